// The replay's frame stages (overhead decode and segmentation, ROV decode and
// detection: most of its time) split across workers: each helper worker
// (opened on the same recording, same profile, same detector) takes one
// stretch of the recording and the pipeline worker the first; the pipeline
// worker then replays, taking every share, its filter sequential (the shares
// are exactly the replay's own frames: tests/litter_pipeline.rs, and the
// page's report with one worker equals the split one's: detection.mjs). Used
// by the page (js/recording.js) and the benchmark page (bench.js).

/// How many workers share a replay's frame stages on this machine: one per
/// logical core, at most `cap` (each holds its own wasm memory and model).
export function frameWorkers(cap = 4) {
  return Math.max(1, Math.min(cap, navigator.hardwareConcurrency ?? 1));
}

/// Opens `source` ({file} or {url}) in the worker `call` talks to, with this
/// profile (TOML) and detector (ONNX bytes, copied; none: no litter stage;
/// `options` its {imgsz, anchors}): a helper like the pipeline worker.
export async function prepareLike(call, source, profileToml, model, options = null) {
  await call("open", source);
  await call("setProfile", profileToml);
  if (model) await call("setDetector", model.slice(0), null, options);
}

/// `pipeline(op, ...args)` and each of `helpers` call a worker.js (or
/// bench-worker.js); `onProgress({stage, done, total})` follows the pipeline
/// worker; `stillCurrent()` is false once the pipeline worker holds another
/// recording (then nothing more is done, and it returns null); `keep(shares)`,
/// if given, gets every share (`{segmentations, detections}`, for a later
/// replay to reuse). Returns the timeline `process` returns, the shares'
/// frames counted in its `work`, with `frameMs` (the split frame stages)
/// added to its `processMs`.
export async function replaySplit(pipeline, helpers, onProgress, stillCurrent = () => true, keep = null) {
  const started = performance.now();
  const of = helpers.length + 1;
  // The stages the replaying worker lacks, for every share.
  const work = await pipeline("pendingFrameWork");
  const shares = await Promise.all([pipeline("frameShare", 0, of, work), ...helpers.map((helper, i) => helper("frameShare", i + 1, of, work))]);
  if (!stillCurrent()) return null; // superseded: nothing to replay
  for (const share of shares) await pipeline("addFrames", share);
  keep?.(shares);
  const frameMs = performance.now() - started;
  onProgress?.({ stage: "replaying", done: 0, total: 1 });
  const timeline = await pipeline("process");
  // The shares' frames were worked in this replay too, in other workers.
  for (const { segmentations, detections } of shares) {
    timeline.work.overhead_frames_segmented += segmentations?.frames.length ?? 0;
    timeline.work.rov_frames_detected += detections?.frames.length ?? 0;
  }
  timeline.frameMs = frameMs;
  timeline.processMs += frameMs;
  return timeline;
}
