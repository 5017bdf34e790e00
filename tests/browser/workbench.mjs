// The page as a workbench, at 1366x768 and 1920x1080 in Debian's headless
// Chromium: the overhead frame, the transport and the RMSE panel in view
// while labelling; clicks on the zoomed overhead frame (2x, 4x) landing
// within 5 mm of the items; the x plot's hover read-out equal to the
// trajectory `rovmap pose` writes; a misspelt topic in the profile named in
// a message in view, gone after the next good run; the transport's keys;
// labelling mode kept across a reload. Screenshots:
// target/browser-screenshots/workbench-*.png.
//   node tests/browser/workbench.mjs [PREFIX]   (after scripts/build-web.sh and a release build of the CLI)
// PREFIX: the output prefix of a `rovmap process fixtures/demo.mcap -o PREFIX`
// already run (scripts/test.sh shares one); without it the test runs it.
import { execFileSync } from "node:child_process";
import { mkdirSync, readFileSync } from "node:fs";
import { keepReplayCaches, root, screenshot, sharedReplayCaches, shots, start, verdict, waitDone as waitForDone, watch } from "./harness.mjs";
import { overheadPixel } from "./overhead_model.mjs";

const cli = `${root}target/release/rovmap`;
const demo = `${root}fixtures/demo.mcap`;
const out = `${root}target/browser-workbench`;
mkdirSync(out, { recursive: true });
const { fail, check, exit } = verdict();

// ------------------------------------------------------------ read natively
const cat = (topic) => JSON.parse(execFileSync(cli, ["cat", "--topic", topic, "--limit", "1", demo]).toString().split("\n")[0]).message;
const prefix = process.argv[2] ?? `${out}/demo`;
if (!process.argv[2]) execFileSync(cli, ["process", demo, "-o", prefix], { stdio: "ignore" });
const truth = JSON.parse(readFileSync(`${prefix}_report.json`, "utf8")).ground_truth;
const tum = readFileSync(`${prefix}_pose.tum`, "utf8").split("\n").filter((l) => l && !l.startsWith("#")).map((l) => l.split(" ").map(Number));
const info = cat("/overhead/camera_info");
const tf = cat("/tf_static").transforms.find((t) => t.child_frame_id === info.header.frame_id);
const pixelOf = overheadPixel(info, tf);
const LABEL_Z = -1.0 + 0.035; // the profile's floor_z_m + object_height_m (the labelling plane)

const { browser, origin, close } = await start();
/// Whether the element's box lies inside the viewport, and is what a person
/// sees at its centre (not covered by the sticky top bar or another panel).
async function inView(page, selector) {
  const [box, size] = [await (await page.$(selector)).boundingBox(), page.viewportSize()];
  const seen = box && await page.evaluate(([sel, x, y]) => Boolean(document.elementFromPoint(x, y)?.closest(sel)), [selector, box.x + box.width / 2, box.y + box.height / 2]);
  const inside = seen && box.x >= -1 && box.y >= -1 && box.x + box.width <= size.width + 1 && box.y + box.height <= size.height + 1;
  return { inside, box: box ? `${box.x.toFixed(0)},${box.y.toFixed(0)} ${box.width.toFixed(0)}x${box.height.toFixed(0)}` : "none" };
}
// The page's detections and segmentations of the demo: those app.mjs's first replay kept (in
// scripts/test.sh), else the first window size's own for the second: each
// size starts as a new user's page would (no labels, profile or layout) but
// replays without detecting again (detection in the page is app.mjs's).
let replayCaches;
async function openPage(width, height) {
  replayCaches ??= await sharedReplayCaches(origin);
  const context = await browser.newContext({ viewport: { width, height }, acceptDownloads: true, storageState: replayCaches });
  const page = await context.newPage();
  watch(page, { origin, onPageError: (e) => fail(`page error: ${e.message}`) });
  await page.goto(`${origin}/`);
  await waitDone(page, `${width}x${height}: the demo replays`);
  return { context, page };
}
const waitDone = (page, what) => waitForDone(page, check, what);
const clock = async (page) => Number((await page.textContent("#clock")).split(" ")[0]);
const duration = async (page) => Number((await page.textContent("#clock")).split(" / ")[1].split(" ")[0]);

