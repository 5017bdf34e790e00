// rovmap's page. Every figure is computed by rovmap-core (wasm) in worker.js;
// the page draws, takes clicks and keys, and keeps the user's labels safe.
// This entry point wires the modules in js/ together: what a seek, a label
// change or a slider redraws, the page-wide keys, opening files, the start.
//   js/store.js      the state (every field declared)
//   js/ui.js         DOM helpers, the status line
//   js/workers.js    the worker protocol: which op, which worker, progress
//   js/autosave.js   labels and profile in IndexedDB, per recording
//   js/recording.js  open, set a profile and the detector, replay
//   js/frames.js     the frames at the clock's instant, from the view worker
//   js/panels.js     the workbench's panels, in grid order: each {id, install, draw}
//   js/layout.js     the workbench grid from that list: splitters, maximised panels
//   js/layers.js     what the panels draw (shown / hidden)
//   js/zoom.js       zoom and pan of the frames and the map
//   js/timeline.js   clock, transport, timeline bar
//   js/overhead.js   overhead-camera panel (and the HSV sliders)
//   js/rov.js        ROV-camera panel
//   js/map.js        map panel
//   js/plots.js      pose-over-time panel
//   js/labels.js     ground-truth labels panel, label files
//   js/report.js     RMSE panel, exports
//   js/setup.js      recording and set-up panel, profile editor
import { state } from "./js/store.js";
import { setStatus, showMessage, $ } from "./js/ui.js";
import { call } from "./js/workers.js";
import { flush } from "./js/autosave.js";
import { applyProfile, editProfile, open, useDetector, useDetectorOptions } from "./js/recording.js";
import { installFrames, showFrames } from "./js/frames.js";
import { drawTimeline, installTimeline, jump, setPlaying, step, stepFrame } from "./js/timeline.js";
import { buildHsvSliders, drawOverhead } from "./js/overhead.js";
import { drawRov } from "./js/rov.js";
import { drawMap } from "./js/map.js";
import { drawPlots } from "./js/plots.js";
import { cycleSelection, deleteSelected, fillClassSelect, onLabelsChanged, redo, undo, updateLabelPixels } from "./js/labels.js";
import { PANELS } from "./js/panels.js";
import { installLayout } from "./js/layout.js";
import { installLayers } from "./js/layers.js";
import { zoomKey } from "./js/zoom.js";
import { markSelectedPair, scheduleReport } from "./js/report.js";
import { installSetup, showMemory } from "./js/setup.js";

const DEFAULT_RECORDING = "data/demo.mcap";

// ---------------------------------------------------------------- what redraws what
installTimeline({
  afterSeek: () => {
    drawMap();
    drawPlots();
    showFrames();
  },
});
// The panels (js/panels.js), given what they may ask of the rest of the page.
for (const panel of PANELS) panel.install({ showFrames, editProfile });
const redrawPanels = () => {
  for (const panel of PANELS) panel.draw?.();
};
installFrames({
  drawAll: () => {
    redrawPanels();
    drawTimeline();
  },
  overheadShown: async (resized) => {
    if (resized) await updateLabelPixels();
    drawOverhead();
  },
  rovShown: drawRov,
  framesShown: () => {
    drawMap();
    drawPlots();
    drawTimeline();
    if (!state.playing) showMemory();
  },
});
installLayers(redrawPanels);
installLayout(PANELS.map((panel) => panel.id), redrawPanels);
onLabelsChanged(({ evaluate }) => {
  drawOverhead();
  drawMap();
  markSelectedPair();
  if (evaluate) scheduleReport();
});

// ---------------------------------------------------------------- keys
// A dropdown keeps the keyboard after a choice (its arrows would change it
// again): a choice hands the keys back to the page.
document.addEventListener("change", (e) => {
  if (e.target.matches("select, input[type=checkbox], input[type=radio]")) e.target.blur();
});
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
  else if (key === "home") { e.preventDefault(); jump(-1); }
  else if (key === "end") { e.preventDefault(); jump(1); }
  else if (key === ",") stepFrame(-1);
  else if (key === ".") stepFrame(1);
  else if (key === "[") cycleSelection(-1);
  else if (key === "]") cycleSelection(1);
  else if (zoomKey(key)) e.preventDefault();
  else if (key === "l") {
    $("label-mode").checked = !$("label-mode").checked;
    $("label-mode").dispatchEvent(new Event("change", { bubbles: true }));
  }
  else if (/^[1-9]$/.test(key) && state.classNames[Number(key) - 1]) $("label-class").value = state.classNames[Number(key) - 1];
  else if (key === "delete" || key === "backspace") { e.preventDefault(); deleteSelected(); }
});

// ---------------------------------------------------------------- panels' buttons, files
installSetup({ applyProfile, editProfile, setupShown: buildHsvSliders });
/// One file is a recording; several (a `ros2 bag record` folder's split
/// files and its metadata.yaml, or `rosbag record --split`'s NAME_0.bag,
/// NAME_1.bag, ...) are one recording, named after the bag.
function openFiles(list) {
  const files = [...list];
  if (files.length === 1) return open({ file: files[0] }, files[0].name);
  if (files.length > 1) {
    const first = files.map((f) => f.name).filter((n) => /\.(mcap|bag)$/.test(n)).sort()[0] ?? files[0].name;
    return open({ files }, first.replace(/(_\d+)?\.(mcap|bag)$/, ""));
  }
}
$("file").addEventListener("change", (e) => {
  const files = [...e.target.files];
  e.target.value = "";
  openFiles(files);
});
$("folder").addEventListener("change", (e) => {
  const files = [...e.target.files];
  e.target.value = "";
  openFiles(files);
});
$("model-file").addEventListener("change", (e) => {
  const file = e.target.files[0];
  e.target.value = "";
  if (file) useDetector(file, modelOptions());
});
/// The Detector panel's loading options, as `rovmap --imgsz --anchors` takes them ("": the model's own).
const modelOptions = () => ({ imgsz: $("model-imgsz").value.trim(), anchors: $("model-anchors").value.trim() });
$("model-bundled").addEventListener("click", () => useDetector(null, modelOptions()));
$("model-options").addEventListener("click", () => useDetectorOptions(modelOptions()));
document.addEventListener("dragover", (e) => e.preventDefault());
document.addEventListener("drop", (e) => {
  e.preventDefault();
  openFiles(e.dataTransfer.files);
});
window.addEventListener("beforeunload", () => flush());

// ---------------------------------------------------------------- start
// ?url=data/x.mcap (or ?recording=) opens a same-origin recording;
// &params=x.yaml runs robot_localization's EKF on it instead of the pipeline;
// &ns=/coug1 runs the filter node in that namespace (ROS's __ns), &node= picks it.
state.defaults = await call("defaults");
fillClassSelect();
const query = new URLSearchParams(location.search);
const url = query.get("url") ?? query.get("recording") ?? DEFAULT_RECORDING;
try {
  const resolved = new URL(url, location.href);
  if (resolved.origin !== location.origin) throw new Error(`${url} is not on this page's origin; the page makes no outside requests`);
  const node = query.has("ns") || query.has("node") ? { name: query.get("node") ?? undefined, namespace: query.get("ns") ?? undefined } : undefined;
  await open({ url: resolved.pathname + resolved.search, params: query.get("params") ?? undefined, node }, url.split("/").pop());
} catch (e) {
  setStatus("open a recording to start", true);
  showMessage(e.message);
}
