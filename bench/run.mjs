// rovmap's benchmark harness: every stage timed in rovmap and in the peer a
// user would otherwise pick, on the same input, in one run; printed as a
// table of ratios (rovmap / peer: < 1 means rovmap is faster) with the goal
// each ratio is held to. Figures are reported, never asserted.
//   node bench/run.mjs --large L.mcap --yolov8n Y.onnx [--yolov8n-int8 Q.onnx] [--bags A.bag,B.bag] [--frames N] [--runs N] [--write bench/RESULTS.md]
// bench/run.sh builds everything this needs and calls it.
// Order: native rovmap, native peers (python), then the browser page (rovmap
// wasm and the browser's peers, one after the other), so no two share a core.
import { execFileSync } from "node:child_process";
import { cpSync, mkdirSync, readFileSync, writeFileSync } from "node:fs";
import { cpus, totalmem } from "node:os";
// The browser tests' harness: scripts/serve.py and Debian's Chromium (playwright-core from tests/browser/).
import { launch, screenshot, serve } from "../tests/browser/harness.mjs";

const root = new URL("../", import.meta.url).pathname;
const arg = (name, fallback) => { const i = process.argv.indexOf(`--${name}`); return i > 0 ? process.argv[i + 1] : fallback; };
const large = arg("large"), yolov8n = arg("yolov8n"), yolov8nInt8 = arg("yolov8n-int8"), write = arg("write");
const frames = arg("frames", "20"), runs = arg("runs", "20");
// ROS 1 bags for the full-read rows (rovmap vs rosbags natively, vs @foxglove/rosbag in the browser).
const bags = (arg("bags", "") ?? "").split(",").filter(Boolean).map((b) => (b.startsWith("/") ? b : `${process.cwd()}/${b}`));
if (!large || !yolov8n) throw new Error("usage: node bench/run.mjs --large L.mcap --yolov8n Y.onnx [--frames N] [--runs N] [--write F]");
const site = `${root}target/bench/site`, inputs = `${root}target/bench/inputs`;
const sh = (cmd, args) => execFileSync(cmd, args, { maxBuffer: 1 << 26 }).toString();

// ---- native: rovmap, then OpenCV and onnxruntime ---------------------------
console.error("native rovmap…");
// The int8 one: yolov8n quantised by onnxruntime's quantize_dynamic, as `yolo export int8=True` does.
const models = [`${root}fixtures/detector/litter.onnx`, yolov8n, ...(yolov8nInt8 ? [yolov8nInt8] : [])];
const native = JSON.parse(sh(`${root}target/release/rovmap-bench`, ["stages", `${root}fixtures/demo.mcap`, "--frames", frames, "--large", large,
  ...models.flatMap((m) => ["--model", m]), "--inputs", inputs]));
console.error("native peers (OpenCV, onnxruntime)…");
const py = JSON.parse(sh("python3", [`${root}bench/peers.py`, inputs, "--runs", runs, "--bounds",
  ...native.hsv_bounds.map(String), ...models.flatMap((m) => ["--model", m])]));
// The demo's whole replay from the command line, the frame stages on one thread and on every core
// (`rovmap process --threads`): wall time of the whole command, median of 3.
const processWall = (threads) => {
  const walls = [0, 1, 2].map(() => {
    const started = process.hrtime.bigint();
    execFileSync(`${root}target/release/rovmap`, ["process", `${root}fixtures/demo.mcap`, "--threads", String(threads), "-o", `${root}target/bench/process_demo`], { stdio: "ignore" });
    return Number(process.hrtime.bigint() - started) / 1e9;
  });
  return walls.sort((a, b) => a - b)[1];
};
console.error("rovmap process on the demo, 1 thread and every core…");
const cores = cpus().length;
const cli = { one: processWall(1), all: processWall(cores) };
let nativeBags = [], pyBags = { bags: [] };
if (bags.length) {
  console.error("ROS 1 bags: rovmap native, then rosbags…");
  nativeBags = JSON.parse(sh(`${root}target/release/rovmap-bench`, ["bag-read", ...bags, "--runs", runs])).bags;
  pyBags = JSON.parse(sh("python3", [`${root}bench/bag_peer.py`, "read", ...bags, "--runs", runs]));
  for (const [i, n] of nativeBags.entries()) {
    const p = pyBags.bags[i];
    if (n.messages !== p.messages || n.payload_bytes !== p.payload_bytes) {
      throw new Error(`${bags[i]}: rovmap read ${n.messages} messages (${n.payload_bytes} bytes), rosbags ${p.messages} (${p.payload_bytes} bytes)`);
    }
  }
}

