// Browser benchmark page: rovmap's wasm (bench-worker.js: the page's worker
// ops plus the benchmark ops; the split replay's helper is the page's own
// worker.js) and the browser's own peers (peers/peers-worker.js:
// createImageBitmap, onnxruntime-web, @mcap/core; peers/rosbag-worker.js:
// @foxglove/rosbag; built by bench/web/build.sh)
// on the same inputs, one after the other so they never share a core. Prints
// a table and the raw JSON, which bench/run.mjs reads and puts beside the
// native figures.
// Query: frames (demo instants timed), runs (repeats), models (comma-separated
// URLs of ONNX models for the forward-pass comparison).
import { harnessInput } from "./harness-input.js";
import { frameWorkers, prepareLike, replaySplit } from "./replay-split.js";

const $ = (id) => document.getElementById(id);

function workerCaller(url, name) {
  const worker = new Worker(url, { type: "module", name });
  let nextId = 1, failed = null;
  const pending = new Map();
  worker.onmessage = ({ data }) => {
    const p = pending.get(data.id);
    if (!p) return;
    if (data.progress) return ($("status").textContent = `${name}: ${data.progress.stage} ${data.progress.done}/${data.progress.total}`);
    pending.delete(data.id);
    data.ok ? p.resolve(data.result) : p.reject(new Error(`${name}: ${data.error}`));
  };
  // A worker that fails to start fails its calls, also those made after.
  worker.onerror = (e) => {
    failed = new Error(`${name} worker failed to start: ${e.message ?? "error"}`);
    for (const p of pending.values()) p.reject(failed);
    pending.clear();
  };
  return (op, ...args) => new Promise((resolve, reject) => {
    if (failed) return reject(failed);
    const id = nextId++;
    pending.set(id, { resolve, reject });
    worker.postMessage({ id, op, args });
  });
}

const stats = (ms) => {
  const sorted = [...ms].sort((a, b) => a - b);
  return { samples: ms.length, median_ms: sorted[Math.floor(ms.length / 2)], min_ms: sorted[0], mean_ms: ms.reduce((a, b) => a + b, 0) / Math.max(ms.length, 1) };
};
const say = (text) => ($("status").textContent = text);

function row(stage, rovmap, peer, peerName) {
  const tr = document.createElement("tr");
  const cells = [stage, rovmap, peer == null ? "" : peer, peerName ?? "", peer ? (rovmap / peer).toFixed(2) : ""];
  for (const [i, v] of cells.entries()) {
    const td = document.createElement("td");
    td.textContent = typeof v === "number" ? (i === 4 ? v : v.toFixed(2)) : v;
    tr.append(td);
  }
  $("results").querySelector("tbody").append(tr);
}

