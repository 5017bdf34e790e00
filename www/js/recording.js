// The recording's life cycle: opening it in both workers (restoring its
// autosaved labels and profile), setting a profile and the litter detector,
// the replay (detection split over a third worker when it pays), the
// robot_localization EKF-only run (?params=), and what is shown after each.
import { state } from "./store.js";
import { $, clearErrors, clearMessages, progress, setStatus, showMessage } from "./ui.js";
import { call, callBoth, makeWorker, workers } from "./workers.js";
import { frameWorkers, prepareLike, replaySplit } from "../replay-split.js";
import { autosave, flush, loadKept, loadSaved, saveKept } from "./autosave.js";
import { showInfo, showMemory, showSetup } from "./setup.js";
import { fillClassSelect, renderLabels } from "./labels.js";
import { drawAll, showFrames } from "./frames.js";
import { refreshReport, showFinal } from "./report.js";

const DETECTOR_URL = "data/litter.onnx";

/// Opens `source` ({file} or {url, params, node}) named `name`, then sets the
/// saved (or default) profile and replays; with `params`, the EKF alone.
/// `node` ({name, namespace}, from ?node= and ?ns=) starts the filter node
/// as the profile's [ekf_node] would.
export async function open(source, name) {
  await flush(); // the open recording's last changes, saved under its own key
  state.name = name;
  state.opened++; // a replay of the previous recording still running is now superseded
  dropFrameHelpers();
  for (const m of document.querySelectorAll(".notice")) m.hidden = true; // another recording: every message was about the last one
  setStatus(`opening ${name}…`);
  let opened;
  try {
    opened = await callBoth("open", [source], progress);
    state.source = source;
  } catch (e) {
    progress(null);
    setStatus(`${name}: cannot open`, true);
    showMessage(`${name}: ${e.message}. ${state.info ? "The previous recording is no longer open; open another file." : "Open another file."}`);
    Object.assign(state, { info: null, timeline: null, report: null, setup: null, overhead: null, rov: null, contentId: null, footprint: [], residuals: null });
    drawAll();
    return;
  }
  progress(null);
  // The id and its saved labels change together: no label edit in between.
  const saved = await loadSaved(opened.contentId);
  Object.assign(state, { info: opened.info, contentId: opened.contentId, timeline: null, report: null, t: opened.info.start, undo: [], redo: [], selected: null });
  state.labels = saved?.labels ?? [];
  state.nextLabel = saved?.nextLabel ?? 1; // labels.js numbers new labels past the ids these have
  showInfo(opened);
  showMemory();
  state.profile = saved?.profile ?? state.defaults;
  if (source.node) state.profile = await call("profileWith", [state.profile, "ekf_node", source.node]);
  $("profile").value = state.profile;
  renderLabels();
  if (source.params) return runEkfOnly(source.params, source.node);
  await applyProfile(state.profile, { detector: true });
}

/// robot_localization's EKF with these parameters (a ROS 2 parameter file or
/// a roslaunch file at `paramsUrl`; `node`: which filter node, in which
/// namespace) on the open recording: the trajectory only.
async function runEkfOnly(paramsUrl, node) {
  try {
    const parameters = await (await fetch(paramsUrl)).text();
    state.timeline = await call("ekfTimeline", [parameters, node ?? null]);
    showFinal();
    drawAll();
    setStatus(`${state.name}: done`);
  } catch (e) {
    setStatus(`${state.name}: EKF failed`, true);
    showMessage(`robot_localization EKF: ${e.message}`);
  }
}

/// The Detector panel: what the model is and how fast it runs here; a
/// warning when the bundled model (trained on simulator frames only) meets
/// a recording that is not the simulator's.
function showDetector(hasRov, near) {
  const info = state.detectorInfo;
  const name = state.detectorName ?? "bundled litter.onnx (trained on rovmap-sim frames)";
  const el = $("detector-info");
  el.classList.remove("warning");
  if (!hasRov) { el.textContent = "no ROV camera topic: no detector runs"; return; }
  if (!info) { el.textContent = `${name}: not loaded (see the message above)`; return; }
  const classes = info.classes.length > 12 ? `${info.classes.slice(0, 12).join(", ")}, …` : info.classes.join(", ");
  el.textContent = `${name}: ${info.layout}, input ${info.inputWidth}x${info.inputHeight}, ${info.classes.length} classes (${classes}), ${info.msPerFrame.toFixed(0)} ms a frame here${info.notes.length ? "; " + info.notes.join("; ") : ""}`;
  if (state.detectorName === null && !info.simulated) {
    const warning = "the bundled detector was trained on simulator frames only: on this recording (not rovmap-sim's) it will find little; load your own model";
    el.textContent += `. Warning: ${warning}`;
    el.classList.add("warning");
    showMessage(warning, "warning", near);
  }
}