// ---- the browser ------------------------------------------------------------
console.error("browser (rovmap wasm, createImageBitmap, onnxruntime-web, @mcap/core)…");
mkdirSync(`${site}/data`, { recursive: true });
cpSync(`${root}www`, site, { recursive: true, dereference: true, filter: (p) => !p.endsWith("large.mcap") });
for (const m of models.slice(1)) cpSync(m, `${site}/data/${m.split("/").pop()}`);
const server = await serve(site);
const browser = await launch();
let web;
try {
  const page = await browser.newPage();
  page.on("console", (m) => m.type() === "error" && console.error(`page: ${m.text()}`));
  // @foxglove/rosbag evaluates strings as code (its message-definition lexer, wasm-bz2's
  // embind glue): its worker, and only it, is served with 'unsafe-eval' added to the
  // CSP (bench/web/rosbag-worker.js); every other script keeps the page's CSP.
  await page.route("**/peers/rosbag-worker.js", async (route) => {
    const response = await route.fetch();
    const headers = response.headers();
    const csp = headers["content-security-policy"] ?? "";
    if (!csp.includes("script-src 'self'")) throw new Error(`rosbag-worker.js served with an unexpected CSP: ${csp}`);
    headers["content-security-policy"] = csp.replace("script-src 'self'", "script-src 'self' 'unsafe-eval'");
    await route.fulfill({ response, headers });
  });
  await page.goto(server.url(`/bench.html?frames=${frames}&runs=${runs}&models=${models.map((m) => `data/${m.split("/").pop()}`).join(",")}`));
  await page.setInputFiles("#large", large);
  if (bags.length) await page.setInputFiles("#bags", bags);
  await page.click("#run");
  let last = "";
  await page.waitForFunction(() => /^(done|failed)/.test(document.getElementById("status").textContent), null, { timeout: 1800000, polling: 1000 })
    .catch(async (e) => { throw new Error(`${e.message}; the page said: ${await page.textContent("#status")}`); });
  last = await page.textContent("#status");
  if (last !== "done") throw new Error(`bench page: ${last}`);
  web = JSON.parse(await page.textContent("#json"));
  await screenshot(page, "bench", { fullPage: true });
  web.chromium = browser.version();
} finally {
  await browser.close().catch(() => {});
  await server.close();
}

