// The page as a user drives it, in Debian's headless Chromium: open the demo,
// play, seek, label every litter item by clicking it on the overhead frame,
// read the RMSE panel and compare it with `rovmap process --truth` on the
// exported labels; reload (labels autosaved), export/clear/import, undo/redo,
// a truncated and a corrupt file, a detector that fails to load. Screenshots
// of each panel go to target/browser-screenshots/app-*.png.
//   node tests/browser/app.mjs [REPORT [X Y Z]]   (after scripts/build-web.sh and a release build of the CLI)
// REPORT: `rovmap process fixtures/demo.mcap`'s report, if it was made
// already (scripts/test.sh's); otherwise this runs it. X Y Z: the final
// position `rovmap pose fixtures/demo.mcap` printed, if it was run already;
// otherwise this runs it. The page's first replay (the default demo, opened
// with no query) is checked against both: it is the one full replay of the
// demo in this file (smoke.mjs checks the other recordings' defaults).
import { execFileSync } from "node:child_process";
import { mkdirSync, readFileSync, writeFileSync } from "node:fs";
import { checkFinalPosition, keepReplayCaches, root, screenshot, shots, start, verdict, waitDone as waitForDone, watch } from "./harness.mjs";
import { overheadPixel } from "./overhead_model.mjs";

const cli = `${root}target/release/rovmap`;
const demo = `${root}fixtures/demo.mcap`;
const out = `${root}target/browser-app`;
mkdirSync(out, { recursive: true });

const { fail, check, exit } = verdict();

// ------------------------------------------------------------ ground truth and the overhead camera, read natively
const cat = (topic) => JSON.parse(execFileSync(cli, ["cat", "--topic", topic, "--limit", "1", demo]).toString().split("\n")[0]).message;
const reportPath = process.argv[2] ?? `${out}/recorded_report.json`;
if (!process.argv[2]) execFileSync(cli, ["process", demo, "-o", `${out}/recorded`], { stdio: "ignore" });
const recorded = JSON.parse(readFileSync(reportPath, "utf8"));
const finalPosition = process.argv.length >= 6 ? process.argv.slice(3, 6).map(Number)
  : execFileSync(cli, ["pose", demo, "-o", `${out}/pose`]).toString().match(/final pose at .*: x (.*) m, y (.*) m, z (.*) m, yaw/).slice(1, 4).map(Number);
const truth = recorded.ground_truth;
const info = cat("/overhead/camera_info");
const tf = cat("/tf_static").transforms.find((t) => t.child_frame_id === info.header.frame_id);

const pixelOf = overheadPixel(info, tf);

// ------------------------------------------------------------ the page
const { browser, origin, close } = await start();
const context = await browser.newContext({ viewport: { width: 1500, height: 1000 }, acceptDownloads: true });
const page = await context.newPage();
const { foreign } = watch(page, { origin, onPageError: (e) => fail(`page error: ${e.message}`) });
page.on("response", (r) => { if (r.status() >= 400) fail(`${r.status()} for ${r.url()}`); });
const status = () => page.textContent("#status");
const waitDone = (what, timeout) => waitForDone(page, check, what, timeout);
async function download(buttonId, path) {
  const [d] = await Promise.all([page.waitForEvent("download"), page.click(`#${buttonId}`)]);
  await d.saveAs(path);
  return readFileSync(path, "utf8");
}
const labelCount = () => page.$$eval("#labels tbody tr", (trs) => trs.length);
const clock = async () => Number((await page.textContent("#clock")).split(" ")[0]);