async function run() {
  const query = new URLSearchParams(location.search);
  const frames = Number(query.get("frames") ?? 20);
  const runs = Number(query.get("runs") ?? 10);
  const models = (query.get("models") ?? "data/litter.onnx").split(",").filter(Boolean);
  const rovmap = workerCaller("bench-worker.js", "rovmap");
  const peers = workerCaller("peers/peers-worker.js", "peers");
  // stages=demo,decode,forward,bags,large,replay (default: all of them)
  const stages = (query.get("stages") ?? "demo,decode,forward,bags,large,replay").split(",");
  const results = { user_agent: navigator.userAgent, frames, runs };

  // ---- the demo: frame read+decode, decoding alone, segmentation, detection
  say("opening the demo…");
  const { info } = await rovmap("open", { url: query.get("url") ?? "data/demo.mcap" });
  const setup = await rovmap("setProfile", await rovmap("defaults"));
  await rovmap("setDetector", await (await fetch("data/litter.onnx")).arrayBuffer(), null);
  const span = info.end - info.start;
  const times = Array.from({ length: frames }, (_, i) => info.start + (span * (2 * i + 1)) / (2 * frames));
  const seg = setup.segmentation;
  const bounds = [seg.hue[0], seg.hue[1], seg.saturation[0], seg.saturation[1], seg.value[0], seg.value[1]];
  if (stages.includes("demo")) {
    const t = await rovmap("bench", setup.roles.overhead_image, setup.roles.rov_image, times, bounds, seg.opening_radius_px);
    results.frame_read_decode = stats(t.read);
    results.segmentation = stats(t.segment);
    results.detection = stats(t.detect);
    row("frame read + decode, demo overhead (ms)", results.frame_read_decode.median_ms);
    row("HSV segmentation 960x540 (ms)", results.segmentation.median_ms);
    row("detection incl. letterbox + NMS (ms)", results.detection.median_ms);
  }

  if (stages.includes("decode")) {
    say("decoding the demo's JPEG frames…");
    const jpegs = await rovmap("compressedImages", setup.roles.overhead_image, times);
    results.jpeg_decode = stats(await rovmap("benchDecode", jpegs, runs));
    results.bitmap_decode = await peers("bitmapDecode", jpegs, runs);
    row("JPEG decode to pixels (ms)", results.jpeg_decode.median_ms, results.bitmap_decode.decode_pixels_median_ms, "createImageBitmap + getImageData");
    row("JPEG decode (ms)", results.jpeg_decode.median_ms, results.bitmap_decode.decode_median_ms, "createImageBitmap");
  }

  // ---- end to end: the demo replayed with detection on every ROV frame
  // (before the large recording, whose 2.5 GB of reads leave garbage behind)
  if (stages.includes("replay")) {
    // As the page replays: the frame stages split over one worker a core.
    say("replaying the demo…");
    const helpers = Array.from({ length: frameWorkers() - 1 }, (_, i) => workerCaller("worker.js", `frames-${i + 1}`));
    const model = await (await fetch("data/litter.onnx")).arrayBuffer();
    const source = { url: query.get("url") ?? "data/demo.mcap" };
    const defaults = await rovmap("defaults");
    for (const call of [rovmap, ...helpers]) await prepareLike(call, source, defaults, model);
    const timeline = await replaySplit(rovmap, helpers);
    results.duration_s = info.duration_secs;
    results.replay_workers = helpers.length + 1;
    results.replay_s = timeline.processMs / 1000;
    results.replay_frames_s = timeline.frameMs / 1000;
    results.replay_x_realtime = info.duration_secs / results.replay_s;
    results.rov_frames = timeline.litter_counts.frames;
    // The same replay with every frame stage in the pipeline worker alone (a
    // fresh session: nothing kept from the split one).
    await prepareLike(rovmap, source, defaults, model);
    const alone = await rovmap("process");
    results.replay_one_worker_s = alone.processMs / 1000;
    say("timing the replay's stages…");
    results.replay_stages = await rovmap("replayStages");
    results.replay_one_worker_x_realtime = info.duration_secs / results.replay_one_worker_s;
    row("demo replay, one worker (s)", results.replay_one_worker_s);
    row("demo replay (s)", results.replay_s);
    row(`of which the frame stages on ${results.replay_workers} workers (s)`, results.replay_frames_s);
    row("demo replay, multiple of real time", results.replay_x_realtime);
  }

  // ---- the forward pass alone: tract (wasm) vs onnxruntime-web (wasm backend)
  results.forward_pass = [];
  for (const url of stages.includes("forward") ? models : []) {
    say(`forward pass: ${url}…`);
    const model = await (await fetch(url)).arrayBuffer();
    const tract = await rovmap("benchForward", model, runs);
    const [w, h] = tract.input;
    const loaded = await peers("ortLoad", model);
    const ort = await peers("ortRun", harnessInput(3 * w * h), [1, 3, h, w], runs);
    const head_diff = Math.max(...tract.output_head.map((v, i) => Math.abs(v - ort.output_sample[i])));
    const entry = { model: url, input: tract.input, tract: stats(tract.ms), ort_load_ms: loaded.ms, ort, head_diff };
    results.forward_pass.push(entry);
    row(`forward pass ${url.split("/").pop()} ${w}x${h} (ms)`, entry.tract.median_ms, ort.median_ms, "onnxruntime-web (wasm, 1 thread)");
  }

  // ---- ROS 1 bags: the full read (open + every message), rovmap wasm vs @foxglove/rosbag
  // (@foxglove/rosbag in a worker of its own: it needs 'unsafe-eval', see rosbag-worker.js)
  results.bags = [];
  const bags = stages.includes("bags") ? [...$("bags").files] : [];
  const rosbag = bags.length ? workerCaller("peers/rosbag-worker.js", "@foxglove/rosbag") : null;
  for (const bag of bags) {
    say(`reading ${bag.name}…`);
    const rovmapRead = await rovmap("benchBag", bag, runs);
    const foxglove = await rosbag("rosbagReadAll", bag, runs);
    const entry = { bag: bag.name, bytes: bag.size, messages: rovmapRead.messages, payload_bytes: rovmapRead.payload_bytes,
      full_read: stats(rovmapRead.ms), open: stats(rovmapRead.open_ms), foxglove };
    results.bags.push(entry);
    row(`full read of ${bag.name} (${entry.messages} messages) (ms)`, entry.full_read.median_ms, foxglove.median_ms, `@foxglove/rosbag (${foxglove.messages} messages)`);
  }

  // ---- a large recording: open, 1920x1080 segmentation, full read
  const file = $("large").files[0];
  if (file && stages.includes("large")) {
    say(`opening ${file.name}…`);
    const opened = await rovmap("open", { file });
    const largeSetup = await rovmap("setProfile", await rovmap("defaults"));
    const mcapOpen = await peers("mcapOpen", file);
    say("segmenting and reading the large recording…");
    const large = await rovmap("benchLarge", largeSetup.roles.overhead_image, bounds, seg.opening_radius_px, runs);
    const mcapRead = await peers("mcapReadAll", file);
    results.large = { bytes: file.size, open_ms: opened.openMs, segmentation: stats(large.segment), frame: large.frame,
      read_all_ms: large.read_all_ms, messages: large.messages, payload_bytes: large.payload_bytes, mcap_open: mcapOpen, mcap_read_all: mcapRead };
    row(`HSV segmentation ${large.frame.join("x")} (ms)`, results.large.segmentation.median_ms);
    row(`open ${(file.size / 1e9).toFixed(2)} GB (summary + index) (ms)`, opened.openMs, mcapOpen.ms, "@mcap/core");
    row(`full read, ${large.messages} messages (ms)`, large.read_all_ms, mcapRead.ms, "@mcap/core");
  }

  $("json").textContent = JSON.stringify(results, null, 1);
  say("done");
}

$("run").addEventListener("click", () => {
  $("run").disabled = true;
  run().catch((e) => {
    say(`failed: ${e.message}`);
    $("status").classList.add("error");
  });
});
if (new URLSearchParams(location.search).get("auto") === "1") $("run").click();
