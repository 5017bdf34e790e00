// rovmap's worker: owns the wasm session, so the page never blocks. The
// recording is read by byte range: Blob.slice + FileReaderSync for local files,
// synchronous HTTP range requests for same-origin URLs (workers may block).
// Messages: {id, op, args} in; {id, ok, result | error} or {id, progress} out.
import { harnessInput } from "./harness-input.js";
import init, { WasmSession, WasmDetector, decodeImage, defaultProfileToml, importIntoProfile, profileWith } from "./pkg/rovmap_wasm.js";

const ready = init();
let session = null;
let detector = null; // a WasmDetector for single-image detection (benchmarks)

/// Reads bytes of a same-origin URL with a synchronous range request.
function urlReader(url) {
  return (offset, length) => {
    const xhr = new XMLHttpRequest();
    xhr.open("GET", url, false);
    xhr.responseType = "arraybuffer";
    xhr.setRequestHeader("Range", `bytes=${offset}-${offset + length - 1}`);
    xhr.send();
    if (xhr.status !== 206) throw new Error(`${url}: range request answered ${xhr.status}`);
    return new Uint8Array(xhr.response);
  };
}

function blobReader(blob) {
  const reader = new FileReaderSync();
  return (offset, length) => new Uint8Array(reader.readAsArrayBuffer(blob.slice(offset, offset + length)));
}

/// The recording's identity for autosave: SHA-256 of its size and its first
/// and last MiB (content, not name; cheap for a multi-GB file).
async function contentId(size, read) {
  const edge = Math.min(size, 1 << 20);
  const head = read(0, edge), tail = read(size - edge, edge);
  const bytes = new Uint8Array(8 + head.length + tail.length);
  new DataView(bytes.buffer).setFloat64(0, size);
  bytes.set(head, 8);
  bytes.set(tail, 8 + head.length);
  const digest = new Uint8Array(await crypto.subtle.digest("SHA-256", bytes));
  return [...digest].map((b) => b.toString(16).padStart(2, "0")).join("");
}

