// Hostile and broken input in the page (issue 19), in Debian's headless
// Chromium on the demo: imported label ids with gaps (a new label gets a
// fresh id, deleting it deletes only it), a label added just before another
// file is opened (autosaved under its own recording, never lost), and 100k
// imported labels (the page stays responsive; the table is capped), a
// decode bomb (refused by name; the labels survive it), and kept
// segmentations that do not deserialise (passed over).
// Screenshots: target/browser-screenshots/hostile-{decode-bomb,100k}.png.
//   node tests/browser/hostile.mjs [BOMB.mcap]   (after scripts/build-web.sh and
//   cargo test, which writes the bomb to target/tmp/decode_bomb.mcap)
import { mkdirSync, writeFileSync } from "node:fs";
import { root, screenshot, sharedReplayCaches, start, verdict, waitDone as waitForDone, watch } from "./harness.mjs";

const demo = `${root}fixtures/demo.mcap`;
const out = `${root}target/browser-hostile`;
mkdirSync(out, { recursive: true });
const { fail, check, exit } = verdict();

const { browser, origin, close } = await start();
// The demo's detections app.mjs kept (in scripts/test.sh): this file's
// subject is hostile input, not detection.
const page = await browser.newPage({ viewport: { width: 1500, height: 1000 }, storageState: await sharedReplayCaches(origin) });
watch(page, { origin, onPageError: (e) => fail(`page error: ${e.message}`) });

const ids = () => page.$$eval("#labels tbody tr", (trs) => trs.map((tr) => tr.cells[0].textContent));
const count = () => page.$eval("#labels-panel", (p) => Number(p.dataset.count));
const waitDone = (what) => waitForDone(page, check, what);
/// A labels file (rovmap-core's JSON) of litter items `[id, x, y]`.
function labelsFile(name, items) {
  const path = `${out}/${name}`;
  writeFileSync(path, JSON.stringify({ litter: items.map(([id, x, y]) => ({ id, class: "plastic", x, y })), rov_checkpoints: [] }));
  return path;
}
async function importLabels(path, n) {
  await page.setInputFiles("#import-labels", path);
  await page.waitForFunction((n) => Number(document.getElementById("labels-panel").dataset.count) === n, n, { timeout: 60000 });
}
/// Adds a litter label by clicking near the map's top-left corner (away from
/// the labels these tests import, which a click there would select instead),
/// each time 40 px further right (a click on an earlier one would select it).
let mapClicks = 0;
async function clickMap() {
  const map = await page.$("#map");
  await map.scrollIntoViewIfNeeded();
  const box = await map.boundingBox();
  await page.mouse.click(box.x + 30 + 40 * (mapClicks++ % 8), box.y + 30);
}