try {
  for (const [width, height] of [[1366, 768], [1920, 1080]]) {
    const { context, page } = await openPage(width, height);
    const tag = `${width}x${height}`;
    // ---- everything needed while labelling is on one screen
    if (!(await page.isChecked("#label-mode"))) await page.keyboard.press("l");
    for (const selector of ["#overhead", "#transport", "#rmse-panel", "#timeline"]) {
      const { inside, box } = await inView(page, selector);
      check(inside, `${tag}: ${selector} is inside the viewport while labelling (${box})`);
    }
    check((await page.evaluate(() => scrollY)) === 0, `${tag}: the page is not scrolled to see them`);
    const plots = await inView(page, "#plots-panel");
    check(plots.inside, `${tag}: the pose plots are in view too (${plots.box})`);
    await screenshot(page, `workbench-${tag}`);

    if (width === 1366) {
      // ---- clicks on the zoomed overhead frame (+ doubles the zoom about the pointer)
      const canvas = await page.$("#overhead");
      const [items, zooms] = [[truth[0], truth[Math.floor(truth.length / 2)]], [2, 4]];
      for (const [k, want] of zooms.entries()) {
        const item = items[k];
        const [u, v] = pixelOf(item.x, item.y, LABEL_Z);
        const screenAt = async () => {
          const box = await canvas.boundingBox();
          const view = JSON.parse(await canvas.getAttribute("data-view"));
          const s = box.width / info.width;
          return [box.x + (u + 0.5 - view.x) * view.zoom * s, box.y + (v + 0.5 - view.y) * view.zoom * s, view.zoom];
        };
        let [sx, sy, zoom] = await screenAt();
        while (zoom < want) {
          await page.mouse.move(sx, sy);
          await page.keyboard.press("+");
          [sx, sy, zoom] = await screenAt();
        }
        const before = Number(await page.getAttribute("#labels-panel", "data-count"));
        await page.mouse.click(sx, sy);
        await page.waitForFunction((n) => Number(document.getElementById("labels-panel").dataset.count) === n + 1, before, { timeout: 10000 });
        const cells = await page.$$eval("#labels tbody tr.selected td", (tds) => tds.map((td) => td.textContent));
        const [x, y] = [Number(cells[2]), Number(cells[3])];
        const error = Math.hypot(x - item.x, y - item.y);
        check(zoom === want && error < 0.005, `${tag}: a click at ${zoom}x zoom lands ${(error * 1000).toFixed(2)} mm from item ${item.id}`);
        await screenshot(page, `workbench-zoom-${want}x`);
        await page.mouse.move(sx, sy);
        await page.keyboard.press("0");
      }
      check(JSON.parse(await canvas.getAttribute("data-view")).zoom === 1, "0 fits the frame again");

      // ---- selecting a label: in the table, its pair in the RMSE panel; ] moves to the next
      await page.waitForFunction(() => document.getElementById("truth-source").textContent.includes("your 2 label"), null, { timeout: 20000 });
      const selectedPair = () => page.$eval("#pairs tbody tr.selected", (tr) => tr.dataset.truth).catch(() => null);
      const marked = (id) => page.waitForFunction((id) => document.querySelector("#labels tbody tr.selected td")?.textContent === id
        && document.querySelector("#pairs tbody tr.selected")?.dataset.truth === id, id, { timeout: 10000 }).then(() => true, () => false);
      await page.click("#labels tbody tr:first-child td:first-child");
      check(await marked("L1"), `a click on L1's row selects it, and marks its pair in the RMSE panel (${await selectedPair()})`);
      await page.keyboard.press("]");
      check(await marked("L2"), `] selects the next label, on every panel (${await selectedPair()})`);

      // ---- the x plot's hover read-out is the trajectory at that time
      const start = Number(await page.getAttribute("#summary", "data-start"));
      const over = await (await page.$("[data-axis=x] .u-over")).boundingBox();
      for (const f of [0.3, 0.62]) {
        await page.mouse.move(over.x + over.width * f, over.y + over.height / 2);
        const legend = await page.$$eval("[data-axis=x] .u-legend .u-series", (rows) => rows.map((r) => [r.querySelector(".u-label")?.textContent, r.querySelector(".u-value")?.textContent]));
        const t = parseFloat(legend[0][1]); // "12.340 s"
        const filtered = Number(legend.find(([name]) => name === "filtered")[1]);
        const row = tum.reduce((best, r) => (Math.abs(r[0] - (start + t)) < Math.abs(best[0] - (start + t)) ? r : best));
        check(Math.abs(row[0] - (start + t)) < 1e-3 && Math.abs(row[1] - filtered) < 1e-4,
          `hover at ${(f * 100).toFixed(0)}% of the x plot: t ${t} s, filtered x ${filtered} m; rovmap pose's TUM at ${(row[0] - start).toFixed(3)} s: ${row[1].toFixed(4)} m`);
      }
      await screenshot(page, "workbench-plot-hover");

      // ---- residuals: rovmap-core's, the filtered estimate minus the ground truth at the truth's stamps
      const truthTum = readFileSync(`${prefix}_truth.tum`, "utf8").split("\n").filter((l) => l && !l.startsWith("#")).map((l) => l.split(" ").map(Number));
      await page.check("input[name=plot-mode][value=residuals]");
      await page.waitForFunction(() => document.querySelector("[data-axis=x] .u-legend")?.textContent.includes("−"), null, { timeout: 20000 });
      const residualOver = await (await page.$("[data-axis=x] .u-over")).boundingBox();
      await page.mouse.move(residualOver.x + residualOver.width * 0.62, residualOver.y + residualOver.height / 2);
      const residualLegend = await page.$$eval("[data-axis=x] .u-legend .u-series", (rows) => rows.map((r) => [r.querySelector(".u-label")?.textContent, r.querySelector(".u-value")?.textContent]));
      const rt = start + parseFloat(residualLegend[0][1]);
      const residualShown = Number(residualLegend.find(([name]) => name?.startsWith("filtered"))?.[1]);
      const sample = truthTum.reduce((best, r) => (Math.abs(r[0] - rt) < Math.abs(best[0] - rt) ? r : best));
      const following = tum.findIndex((r) => r[0] >= sample[0]);
      const [a, b] = [tum[following - 1], tum[following]];
      const estimate = a[1] + ((sample[0] - a[0]) / (b[0] - a[0])) * (b[1] - a[1]);
      check(Math.abs(sample[0] - rt) < 1e-3 && Math.abs(estimate - sample[1] - residualShown) < 1e-4,
        `residuals at ${(rt - start).toFixed(3)} s: the plot's filtered x − truth ${residualShown} m; rovmap pose's TUM minus the truth's: ${(estimate - sample[1]).toFixed(4)} m`);
      await screenshot(page, "workbench-residuals");
      await page.check("input[name=plot-mode][value=values]");

      // ---- a misspelt topic: the message is in view, naming the close match; the next good run clears it
      const good = await page.inputValue("#profile");
      const misspelt = /^\s*overhead_image\s*=/m.test(good)
        ? good.replace(/^(\s*overhead_image\s*=\s*)".*"/m, '$1"/overhead/image_raw/compresed"')
        : good.includes("[topics]") ? good.replace("[topics]", '[topics]\noverhead_image = "/overhead/image_raw/compresed"')
        : `${good}\n[topics]\noverhead_image = "/overhead/image_raw/compresed"\n`;
      await page.fill("#profile", misspelt);
      await page.click("#profile-apply");
      await page.waitForFunction(() => { const n = document.querySelector("#setup > .notice"); return n && !n.hidden; }, null, { timeout: 60000 });
      const said = await page.textContent("#setup > .notice");
      const shown = await inView(page, "#setup > .notice");
      check(said.includes("/overhead/image_raw/compresed") && said.includes("closest recorded: `/overhead/image_raw/compressed`"), `a misspelt topic is named with its close match: "${said.slice(0, 160)}"`);
      check(shown.inside, `the message is in view where the profile was applied (${shown.box})`);
      await screenshot(page, "workbench-broken-profile");
      await page.fill("#profile", good);
      await page.click("#profile-apply");
      await waitDone(page, "the good profile replays again");
      check(await page.$eval("#setup > .notice", (n) => n.hidden), "the message is gone after the next good run");

      // ---- the overhead preview segments as the replay does, the profile's min_area_px included
      const bar = await (await page.$("#timeline")).boundingBox();
      await page.mouse.click(bar.x + bar.width / 2, bar.y + bar.height / 2);
      await page.waitForFunction(() => /frame at (29\.9|30\.0)/.test(document.getElementById("overhead-info").textContent), null, { timeout: 20000 });
      const patches = () => page.$eval("#overhead-info", (e) => ({ preview: e.dataset.patch, replay: e.dataset.replayPatch, text: e.textContent }));
      const taken = await patches();
      check(taken.preview !== "null" && taken.preview === taken.replay, `at 30 s the preview's patch is the replay's: ${taken.preview}`);
      // One pixel more than that patch: the replay no longer takes it, nor does the preview.
      const area = JSON.parse(taken.preview).area_px;
      const strict = /^\s*min_area_px\s*=/m.test(good)
        ? good.replace(/^(\s*min_area_px\s*=\s*)\d+/m, `$1${area + 1}`)
        : good.includes("[segmentation]") ? good.replace("[segmentation]", `[segmentation]\nmin_area_px = ${area + 1}`)
        : `${good}\n[segmentation]\nmin_area_px = ${area + 1}\n`;
      await page.fill("#profile", strict);
      await page.click("#profile-apply");
      await waitDone(page, `the replay with min_area_px = ${area + 1}`);
      const strictShown = await page.waitForFunction(() => {
        const e = document.getElementById("overhead-info");
        return e.dataset.patch === "null" && e.dataset.replayPatch === "null" && e.textContent;
      }, null, { timeout: 20000 }).then((h) => h.jsonValue(), () => null);
      const rejected = await patches();
      check(strictShown && rejected.text.includes(`no patch: largest ${area} px`) && rejected.text.includes(`< min_area_px ${area + 1}, as replayed`),
        `with min_area_px ${area + 1} neither the preview nor the replay takes the ${area} px region: preview ${rejected.preview}, replay ${rejected.replay}, "${rejected.text}"`);
      await screenshot(await page.$("#overhead-panel"), "workbench-min-area");
      await page.fill("#profile", good);
      await page.click("#profile-apply");
      await waitDone(page, "the good profile replays again");

      // ---- the HSV sliders applied to the pipeline: keys of the session's profile, shown in its editor
      await page.click("#overhead-panel details summary");
      await page.$eval("#hsv input[data-index='4']", (input) => { input.value = "97"; input.dispatchEvent(new Event("input")); });
      await page.click("#hsv button");
      await waitDone(page, "the replay with the sliders' value low 97");
      const slid = await page.inputValue("#profile");
      const section = (/\[segmentation\]\n[^]*?(\n\n|$)/.exec(slid) ?? [""])[0];
      check(/\nvalue = \[\s*97,/.test(section), `the sliders' value low is in the profile: ${section.replace(/\s+/g, " ")}`);
      await page.fill("#profile", good);
      await page.click("#profile-apply");
      await waitDone(page, "the good profile replays again");

      // ---- the filter node's namespace, typed in the set-up: into the profile, and the node runs there
      const finalBefore = await page.textContent("#final");
      await page.fill("#filter-namespace", "/coug1");
      await page.press("#filter-namespace", "Enter");
      await page.waitForFunction(() => /namespace = "\/coug1"/.test(document.getElementById("profile").value), null, { timeout: 60000 });
      await waitDone(page, "the replay with the filter in /coug1");
      const title = await page.getAttribute("#filter-namespace", "title");
      check(title.includes("coug1/") && title.includes("in /coug1"), `the set-up says where the node runs: "${title}"`);
      // The demo's inputs are the engine's own stages, bound by name: a namespace moves none of them.
      check((await page.textContent("#final")) === finalBefore, "the demo's filter ends where it did (its inputs are bound to rovmap's stages)");
      await page.fill("#filter-namespace", "");
      await page.press("#filter-namespace", "Enter");
      await page.waitForFunction(() => !/namespace = /.test(document.getElementById("profile").value), null, { timeout: 60000 });
      await waitDone(page, "the replay with the file's namespace again");

      // ---- transport keys, also after a dropdown took the focus
      await page.selectOption("#speed", "10");
      await page.keyboard.press("End");
      check(Math.abs((await clock(page)) - (await duration(page))) < 1e-6, "End goes to the end (after choosing a speed)");
      await page.keyboard.press("Space");
      await page.waitForTimeout(400);
      await page.keyboard.press("Space");
      const replayed = await clock(page);
      check(replayed > 0 && replayed < 20, `play at the end plays from the start (clock ${replayed} s)`);
      await page.keyboard.press("Home");
      check((await clock(page)) === 0, "Home goes to the start");
      await page.keyboard.press(".");
      const next = await clock(page);
      await page.keyboard.press(".");
      const after = await clock(page);
      check(next > 0 && after > next && after - next < 0.5, `. steps by overhead frame: ${next} s, then ${after} s`);
      // Undo keeps a selection, so Delete acts.
      const count = Number(await page.getAttribute("#labels-panel", "data-count"));
      await page.keyboard.press("Control+z");
      await page.waitForFunction((n) => Number(document.getElementById("labels-panel").dataset.count) === n - 1, count, { timeout: 10000 });
      check((await page.$$("#labels tbody tr.selected")).length === 1, "after undo a label is selected");
      await page.keyboard.press("Delete");
      await page.waitForFunction((n) => Number(document.getElementById("labels-panel").dataset.count) === n - 2, count, { timeout: 10000 });
      check(true, "Delete then removes the selected label");
      // Labelling mode survives a reload.
      await page.reload();
      await waitDone(page, "reloaded");
      check(await page.isChecked("#label-mode"), "labelling mode is remembered across a reload");
      // Maximise the map, with the whole recording's map on.
      await page.click("#layers summary");
      await page.check("[data-layer=allTime]");
      await page.click("#layers summary");
      await page.click("#map-panel .maximise");
      const map = await inView(page, "#map");
      check(map.inside, `the maximised map fills the window (${map.box})`);
      check((await page.textContent("#map-legend")).includes("in the whole recording"), "the map shows the whole recording's map");
      await screenshot(page, "workbench-map-maximised");
      await page.keyboard.press("Escape");

      // ---- the grid follows js/panels.js's list, and its splitters resize its tracks
      const order = await page.$$eval("#workbench > .panel", (ps) => ps.map((p) => p.id).join());
      check(order === "overhead-panel,map-panel,rmse-panel,rov-panel,plots-panel,labels-panel", `the panels in the list's order: ${order}`);
      const box = (sel) => page.$eval(sel, (e) => { const r = e.getBoundingClientRect(); return [r.width, r.height]; });
      const dragBy = async (sel, dx, dy) => {
        const b = await (await page.$(sel)).boundingBox();
        const [x, y] = [b.x + b.width / 2, b.y + Math.min(b.height / 2, 200)];
        await page.mouse.move(x, y);
        await page.mouse.down();
        await page.mouse.move(x + dx, y + dy, { steps: 5 });
        await page.mouse.up();
      };
      const [overheadBefore, mapBefore, rovBefore] = [await box("#overhead-panel"), await box("#map-panel"), await box("#rov-panel")];
      await dragBy(".splitter.col[data-key=c1]", 80, 0);
      await dragBy(".splitter.row[data-key=r1]", 0, 60);
      const [overheadAfter, mapAfter, rovAfter] = [await box("#overhead-panel"), await box("#map-panel"), await box("#rov-panel")];
      check(overheadAfter[0] > overheadBefore[0] + 50 && mapAfter[0] < mapBefore[0] - 50,
        `the first column's splitter moves the overhead | map boundary: widths ${overheadBefore[0].toFixed(0)} | ${mapBefore[0].toFixed(0)} -> ${overheadAfter[0].toFixed(0)} | ${mapAfter[0].toFixed(0)}`);
      check(overheadAfter[1] > overheadBefore[1] + 30 && rovAfter[1] < rovBefore[1] - 30,
        `the row splitter moves the rows' boundary: heights ${overheadBefore[1].toFixed(0)} / ${rovBefore[1].toFixed(0)} -> ${overheadAfter[1].toFixed(0)} / ${rovAfter[1].toFixed(0)}`);
      await screenshot(page, "workbench-resized");
      await page.click("#layout-reset");
      const reset = await box("#overhead-panel");
      check(Math.abs(reset[0] - overheadBefore[0]) < 2 && Math.abs(reset[1] - overheadBefore[1]) < 2, `reset layout restores the tracks (${reset.map((v) => v.toFixed(0))})`);
    }
    replayCaches ??= await keepReplayCaches(context);
    await context.close();
  }
} catch (e) {
  fail(e.stack ?? String(e));
} finally {
  await close();
}
console.log(`screenshots: ${shots}/workbench-*.png`);
exit();