// ---- the table --------------------------------------------------------------
const ortWeb = JSON.parse(readFileSync(`${root}bench/web/node_modules/onnxruntime-web/package.json`)).version;
const mcapCore = JSON.parse(readFileSync(`${root}bench/web/node_modules/@mcap/core/package.json`)).version;
const npmVersion = (name) => JSON.parse(readFileSync(`${root}bench/web/node_modules/${name}/package.json`)).version;
const foxgloveRosbag = npmVersion("@foxglove/rosbag"), wasmBz2 = npmVersion("@foxglove/wasm-bz2"), wasmLz4 = npmVersion("@foxglove/wasm-lz4");
const name = (m) => m.split("/").pop();
const rows = [];
const add = (stage, rovmap, peer, peerName, goal, goalMax) => rows.push({ stage, rovmap, peer, peerName, ratio: rovmap / peer, goal, met: goalMax == null ? null : rovmap / peer <= goalMax });
const seg1080 = `HSV segmentation ${native.large.overhead_frame.join("x")}`;
add(`${seg1080}, native (ms)`, native.large.segmentation.median_ms, py.segmentation.median_ms, `OpenCV ${py.opencv} (cvtColor+inRange+components, 1 thread)`, "<= 1.0", 1.0);
add(`${seg1080}, wasm (ms)`, web.large.segmentation.median_ms, native.large.segmentation.median_ms, "rovmap native", "<= 2.0", 2.0);
add(`${seg1080}, wasm (ms)`, web.large.segmentation.median_ms, py.segmentation.median_ms, `OpenCV ${py.opencv} (native)`, "", null);
add("JPEG decode 960x540, native (ms)", native.jpeg_decode.median_ms, web.bitmap_decode.decode_pixels_median_ms, "createImageBitmap + getImageData", "", null);
add("JPEG decode 960x540, native (ms)", native.jpeg_decode.median_ms, native.jpeg_decode_zune.median_ms, `zune-jpeg (differs from libjpeg-turbo on ${native.jpeg_zune_samples_differing_percent.toFixed(1)}% of samples)`, "", null);
add("JPEG decode 960x540, wasm (ms)", web.jpeg_decode.median_ms, web.bitmap_decode.decode_pixels_median_ms, "createImageBitmap + getImageData", "", null);
add("JPEG decode 960x540, wasm (ms)", web.jpeg_decode.median_ms, web.bitmap_decode.decode_median_ms, "createImageBitmap alone", "", null);
for (const [i, m] of models.entries()) {
  const n = native.forward_pass[i], p = py.detection[i], w = web.forward_pass[i];
  const label = `${name(m)} ${n.input.join("x")} forward pass`;
  add(`${label}, native (ms)`, n.timing.median_ms, p.one_thread.median_ms, `onnxruntime ${py.onnxruntime}, 1 thread`, "<= 1.5", 1.5);
  add(`${label}, native (ms)`, n.timing.median_ms, p.all_threads.median_ms, `onnxruntime ${py.onnxruntime}, all ${py.cores} threads`, "", null);
  add(`${label}, wasm (ms)`, w.tract.median_ms, w.ort.median_ms, `onnxruntime-web ${ortWeb} (wasm, 1 thread)`, "<= 1.5", 1.5);
}
const gb = (native.large.bytes / 1e9).toFixed(2);
add(`open ${gb} GB recording (summary + index; rovmap also reads tf_static and camera_info), wasm (ms)`, web.large.open_ms, web.large.mcap_open.ms, `@mcap/core ${mcapCore}`, "< 1000 ms", null);
rows.at(-1).met = web.large.open_ms < 1000;
add(`full read, ${web.large.messages} messages, wasm (ms)`, web.large.read_all_ms, web.large.mcap_read_all.ms, `@mcap/core ${mcapCore}`, "<= 1.0", 1.0);
add(`full read, native (ms)`, native.large.read_all_ms, web.large.mcap_read_all.ms, `@mcap/core ${mcapCore} (browser)`, "", null);
add(`overhead frame ${native.large.overhead_frame.join("x")} to RGB: raw rgb8 messages read in order (zstd chunks inflated, decoded, converted; mean), native (ms)`, native.large.raw_frame_to_rgb.mean_ms, native.large.jpeg_frame_to_rgb.median_ms, `the same frame as a JPEG (q90, ${(native.large.jpeg_frame_bytes / 1e3).toFixed(0)} kB) decoded`, "<= 1.0", 1.0);
// ROS 1 bags: one full read = open + every message's raw bytes in log-time order (see the notes).
for (const [i, n] of nativeBags.entries()) {
  const w = web.bags[i], p = pyBags.bags[i];
  if (w.messages !== n.messages || w.payload_bytes !== n.payload_bytes || w.foxglove.messages !== n.messages || w.foxglove.bytes !== n.payload_bytes) {
    throw new Error(`${bags[i]}: messages (bytes) read: rovmap native ${n.messages} (${n.payload_bytes}), rovmap wasm ${w.messages} (${w.payload_bytes}), @foxglove/rosbag ${w.foxglove.messages} (${w.foxglove.bytes})`);
  }
  const compression = p.compression.join("+");
  const label = `full read of ${bags[i].split("/").pop()} (${n.messages} messages, ${(n.bytes / 1e6).toFixed(n.bytes < 1e7 ? 2 : 1)} MB, ${compression === "none" ? "uncompressed" : compression} chunks)`;
  const decompressor = compression === "bz2" ? ` + wasm-bz2 ${wasmBz2}` : compression === "lz4" ? ` + wasm-lz4 ${wasmLz4}` : "";
  add(`${label}, wasm (ms)`, w.full_read.median_ms, w.foxglove.median_ms, `@foxglove/rosbag ${foxgloveRosbag}${decompressor}`, "<= 1.0", 1.0);
  add(`${label}, native (ms)`, n.full_read.median_ms, p.full_read.median_ms, `rosbags ${pyBags.rosbags} (Python)`, "<= 1.0", 1.0);
}
const replay = { stage: `demo replay in the browser, ${web.rov_frames} ROV frames detected (${web.replay_s.toFixed(1)} s, of which ${web.replay_frames_s.toFixed(1)} s the frame stages (decode, segmentation, detection) split over ${web.replay_workers} workers; one worker: ${web.replay_one_worker_s.toFixed(1)} s, ${web.replay_one_worker_x_realtime.toFixed(2)}x)`, x: web.replay_x_realtime, native: native.replay_x_realtime };
const demoSecs = web.duration_s;
const cliRow = { stage: `demo replay natively, \`rovmap process\` (whole command: ${cli.all.toFixed(2)} s with the frame stages on ${cores} threads; on one: ${cli.one.toFixed(2)} s, ${(demoSecs / cli.one).toFixed(2)}x)`, x: demoSecs / cli.all };

