// The worker protocol, the page's side. Two workers (www/worker.js) hold the
// same recording and profile: the *pipeline* worker replays, the *view*
// worker decodes frames and maps pixels, so scrubbing stays live during a
// replay. In a split replay *frames-1*, *frames-2*, ... (one a logical core
// beside the pipeline worker) take stretches of the frame stages
// (recording.js, www/replay-split.js); they are kept for the next replay.
//
// Messages: {id, op, args} to a worker; {id, ok: true, result},
// {id, ok: false, error} or, before either, any number of
// {id, progress: {stage, done, total}} back (the `onProgress` of `call`).
//
// The ops the page calls, and who serves them (every wasm call is in
// www/worker.js; www/worker-common.js holds `open` and the dispatcher):
//   both (callBoth):  open ({file} | {url}) -> {info, contentId, how, openMs}, progress "scanning";
//                     setProfile (toml) -> set-up; editProfile ([{key, value}]) -> {profile (toml), setup}
//   view (VIEW_OPS):  frame (topic, t, {hue, saturation, value, opening_radius_px} | null: over the profile's [segmentation]) -> {width, height, logTime, stamp, rgba, mask?, segmentation?, ms};
//                     floorFromPixel (u, v, w, h, z?) -> [x, y] | []; pixelsFromFloor ([[x, y, z]], w, h) -> [[u, v] | []];
//                     parseLabels (text) -> {litter, rov_checkpoints}; writeLabels (that, "json" | "csv") -> text;
//                     checkFile (text | null, profile toml: its ekf_parameters with its ekf_files) -> {kind, usable, lines: [{level, text}]}
//                     (the view worker: the pipeline one may be busy replaying)
//   pipeline:         defaults, setDetector (model, names, {imgsz, anchors}) -> class names, pendingFrameWork -> {segment, detect},
//                     segmentations -> the last replay's | null, addSegmentations (that),
//                     process -> timeline (progress "replaying"), report (truth: [{id, class, x, y}] | null),
//                     checkpoints (points), recordedTruth, trajectoryTum, poseResiduals (smoothed) -> [[t, x, y, z, yaw]], mapCsv, mapJson, resultsMcap (truth as report's, withSource), foxgloveLayout, ekfTimeline (yaml),
//                     importProfile (toml, kind, text), importRobotLocalizationFiles (toml, [[name, text]...]),
//                     profileWith (toml, path, value)
//   any (`to`):       memory -> wasm memory bytes
//   frames-N helpers: open, setProfile, setDetector, frameShare (share, of, work) -> {segmentations, detections}
//                     (progress "segmenting and detecting"); the pipeline worker: frameShare,
//                     addFrames (that), process (replay-split.js)
import { showMessage } from "./ui.js";

const pending = new Map(); // id -> {resolve, reject, onProgress, to}
let nextId = 1;

/// A worker.js named `name` ("pipeline", "view", "frames-N"); if it dies, its
/// calls fail rather than wait forever.
export function makeWorker(name) {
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

/// The workers by name; the `frames-N` helpers are there once a replay was
/// split, while the recording and the detector stay the same (recording.js).
export const workers = { pipeline: makeWorker("pipeline"), view: makeWorker("view") };
/// The ops the view worker serves; every other op goes to the pipeline worker.
export const VIEW_OPS = new Set(["frame", "floorFromPixel", "pixelsFromFloor", "parseLabels", "writeLabels", "checkFile"]);

/// Calls `op` in worker `to` (by default the one that serves it).
export function call(op, args = [], onProgress, to = VIEW_OPS.has(op) ? "view" : "pipeline") {
  const id = nextId++;
  return new Promise((resolve, reject) => {
    pending.set(id, { resolve, reject, onProgress, to });
    workers[to].postMessage({ id, op, args });
  });
}
/// Both workers: the recording and the profile are the same in each.
/// Waits for both (a late progress message of one must not land after the
/// other's failure has been shown).
export async function callBoth(op, args, onProgress) {
  const [a, b] = await Promise.allSettled([call(op, args, onProgress, "pipeline"), call(op, args, undefined, "view")]);
  if (a.status === "rejected") throw a.reason;
  if (b.status === "rejected") throw b.reason;
  return a.value;
}