try {
  await page.goto(`${origin}/`);
  await waitDone("demo opened and replayed");
  await keepReplayCaches(context); // for the browser files after this one (harness.mjs)
  const firstWork = await page.getAttribute("#status", "title");
  check(firstWork.includes(` ${recorded.counts.overhead_frames} of ${recorded.counts.overhead_frames} overhead frames decoded and segmented in this replay`),
    `a fresh page's replay decodes and segments each overhead frame once: "${firstWork}"`);
  // The default page's figures against the native CLI's on the same recording.
  const topicRows = await page.$$eval("#topics tbody tr", (trs) => trs.length);
  check(topicRows > 0, `the demo's topics are listed (${topicRows})`);
  await checkFinalPosition(page, finalPosition, "default demo", check);
  console.log(`page: ${await page.textContent("#rmse")}`);
  await screenshot(page, "page-0");
  const summary = await page.textContent("#summary");
  console.log(`page: ${summary}`);
  check(summary.includes("read by HTTP range requests"), "the demo is read by range requests, not downloaded whole");

  // Play for a while, pause: the clock moves and the frames follow it.
  await page.keyboard.press("Space");
  await page.waitForTimeout(2500);
  await page.keyboard.press("Space");
  const played = await clock();
  check(played > 0.5, `space plays and pauses (clock at ${played} s)`);
  // Seek by clicking the middle of the timeline.
  const bar = await page.$("#timeline");
  const box = await bar.boundingBox();
  await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
  await page.waitForFunction(() => /frame at 29\.9|frame at 30\.0/.test(document.getElementById("overhead-info").textContent), null, { timeout: 20000 });
  const seeked = await clock();
  check(Math.abs(seeked - 30) < 0.2, `clicking the timeline's middle seeks to ${seeked} s`);
  await page.keyboard.press("ArrowRight");
  check(Math.abs((await clock()) - seeked - 0.1) < 1e-6, "right arrow steps 0.1 s");
  await page.waitForFunction(() => /frame at 30\.[01]/.test(document.getElementById("rov-info").textContent), null, { timeout: 20000 });
  console.log(`overhead: ${await page.textContent("#overhead-info")}`);
  console.log(`rov: ${await page.textContent("#rov-info")}`);

  // Label every item by clicking where it is on the overhead frame.
  await page.keyboard.press("l");
  check(await page.isChecked("#label-mode"), "L turns labelling mode on");
  const canvas = await page.$("#overhead");
  const cbox = await canvas.boundingBox();
  const classes = await page.$$eval("#label-class option", (os) => os.map((o) => o.value));
  const z = -1.0 + 0.035; // the profile's floor_z_m + object_height_m (the labelling plane)
  for (const [i, item] of truth.entries()) {
    await page.keyboard.press(String(classes.indexOf(item.class) + 1));
    const [u, v] = pixelOf(item.x, item.y, z);
    await page.mouse.click(cbox.x + (u + 0.5) * (cbox.width / info.width), cbox.y + (v + 0.5) * (cbox.height / info.height));
    await page.waitForFunction((n) => document.querySelectorAll("#labels tbody tr").length === n, i + 1, { timeout: 10000 });
  }
  await page.waitForFunction((n) => document.getElementById("truth-source").textContent.includes(`your ${n} label`), truth.length, { timeout: 20000 });
  const labelsFile = JSON.parse(await download("labels-json", `${out}/labels.json`));
  const labels = labelsFile.litter;
  const worst = Math.max(...labels.map((l, i) => Math.hypot(l.x - truth[i].x, l.y - truth[i].y)));
  check(labels.length === truth.length && worst < 0.005, `${labels.length} labels clicked; largest distance from the true item ${(worst * 1000).toFixed(2)} mm`);
  check(labels.every((l, i) => l.class === truth[i].class), "each label has the class chosen with the number keys");

  // The RMSE panel against `rovmap process --truth` on the same labels.
  execFileSync(cli, ["process", demo, "--truth", `${out}/labels.json`, "-o", `${out}/native`], { stdio: "ignore" });
  const native = JSON.parse(readFileSync(`${out}/native_report.json`, "utf8"));
  const pageReport = JSON.parse(await download("export-report", `${out}/page_report.json`));
  // The selected map's row: map, items, RMSE x, y, overall (cm), precision, recall, duplicates.
  const cells = await page.$$eval("#rmse-selected td", (tds) => tds.map((td) => td.textContent));
  const shown = cells.join(" | ");
  const [sx, sy, so] = [2, 3, 4].map((i) => Number(cells[i]));
  const n = native.fused.evaluation, p = pageReport.fused.evaluation;
  console.log(`page panel: ${shown}`);
  console.log(`native: RMSE x ${(n.rmse_x_m * 100).toFixed(4)} cm, y ${(n.rmse_y_m * 100).toFixed(4)} cm, overall ${(n.rmse_m * 100).toFixed(4)} cm, precision ${n.precision}, recall ${n.recall}`);
  const shownDiff = Math.max(Math.abs(sx / 100 - n.rmse_x_m), Math.abs(sy / 100 - n.rmse_y_m), Math.abs(so / 100 - n.rmse_m));
  check(shownDiff <= 0.001, `the RMSE panel equals rovmap process to 1 mm (largest difference ${(shownDiff * 1000).toFixed(3)} mm; the panel rounds to 0.1 mm)`);
  for (const key of ["fused", "fused_live", "nearest_rule"]) {
    const [a, b] = [pageReport[key].evaluation, native[key].evaluation];
    const d = Math.max(...["rmse_x_m", "rmse_y_m", "rmse_m", "precision", "recall"].map((k) => Math.abs(a[k] - b[k])));
    // wasm and native floating point differ in the last bits (libm, fused
    // operations): agreement to a micrometre is agreement.
    check(d < 1e-6 && a.pairs.length === b.pairs.length && a.duplicates.length === b.duplicates.length, `${key} map: the page's report equals the CLI's (largest difference ${d.toExponential(2)})`);
  }
  for (const key of ["pose_rmse", "smoothed_pose_rmse"]) {
    const pr = [pageReport[key], native[key]];
    check(Math.abs(pr[0].x_m - pr[1].x_m) < 1e-6 && Math.abs(pr[0].y_m - pr[1].y_m) < 1e-6, `${key} equals the CLI's (x ${(pr[0].x_m * 100).toFixed(3)} cm)`);
  }
  // What the replay estimated: the IMU's yaw offset (the demo's is 0) and the floor (-1 m).
  const [py, ny] = [pageReport.yaw_offset, native.yaw_offset];
  check(py.source === "estimated" && Math.abs(py.applied_deg - ny.applied_deg) < 1e-6 && Math.abs(py.applied_deg) < 1,
    `the yaw offset estimated in the page equals the CLI's (${py.applied_deg.toFixed(3)}° vs ${ny.applied_deg.toFixed(3)}°)`);
  check(Math.abs(pageReport.floor.z_m - native.floor.z_m) < 1e-6 && Math.abs(pageReport.floor.z_m + 1) < 0.03,
    `the floor height equals the CLI's (${pageReport.floor.z_m.toFixed(4)} m)`);
  const estimates = await page.textContent("#estimates");
  check(estimates.includes(`IMU yaw offset ${py.applied_deg.toFixed(2)}° (estimated from the recording)`) && estimates.includes("Floor height"), `the page shows the estimates: ${estimates}`);
  check((await page.textContent("#pairs tbody")).length > 0 && (await page.$$("#pairs tbody tr")).length === n.pairs.length, "matched pairs listed");

  // Drag a label, undo the drag (the page may have scrolled: measure again).
  await canvas.scrollIntoViewIfNeeded();
  const dbox = await canvas.boundingBox();
  const [u0, v0] = pixelOf(truth[0].x, truth[0].y, z);
  const at = (u, v) => [dbox.x + (u + 0.5) * (dbox.width / info.width), dbox.y + (v + 0.5) * (dbox.height / info.height)];
  await page.mouse.move(...at(u0, v0));
  await page.mouse.down();
  await page.mouse.move(...at(u0 + 30, v0 + 20), { steps: 5 });
  await page.mouse.up();
  await page.waitForTimeout(500);
  const dragged = JSON.parse(await download("labels-json", `${out}/dragged.json`)).litter;
  check(Math.hypot(dragged[0].x - labels[0].x, dragged[0].y - labels[0].y) > 0.02, "dragging a label moves it");
  await page.keyboard.press("Control+z");
  await page.waitForTimeout(300);
  const undone = JSON.parse(await download("labels-json", `${out}/undone.json`)).litter;
  check(JSON.stringify(undone) === JSON.stringify(labels), "Ctrl+Z undoes the drag");

  for (const id of ["overhead", "rov", "map", "plots"]) {
    await (await page.$(`#${id}`)).evaluate((e) => e.closest("section").scrollIntoView());
    await (await page.$(`#${id}`)).evaluateHandle((e) => e.closest("section")).then((s) => screenshot(s.asElement(), `app-${id}`));
  }
  for (const id of ["labels-panel", "rmse-panel", "setup", "transport"]) await screenshot(await page.$(`#${id}`), `app-${id}`);
  await screenshot(page, "app-page", { fullPage: true });

  // Reload: the labels come back from IndexedDB, and the replay starts from
  // the segmentations and detections the last one kept there.
  await page.reload();
  await waitDone("reloaded");
  const work = await page.getAttribute("#status", "title");
  check(work.includes(` 0 of ${recorded.counts.overhead_frames} overhead frames decoded and segmented in this replay`), `the reload's replay reuses the kept segmentations: "${work}"`);
  const reloaded = JSON.parse(await download("labels-json", `${out}/reloaded.json`)).litter;
  check(JSON.stringify(reloaded) === JSON.stringify(labels), `after a reload the ${reloaded.length} labels are still there, unchanged`);

  // Export, clear, import: identical. Undo/redo around the clear.
  await page.click("#clear-labels");
  check((await labelCount()) === 0, "clear removes the labels");
  await page.keyboard.press("Control+z");
  check((await labelCount()) === truth.length, "Ctrl+Z brings them back");
  await page.keyboard.press("Control+Shift+z");
  check((await labelCount()) === 0, "Ctrl+Shift+Z clears them again");
  await page.setInputFiles("#import-labels", `${out}/labels.json`);
  await page.waitForFunction((n) => document.querySelectorAll("#labels tbody tr").length === n, truth.length);
  const imported = JSON.parse(await download("labels-json", `${out}/imported.json`)).litter;
  check(JSON.stringify(imported) === JSON.stringify(labels), "export, clear, import: identical labels (JSON)");
  await download("labels-csv", `${out}/labels.csv`);
  await page.click("#clear-labels");
  await page.setInputFiles("#import-labels", `${out}/labels.csv`);
  await page.waitForFunction((n) => document.querySelectorAll("#labels tbody tr").length === n, truth.length);
  const fromCsv = JSON.parse(await download("labels-json", `${out}/imported_csv.json`)).litter;
  check(fromCsv.every((l, i) => l.id === labels[i].id && l.class === labels[i].class && Math.abs(l.x - labels[i].x) < 1e-12 && Math.abs(l.y - labels[i].y) < 1e-12), "export, clear, import: identical labels (CSV)");
  const afterImport = JSON.parse(await download("export-report", `${out}/page_report_imported.json`));
  check(Math.abs(afterImport.fused.evaluation.rmse_m - native.fused.evaluation.rmse_m) < 1e-6, "imported labels give the same RMSE");

  // Bad files: a truncated recording and a corrupt one; the page keeps working.
  const bytes = readFileSync(demo);
  writeFileSync(`${out}/truncated.mcap`, bytes.subarray(0, Math.floor(bytes.length * 0.4)));
  const corrupt = Buffer.from(bytes.subarray(0, 4096));
  for (let i = 8; i < corrupt.length; i += 7) corrupt[i] ^= 0x5a;
  writeFileSync(`${out}/corrupt.mcap`, corrupt);
  writeFileSync(`${out}/not_mcap.mcap`, "this is not a recording\n");
  for (const name of ["not_mcap.mcap", "corrupt.mcap", "truncated.mcap"]) {
    await page.setInputFiles("#file", `${out}/${name}`);
    await page.waitForFunction(() => !document.getElementById("message").hidden || document.getElementById("status").textContent.endsWith("done"), null, { timeout: 600000 });
    await page.waitForFunction(() => !/opening|setting up|detecting|replaying|scanning/.test(document.getElementById("status").textContent), null, { timeout: 600000 });
    const message = await page.textContent("#message");
    console.log(`${name}: status "${await status()}", message "${message}"`);
    check(message.includes(name), `${name}: the page says what is wrong, naming the file`);
    if (name === "truncated.mcap") {
      check(/the file ends at byte \d+, before its summary: was the recording cut off\? \d+ complete chunks/.test(message), "a cut-off file is said to be cut off, with what was recovered");
    }
    await screenshot(page, `app-bad-${name.replace(".mcap", "")}`);
  }
  // Still usable: open the demo again from the file picker.
  await page.setInputFiles("#file", demo);
  await waitDone("the demo opens from the file picker after the bad files");
  check((await page.textContent("#summary")).includes("read by byte range from the local file"), "a local file is read by byte range");
  const back = JSON.parse(await download("labels-json", `${out}/back.json`)).litter;
  check(JSON.stringify(back) === JSON.stringify(labels), "the demo's labels come back when it is opened again (identified by content)");

  // An ROV check point: the ROV's position clicked on the overhead frame at
  // 10 s, against `rovmap pose --truth` on the exported point.
  await page.check("#label-mode"); // (remembered across the reload: check is a no-op then)
  await page.selectOption("#label-kind", "rov");
  for (let i = 0; i < 10; i++) await page.keyboard.press("Shift+ArrowRight");
  await page.waitForFunction(() => /^frame at 10\.00/.test(document.getElementById("overhead-info").textContent), null, { timeout: 20000 });
  const poses = execFileSync(cli, ["cat", "--topic", "/ground_truth/pose", "--limit", "1000", demo], { maxBuffer: 1 << 28 }).toString().trim().split("\n").map((l) => JSON.parse(l));
  const at10 = poses.reduce((best, m) => (Math.abs(m.log_time - (poses[0].log_time + 10e9)) < Math.abs(best.log_time - (poses[0].log_time + 10e9)) ? m : best));
  const rovAt = at10.message.pose.position;
  const overheadNow = await page.$("#overhead"); // the page was reloaded
  await overheadNow.scrollIntoViewIfNeeded();
  const rbox = await overheadNow.boundingBox();
  const [ru, rv] = pixelOf(rovAt.x, rovAt.y, rovAt.z);
  await page.mouse.click(rbox.x + (ru + 0.5) * (rbox.width / info.width), rbox.y + (rv + 0.5) * (rbox.height / info.height));
  await page.waitForFunction(() => /ROV check points: 1 inside/.test(document.getElementById("checkpoint-rmse").textContent), null, { timeout: 20000 });
  const shownCheckpoint = await page.textContent("#checkpoint-rmse");
  const file = JSON.parse(await download("labels-json", `${out}/with_checkpoint.json`));
  const cp = file.rov_checkpoints[0];
  check(Math.hypot(cp.x - rovAt.x, cp.y - rovAt.y) < 0.01, `ROV check point clicked at ${(Math.hypot(cp.x - rovAt.x, cp.y - rovAt.y) * 1000).toFixed(1)} mm from the true position`);
  writeFileSync(`${out}/checkpoints.csv`, `stamp_secs,x,y\n${cp.stamp_secs},${cp.x},${cp.y}\n`);
  const poseOut = execFileSync(cli, ["pose", demo, "--truth", `${out}/checkpoints.csv`, "-o", `${out}/pose`], { stdio: ["ignore", "pipe", "ignore"] }).toString();
  const nativeCp = poseOut.match(/check-point RMSE \(1 points\): x ([\d.]+) m, y ([\d.]+) m/);
  const pageCp = shownCheckpoint.match(/RMSE x ([\d.]+) cm, y ([\d.]+) cm/);
  const cpDiff = nativeCp && pageCp ? Math.max(Math.abs(pageCp[1] / 100 - nativeCp[1]), Math.abs(pageCp[2] / 100 - nativeCp[2])) : NaN;
  check(cpDiff <= 0.001, `check-point RMSE in the page (${shownCheckpoint}) equals rovmap pose --truth (x ${nativeCp?.[1]} m, y ${nativeCp?.[2]} m) to 1 mm`);

  // The Detector panel: the bundled model on the simulator's recording
  // (no warning), then a model from another lab loaded from a file (an
  // ultralytics nms=True export), then the bundled one again; the labels stay.
  const panel = () => page.textContent("#detector-info");
  const bundledText = await panel();
  check(/YOLOv8 \[1, 8, 2100\], input 320x320, 4 classes \(plastic, glass, carton, metal\), \d+ ms a frame here/.test(bundledText) && !bundledText.includes("Warning"), `bundled model: "${bundledText}"`);
  // The status is marked first, so that waiting for "done" waits for this replay.
  const markStatus = () => page.evaluate(() => { document.getElementById("status").textContent = "test: switching models"; });
  await markStatus();
  await page.setInputFiles("#model-file", `${root}fixtures/detector/ultralytics/v8_nms.onnx`);
  await page.waitForFunction(() => document.getElementById("detector-info").textContent.startsWith("v8_nms.onnx"), null, { timeout: 600000 });
  await waitDone("replayed with a loaded model");
  const loadedText = await panel();
  check(/^v8_nms\.onnx: YOLOv8 \[1, 6, 336\], input 128x128, 2 classes \(red, green\), \d+ ms a frame here; nms=True: cut before its NonMaxSuppression/.test(loadedText), `a loaded model is described: "${loadedText}"`);
  check((await page.$$eval("#label-class option", (os) => os.map((o) => o.value))).join() === "red,green", "its classes become the label classes");
  await screenshot(await page.$("#setup"), "app-detector-loaded");
  // A dynamic=True export at the imgsz given (H,W, as ultralytics and rovmap --imgsz read it).
  await markStatus();
  await page.fill("#model-imgsz", "96,160");
  await page.setInputFiles("#model-file", `${root}fixtures/detector/ultralytics/v8_dynamic.onnx`);
  await page.waitForFunction(() => document.getElementById("detector-info").textContent.startsWith("v8_dynamic.onnx"), null, { timeout: 600000 });
  await waitDone("replayed with a dynamic export at imgsz 96,160");
  const dynamicText = await panel();
  check(/input 160x96/.test(dynamicText), `the dynamic export runs at the imgsz given: "${dynamicText}"`);
  // A malformed imgsz is named, and the pose still replays.
  await markStatus();
  await page.fill("#model-imgsz", "big");
  await page.click("#model-options");
  await page.waitForFunction(() => /imgsz/.test(document.querySelector("#setup .notice:not([hidden])")?.textContent ?? ""), null, { timeout: 600000 });
  const imgszMessage = await page.textContent("#setup .notice:not([hidden])");
  check(imgszMessage.includes("imgsz: `big` is not a positive size"), `a malformed imgsz is named: "${imgszMessage.slice(0, 160)}"`);
  await waitDone("replayed without a detector after the malformed imgsz");
  await page.fill("#model-imgsz", "");
  await markStatus();
  await page.click("#model-bundled");
  await page.waitForFunction(() => document.getElementById("detector-info").textContent.startsWith("bundled"), null, { timeout: 600000 });
  await waitDone("replayed with the bundled model again");
  const afterModels = JSON.parse(await download("labels-json", `${out}/after_models.json`)).litter;
  check(JSON.stringify(afterModels) === JSON.stringify(labels), "switching models keeps the labels");

  // A detector that fails to load: the pose still replays.
  const broken = await context.newPage();
  await broken.route("**/data/litter.onnx", (route) => route.fulfill({ status: 200, body: readFileSync(`${root}fixtures/detector/litter.onnx`).subarray(0, 5000) }));
  watch(broken, { onPageError: (e) => fail(`page error: ${e.message}`) });
  await broken.goto(`${origin}/`);
  await broken.waitForFunction(() => document.getElementById("status").textContent.endsWith("done") || document.getElementById("status").classList.contains("error"), null, { timeout: 600000 });
  const brokenMessage = await broken.textContent("#message");
  check(/detector failed to load/.test(brokenMessage) && (await broken.textContent("#final")).includes("final position"), `a broken model: "${brokenMessage.slice(0, 120)}…", and the pose is still replayed`);
  await screenshot(broken, "app-bad-model");
  await broken.close();

  check(foreign.length === 0, `no request outside the page's origin${foreign.length ? ": " + foreign.join(", ") : ""}`);
} catch (e) {
  fail(e.stack ?? String(e));
  await screenshot(page, "app-failure", { fullPage: true }).catch(() => {});
} finally {
  await close();
}
console.log(`screenshots: ${shots}/app-*.png`);
exit();
