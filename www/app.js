// rovmap's page. Every figure is computed by rovmap-core (wasm) in worker.js;
// this file draws, takes clicks and keys, and keeps the user's labels safe.
import { prepareLike, replaySplit } from "./replay-split.js";

const $ = (id) => document.getElementById(id);
const DEFAULT_RECORDING = "data/demo.mcap";
const DETECTOR_URL = "data/litter.onnx";
const CLASS_COLOURS = ["#e67e22", "#16a085", "#8e44ad", "#7f8c8d", "#c0392b", "#2980b9"];

// ---------------------------------------------------------------- worker calls
// Two workers over the same recording: one replays the pipeline, the other
// decodes frames and maps pixels, so scrubbing stays live during a replay.
const pending = new Map();
let nextId = 1;
function makeWorker(name) {
  const w = new Worker("worker.js", { type: "module", name });
  w.onmessage = ({ data }) => {
    const p = pending.get(data.id);
    if (!p) return;
    if (data.progress) return p.onProgress?.(data.progress);
    pending.delete(data.id);
    data.ok ? p.resolve(data.result) : p.reject(new Error(data.error));
  };
  w.onerror = (e) => {
    // Its calls fail rather than wait forever.
    for (const [id, p] of pending) {
      if (p.to === name) {
        pending.delete(id);
        p.reject(new Error(`the ${name} worker failed: ${e.message}`));
      }
    }
    showMessage(`the ${name} worker failed: ${e.message}`);
  };
  return w;
}
const workers = { pipeline: makeWorker("pipeline"), view: makeWorker("view") };
const VIEW_OPS = new Set(["frame", "floorFromPixel", "pixelsFromFloor"]);
function call(op, args = [], onProgress, to = VIEW_OPS.has(op) ? "view" : "pipeline") {
  const id = nextId++;
  return new Promise((resolve, reject) => {
    pending.set(id, { resolve, reject, onProgress, to });
    workers[to].postMessage({ id, op, args });
  });
}
/// Both workers: the recording and the profile are the same in each.
/// Waits for both (a late progress message of one must not land after the
/// other's failure has been shown).
async function callBoth(op, args, onProgress) {
  const [a, b] = await Promise.allSettled([call(op, args, onProgress, "pipeline"), call(op, args, undefined, "view")]);
  if (a.status === "rejected") throw a.reason;
  if (b.status === "rejected") throw b.reason;
  return a.value;
}

// ---------------------------------------------------------------- state
const state = {
  name: null,
  info: null,
  contentId: null,
  setup: null,
  timeline: null,
  report: null,
  profile: "",
  defaults: "",
  classNames: ["plastic", "glass", "carton", "metal"],
  detectorModel: null,
  t: 0,
  opened: 0, // recordings opened so far
  playing: false,
  speed: 1,
  labels: [],
  labelPixels: [],
  undo: [],
  redo: [],
  selected: null,
  nextLabel: 1,
  hsv: null,
  overhead: null, // {canvas, mask, segmentation, width, height, logTime}
  rov: null,
  footprint: [],
  busy: 0,
};

function setStatus(text, isError = false) {
  $("status").textContent = text;
  $("status").classList.toggle("error", isError);
}
function showMessage(text, kind = "error") {
  const m = $("message");
  m.hidden = !text;
  m.textContent = text ?? "";
  m.className = kind;
}
function progress(p) {
  const bar = $("progress");
  bar.hidden = !p;
  if (p) {
    bar.max = p.total || 1;
    bar.value = p.done;
    setStatus(`${state.name}: ${p.stage} ${Math.round((100 * p.done) / (p.total || 1))}%`);
  }
}

// ---------------------------------------------------------------- autosave (IndexedDB, per recording content)
const db = new Promise((resolve) => {
  const req = indexedDB.open("rovmap", 1);
  req.onupgradeneeded = () => req.result.createObjectStore("recordings");
  req.onsuccess = () => resolve(req.result);
  req.onerror = () => resolve(null);
});
async function loadSaved(key) {
  const d = await db;
  if (!d) return null;
  return new Promise((resolve) => {
    const req = d.transaction("recordings").objectStore("recordings").get(key);
    req.onsuccess = () => resolve(req.result ?? null);
    req.onerror = () => resolve(null);
  });
}
let saveTimer = null;
function autosave() {
  clearTimeout(saveTimer);
  saveTimer = setTimeout(saveNow, 150);
}
async function saveNow() {
  const d = await db;
  if (!d || !state.contentId) return;
  const record = { labels: state.labels, nextLabel: state.nextLabel, profile: state.profile, name: state.name, saved: new Date().toISOString() };
  await new Promise((resolve) => {
    const tx = d.transaction("recordings", "readwrite");
    tx.objectStore("recordings").put(record, state.contentId);
    tx.oncomplete = tx.onerror = resolve;
  });
  $("labels-panel").dataset.saved = String(state.labels.length);
}

// ---------------------------------------------------------------- opening
async function open(source, name) {
  state.name = name;
  state.opened++; // a replay of the previous recording still running is now superseded
  showMessage(null);
  setStatus(`opening ${name}…`);
  let opened;
  try {
    opened = await callBoth("open", [source], progress);
    state.source = source;
  } catch (e) {
    progress(null);
    setStatus(`${name}: cannot open`, true);
    showMessage(`${name}: ${e.message}. ${state.info ? "The previous recording is no longer open; open another file." : "Open another file."}`);
    Object.assign(state, { info: null, timeline: null, report: null, setup: null, overhead: null, rov: null, contentId: null, footprint: [] });
    drawAll();
    return;
  }
  progress(null);
  Object.assign(state, { info: opened.info, contentId: opened.contentId, timeline: null, report: null, t: opened.info.start, undo: [], redo: [], selected: null });
  showInfo(opened);
  showMemory();
  const saved = await loadSaved(state.contentId);
  state.labels = saved?.labels ?? [];
  state.nextLabel = saved?.nextLabel ?? state.labels.length + 1;
  state.profile = saved?.profile ?? state.defaults;
  $("profile").value = state.profile;
  renderLabels();
  if (source.params) return runEkfOnly(source.params);
  await applyProfile(state.profile, { detector: true });
}

async function runEkfOnly(paramsUrl) {
  try {
    const yaml = await (await fetch(paramsUrl)).text();
    const tum = await call("ekfTum", [yaml]);
    const rows = tum.split("\n").filter((l) => l && !l.startsWith("#")).map((l) => l.split(" ").map(Number));
    state.timeline = { start: rows[0]?.[0] ?? 0, end: rows.at(-1)?.[0] ?? 0, trajectory: rows.map((r) => [r[0], r[1], r[2], r[3], 0, 0, 0, 0]), truth: [], fixes: [], depths: [], frames: [], maps: [], segmentations: [] };
    showFinal();
    drawAll();
    setStatus(`${state.name}: done`);
  } catch (e) {
    setStatus(`${state.name}: EKF failed`, true);
    showMessage(`robot_localization EKF: ${e.message}`);
  }
}