const f = (v) => (v >= 100 ? v.toFixed(0) : v >= 10 ? v.toFixed(1) : v.toFixed(2));
const lines = ["| stage | rovmap | peer | peer is | rovmap / peer | goal | met |", "|---|---:|---:|---|---:|---|---|"];
for (const r of rows) lines.push(`| ${r.stage} | ${f(r.rovmap)} | ${f(r.peer)} | ${r.peerName} | ${r.ratio.toFixed(2)} | ${r.goal} | ${r.met == null ? "" : r.met ? "yes" : "**no**"} |`);
lines.push(`| ${replay.stage} (x real time) | ${replay.x.toFixed(2)} | | (native, one thread, in rovmap-bench: ${replay.native.toFixed(2)}) | | >= 3.0 | ${replay.x >= 3 ? "yes" : "**no**"} |`);
lines.push(`| ${cliRow.stage} (x real time) | ${cliRow.x.toFixed(2)} | | | | >= 8.0 | ${cliRow.x >= 8 ? "yes" : "**no**"} |`);
const table = lines.join("\n");
/// Each stage's seconds, natively and in the page, the costliest first.
function stageLine(native, page) {
  return Object.entries(native).sort((a, b) => b[1] - a[1])
    .map(([k, v]) => `${k.replaceAll("_", " ")} ${v.toFixed(3)}${page ? ` / ${page[k].toFixed(3)}` : ""}`).join(", ");
}
const machine = [
  `- CPU: ${cpus()[0].model}, ${cpus().length} cores; ${(totalmem() / 2 ** 30).toFixed(0)} GiB RAM`,
  `- ${sh("rustc", ["--version"]).trim()}; ${web.chromium ? `Chromium ${web.chromium}` : ""} (headless, Debian); node ${process.version}`,
  `- python ${sh("python3", ["--version"]).trim().split(" ")[1]}: OpenCV ${py.opencv}, onnxruntime ${py.onnxruntime}${nativeBags.length ? `, rosbags ${pyBags.rosbags}` : ""}; npm: onnxruntime-web ${ortWeb}, @mcap/core ${mcapCore}${nativeBags.length ? `, @foxglove/rosbag ${foxgloveRosbag}, @foxglove/wasm-bz2 ${wasmBz2}, @foxglove/wasm-lz4 ${wasmLz4}` : ""}`,
  `- same answers: largest region ${native.large.largest_area_px} px at (${native.large.centroid_px?.map((v) => v.toFixed(2)).join(", ")}) in rovmap, ${py.segmentation.largest_area_px} px at (${py.segmentation.centroid_px?.map((v) => v.toFixed(2)).join(", ")}) in OpenCV; forward-pass outputs: tract wasm vs onnxruntime-web differ by at most ${Math.max(...web.forward_pass.map((f) => f.head_diff)).toExponential(1)} (first 8 values)`,
  `- medians of ${runs} runs (${frames} demo frames); large recording ${native.large.bytes} bytes, ${native.large.messages} messages`,
  `- where the demo's replay goes, one thread, each stage run alone over the whole recording (rovmap-stage-profile, s; natively by rovmap-bench, in the page by its pipeline worker): `
    + stageLine(native.replay_stages, web.replay_stages)
    + ` (the replay itself: ${native.replay_s.toFixed(2)} s natively, ${web.replay_one_worker_s.toFixed(2)} s in one worker)`,
  ...(nativeBags.length ? [`- ROS 1 bags: one full read is the bag opened (its index) and every message's raw bytes read in log-time order, from a closed file, `
    + `nothing deserialised on any side (rovmap Recording::read_all; rosbags Reader.messages(); @foxglove/rosbag Bag with parse: false and messageIterator(), over a BlobReader, `
    + `rovmap wasm over the page's Blob reader); median of ${runs} after a warm-up; every side read the same messages and payload bytes (`
    + nativeBags.map((n) => `${n.bag.split("/").pop()}: ${n.messages}, ${n.payload_bytes} B`).join("; ") + ")"] : []),
].join("\n");
console.log(table);
console.log(machine);
writeFileSync(`${root}target/bench/results.json`, JSON.stringify({ native, py, nativeBags, pyBags, web, rows, replay }, null, 1));
if (write) {
  const text = readFileSync(write, "utf8");
  const start = "<!-- harness table -->", end = "<!-- end harness table -->";
  const [head, rest] = text.split(start);
  const tail = rest.split(end)[1];
  writeFileSync(write, `${head}${start}\n${table}\n\n${machine}\n${end}${tail}`);
  console.error(`table written into ${write}`);
}
