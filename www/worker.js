// rovmap's worker, the page's (www/js/workers.js starts it as the pipeline,
// view and detect workers): owns the wasm session, so the page never blocks.
// The product ops, every wasm call the page makes; the recording, `open`,
// the byte-range readers and the message dispatcher are in worker-common.js.
// Messages: {id, op, args} in; {id, ok, result | error} or {id, progress} out.
// The benchmark ops are in bench-worker.js, which adds them to these.
import { addOps, progressOf, ready, session } from "./worker-common.js";
import { checkFile, defaultProfileToml, importIntoProfile, importRobotLocalizationFiles, parseLabels, profileWith, writeLabels } from "./pkg/rovmap_wasm.js";

addOps({
  defaults: () => defaultProfileToml(),
  // This worker's wasm linear memory, bytes (it only grows).
  memory: async () => (await ready).memory.buffer.byteLength,
  setProfile: (id, toml) => session.setProfile(toml),
  editProfile: (id, edits) => session.editProfile(edits),
  setDetector: (id, model, names, options) => session.setDetector(new Uint8Array(model), names ?? undefined, options?.imgsz || undefined, options?.anchors || undefined),
  detectorInfo: () => session.detectorInfo(),
  process(id) {
    const started = performance.now();
    const timeline = session.process(progressOf(id, "replaying"));
    timeline.processMs = performance.now() - started;
    return timeline;
  },
  // The frame stages split across workers (www/replay-split.js): what the
  // next replay still has to do, this worker's stretch of it (an object
  // another worker's session takes), and another's stretch taken.
  pendingFrameWork: () => session.pendingFrameWork(),
  frameShare: (id, share, of, work) => session.frameShare(share, of, work, progressOf(id, "segmenting and detecting")),
  addFrames: (id, shared, whole) => session.addFrames(shared, whole ?? undefined),
  // A replay's overhead segmentations, kept by the page for a later open.
  segmentations: () => session.segmentations(),
  addSegmentations: (id, shared) => session.addSegmentations(shared),
  report: (id, truth) => session.report(truth ?? undefined),
  recordedTruth: () => session.recordedTruth(),
  frame(id, topic, time, segmentation) {
    const started = performance.now();
    const frame = session.frame(topic, time);
    const out = { width: frame.width, height: frame.height, logTime: frame.logTime, stamp: frame.stamp, rgba: frame.rgba().buffer };
    if (segmentation) {
      // The profile's [segmentation] with the sliders' settings on top, as the replay segments.
      const { segmentation: found, patch, settings, mask } = frame.segment(segmentation, true);
      out.mask = mask.buffer;
      out.segmentation = { ...found, patch, settings };
    }
    frame.free();
    out.ms = performance.now() - started;
    return out;
  },
  floorFromPixel: (id, u, v, w, h, z) => Array.from(session.floorFromOverheadPixel(u, v, w, h, z ?? undefined)),
  pixelsFromFloor: (id, points, w, h) => points.map(([x, y, z]) => Array.from(session.overheadPixelFromFloor(x, y, w, h, z ?? undefined))),
  checkpoints: (id, points) => session.checkpointRmse(points),
  trajectoryTum: (id, smoothed) => session.trajectoryTum(!!smoothed),
  poseResiduals: (id, smoothed) => session.poseResiduals(!!smoothed),
  mapCsv: () => session.mapCsv(),
  mapJson: () => session.mapJson(),
  resultsMcap: (id, truth, withSource) => session.resultsMcap(truth ?? undefined, !!withSource),
  foxgloveLayout: () => session.foxgloveLayout(),
  ekfTimeline: (id, parameters, node) => session.runEkf(parameters, node),
  importProfile: (id, toml, kind, text) => importIntoProfile(toml, kind, text),
  importRobotLocalizationFiles: (id, toml, files) => importRobotLocalizationFiles(toml, files),
  profileWith: (id, toml, path, value) => profileWith(toml, path, value),
  // The labels file, read and written by rovmap-core.
  parseLabels: (id, text) => parseLabels(text),
  writeLabels: (id, labels, format) => writeLabels(labels, format),
  // What rovmap does with a file (rovmap check's report).
  checkFile: (id, text, profile) => checkFile(text ?? undefined, profile ?? undefined),
}, { sessionless: ["defaults", "memory", "importProfile", "importRobotLocalizationFiles", "profileWith", "parseLabels", "writeLabels", "checkFile"] });