async function loadDetector() {
  if (state.detectorModel) return true;
  try {
    const response = await fetch(DETECTOR_URL);
    if (!response.ok) throw new Error(`${DETECTOR_URL}: HTTP ${response.status}`);
    state.detectorModel = await response.arrayBuffer();
    return true;
  } catch (e) {
    showMessage(`the litter detector could not be fetched (${e.message}); the pose pipeline still works`, "warning");
    return false;
  }
}

/// The replay. With a detector, on a machine with a second core, and unless
/// the last replay's detections are reused anyway, a third worker (opened on
/// the same recording, dropped afterwards) takes half of the detection. If
/// it fails, the pipeline worker detects everything itself.
async function replay() {
  const split = state.detectorLoaded && state.setup.roles.rov_image && (navigator.hardwareConcurrency ?? 1) > 1
    && !(await call("detectionsReusable"));
  if (!split) return call("process", [], progress);
  const opened = state.opened;
  const helper = makeWorker("detect");
  workers.detect = helper;
  try {
    const onHelper = (op, ...args) => call(op, args, undefined, "detect");
    await prepareLike(onHelper, state.source, state.profile, state.detectorModel);
    return await replaySplit((op, ...args) => call(op, args, progress, "pipeline"), onHelper, progress, () => opened === state.opened);
  } catch (e) {
    showMessage(`detection in a second worker failed (${e.message}); replaying in one`, "warning");
    return call("process", [], progress);
  } finally {
    helper.terminate();
    if (workers.detect === helper) delete workers.detect;
  }
}

/// Sets the profile, (re)loads the detector when asked, replays and evaluates.
async function applyProfile(toml, { detector = false } = {}) {
  state.busy++;
  try {
    try {
      state.setup = await callBoth("setProfile", [toml]);
    } catch (e) {
      setStatus(`${state.name}: cannot set up the pipeline`, true);
      showMessage(`${state.name}: ${e.message}. ${state.setup ? "The previous settings stay in use." : "Check the roles and the profile below."}`);
      return;
    }
    state.profile = toml;
    $("profile").value = toml;
    autosave();
    showSetup();
    if (detector) {
      const hasRov = Boolean(state.setup.roles.rov_image);
      if (hasRov && (await loadDetector())) {
        try {
          state.detectorLoaded = false;
          state.classNames = await call("setDetector", [state.detectorModel.slice(0), null]);
          state.detectorLoaded = true;
        } catch (e) {
          showMessage(`the litter detector failed to load (${e.message}); the pose pipeline still works`, "warning");
          await call("setDetector", [new ArrayBuffer(0), null]);
        }
      } else {
        state.detectorLoaded = false;
        await call("setDetector", [new ArrayBuffer(0), null]);
      }
      fillClassSelect();
    }
    state.footprint = await overheadFootprint();
    showFrames(true); // the first frames, while the replay runs
    setStatus(`${state.name}: replaying…`);
    const opened = state.opened;
    try {
      const timeline = await replay();
      // Another recording was opened meanwhile: its own replay shows it.
      if (opened !== state.opened) return;
      state.timeline = timeline;
    } catch (e) {
      if (opened !== state.opened) return;
      progress(null);
      setStatus(`${state.name}: replay failed`, true);
      showMessage(`${e.message}. The recording is open: fix the roles or the profile below and apply.`);
      return;
    }
    progress(null);
    showMemory();
    const w = state.timeline.warnings;
    if (w.length) showMessage(`${w.length} warning(s): ${w.slice(0, 3).join("; ")}${w.length > 3 ? "; …" : ""}`, "warning");
    await refreshReport();
    showFinal();
    await showFrames(true);
    const c = state.timeline.litter_counts;
    setStatus(`${state.name}: done`);
    $("status").title = `replayed in ${(state.timeline.processMs / 1000).toFixed(1)} s; ${c.frames} ROV frames, ${c.detections} detections`;
  } finally {
    state.busy--;
  }
}

/// Shows the workers' wasm memory (the page's own heap is small), each as it
/// answers: the pipeline worker answers only between replays.
const memory = { pipeline: null, view: null };
function showMemory() {
  for (const which of ["pipeline", "view"]) {
    call("memory", [], undefined, which).then((bytes) => {
      memory[which] = bytes;
      const mb = (n) => (n === null ? "busy" : `${(n / 1048576).toFixed(0)} MiB`);
      $("memory").textContent = `wasm memory: pipeline worker ${mb(memory.pipeline)}, view worker ${mb(memory.view)}`;
      $("memory").dataset.bytes = String((memory.pipeline ?? 0) + (memory.view ?? 0));
    }, () => {});
  }
}

async function overheadFootprint() {
  const cam = state.setup.overhead_camera;
  if (!cam) return [];
  const corners = [[0, 0], [cam.width - 1, 0], [cam.width - 1, cam.height - 1], [0, cam.height - 1]];
  const out = [];
  for (const [u, v] of corners) {
    const p = await call("floorFromPixel", [u, v, cam.width, cam.height]);
    if (p.length) out.push(p);
  }
  return out;
}

