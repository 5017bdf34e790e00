// The replay with detection, its costliest stage, split across two workers:
// a helper worker (opened on the same recording, same profile, same
// detector) detects every other ROV frame while the pipeline worker detects
// the rest; the pipeline worker then replays, reusing both shares (the
// detections are exactly the replay's own: tests/litter_pipeline.rs). Used by
// the page (js/recording.js) and the benchmark page (bench.js).
//
// `pipeline(op, ...args)` and `helper(op, ...args)` call a worker.js (or
// bench-worker.js) each; `onProgress({stage, done, total})` follows the
// pipeline worker;
// `stillCurrent()` is false once the pipeline worker holds another recording
// (then nothing more is done, and it returns null); `keep([mine, theirs])`,
// if given, gets both shares (for a later replay to reuse). Returns the
// timeline `process` returns, with `detectMs` (the split detection) added.
/// Opens `source` ({file} or {url}) in the worker `call` talks to, with this
/// profile (TOML) and detector (ONNX bytes, copied): a helper like the
/// pipeline worker.
export async function prepareLike(call, source, profileToml, model) {
  await call("open", source);
  await call("setProfile", profileToml);
  await call("setDetector", model.slice(0), null);
}

export async function replaySplit(pipeline, helper, onProgress, stillCurrent = () => true, keep = null) {
  const started = performance.now();
  const [mine, theirs] = await Promise.all([pipeline("detectShare", 0, 2), helper("detectShare", 1, 2)]);
  if (!stillCurrent()) return null; // superseded: nothing to replay
  await pipeline("addDetections", mine);
  await pipeline("addDetections", theirs);
  keep?.([mine, theirs]);
  const detectMs = performance.now() - started;
  onProgress?.({ stage: "replaying", done: 0, total: 1 });
  const timeline = await pipeline("process");
  timeline.detectMs = detectMs;
  timeline.processMs += detectMs;
  return timeline;
}