/// Uses a model file from now on (`null`: the bundled model), loaded with
/// `options` ({imgsz, anchors}), and replays.
export async function useDetector(file, options = state.detectorOptions) {
  state.detectorModel = file ? await file.arrayBuffer() : null;
  state.detectorName = file ? file.name : null;
  state.detectorOptions = options;
  if (state.info) await applyProfile(state.profile, { detector: true, near: "setup" });
}

/// Loads the model in use again with these options ({imgsz, anchors}: text,
/// "" for the model's own) and replays.
export async function useDetectorOptions(options) {
  state.detectorOptions = options;
  if (state.info) await applyProfile(state.profile, { detector: true, near: "setup" });
}

async function loadDetector(near) {
  if (state.detectorModel) return true;
  try {
    const response = await fetch(DETECTOR_URL);
    if (!response.ok) throw new Error(`${DETECTOR_URL}: HTTP ${response.status}`);
    state.detectorModel = await response.arrayBuffer();
    return true;
  } catch (e) {
    showMessage(`the litter detector could not be fetched (${e.message}); the pose pipeline still works`, "warning", near);
    return false;
  }
}

/// Detections of earlier split replays, by recording content, model and
/// profile (the last few, in memory and in IndexedDB): opening the same
/// recording again (after a bad file, another recording or another model, or
/// a reload) replays without detecting again. The detector is deterministic,
/// so they are what it would find; the session checks their thresholds
/// against the profile's as well.
const earlierDetections = new Map(); // key -> [SharedDetections, ...]
const EARLIER_DETECTIONS_KEPT = 4;
/// Puts `value` under `key` in `map` as its newest entry, and keeps only
/// the newest EARLIER_DETECTIONS_KEPT (a Map iterates in insertion order).
function remember(map, key, value) {
  map.delete(key);
  map.set(key, value);
  while (map.size > EARLIER_DETECTIONS_KEPT) map.delete(map.keys().next().value);
}
/// This page's build, for the detections kept in IndexedDB (a reload may
/// load a newer rovmap, whose detector must not reuse an older one's): the
/// wasm module's size and ETag or modification time, from a HEAD request.
/// null when the server says neither: detections are then kept in memory only.
const build = fetch("pkg/rovmap_wasm_bg.wasm", { method: "HEAD" })
  .then((r) => {
    const id = r.headers.get("etag") ?? r.headers.get("last-modified");
    return r.ok && id ? `${r.headers.get("content-length")} ${id}` : null;
  })
  .catch(() => null);
const detectionsKey = () => `${state.contentId}\n${modelKey(state.detectorModel)}\n${JSON.stringify(state.detectorOptions)}\n${state.profile}`;
/// A model's identity: its size and a 32-bit FNV-1a of its bytes (computed
/// once per buffer).
const modelKeys = new WeakMap();
function modelKey(buffer) {
  if (!modelKeys.has(buffer)) {
    const bytes = new Uint8Array(buffer);
    let h = 0x811c9dc5;
    for (let i = 0; i < bytes.length; i++) h = Math.imul(h ^ bytes[i], 0x01000193);
    modelKeys.set(buffer, `${bytes.length}:${(h >>> 0).toString(16)}`);
  }
  return modelKeys.get(buffer);
}