// ---------------------------------------------------------------- set-up panel
const ROLES = [
  ["overhead_image", "overhead camera"], ["overhead_camera_info", "overhead camera_info"], ["imu", "IMU"],
  ["pressure", "depth (pressure)"], ["rov_image", "ROV camera"], ["rov_camera_info", "ROV camera_info"],
  ["tilt", "camera tilt"], ["ground_truth", "ground-truth pose"],
];
function showInfo(opened) {
  const info = opened.info;
  const access = info.access.indexed ? "indexed" : `scanned (${info.access.reason}; ${info.access.recovered_bytes} of ${info.access.file_bytes} bytes recovered)`;
  $("summary").textContent = `${state.name}: ${(info.size_bytes / 1e6).toFixed(1)} MB, ${info.duration_secs.toFixed(1)} s, ${info.message_count} messages, ${access}, ${opened.how}; opened in ${opened.openMs.toFixed(0)} ms`;
  $("summary").dataset.openMs = opened.openMs.toFixed(1);
  const body = $("topics").querySelector("tbody");
  body.replaceChildren(...info.channels.map((c) => row([c.topic, c.type, c.encoding, c.count ?? "?", c.roles.join(", ") || "-"], [3])));
  const problems = [...info.warnings];
  if (!info.access.indexed) {
    problems.unshift(`${state.name} has no usable index (${info.access.reason}): it was scanned, ${info.access.recovered_bytes} of ${info.access.file_bytes} bytes recovered${info.access.stopped ? ` (${info.access.stopped})` : ""}; what was recovered is replayed`);
  }
  if (problems.length) showMessage(problems.join("; "), "warning");
}
function row(cells, numeric = []) {
  const tr = document.createElement("tr");
  cells.forEach((text, i) => {
    const td = document.createElement("td");
    if (text instanceof Node) td.append(text);
    else td.textContent = text;
    if (numeric.includes(i)) td.className = "n";
    tr.append(td);
  });
  return tr;
}
function showSetup() {
  const s = state.setup;
  const topics = state.info.channels.map((c) => c.topic);
  $("roles").querySelector("tbody").replaceChildren(...ROLES.map(([key, label]) => {
    const select = document.createElement("select");
    select.dataset.role = key;
    select.append(new Option("(none)", ""), ...topics.map((t) => new Option(t, t)));
    select.value = s.roles[key] ?? "";
    select.addEventListener("change", async () => {
      const toml = await call("profileWith", [state.profile, `topics.${key}`, select.value || null]);
      await applyProfile(toml, { detector: key === "rov_image" });
    });
    return row([label, select]);
  }));
  const cam = s.overhead_camera;
  $("setup-info").textContent = `overhead camera: ${cam ? `${cam.width}x${cam.height}, fx ${cam.fx.toFixed(1)}` : "none"} (${s.overhead_camera_source}), at (${s.overhead_camera_position.map((v) => v.toFixed(3)).join(", ")}) m (${s.overhead_pose_source}); refraction ${s.refraction ? "on" : "off"}; ROV camera mount: ${s.rov_camera_mount_source}${s.warnings.length ? "; " + s.warnings.join("; ") : ""}`;
  const seg = s.segmentation;
  state.hsv = [seg.hue[0], seg.hue[1], seg.saturation[0], seg.saturation[1], seg.value[0], seg.value[1]];
  state.opening = seg.opening_radius_px;
  buildHsvSliders();
}
function buildHsvSliders() {
  const names = ["hue low", "hue high", "saturation low", "saturation high", "value low", "value high"];
  const box = $("hsv");
  box.replaceChildren(...names.map((name, i) => {
    const label = document.createElement("label");
    const input = document.createElement("input");
    Object.assign(input, { type: "range", min: 0, max: i < 2 ? 179 : 255, value: state.hsv[i] });
    input.dataset.index = i;
    const out = document.createElement("output");
    out.textContent = state.hsv[i];
    input.addEventListener("input", () => {
      state.hsv[i] = Number(input.value);
      out.textContent = input.value;
      showFrames(true, { rov: false });
    });
    label.append(`${name} `, input, out);
    return label;
  }));
  const apply = document.createElement("button");
  apply.textContent = "apply to the pipeline";
  apply.addEventListener("click", async () => {
    let toml = state.profile;
    toml = await call("profileWith", [toml, "segmentation.hue", [state.hsv[0], state.hsv[1]]]);
    toml = await call("profileWith", [toml, "segmentation.saturation", [state.hsv[2], state.hsv[3]]]);
    toml = await call("profileWith", [toml, "segmentation.value", [state.hsv[4], state.hsv[5]]]);
    await applyProfile(toml);
  });
  box.append(apply);
}
function fillClassSelect() {
  const select = $("label-class");
  const keep = select.value;
  select.replaceChildren(...state.classNames.map((c, i) => new Option(`${i + 1} ${c}`, c)));
  if (state.classNames.includes(keep)) select.value = keep;
}

// ---------------------------------------------------------------- report and RMSE panel
async function refreshReport() {
  if (!state.timeline || !state.timeline.frames) return;
  const items = litter();
  const truth = items.length ? JSON.stringify(items.map(({ id, class: c, x, y }) => ({ id, class: c, x, y }))) : null;
  try {
    state.report = await call("report", [truth]);
    const points = checkpoints();
    state.checkpointRmse = points.length ? await call("checkpoints", [points.map(({ t, x, y }) => ({ stamp_secs: t, x, y }))]) : null;
  } catch (e) {
    showMessage(`evaluation: ${e.message}`);
    return;
  }
  showReport();
  drawMap();
}
const cm = (m) => (m * 100).toFixed(2);
function chosenMap(report) {
  return report.mode === "nearest_rule" ? report.nearest_rule : report.fused;
}
function showReport() {
  const r = state.report;
  const body = $("rmse-table").querySelector("tbody");
  const c = state.checkpointRmse;
  $("checkpoint-rmse").textContent = c
    ? `ROV check points: ${c.points} inside the replay${c.outside ? ` (${c.outside} outside)` : ""}, RMSE x ${cm(c.x_m)} cm, y ${cm(c.y_m)} cm`
    : "ROV check points: none (label the ROV's position at chosen instants to compare the trajectory with them)";
  $("truth-source").textContent = litter().length
    ? `against your ${litter().length} label(s)`
    : r.ground_truth.length ? `against the recording's ground truth (${r.ground_truth.length} items); label to use your own` : "no ground truth: label litter on the overhead frame or the map";
  const rows = [];
  const pr = r.pose_rmse;
  if (pr && pr.samples) {
    $("rmse").textContent = `pose RMSE vs ground truth: x ${cm(pr.x_m)} cm, y ${cm(pr.y_m)} cm, z ${cm(pr.z_m)} cm, yaw ${((pr.yaw_rad * 180) / Math.PI).toFixed(2)}° (${pr.samples} samples)`;
  } else $("rmse").textContent = "no ground-truth pose in this recording";
  for (const [label, map] of [[`${r.mode === "nearest_rule" ? "paper's 30 cm rule (selected)" : "fused (selected)"}`, chosenMap(r)], [r.mode === "nearest_rule" ? "fused" : "paper's 30 cm rule", r.mode === "nearest_rule" ? r.fused : r.nearest_rule]]) {
    const e = map.evaluation;
    const tr = e
      ? row([label, `${map.objects.length} objects`, `RMSE x ${cm(e.rmse_x_m)} cm`, `y ${cm(e.rmse_y_m)} cm`, `overall ${cm(e.rmse_m)} cm`, `precision ${e.precision.toFixed(3)}`, `recall ${e.recall.toFixed(3)}`, `${e.duplicates.length} duplicates`])
      : row([label, `${map.objects.length} objects`, "not evaluated"]);
    rows.push(tr);
  }
  rows[0].id = "rmse-selected";
  body.replaceChildren(...rows);
  const e = chosenMap(r).evaluation;
  $("pairs").querySelector("tbody").replaceChildren(...(e?.pairs ?? []).map((p) =>
    row([p.truth_id, p.map_id, cm(p.dx_m), cm(p.dy_m), cm(p.distance_m), p.class_correct ? "right" : "wrong"], [2, 3, 4])));
  drawErrors(e);
}
function drawErrors(e) {
  const canvas = $("errors");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!e || !e.pairs.length) return;
  const max = Math.max(...e.pairs.map((p) => p.distance_m), 0.01);
  const w = (canvas.width - 60) / e.pairs.length;
  ctx.font = "11px sans-serif";
  e.pairs.forEach((p, i) => {
    const h = (p.distance_m / max) * (canvas.height - 40);
    ctx.fillStyle = p.class_correct ? "#1d6f99" : "#c0392b";
    ctx.fillRect(50 + i * w + 2, canvas.height - 20 - h, w - 4, h);
    ctx.fillStyle = "#333";
    ctx.fillText(p.truth_id, 50 + i * w + 2, canvas.height - 6);
  });
  ctx.fillText(`${cm(max)} cm`, 2, 14);
  ctx.fillText("error per item", 2, canvas.height / 2);
}
function showFinal() {
  const tr = state.timeline?.trajectory ?? [];
  const last = tr.at(-1);
  $("final").textContent = last ? `final position x ${last[1].toFixed(4)} m, y ${last[2].toFixed(4)} m, z ${last[3].toFixed(4)} m (${tr.length} poses)` : "";
}

