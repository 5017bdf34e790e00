// The benchmark page's worker (bench.js; bench.html, driven by bench/run.mjs):
// the page's worker ops (worker.js: open, setProfile, setDetector, process,
// the split detection…) and the benchmark ops below, which time the same
// calls `rovmap-bench stages` times natively. Not used by the page (index.html).
// Messages and dispatcher as in worker-common.js.
import { addOps, blobReader, progressOf, session } from "./worker-common.js";
import "./worker.js"; // the product ops
import { harnessInput } from "./harness-input.js";
import { WasmDetector, WasmSession, decodeImage } from "./pkg/rovmap_wasm.js";

/// The six slider numbers [h lo, h hi, s lo, s hi, v lo, v hi] and an opening radius as the
/// segmentation settings a frame's `segment` lays over the profile's.
const hsvSettings = (b, opening) => ({ hue: [b[0], b[1]], saturation: [b[2], b[3]], value: [b[4], b[5]], opening_radius_px: opening });

let detector = null; // a WasmDetector for single-image detection (benchmarks)

addOps({
  // Where the last replay's time went, stage by stage (rovmap-stage-profile,
  // as `rovmap-bench stages` prints it natively), seconds.
  replayStages: () => session.replayStages(),
  // The benchmark page: the same calls `rovmap-bench stages` times natively, on
  // frames at the same instants (seconds of log time).
  bench(id, overhead, rov, times, bounds, opening) {
    const read = [], segment = [], detect = [];
    const progress = progressOf(id, "timing frames");
    for (const t of times) {
      let started = performance.now();
      const frame = session.frame(overhead, t);
      read.push(performance.now() - started);
      started = performance.now();
      frame.segment(hsvSettings(bounds, opening), false);
      segment.push(performance.now() - started);
      frame.free();
      if (rov) {
        const rovFrame = session.frame(rov, t);
        started = performance.now();
        session.detectFrame(rovFrame);
        detect.push(performance.now() - started);
        rovFrame.free();
      }
      progress(read.length, times.length);
    }
    return { read, segment, detect };
  },
  // The harness (bench/run.mjs): the recording's own JPEG bytes at these
  // instants, undecoded, for timing decoders on them.
  compressedImages(id, topic, times) {
    return times.map((t) => session.compressedImage(topic, t).buffer);
  },
  // rovmap's decoder on those bytes, ms per image.
  benchDecode(id, jpegs, runs) {
    const ms = [];
    for (let r = 0; r < runs; r++) {
      for (const bytes of jpegs) {
        const started = performance.now();
        decodeImage(new Uint8Array(bytes)).free();
        ms.push(performance.now() - started);
      }
    }
    return ms;
  },
  // tract's forward pass alone on the harness's fixed input, ms per call.
  benchForward(id, model, runs) {
    const net = new WasmDetector(new Uint8Array(model), undefined, undefined, undefined);
    try {
      const [w, h] = net.inputSize();
      const input = harnessInput(3 * w * h);
      const head = Array.from(net.runRaw(input).slice(0, 8)); // and the warm-up
      const ms = [];
      for (let r = 0; r < runs; r++) {
        const started = performance.now();
        net.runRaw(input);
        ms.push(performance.now() - started);
      }
      return { input: [w, h], ms, output_head: head };
    } finally {
      net.free();
    }
  },
  // Segmentation of the session's middle overhead frame (1920x1080 in the
  // large recording), then a full read of every message.
  benchLarge(id, topic, bounds, opening, runs) {
    const info = session.info();
    const frame = session.frame(topic, (info.start + info.end) / 2);
    const segment = [];
    for (let r = 0; r < runs; r++) {
      const started = performance.now();
      frame.segment(hsvSettings(bounds, opening), false);
      segment.push(performance.now() - started);
    }
    const size = [frame.width, frame.height];
    frame.free();
    const started = performance.now();
    const read = session.readAll();
    return { frame: size, segment, read_all_ms: performance.now() - started, ...read };
  },
  // The full read of a ROS 1 bag, as `rovmap-bench bag-read` times it natively and
  // the peers worker times @foxglove/rosbag: open (bag header and index, by
  // byte range from the File, as the page opens one) and every message in
  // log-time order (readAll: chunks read and inflated, each message's bytes
  // copied out, nothing deserialised), `runs` times after a warm-up. Its own
  // session each time; the worker's open recording is left alone.
  benchBag(id, file, runs) {
    const once = () => {
      const started = performance.now();
      const bag = WasmSession.open(file.size, blobReader(file), () => {});
      const opened = performance.now();
      try {
        const read = bag.readAll();
        return { ms: performance.now() - started, open_ms: opened - started, ...read };
      } finally {
        bag.free();
      }
    };
    const first = once();
    const ms = [], openMs = [];
    for (let r = 0; r < runs; r++) {
      const run = once();
      if (run.messages !== first.messages || run.payload_bytes !== first.payload_bytes) throw new Error("benchBag: two reads disagree");
      ms.push(run.ms);
      openMs.push(run.open_ms);
    }
    return { ms, open_ms: openMs, messages: first.messages, payload_bytes: first.payload_bytes };
  },
  // Benchmarks: one encoded image through the detector, timed.
  loadBenchDetector(id, model) {
    detector?.free();
    detector = new WasmDetector(new Uint8Array(model), undefined, undefined, undefined);
    return detector.classNames();
  },
  detectEncoded(id, bytes, confidence, iou) {
    const started = performance.now();
    const result = detector.detectEncoded(new Uint8Array(bytes), confidence, iou);
    result.ms = performance.now() - started;
    return result;
  },
}, { sessionless: ["loadBenchDetector", "detectEncoded", "benchDecode", "benchForward", "benchBag"] });