try {
  await page.goto(`${origin}/`);
  await waitDone("demo opened and replayed");
  await page.check("#label-mode");

  // ---- ids: after importing L1, L3 a new label is L4, not a second L3.
  await importLabels(labelsFile("gaps.json", [["L1", 1, 1], ["L3", 1.2, 1.2]]), 2);
  await clickMap();
  await page.waitForFunction(() => Number(document.getElementById("labels-panel").dataset.count) === 3);
  const added = await ids();
  check(JSON.stringify(added) === '["L1","L3","L4"]', `after importing L1, L3 a new label gets a fresh id: ${added.join(", ")}`);
  await page.click("#labels tbody tr:last-child button");
  await page.waitForFunction(() => Number(document.getElementById("labels-panel").dataset.count) !== 3);
  const left = await ids();
  check(JSON.stringify(left) === '["L1","L3"]', `deleting the new label deletes only it: ${left.join(", ")} left`);

  // ---- autosave: a label added right before another file is opened (here
  // one that fails to open, quickly) is saved under the demo's content.
  writeFileSync(`${out}/not_mcap.mcap`, "this is not a recording\n");
  await clickMap();
  await page.setInputFiles("#file", `${out}/not_mcap.mcap`); // well within the 150 ms debounce
  await page.waitForFunction(() => !document.getElementById("message").hidden, null, { timeout: 60000 });
  await page.setInputFiles("#file", demo);
  await waitDone("the demo opened again after a bad file");
  const back = await ids();
  check(back.length === 3 && back.includes("L1") && back.includes("L3"), `the label added just before opening another file was saved with the demo: ${back.join(", ")}`);

  // ---- the same, opening a different valid recording: its labels are its
  // own (the demo's are not saved under it), and the demo keeps the new one.
  await page.check("#label-mode");
  await clickMap();
  await page.setInputFiles("#file", `${root}fixtures/robot_localization/husky_bag1.mcap`);
  await page.waitForFunction(() => /husky_bag1\.mcap: (done|.*fail|cannot)/.test(document.getElementById("status").textContent), null, { timeout: 600000 });
  const husky = await count();
  check(husky === 0, `the other recording opens with its own (no) labels: ${husky}`);
  await page.setInputFiles("#file", demo);
  await waitDone("the demo opened again after the other recording");
  const demoAgain = await ids();
  check(demoAgain.length === 4, `the demo has its 4 labels back: ${demoAgain.join(", ")}`);

  // ---- a decode bomb (tests/cli.rs writes it: 4 KB, one IMU message of 100M
  // empty structs, 3.2 GB decoded): the page refuses the message by name and
  // stays up (its worker grew to 7.6 GB and the tab died before the limit);
  // the demo's labels are still there after it.
  const bomb = process.argv[2] ?? `${root}target/tmp/decode_bomb.mcap`;
  await page.setInputFiles("#file", bomb);
  await page.waitForFunction(() => /decode_bomb\.mcap: (done|.*fail|cannot)/.test(document.getElementById("status").textContent) || !document.getElementById("message").hidden, null, { timeout: 300000 });
  const said = await page.evaluate(() => document.body.innerText);
  const refusal = said.split("\n").find((l) => l.includes("per-message limit")) ?? "";
  check(/over the per-message limit of 256 MiB/.test(refusal) && refusal.includes("/imu"), `the decode bomb's message is refused by name: "${refusal.trim()}"`);
  await page.evaluate(() => window.scrollTo(0, 0)); // the status and its warnings
  await screenshot(page, "hostile-decode-bomb");
  await page.setInputFiles("#file", demo);
  await waitDone("the demo opened again after the decode bomb");
  const afterBomb = await ids();
  check(afterBomb.length === 4, `the demo's 4 labels survive the decode bomb: ${afterBomb.join(", ")}`);

  // ---- kept segmentations that do not deserialise (a damaged IndexedDB):
  // after a reload (nothing in memory) the demo still replays, segmenting
  // every overhead frame itself, and its labels are there.
  const damaged = await page.evaluate(() => new Promise((resolve) => {
    const req = indexedDB.open("rovmap");
    req.onerror = () => resolve(-1);
    req.onsuccess = () => {
      const tx = req.result.transaction("segmentations", "readwrite");
      const keys = tx.objectStore("segmentations").getAllKeys();
      keys.onsuccess = () => { for (const k of keys.result) tx.objectStore("segmentations").put({ value: { segmentation: "garbage", frames: 7 }, saved: Date.now() }, k); };
      tx.oncomplete = () => { req.result.close(); resolve(keys.result.length); };
    };
  }));
  await page.reload();
  await waitDone("the demo replayed after its kept segmentations were damaged");
  const work = (await page.getAttribute("#status", "title")) ?? "";
  const frames = work.match(/ (\d+) of (\d+) overhead frames decoded and segmented/);
  check(damaged > 0 && frames && frames[1] === frames[2] && Number(frames[1]) > 0, `${damaged} damaged segmentation record(s) are passed over: "${work}"`);
  const afterDamage = await ids();
  check(afterDamage.length === 4, `the demo's 4 labels are there after it: ${afterDamage.join(", ")}`);

  // ---- 100k labels: imported, evaluated and drawn without freezing.
  const n = 100000;
  const many = Array.from({ length: n }, (_, i) => [`L${i + 1}`, -1.5 + 3 * ((i * 7919) % n) / n, -1 + 2 * ((i * 104729) % n) / n]);
  const path = labelsFile("100k.json", many);
  const started = Date.now();
  await page.setInputFiles("#import-labels", path);
  await page.waitForFunction((n) => document.getElementById("truth-source").textContent.includes(`your ${n} label`), n, { timeout: 120000 });
  const took = (Date.now() - started) / 1000;
  // Timings are reported, not asserted (speed belongs in benchmarks); the
  // wait's timeout is the hang guard, and a RangeError fails the run below.
  check(true, `100k labels imported, evaluated and drawn in ${took.toFixed(1)} s`);
  const frameStarted = Date.now();
  await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => resolve())));
  const frame = Date.now() - frameStarted;
  check(true, `the page then paints a frame in ${frame} ms`);
  const rows = await page.$$eval("#labels tbody tr", (trs) => trs.length);
  const tail = await page.textContent("#labels tbody tr:last-child");
  check(rows <= 501 && tail.includes(`and ${n - 500} more`), `the table shows ${rows} rows, the last "${tail}"`);
  const rmse = await page.$$eval("#rmse-selected td", (tds) => tds.map((td) => td.textContent));
  check(rmse.length === 8 && Number.isFinite(Number(rmse[2])), `the RMSE panel is evaluated against them: ${rmse.join(" | ")}`);
  const addStarted = Date.now();
  await clickMap();
  await page.waitForFunction((n) => Number(document.getElementById("labels-panel").dataset.count) === n + 1, n, { timeout: 20000 });
  check(true, `one more label added among them in ${Date.now() - addStarted} ms`);
  await screenshot(page, "hostile-100k"); // the map (dots), the RMSE panel, the table's head
} catch (e) {
  fail(e.stack ?? String(e));
  await screenshot(page, "hostile-failure", { fullPage: true }).catch(() => {});
} finally {
  await close();
}
exit();