// ---------------------------------------------------------------- labels
function snapshot() {
  state.undo.push(JSON.stringify([state.labels, state.nextLabel]));
  if (state.undo.length > 200) state.undo.shift();
  state.redo = [];
}
function restore(text) {
  [state.labels, state.nextLabel] = JSON.parse(text);
  state.selected = null;
  labelsChanged();
}
function undo() {
  if (!state.undo.length) return;
  state.redo.push(JSON.stringify([state.labels, state.nextLabel]));
  restore(state.undo.pop());
}
function redo() {
  if (!state.redo.length) return;
  state.undo.push(JSON.stringify([state.labels, state.nextLabel]));
  restore(state.redo.pop());
}
/// Litter labels, and ROV check points (`kind: "rov"`, at instant `t`).
const litter = () => state.labels.filter((l) => l.kind !== "rov");
const checkpoints = () => state.labels.filter((l) => l.kind === "rov");
/// The plane a label lives on: litter on the labelling plane (the worker's
/// default), an ROV check point at the filtered base_link height then.
const zOf = (l) => (l.kind === "rov" ? poseAt(l.t)?.state[3] ?? null : null);
function addLabel(x, y) {
  snapshot();
  const rov = $("label-kind").value === "rov";
  const label = rov
    ? { id: `R${state.nextLabel++}`, kind: "rov", t: state.overhead?.stamp ?? state.t, x, y }
    : { id: `L${state.nextLabel++}`, class: $("label-class").value || state.classNames[0], x, y };
  state.labels.push(label);
  state.selected = label.id;
  labelsChanged();
}
function deleteLabel(id) {
  snapshot();
  state.labels = state.labels.filter((l) => l.id !== id);
  if (state.selected === id) state.selected = null;
  labelsChanged();
}
function setLabels(labels) {
  snapshot();
  state.labels = labels;
  state.nextLabel = labels.length + 1;
  state.selected = null;
  labelsChanged();
}
let reportTimer = null;
async function labelsChanged({ evaluate = true } = {}) {
  renderLabels();
  autosave();
  await updateLabelPixels();
  drawOverhead();
  drawMap();
  if (evaluate) {
    clearTimeout(reportTimer);
    reportTimer = setTimeout(refreshReport, 50);
  }
}
function renderLabels() {
  $("labels").querySelector("tbody").replaceChildren(...state.labels.map((l) => {
    if (l.kind === "rov") {
      const del = document.createElement("button");
      del.textContent = "delete";
      del.addEventListener("click", () => deleteLabel(l.id));
      const tr = row([l.id, `ROV at ${(l.t - (state.info?.start ?? 0)).toFixed(2)} s`, l.x.toFixed(4), l.y.toFixed(4), del], [2, 3]);
      if (l.id === state.selected) tr.className = "selected";
      return tr;
    }
    const select = document.createElement("select");
    const classes = state.classNames.includes(l.class) || !l.class ? state.classNames : [...state.classNames, l.class];
    select.append(...classes.map((c) => new Option(c, c)));
    select.value = l.class ?? "";
    select.addEventListener("change", () => { snapshot(); l.class = select.value; labelsChanged(); });
    const del = document.createElement("button");
    del.textContent = "delete";
    del.addEventListener("click", () => deleteLabel(l.id));
    const tr = row([l.id, select, l.x.toFixed(4), l.y.toFixed(4), del], [2, 3]);
    if (l.id === state.selected) tr.className = "selected";
    tr.addEventListener("click", (e) => { if (e.target === tr.cells[0]) { state.selected = l.id; labelsChanged({ evaluate: false }); } });
    return tr;
  }));
  $("labels-panel").dataset.count = String(state.labels.length);
}
async function updateLabelPixels() {
  const o = state.overhead;
  if (!o || !state.info) return (state.labelPixels = []);
  state.labelPixels = await call("pixelsFromFloor", [state.labels.map((l) => [l.x, l.y, zOf(l)]), o.width, o.height]);
}
function download(name, text, type = "text/plain") {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type }));
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}
const stem = () => (state.name ?? "rovmap").replace(/\.mcap$/, "");
function labelsCsv() {
  return "id,class,x,y\n" + litter().map((l) => `${l.id},${l.class ?? ""},${l.x},${l.y}`).join("\n") + "\n";
}
/// The labels file: `litter` is what `rovmap process --truth` reads,
/// `rov_checkpoints` what `rovmap pose --truth` reads (as CSV stamp_secs,x,y).
function labelsJson() {
  return JSON.stringify({ litter: litter(), rov_checkpoints: checkpoints().map(({ id, t, x, y }) => ({ id, stamp_secs: t, x, y })) }, null, 1);
}
function parseLabels(text, name) {
  const t = text.trim();
  let items;
  let rov = [];
  if (t.startsWith("[") || t.startsWith("{")) {
    const parsed = JSON.parse(t);
    items = Array.isArray(parsed) ? parsed : parsed.items ?? parsed.litter;
    rov = (parsed.rov_checkpoints ?? []).map((p, i) => {
      const [x, y, at] = [Number(p.x), Number(p.y), Number(p.stamp_secs)];
      if (![x, y, at].every(Number.isFinite)) throw new Error(`${name}: ROV check point ${i + 1} has no numeric stamp_secs, x, y`);
      return { id: String(p.id ?? `R${i + 1}`), kind: "rov", t: at, x, y };
    });
  } else {
    const [head, ...lines] = t.split(/\r?\n/);
    const cols = head.split(",").map((c) => c.trim());
    items = lines.filter(Boolean).map((line) => Object.fromEntries(line.split(",").map((v, i) => [cols[i], v.trim()])));
  }
  if (!Array.isArray(items)) throw new Error(`${name}: expected a list of {id, class, x, y}`);
  return items.map((it, i) => {
    const x = Number(it.x), y = Number(it.y);
    if (!Number.isFinite(x) || !Number.isFinite(y)) throw new Error(`${name}: item ${i + 1} has no numeric x, y`);
    return { id: String(it.id ?? `L${i + 1}`), class: it.class || null, x, y };
  }).concat(rov);
}