const ops = {
  defaults: () => defaultProfileToml(),
  // This worker's wasm linear memory, bytes (it only grows).
  memory: async () => (await ready).memory.buffer.byteLength,
  async open(id, { file, url }) {
    session?.free();
    session = null;
    let size, read, how;
    if (file) {
      size = file.size;
      read = blobReader(file);
      how = "read by byte range from the local file";
    } else {
      const head = await fetch(url, { method: "HEAD" });
      if (!head.ok) throw new Error(`${url}: HTTP ${head.status}`);
      size = Number(head.headers.get("Content-Length"));
      if (head.headers.get("Accept-Ranges") === "bytes" && size > 0) {
        read = urlReader(url);
        how = "read by HTTP range requests";
      } else {
        const blob = await (await fetch(url)).blob(); // the server cannot serve ranges
        size = blob.size;
        read = blobReader(blob);
        how = "downloaded whole (the server does not serve byte ranges)";
      }
    }
    if (size < 8) throw new Error(`the file is ${size} bytes long: not an MCAP recording`);
    const started = performance.now();
    session = WasmSession.open(size, read, (done, total) => postMessage({ id, progress: { stage: "scanning", done, total } }));
    const openMs = performance.now() - started;
    return { info: JSON.parse(session.infoJson()), contentId: await contentId(size, read), how, openMs };
  },
  setProfile: (id, toml) => JSON.parse(session.setProfile(toml)),
  setDetector: (id, model, names) => JSON.parse(session.setDetector(new Uint8Array(model), names ?? undefined)),
  process(id) {
    const started = performance.now();
    const timeline = JSON.parse(session.process((done, total) => postMessage({ id, progress: { stage: "replaying", done, total } })));
    timeline.processMs = performance.now() - started;
    return timeline;
  },
  // Detection split across workers (www/replay-split.js): this worker's
  // share of the ROV frames, as JSON another worker's session takes.
  detectShare: (id, share, of) => session.detectShareJson(share, of, (done, total) => postMessage({ id, progress: { stage: "detecting", done, total } })),
  addDetections: (id, json) => session.addDetectionsJson(json),
  detectionsReusable: () => session.detectionsReusable(),
  report: (id, truth) => JSON.parse(session.reportJson(truth ?? undefined)),
  recordedTruth: () => JSON.parse(session.recordedTruthJson() ?? "null"),
  frame(id, topic, time, segmentation) {
    const started = performance.now();
    const frame = session.frame(topic, time);
    const out = { width: frame.width, height: frame.height, logTime: frame.logTime, stamp: frame.stamp, rgba: frame.rgba().buffer };
    if (segmentation) {
      const bounds = new Uint8Array(segmentation.bounds);
      out.mask = frame.maskRgba(bounds, segmentation.opening).buffer;
      out.segmentation = JSON.parse(frame.segmentJson(bounds, segmentation.opening));
    }
    frame.free();
    out.ms = performance.now() - started;
    return out;
  },
  floorFromPixel: (id, u, v, w, h, z) => Array.from(session.floorFromOverheadPixel(u, v, w, h, z ?? undefined)),
  pixelsFromFloor: (id, points, w, h) => points.map(([x, y, z]) => Array.from(session.overheadPixelFromFloor(x, y, w, h, z ?? undefined))),
  checkpoints: (id, points) => JSON.parse(session.checkpointRmseJson(JSON.stringify(points))),
  trajectoryTum: () => session.trajectoryTum(),
  mapCsv: () => session.mapCsv(),
  ekfTum: (id, yaml) => session.runEkfTum(yaml),
  importProfile: (id, toml, kind, text) => importIntoProfile(toml, kind, text),
  profileWith: (id, toml, path, value) => profileWith(toml, path, JSON.stringify(value)),
  // The benchmark page: the same calls `rovmap bench` times natively, on
  // frames at the same instants (seconds of log time).
  bench(id, overhead, rov, times, bounds, opening) {
    const read = [], segment = [], detect = [];
    for (const t of times) {
      let started = performance.now();
      const frame = session.frame(overhead, t);
      read.push(performance.now() - started);
      started = performance.now();
      frame.segmentJson(new Uint8Array(bounds), opening);
      segment.push(performance.now() - started);
      frame.free();
      if (rov) {
        const rovFrame = session.frame(rov, t);
        started = performance.now();
        session.detectFrame(rovFrame);
        detect.push(performance.now() - started);
        rovFrame.free();
      }
      postMessage({ id, progress: { stage: "timing frames", done: read.length, total: times.length } });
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
    const net = new WasmDetector(new Uint8Array(model), undefined);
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
    const info = JSON.parse(session.infoJson());
    const frame = session.frame(topic, (info.start + info.end) / 2);
    const segment = [];
    for (let r = 0; r < runs; r++) {
      const started = performance.now();
      frame.segmentJson(new Uint8Array(bounds), opening);
      segment.push(performance.now() - started);
    }
    const size = [frame.width, frame.height];
    frame.free();
    const started = performance.now();
    const read = JSON.parse(session.readAllJson());
    return { frame: size, segment, read_all_ms: performance.now() - started, ...read };
  },
  // Benchmarks: one encoded image through the detector, timed.
  loadBenchDetector(id, model) {
    detector?.free();
    detector = new WasmDetector(new Uint8Array(model), undefined);
    return JSON.parse(detector.classNamesJson());
  },
  detectEncoded(id, bytes, confidence, iou) {
    const started = performance.now();
    const result = JSON.parse(detector.detectEncodedJson(new Uint8Array(bytes), confidence, iou));
    result.ms = performance.now() - started;
    return result;
  },
};

onmessage = async ({ data: { id, op, args } }) => {
  try {
    await ready;
    if (!ops[op]) throw new Error(`unknown operation ${op}`);
    if (!session && !["open", "defaults", "memory", "importProfile", "profileWith", "loadBenchDetector", "detectEncoded", "benchDecode", "benchForward"].includes(op)) {
      throw new Error("no recording is open");
    }
    const result = await ops[op](id, ...(args ?? []));
    const transfer = result && typeof result === "object" ? [result.rgba, result.mask].filter(Boolean) : [];
    postMessage({ id, ok: true, result }, transfer);
  } catch (e) {
    postMessage({ id, ok: false, error: String(e?.message ?? e) });
  }
};
