// The page's state: one plain object every module reads and writes (no
// framework, no setters: the module that changes a field redraws what depends
// on it, as the entry point app.js wires it). Every field is declared here,
// with its initial value; no module adds fields of its own.
//
// Owned by: the recording -> recording.js; the set-up -> recording.js and
// setup.js; the clock -> timeline.js; labels -> labels.js; frames on screen
// -> frames.js; the report -> report.js; the map's floor -> recording.js;
// the pose residuals -> plots.js.

export const state = {
  // ---- the recording (recording.js)
  name: null, // the recording's file name: the status line, export file names
  source: null, // what the workers opened, {file} or {url, params}; a detection helper opens the same
  info: null, // the worker's `open` answer `info` (start, end, channels, access, warnings…); null: nothing open
  contentId: null, // SHA-256 of its size and first and last MiB: the autosave key (autosave.js)
  opened: 0, // recordings opened so far: a replay of an earlier one is superseded once this moves on
  busy: 0, // profile applications (set-up + replay) in flight

  // ---- the set-up (recording.js, setup.js)
  setup: null, // the worker's `setProfile` answer: roles, cameras, segmentation, warnings
  profile: "", // the profile TOML in use (autosaved)
  defaults: "", // the lab-default profile TOML (the worker's `defaults`)
  hsv: null, // the overhead sliders' HSV bounds [h lo, h hi, s lo, s hi, v lo, v hi]; applied to the pipeline only on "apply"
  opening: null, // the segmentation's opening radius (px), from the profile

  // ---- the detector (recording.js)
  classNames: ["plastic", "glass", "carton", "metal"], // the detector's classes (the label class choices)
  detectorModel: null, // the ONNX model's bytes, fetched once (ArrayBuffer)
  detectorLoaded: false, // the pipeline worker holds a working detector (the split replay needs one)
  detectorName: null, // the model file's name; null: the bundled model (fetched on first use)
  detectorOptions: { imgsz: "", anchors: "" }, // how to load it (the Detector panel's fields, as rovmap --imgsz --anchors): "" = the model's own
  detectorInfo: null, // what the loaded model is (the worker's detectorInfo), for the Detector panel

  // ---- results (recording.js, report.js)
  timeline: null, // the worker's `process` answer (trajectory rows [t, x, y, z, yaw, vxx, vxy, vyy, 2σ major, minor, angle], fixes, frames, maps…), or the EKF-only one
  report: null, // the worker's `report` answer: fused and nearest-rule maps, evaluations, pose RMSE, ground truth
  checkpointRmse: null, // the worker's `checkpoints` answer for the ROV check points, or null (none)
  footprint: [], // the floor the overhead camera sees: up to 4 [x, y] corners (drawn on the map)
  residuals: null, // the replay's pose residuals (the worker's poseResiduals), {timeline, filtered, smoothed} | {timeline, error}: fetched by plots.js for state.timeline

  // ---- the clock (timeline.js)
  t: 0, // the instant shown, seconds of log time
  playing: false, // the replay clock runs
  speed: 1, // its speed, a multiple of real time

  // ---- labels (labels.js)
  labels: [], // litter {id, class, x, y} and ROV check points {id, kind: "rov", t, x, y}, metres (autosaved)
  labelPixels: [], // each label's overhead pixel [u, v] ([] when not in view), in the order of `labels`
  undo: [], // undo stack: JSON of [labels, nextLabel]
  redo: [], // redo stack, same
  selected: null, // the selected label's id
  nextLabel: 1, // the number of the next label's id (autosaved)

  // ---- what the panels draw (layers.js; remembered in this browser)
  layers: { mask: true, region: true, boxes: true, tracks: true, labels: true, truth: true, ellipse: true, trajectories: true, errors: true, allTime: false },

  // ---- frames on screen (frames.js): {canvas, mask, segmentation, width, height, logTime, stamp, requested, ms}
  overhead: null, // the overhead frame (mask and segmentation with it)
  rov: null, // the ROV frame
};