// ---------------------------------------------------------------- frames
let frameBusy = { overhead: false, rov: false };
let frameWanted = { overhead: false, rov: false };
async function showFrames(force = false, { rov = true } = {}) {
  if (!state.setup || !state.info) return drawAll();
  const jobs = [["overhead", state.setup.roles.overhead_image]];
  if (rov) jobs.push(["rov", state.setup.roles.rov_image]);
  await Promise.all(jobs.map(async ([which, topic]) => {
    if (!topic) return;
    if (frameBusy[which]) { frameWanted[which] = true; return; }
    const current = state[which];
    if (!force && current && Math.abs(current.requested - state.t) < 1e-6) return;
    frameBusy[which] = true;
    try {
      do {
        frameWanted[which] = false;
        const t = state.t;
        const seg = which === "overhead" && state.hsv ? { bounds: state.hsv, opening: state.opening } : null;
        let f;
        try {
          f = await call("frame", [topic, t, seg]);
        } catch (e) {
          state[which] = null;
          $(`${which}-info`).textContent = e.message;
          break;
        }
        const canvas = document.createElement("canvas");
        [canvas.width, canvas.height] = [f.width, f.height];
        canvas.getContext("2d").putImageData(new ImageData(new Uint8ClampedArray(f.rgba), f.width, f.height), 0, 0);
        let mask = null;
        if (f.mask) {
          mask = document.createElement("canvas");
          [mask.width, mask.height] = [f.width, f.height];
          mask.getContext("2d").putImageData(new ImageData(new Uint8ClampedArray(f.mask), f.width, f.height), 0, 0);
        }
        const resized = !state[which] || state[which].width !== f.width;
        state[which] = { canvas, mask, segmentation: f.segmentation, width: f.width, height: f.height, logTime: f.logTime, stamp: f.stamp, requested: t, ms: f.ms };
        if (which === "overhead") {
          if (resized) await updateLabelPixels();
          drawOverhead();
        } else drawRov();
      } while (frameWanted[which]);
    } finally {
      frameBusy[which] = false;
    }
  }));
  drawMap();
  drawPlots();
  drawTimeline();
  if (!state.playing) showMemory();
}

function fitCanvas(canvas, w, h) {
  if (canvas.width !== w || canvas.height !== h) [canvas.width, canvas.height] = [w, h];
}
function drawOverhead() {
  const canvas = $("overhead");
  const ctx = canvas.getContext("2d");
  const o = state.overhead;
  if (!o || !state.info) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    return;
  }
  fitCanvas(canvas, o.width, o.height);
  ctx.drawImage(o.canvas, 0, 0);
  if (o.mask) ctx.drawImage(o.mask, 0, 0);
  const s = o.segmentation;
  const scale = o.width / 960;
  if (s?.largest) {
    const [x0, y0, x1, y1] = s.largest.bbox;
    ctx.strokeStyle = "#00e5ff";
    ctx.lineWidth = 2 * scale;
    ctx.strokeRect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
    const [cu, cv] = s.largest.centroid;
    ctx.strokeStyle = "#ff1744";
    ctx.beginPath();
    ctx.moveTo(cu - 8 * scale, cv); ctx.lineTo(cu + 8 * scale, cv);
    ctx.moveTo(cu, cv - 8 * scale); ctx.lineTo(cu, cv + 8 * scale);
    ctx.stroke();
  }
  ctx.font = `${Math.round(13 * scale)}px sans-serif`;
  state.labels.forEach((l, i) => {
    const p = state.labelPixels[i];
    if (!p || !p.length) return;
    ctx.strokeStyle = l.id === state.selected ? "#ffeb3b" : "#ffffff";
    ctx.lineWidth = 2 * scale;
    ctx.beginPath();
    if (l.kind === "rov") ctx.rect(p[0] - 9 * scale, p[1] - 9 * scale, 18 * scale, 18 * scale);
    else ctx.arc(p[0], p[1], 9 * scale, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.fillStyle = "#ffffff";
    ctx.fillText(l.kind === "rov" ? `${l.id} ROV at ${(l.t - state.info.start).toFixed(1)} s` : `${l.id} ${l.class ?? ""}`, p[0] + 11 * scale, p[1] - 8 * scale);
  });
  const info = s ? `${s.region_count} region(s)${s.largest ? `, largest ${s.largest.area_px} px at (${s.largest.centroid[0].toFixed(1)}, ${s.largest.centroid[1].toFixed(1)})` : ", no patch"}` : "";
  $("overhead-info").textContent = `frame at ${(o.logTime - (state.info?.start ?? 0)).toFixed(2)} s: ${info} (decoded and segmented in ${o.ms.toFixed(0)} ms)`;
}
function frameAt(frames, t) {
  let best = null;
  for (const f of frames) {
    if (f.stamp_secs <= t + 1e-6) best = f;
    else break;
  }
  return best;
}
function drawRov() {
  const canvas = $("rov");
  const ctx = canvas.getContext("2d");
  const r = state.rov;
  if (!r || !state.info) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    return;
  }
  fitCanvas(canvas, r.width, r.height);
  ctx.drawImage(r.canvas, 0, 0);
  const event = state.timeline ? frameAt(state.timeline.frames, r.stamp) : null;
  if (!event || Math.abs(event.stamp_secs - r.stamp) > 1e-3) {
    $("rov-info").textContent = `frame at ${(r.logTime - state.info.start).toFixed(2)} s: not run through the detector`;
    return;
  }
  const trackOf = new Map(event.observations.map((o) => [o.detection, o]));
  ctx.font = "13px sans-serif";
  ctx.lineWidth = 2;
  event.detections.forEach((d, i) => {
    const [x0, y0, x1, y1] = d.bbox;
    ctx.strokeStyle = ctx.fillStyle = CLASS_COLOURS[d.class_id % CLASS_COLOURS.length];
    ctx.strokeRect(x0, y0, x1 - x0, y1 - y0);
    const o = trackOf.get(i);
    const text = `${state.timeline.class_names[d.class_id] ?? d.class_id} ${d.score.toFixed(2)}${o ? ` #${o.track_id}` : ""}`;
    ctx.fillRect(x0, y0 - 16, ctx.measureText(text).width + 6, 16);
    ctx.fillStyle = "#fff";
    ctx.fillText(text, x0 + 3, y0 - 4);
  });
  const mapped = event.observations.filter((o) => o.status === "mapped").length;
  $("rov-info").textContent = `frame at ${(r.logTime - state.info.start).toFixed(2)} s: ${event.detections.length} detection(s), ${event.tracks.filter((t) => t.confirmed).length} confirmed track(s), ${mapped} mapped; tilt ${event.tilt_deg.toFixed(1)}°`;
}

