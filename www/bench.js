// Browser benchmark page: drives worker.js, prints a table and the raw JSON
// (read by tests/browser/bench.mjs, which puts the native figures beside it).
const $ = (id) => document.getElementById(id);
const worker = new Worker("worker.js", { type: "module", name: "bench" });
let nextId = 1;
const pending = new Map();
worker.onmessage = ({ data }) => {
  const p = pending.get(data.id);
  if (!p) return;
  if (data.progress) return ($("status").textContent = `${data.progress.stage} ${data.progress.done}/${data.progress.total}`);
  pending.delete(data.id);
  data.ok ? p.resolve(data.result) : p.reject(new Error(data.error));
};
const call = (op, ...args) => new Promise((resolve, reject) => {
  const id = nextId++;
  pending.set(id, { resolve, reject });
  worker.postMessage({ id, op, args });
});
const stats = (ms) => {
  const sorted = [...ms].sort((a, b) => a - b);
  return { samples: ms.length, median_ms: sorted[Math.floor(ms.length / 2)], mean_ms: ms.reduce((a, b) => a + b, 0) / Math.max(ms.length, 1) };
};

const query = new URLSearchParams(location.search);
const frames = Number(query.get("frames") ?? 20);
try {
  const { info } = await call("open", { url: query.get("url") ?? "data/demo.mcap" });
  const setup = await call("setProfile", await call("defaults"));
  await call("setDetector", await (await fetch("data/litter.onnx")).arrayBuffer(), null);
  const span = info.end - info.start;
  const times = Array.from({ length: frames }, (_, i) => info.start + (span * (2 * i + 1)) / (2 * frames));
  const seg = setup.segmentation;
  const bounds = [seg.hue[0], seg.hue[1], seg.saturation[0], seg.saturation[1], seg.value[0], seg.value[1]];
  const t = await call("bench", setup.roles.overhead_image, setup.roles.rov_image, times, bounds, seg.opening_radius_px);
  $("status").textContent = "replaying the demo…";
  const timeline = await call("process");
  const results = {
    duration_s: info.duration_secs,
    frame_read_decode: stats(t.read),
    segmentation: stats(t.segment),
    detection: stats(t.detect),
    replay_s: timeline.processMs / 1000,
    replay_x_realtime: info.duration_secs / (timeline.processMs / 1000),
    rov_frames: timeline.litter_counts.frames,
  };
  const body = $("results").querySelector("tbody");
  for (const key of ["frame_read_decode", "segmentation", "detection"]) {
    const r = results[key];
    const tr = document.createElement("tr");
    for (const text of [key, `${r.median_ms.toFixed(2)} ms`, `${r.mean_ms.toFixed(2)} ms`, `${(1000 / r.median_ms).toFixed(1)}`]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    body.append(tr);
  }
  const tr = document.createElement("tr");
  for (const text of ["replay (with detection)", `${results.replay_s.toFixed(1)} s`, "", `${results.replay_x_realtime.toFixed(2)}x real time`]) {
    const td = document.createElement("td");
    td.textContent = text;
    tr.append(td);
  }
  body.append(tr);
  $("json").textContent = JSON.stringify(results, null, 1);
  $("status").textContent = "done";
} catch (e) {
  $("status").textContent = `failed: ${e.message}`;
  $("status").classList.add("error");
}