/// The overhead segmentations of the last few recordings' replays, by
/// recording content (in memory, and in IndexedDB with this build): a
/// session opened on one of them again starts with them, so its replay
/// neither decodes nor segments those frames (the session checks that its
/// segmentation settings are theirs). Within a session, re-runs reuse the
/// session's own.
const earlierSegmentations = new Map(); // contentId -> SharedSegmentations
let segmentationsGivenTo = null; // the state.opened they were given to
async function giveSegmentations() {
  if (segmentationsGivenTo === state.opened) return;
  segmentationsGivenTo = state.opened;
  const persisted = await build;
  const kept = earlierSegmentations.get(state.contentId) ?? (persisted && (await loadKept("segmentations", `${persisted}\n${state.contentId}`)));
  // One that does not deserialise only costs this replay that work.
  if (kept) await call("addSegmentations", [kept]).catch(() => {});
}
async function keepSegmentations(contentId) {
  const asked = call("segmentations"); // first: before anything else reaches the worker
  const [persisted, shared] = [await build, await asked];
  if (!shared) return;
  remember(earlierSegmentations, contentId, shared);
  if (persisted) await saveKept("segmentations", `${persisted}\n${contentId}`, shared, EARLIER_DETECTIONS_KEPT);
}

/// The replay, starting from the segmentations kept from an earlier open
/// of the same recording, and keeping its own for a later one.
async function replay(near) {
  const [opened, contentId] = [state.opened, state.contentId];
  await giveSegmentations();
  const timeline = await replayOnWorkers(near);
  // (A failure only costs a later open that work.)
  if (opened === state.opened) keepSegmentations(contentId).catch(() => {});
  return timeline;
}

/// The replay, its frame stages split across workers. Detections an earlier
/// split replay of the same recording, model and profile kept are given to
/// the pipeline worker first; then, with frame work left (segmentation or
/// detection) and a second core, helper workers (kept for the next replay of
/// the same recording and model) take stretches of it, one worker a logical
/// core (`?workers=N` says how many, 1: none). If one fails, the pipeline
/// worker replays alone.
async function replayOnWorkers(near) {
  const detecting = state.detectorLoaded && state.setup.roles.rov_image;
  const key = detecting ? detectionsKey() : null;
  const persisted = key !== null && (await build);
  let work = await call("pendingFrameWork");
  const earlier = work.detect && key !== null && (earlierDetections.get(key) ?? (persisted && (await loadKept("detections", `${persisted}\n${key}`))));
  if (earlier) {
    // Every share of that replay: every ROV frame's detections.
    for (const [k, detections] of earlier.entries()) await call("addFrames", [{ segmentations: null, detections }, k + 1 === earlier.length]);
    work = await call("pendingFrameWork");
  }
  const count = requestedWorkers();
  if (count < 2 || !(work.segment || work.detect)) return call("process", [], progress);
  const opened = state.opened;
  const keep = (shares) => {
    if (!work.detect) return;
    const detections = shares.map((s) => s.detections);
    remember(earlierDetections, key, detections);
    if (persisted) saveKept("detections", `${persisted}\n${key}`, detections, EARLIER_DETECTIONS_KEPT);
  };
  try {
    const pipeline = (op, ...args) => call(op, args, progress, "pipeline");
    return await replaySplit(pipeline, await frameHelpers(count - 1), progress, () => opened === state.opened, keep);
  } catch (e) {
    dropFrameHelpers();
    showMessage(`the frame stages in ${count} workers failed (${e.message}); replaying in one`, "warning", near);
    return call("process", [], progress);
  }
}

/// How many workers share a replay's frame stages: `?workers=N` if given
/// (1: the pipeline worker alone), else one a logical core, at most 4.
function requestedWorkers() {
  const asked = Number.parseInt(new URLSearchParams(location.search).get("workers") ?? "", 10);
  return Number.isFinite(asked) && asked >= 1 ? Math.min(asked, 16) : frameWorkers();
}

/// The helper workers, kept across replays of the same recording and
/// detector, so the model is loaded and optimised once in each; only a
/// changed profile is sent again. Another recording or model starts new ones.
let helpers = null; // {workers: [name...], opened, model, profile}
async function frameHelpers(count) {
  const model = state.detectorLoaded ? state.detectorModel : null;
  if (!helpers || helpers.opened !== state.opened || helpers.model !== model || helpers.workers.length !== count) {
    dropFrameHelpers();
    helpers = { workers: [], opened: state.opened, model, profile: null };
    for (let i = 1; i <= count; i++) {
      const name = `frames-${i}`;
      workers[name] = makeWorker(name);
      helpers.workers.push(name);
    }
  }
  const callers = helpers.workers.map((name) => (op, ...args) => call(op, args, undefined, name));
  if (helpers.profile === null) {
    await Promise.all(callers.map((c) => prepareLike(c, state.source, state.profile, model, state.detectorOptions)));
    helpers.profile = state.profile;
  } else if (helpers.profile !== state.profile) {
    await Promise.all(callers.map((c) => c("setProfile", state.profile)));
    helpers.profile = state.profile;
  }
  return callers;
}
function dropFrameHelpers() {
  for (const name of helpers?.workers ?? []) {
    workers[name]?.terminate();
    delete workers[name];
  }
  helpers = null;
}