// ---------------------------------------------------------------- map
function mapView() {
  const canvas = $("map");
  const pts = [...state.footprint];
  const tl = state.timeline;
  if (tl) {
    for (const s of tl.trajectory) pts.push([s[1], s[2]]);
    for (const g of tl.truth) pts.push([g[1], g[2]]);
  }
  for (const l of state.labels) pts.push([l.x, l.y]);
  for (const g of state.report?.ground_truth ?? []) pts.push([g.x, g.y]);
  if (!pts.length) pts.push([-1, -1], [1, 1]);
  const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
  const [minX, maxX, minY, maxY] = [Math.min(...xs) - 0.2, Math.max(...xs) + 0.2, Math.min(...ys) - 0.2, Math.max(...ys) + 0.2];
  const scale = Math.min((canvas.width - 20) / (maxX - minX), (canvas.height - 20) / (maxY - minY));
  const ox = (canvas.width - (maxX - minX) * scale) / 2, oy = (canvas.height - (maxY - minY) * scale) / 2;
  return {
    px: (x) => ox + (x - minX) * scale,
    py: (y) => canvas.height - oy - (y - minY) * scale,
    world: (u, v) => [minX + (u - ox) / scale, minY + (canvas.height - oy - v) / scale],
    scale,
  };
}
function poseAt(t) {
  const tr = state.timeline?.trajectory;
  if (!tr?.length) return null;
  let lo = 0, hi = tr.length - 1;
  if (tr[0][0] > t) return null;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (tr[mid][0] <= t) lo = mid; else hi = mid - 1;
  }
  return { index: lo, state: tr[lo] };
}
function drawMap() {
  const canvas = $("map");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const tl = state.timeline;
  const v = mapView();
  const { px, py } = v;
  // The floor the overhead camera sees (the pool), and the world origin.
  if (state.footprint.length === 4) {
    ctx.fillStyle = "#e8f4fa";
    ctx.strokeStyle = "#7fb3cc";
    ctx.beginPath();
    state.footprint.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
    ctx.closePath();
    ctx.fill();
    ctx.stroke();
  }
  ctx.lineWidth = 2;
  ctx.strokeStyle = "#c0392b";
  ctx.beginPath(); ctx.moveTo(px(0), py(0)); ctx.lineTo(px(0.25), py(0)); ctx.stroke();
  ctx.strokeStyle = "#27ae60";
  ctx.beginPath(); ctx.moveTo(px(0), py(0)); ctx.lineTo(px(0), py(0.25)); ctx.stroke();
  ctx.fillStyle = "#333";
  ctx.font = "11px sans-serif";
  ctx.fillText("x", px(0.27), py(0) + 4);
  ctx.fillText("y", px(0) - 3, py(0.27));
  if (!tl) return;
  const now = poseAt(state.t);
  // Ground-truth trajectory (dashed) and the filtered history up to now (dotted).
  if (tl.truth.length) {
    ctx.strokeStyle = "#aaa";
    ctx.lineWidth = 1;
    ctx.setLineDash([4, 4]);
    ctx.beginPath();
    tl.truth.forEach((g, i) => (i ? ctx.lineTo(px(g[1]), py(g[2])) : ctx.moveTo(px(g[1]), py(g[2]))));
    ctx.stroke();
    ctx.setLineDash([]);
  }
  ctx.fillStyle = "#1d6f99";
  const upto = now ? now.index : -1;
  for (let i = 0; i <= upto; i += 5) ctx.fillRect(px(tl.trajectory[i][1]) - 1, py(tl.trajectory[i][2]) - 1, 2, 2);
  if (now) {
    const [, x, y, , yaw, vxx, vxy, vyy] = now.state;
    // 2-sigma covariance ellipse of x, y.
    const tr = vxx + vyy, det = vxx * vyy - vxy * vxy;
    const l1 = tr / 2 + Math.sqrt(Math.max(tr * tr / 4 - det, 0)), l2 = tr / 2 - Math.sqrt(Math.max(tr * tr / 4 - det, 0));
    const angle = 0.5 * Math.atan2(2 * vxy, vxx - vyy);
    ctx.strokeStyle = "#1d6f99";
    ctx.beginPath();
    ctx.ellipse(px(x), py(y), Math.max(2 * Math.sqrt(Math.max(l1, 0)) * v.scale, 1), Math.max(2 * Math.sqrt(Math.max(l2, 0)) * v.scale, 1), -angle, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.moveTo(px(x), py(y));
    ctx.lineTo(px(x + 0.2 * Math.cos(yaw)), py(y + 0.2 * Math.sin(yaw)));
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(px(x), py(y), 4, 0, 2 * Math.PI);
    ctx.fill();
  }
  // The map as it was at t.
  let map = null;
  for (const m of tl.maps) if (m[0] <= state.t + 1e-6) map = m; else break;
  const selectedIsRule = state.report?.mode === "nearest_rule";
  const objects = map ? map[selectedIsRule ? 2 : 1] : [];
  const classIndex = (c) => Math.max(state.classNames.indexOf(c), 0);
  const truth = litter().length ? litter() : state.report?.ground_truth ?? [];
  ctx.strokeStyle = "#d35400";
  ctx.lineWidth = 2;
  for (const c of checkpoints()) ctx.strokeRect(px(c.x) - 6, py(c.y) - 6, 12, 12);
  // Error lines of the final evaluation, for objects already mapped at t.
  const e = state.report ? chosenMap(state.report).evaluation : null;
  if (e) {
    const byId = new Map(objects.map((o) => [String(o.id), o]));
    const truthById = new Map(truth.map((g) => [String(g.id), g]));
    ctx.strokeStyle = "#c0392b";
    ctx.lineWidth = 1;
    for (const p of e.pairs) {
      const o = byId.get(String(p.map_id)), g = truthById.get(String(p.truth_id));
      if (!o || !g) continue;
      ctx.beginPath(); ctx.moveTo(px(o.x), py(o.y)); ctx.lineTo(px(g.x), py(g.y)); ctx.stroke();
    }
  }
  for (const g of truth) {
    ctx.strokeStyle = CLASS_COLOURS[classIndex(g.class) % CLASS_COLOURS.length];
    ctx.lineWidth = g.id === state.selected ? 3 : 1.5;
    ctx.beginPath();
    ctx.moveTo(px(g.x) - 6, py(g.y) - 6); ctx.lineTo(px(g.x) + 6, py(g.y) + 6);
    ctx.moveTo(px(g.x) + 6, py(g.y) - 6); ctx.lineTo(px(g.x) - 6, py(g.y) + 6);
    ctx.stroke();
  }
  for (const o of objects) {
    ctx.fillStyle = CLASS_COLOURS[classIndex(o.class) % CLASS_COLOURS.length];
    ctx.beginPath();
    ctx.arc(px(o.x), py(o.y), 5, 0, 2 * Math.PI);
    ctx.fill();
  }
  $("map-legend").replaceChildren(...state.classNames.map((c, i) => {
    const span = document.createElement("span");
    span.className = `legend c${i % CLASS_COLOURS.length}`;
    span.textContent = c;
    return span;
  }), ` ● mapped (${selectedIsRule ? "30 cm rule" : "fused"}, ${objects.length} at this time) ✕ ground truth, red lines: errors; dashed: ground-truth path; dotted: filtered path; ellipse: 2σ`);
}

// ---------------------------------------------------------------- time plots
function drawPlots() {
  const canvas = $("plots");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const tl = state.timeline;
  if (!tl || !tl.trajectory.length) return;
  const t0 = tl.start, t1 = Math.max(tl.end, t0 + 1e-3);
  const rowH = canvas.height / 4;
  const left = 46, width = canvas.width - left - 8;
  const tx = (t) => left + ((t - t0) / (t1 - t0)) * width;
  const fixes = tl.fixes.filter((f) => f.position_m && f.status === "Used");
  const series = [
    ["x (m)", tl.trajectory.map((s) => [s[0], s[1]]), fixes.map((f) => [f.stamp_secs, f.position_m[0]]), tl.truth.map((g) => [g[0], g[1]])],
    ["y (m)", tl.trajectory.map((s) => [s[0], s[2]]), fixes.map((f) => [f.stamp_secs, f.position_m[1]]), tl.truth.map((g) => [g[0], g[2]])],
    ["z (m)", tl.trajectory.map((s) => [s[0], s[3]]), tl.depths.filter((d) => Number.isFinite(d[1])).map((d) => [d[0], d[1]]), tl.truth.map((g) => [g[0], g[3]])],
    ["yaw (°)", unwrapDegrees(tl.trajectory.map((s) => [s[0], s[4]])), [], unwrapDegrees(tl.truth.map((g) => [g[0], g[4]]))],
  ];
  ctx.font = "11px sans-serif";
  series.forEach(([name, filtered, measured, truth], k) => {
    const top = k * rowH + 6, h = rowH - 14;
    const vals = [...filtered, ...measured, ...truth].map((p) => p[1]).filter(Number.isFinite);
    const lo = Math.min(...vals), hi = Math.max(...vals);
    const pad = (hi - lo) * 0.05 || 0.05;
    const vy = (v) => top + h - ((v - (lo - pad)) / (hi - lo + 2 * pad)) * h;
    ctx.strokeStyle = "#ddd";
    ctx.strokeRect(left, top, width, h);
    ctx.fillStyle = "#333";
    ctx.fillText(name, 2, top + 12);
    ctx.fillText((hi).toFixed(2), 2, top + 24);
    ctx.fillText((lo).toFixed(2), 2, top + h);
    if (truth.length) {
      ctx.strokeStyle = "#999";
      ctx.setLineDash([4, 3]);
      line(ctx, truth, tx, vy);
      ctx.setLineDash([]);
    }
    ctx.fillStyle = "#e67e22";
    for (let i = 0; i < measured.length; i += Math.ceil(measured.length / 400) || 1) ctx.fillRect(tx(measured[i][0]) - 1, vy(measured[i][1]) - 1, 2, 2);
    ctx.strokeStyle = "#1d6f99";
    line(ctx, filtered, tx, vy);
  });
  ctx.strokeStyle = "#c0392b";
  ctx.beginPath();
  ctx.moveTo(tx(state.t), 0);
  ctx.lineTo(tx(state.t), canvas.height);
  ctx.stroke();
}
/// Yaw in radians -> degrees without the jumps at ±180° (a plot, not a state).
function unwrapDegrees(rows) {
  let offset = 0, previous = null;
  return rows.map(([t, yaw]) => {
    if (previous !== null) offset -= 2 * Math.PI * Math.round((yaw + offset - previous) / (2 * Math.PI));
    previous = yaw + offset;
    return [t, (previous * 180) / Math.PI];
  });
}
function line(ctx, pts, tx, vy) {
  ctx.beginPath();
  const step = Math.ceil(pts.length / 1500) || 1;
  for (let i = 0; i < pts.length; i += step) (i ? ctx.lineTo(tx(pts[i][0]), vy(pts[i][1])) : ctx.moveTo(tx(pts[i][0]), vy(pts[i][1])));
  ctx.stroke();
}

// ---------------------------------------------------------------- timeline and transport
function drawTimeline() {
  const canvas = $("timeline");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const info = state.info;
  if (!info) return;
  const t0 = info.start, t1 = Math.max(info.end, t0 + 1e-3);
  const tx = (t) => ((t - t0) / (t1 - t0)) * canvas.width;
  ctx.fillStyle = "#eef";
  ctx.fillRect(0, 10, canvas.width, 16);
  const tl = state.timeline;
  if (tl) {
    ctx.fillStyle = "#16a085";
    for (const f of tl.frames) if (f.detections.length) ctx.fillRect(tx(f.stamp_secs), 2, 1, 8);
    ctx.fillStyle = "#c0392b";
    for (const f of tl.fixes) if (f.status !== "Used") ctx.fillRect(tx(f.stamp_secs), 26, 1, 8);
  }
  ctx.fillStyle = "#1d6f99";
  ctx.fillRect(tx(state.t) - 1, 6, 3, 24);
  $("clock").textContent = `${(state.t - t0).toFixed(2)} / ${(t1 - t0).toFixed(2)} s`;
}
function seek(t) {
  if (!state.info) return;
  state.t = Math.min(Math.max(t, state.info.start), state.info.end);
  drawTimeline();
  drawMap();
  drawPlots();
  showFrames();
}
let lastTick = null;
function tick(now) {
  if (!state.playing) return;
  if (lastTick !== null) {
    const next = state.t + ((now - lastTick) / 1000) * state.speed;
    if (next >= state.info.end) {
      seek(state.info.end);
      return setPlaying(false);
    }
    seek(next);
  }
  lastTick = now;
  requestAnimationFrame(tick);
}
function setPlaying(on) {
  state.playing = on && Boolean(state.info);
  $("play").textContent = state.playing ? "pause" : "play";
  lastTick = null;
  if (state.playing) requestAnimationFrame(tick);
}
function step(seconds) {
  setPlaying(false);
  seek(state.t + seconds);
}

// ---------------------------------------------------------------- events
$("play").addEventListener("click", () => setPlaying(!state.playing));
$("back").addEventListener("click", () => step(-0.1));
$("forward").addEventListener("click", () => step(0.1));
$("speed").addEventListener("change", (e) => (state.speed = Number(e.target.value)));
{
  const timeline = $("timeline");
  let dragging = false;
  const at = (e) => {
    const r = timeline.getBoundingClientRect();
    seek(state.info.start + ((e.clientX - r.left) / r.width) * (state.info.end - state.info.start));
  };
  timeline.addEventListener("pointerdown", (e) => { if (state.info) { dragging = true; timeline.setPointerCapture(e.pointerId); at(e); } });
  timeline.addEventListener("pointermove", (e) => dragging && at(e));
  timeline.addEventListener("pointerup", () => (dragging = false));
}
function canvasPoint(canvas, e) {
  const r = canvas.getBoundingClientRect();
  return [((e.clientX - r.left) / r.width) * canvas.width, ((e.clientY - r.top) / r.height) * canvas.height];
}
{
  // Overhead frame: click to add a label, drag one to move it.
  const canvas = $("overhead");
  let drag = null;
  canvas.addEventListener("pointerdown", async (e) => {
    if (!state.overhead) return;
    const [u, v] = canvasPoint(canvas, e);
    const radius = 12 * (state.overhead.width / 960);
    const hit = state.labels.findIndex((l, i) => state.labelPixels[i]?.length && Math.hypot(state.labelPixels[i][0] - u, state.labelPixels[i][1] - v) < radius);
    if (hit >= 0) {
      state.selected = state.labels[hit].id;
      drag = { index: hit, moved: false, before: JSON.stringify([state.labels, state.nextLabel]) };
      canvas.setPointerCapture(e.pointerId);
      return labelsChanged({ evaluate: false });
    }
    if (!$("label-mode").checked) return;
    let z = null;
    if ($("label-kind").value === "rov") {
      z = poseAt(state.overhead.stamp)?.state[3];
      if (z === undefined) return showMessage("replay the recording first: an ROV check point needs the filtered height at that instant", "warning");
    }
    const p = await call("floorFromPixel", [u, v, state.overhead.width, state.overhead.height, z]);
    if (p.length) addLabel(p[0], p[1]);
    else showMessage("that pixel's ray does not reach the floor", "warning");
  });
  // Moves follow the pointer as fast as the worker answers; the release
  // commits the last position (one undo step per drag).
  const moveTo = async (d, [u, v]) => {
    const p = await call("floorFromPixel", [u, v, state.overhead.width, state.overhead.height, zOf(state.labels[d.index])]);
    if (p.length) Object.assign(state.labels[d.index], { x: p[0], y: p[1] });
  };
  canvas.addEventListener("pointermove", async (e) => {
    if (!drag) return;
    drag.last = canvasPoint(canvas, e);
    drag.moved = true;
    if (drag.busy) return;
    const d = drag;
    d.busy = true;
    await moveTo(d, d.last);
    d.busy = false;
    labelsChanged({ evaluate: false });
  });
  canvas.addEventListener("pointerup", async () => {
    const d = drag;
    drag = null;
    if (!d?.moved) return;
    await moveTo(d, d.last);
    state.undo.push(d.before);
    state.redo = [];
    labelsChanged();
  });
}
{
  // Map: click to add a label (labelling mode), drag a label to move it.
  const canvas = $("map");
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    const [u, v] = canvasPoint(canvas, e);
    const view = mapView();
    const hit = state.labels.findIndex((l) => Math.hypot(view.px(l.x) - u, view.py(l.y) - v) < 8);
    if (hit >= 0) {
      state.selected = state.labels[hit].id;
      drag = { index: hit, view, moved: false, before: JSON.stringify([state.labels, state.nextLabel]) };
      canvas.setPointerCapture(e.pointerId);
      return labelsChanged({ evaluate: false });
    }
    if ($("label-mode").checked && state.info) addLabel(...view.world(u, v));
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const [x, y] = drag.view.world(...canvasPoint(canvas, e));
    drag.moved = true;
    Object.assign(state.labels[drag.index], { x, y });
    labelsChanged({ evaluate: false });
  });
  canvas.addEventListener("pointerup", () => {
    if (drag?.moved) {
      state.undo.push(drag.before);
      state.redo = [];
      labelsChanged();
    }
    drag = null;
  });
}
document.addEventListener("keydown", (e) => {
  if (e.target.closest("textarea, input[type=text], input[type=number], select")) return;
  const key = e.key.toLowerCase();
  if ((e.ctrlKey || e.metaKey) && key === "z") {
    e.preventDefault();
    return e.shiftKey ? redo() : undo();
  }
  if ((e.ctrlKey || e.metaKey) && key === "y") return (e.preventDefault(), redo());
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  if (key === " ") { e.preventDefault(); setPlaying(!state.playing); }
  else if (key === "arrowleft") { e.preventDefault(); step(e.shiftKey ? -1 : -0.1); }
  else if (key === "arrowright") { e.preventDefault(); step(e.shiftKey ? 1 : 0.1); }
  else if (key === "l") $("label-mode").checked = !$("label-mode").checked;
  else if (/^[1-9]$/.test(key) && state.classNames[Number(key) - 1]) $("label-class").value = state.classNames[Number(key) - 1];
  else if ((key === "delete" || key === "backspace") && state.selected) deleteLabel(state.selected);
});
$("undo").addEventListener("click", undo);
$("redo").addEventListener("click", redo);
$("clear-labels").addEventListener("click", () => setLabels([]));
$("use-recorded").addEventListener("click", async () => {
  if (!state.info) return;
  const truth = await call("recordedTruth");
  if (!truth) return showMessage("this recording has no litter ground truth in its metadata", "warning");
  setLabels(truth.map((g) => ({ id: String(g.id), class: g.class ?? null, x: g.x, y: g.y })));
});
$("labels-json").addEventListener("click", () => download(`${stem()}_labels.json`, labelsJson(), "application/json"));
$("labels-csv").addEventListener("click", () => download(`${stem()}_labels.csv`, labelsCsv(), "text/csv"));
$("import-labels").addEventListener("change", async (e) => {
  const file = e.target.files[0];
  e.target.value = "";
  if (!file) return;
  try {
    setLabels(parseLabels(await file.text(), file.name));
    showMessage(null);
  } catch (err) {
    showMessage(`labels not imported: ${err.message}; your labels are unchanged`);
  }
});
const needsReplay = (fn) => async () => {
  if (!state.timeline) return showMessage("nothing replayed yet", "warning");
  try { await fn(); } catch (e) { showMessage(e.message); }
};
$("export-map-json").addEventListener("click", needsReplay(() => download(`${stem()}_map.json`, JSON.stringify(chosenMap(state.report).objects, null, 1), "application/json")));
$("export-map-csv").addEventListener("click", needsReplay(async () => download(`${stem()}_map.csv`, await call("mapCsv"), "text/csv")));
$("export-tum").addEventListener("click", needsReplay(async () => download(`${stem()}_pose.tum`, await call("trajectoryTum"))));
$("export-report").addEventListener("click", needsReplay(() => download(`${stem()}_report.json`, JSON.stringify(state.report, null, 1), "application/json")));
$("profile-apply").addEventListener("click", () => state.info && applyProfile($("profile").value));
$("profile-reset").addEventListener("click", () => state.info && applyProfile(state.defaults));
$("profile-export").addEventListener("click", () => download(`${stem()}_profile.toml`, state.profile));
$("import-profile").addEventListener("change", async (e) => {
  const file = e.target.files[0];
  e.target.value = "";
  if (!file || !state.info) return;
  try {
    const toml = await call("importProfile", [state.profile, $("import-kind").value, await file.text()]);
    await applyProfile(toml);
  } catch (err) {
    showMessage(`${file.name}: ${err.message}; the profile is unchanged`);
  }
});
$("file").addEventListener("change", (e) => {
  const file = e.target.files[0];
  e.target.value = "";
  if (file) open({ file }, file.name);
});
document.addEventListener("dragover", (e) => e.preventDefault());
document.addEventListener("drop", (e) => {
  e.preventDefault();
  const file = e.dataTransfer.files[0];
  if (file) open({ file }, file.name);
});
window.addEventListener("beforeunload", () => saveNow());

function drawAll() {
  drawOverhead();
  drawRov();
  drawMap();
  drawPlots();
  drawTimeline();
}

// ---------------------------------------------------------------- start
// ?url=data/x.mcap (or ?recording=) opens a same-origin recording;
// &params=x.yaml runs robot_localization's EKF on it instead of the pipeline.
state.defaults = await call("defaults");
fillClassSelect();
const query = new URLSearchParams(location.search);
const url = query.get("url") ?? query.get("recording") ?? DEFAULT_RECORDING;
try {
  const resolved = new URL(url, location.href);
  if (resolved.origin !== location.origin) throw new Error(`${url} is not on this page's origin; the page makes no outside requests`);
  await open({ url: resolved.pathname + resolved.search, params: query.get("params") ?? undefined }, url.split("/").pop());
} catch (e) {
  setStatus("open a recording to start", true);
  showMessage(e.message);
}