/// Sets the profile (TOML), (re)loads the detector when asked, replays and
/// evaluates. `near`: the panel the user acted in (its section id), where
/// messages go; none (opening a recording): the top bar. Success clears
/// earlier errors.
export async function applyProfile(toml, options) {
  await setUp(async () => ({ setup: await callBoth("setProfile", [toml]), profile: toml }), options);
}

/// Sets keys of the profile in use (`edits`: [{key, value}], dotted keys),
/// typed in both workers' sessions, then as applyProfile.
export async function editProfile(edits, options) {
  await setUp(() => callBoth("editProfile", [edits]), options);
}

/// applyProfile's and editProfile's work, `apply()` setting the workers'
/// profile and answering {setup, profile (TOML)}.
async function setUp(apply, { detector = false, near = null } = {}) {
  state.busy++;
  setStatus(`${state.name}: setting up…`);
  try {
    try {
      const { setup, profile } = await apply();
      state.setup = setup;
      state.profile = profile;
    } catch (e) {
      setStatus(`${state.name}: cannot set up the pipeline`, true);
      showMessage(`${state.name}: ${e.message}. ${state.setup ? "The previous settings stay in use." : "Check the roles and the profile in the set-up panel."}`, "error", near);
      return;
    }
    $("profile").value = state.profile;
    autosave();
    showSetup();
    if (detector) {
      const hasRov = Boolean(state.setup.roles.rov_image);
      if (hasRov && (await loadDetector(near))) {
        try {
          state.detectorLoaded = false;
          state.classNames = await call("setDetector", [state.detectorModel.slice(0), null, state.detectorOptions]);
          state.detectorLoaded = true;
          state.detectorInfo = await call("detectorInfo");
        } catch (e) {
          showMessage(`the litter detector${state.detectorName ? ` ${state.detectorName}` : ""} failed to load (${e.message}); the pose pipeline still works`, "warning", near);
          state.detectorInfo = null;
          await call("setDetector", [new ArrayBuffer(0), null]);
        }
      } else {
        state.detectorLoaded = false;
        state.detectorInfo = null;
        await call("setDetector", [new ArrayBuffer(0), null]);
      }
      fillClassSelect();
      showDetector(hasRov, near);
    }
    state.footprint = state.setup.overhead_footprint ?? [];
    showFrames(true); // the first frames, while the replay runs
    setStatus(`${state.name}: replaying…`);
    const opened = state.opened;
    try {
      const timeline = await replay(near);
      // Another recording was opened meanwhile: its own replay shows it.
      if (opened !== state.opened) return;
      state.timeline = timeline;
    } catch (e) {
      if (opened !== state.opened) return;
      progress(null);
      setStatus(`${state.name}: replay failed`, true);
      showMessage(`${e.message}. The recording is open: fix the roles or the profile in the set-up panel and apply.`, "error", near);
      return;
    }
    progress(null);
    clearErrors();
    showMemory();
    const w = state.timeline.warnings;
    // This replay's warnings replace the last one's, wherever those were shown.
    clearMessages("replay");
    if (w.length) {
      const more = w.length > 3 ? `; … (${w.length - 3} more: hover here, or the report's warnings)` : "";
      showMessage(`${w.length} warning(s): ${w.slice(0, 3).join("; ")}${more}`, "warning", near, { source: "replay", detail: w.join("\n") });
    }
    await refreshReport();
    showFinal();
    await showFrames(true);
    const c = state.timeline.litter_counts;
    setStatus(`${state.name}: done`);
    const work = state.timeline.work;
    $("status").title = `replayed in ${(state.timeline.processMs / 1000).toFixed(1)} s; ${c.frames} ROV frames, ${c.detections} detections; ` +
      `${work.overhead_frames_segmented} of ${state.timeline.counts.overhead_frames} overhead frames decoded and segmented in this replay (the others kept from an earlier one)`;
  } finally {
    state.busy--;
  }
}
