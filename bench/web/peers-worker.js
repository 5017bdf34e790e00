// Module worker that times the browser peers rovmap is compared against: Foxglove's
// MCAP reader (@mcap/core + @foxglove/wasm-zstd), onnxruntime-web
// (wasm execution provider, one thread) and the browser's own JPEG decoder.
// Built by build.sh into OUT_DIR/peers/; bench.html creates it with
// `new Worker('peers/peers-worker.js', { type: 'module' })`.
//
// Protocol: in `{id, op, args}`, out `{id, ok: true, result}` or
// `{id, ok: false, error}`. Ops run one at a time, in arrival order, so timings never
// overlap. All times are milliseconds from performance.now().

import { McapIndexedReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";
import * as ort from "onnxruntime-web/wasm"; // wasm EP only: no WebGPU/WebGL code
import { median, now, serveOps, step, withTimeout } from "./worker-ops.js";

// ---- onnxruntime-web setup ---------------------------------------------------------
// One thread: the page is not cross-origin isolated, so no SharedArrayBuffer anyway.
ort.env.wasm.numThreads = 1;
ort.env.wasm.simd = true;
ort.env.wasm.proxy = false; // we are already off the main thread
// The runtime's JS glue is inside this bundle; only its .wasm is fetched, from next
// to this file. An object (not a prefix string) so ort does not also try to import
// ort-wasm-simd-threaded.mjs from that directory.
ort.env.wasm.wasmPaths = { wasm: new URL("./ort-wasm-simd-threaded.wasm", import.meta.url).href };
ort.env.wasm.initTimeout = 60_000; // a failed runtime load rejects instead of hanging

const LOAD_TIMEOUT_MS = 60_000;
let session = null; // the InferenceSession from the last ortLoad
let ortReady = false; // true once a session was created (wasm runtime initialised)

// ---- helpers -----------------------------------------------------------------------
function needBlob(op, file) {
  if (!(file instanceof Blob)) throw new Error(`${op}: expected a File or Blob, got ${typeof file}`);
}

// ---- MCAP ----------------------------------------------------------------------------
// zstd chunks are decompressed by @foxglove/wasm-zstd, with the same handler as
// @mcap/support's loadDecompressHandlers (which Foxglove uses). That function itself
// is not used: it also loads wasm-bz2, whose embind glue calls `new Function` at
// start-up and so fails under the page's CSP (no 'unsafe-eval') once the CSP reaches
// the worker. Other compressions fail with @mcap/core's "Unsupported compression".
// The wasm is compiled once, at worker start; that is not part of any op's `ms`.
const handlers = async () => {
  await withTimeout(step("loading wasm-zstd", zstd.isLoaded), LOAD_TIMEOUT_MS, "loading wasm-zstd");
  return { zstd: (buffer, size) => new Uint8Array(zstd.decompress(buffer, Number(size))) };
};

// Random access to a File by byte range, as Foxglove's BlobReadable does.
const blobReadable = (file) => ({
  size: async () => BigInt(file.size),
  read: async (offset, length) =>
    new Uint8Array(await file.slice(Number(offset), Number(offset + length)).arrayBuffer()),
});

async function openReader(file) {
  const decompressHandlers = await handlers();
  const t0 = now();
  const reader = await step(
    "McapIndexedReader.Initialize",
    McapIndexedReader.Initialize({ readable: blobReadable(file), decompressHandlers }),
  );
  return { reader, t0 };
}

async function mcapOpen(file) {
  needBlob("mcapOpen", file);
  const { reader, t0 } = await openReader(file);
  const ms = now() - t0;
  const count = reader.statistics?.messageCount;
  return {
    ms,
    channels: reader.channelsById.size,
    chunk_indexes: reader.chunkIndexes.length,
    message_count: count === undefined ? null : Number(count), // null: no Statistics record
  };
}

// Every message of every topic in log-time order. `validateCrcs` defaults to false,
// as in Foxglove's McapIndexedIterableSource; pass `{validateCrcs: true}` for the
// library default (CRC-32 of every decompressed chunk in JS).
async function mcapReadAll(file, { validateCrcs = false } = {}) {
  needBlob("mcapReadAll", file);
  const { reader, t0 } = await openReader(file);
  let messages = 0;
  let bytes = 0; // payload bytes (message.data), not file bytes
  await step(
    "readMessages",
    (async () => {
      for await (const message of reader.readMessages({ validateCrcs })) {
        messages += 1;
        bytes += message.data.byteLength;
      }
    })(),
  );
  return { ms: now() - t0, messages, bytes, validate_crcs: validateCrcs };
}

// ---- onnxruntime-web -----------------------------------------------------------------
// `ms` is InferenceSession.create on the model bytes. The first call also fetches and
// compiles ort's wasm runtime (~15 MB); `cold` says whether this call did.
async function ortLoad(modelBytes) {
  if (!(modelBytes instanceof ArrayBuffer)) throw new Error("ortLoad: expected an ArrayBuffer of the .onnx file");
  if (session) {
    await session.release().catch(() => {});
    session = null;
  }
  const cold = !ortReady;
  const t0 = now();
  session = await withTimeout(
    step(
      "InferenceSession.create",
      ort.InferenceSession.create(new Uint8Array(modelBytes), {
        executionProviders: ["wasm"],
        graphOptimizationLevel: "all",
      }),
    ),
    LOAD_TIMEOUT_MS,
    "InferenceSession.create",
  );
  const ms = now() - t0;
  ortReady = true;
  return { ms, cold, inputs: [...session.inputNames], outputs: [...session.outputNames] };
}

// One untimed warm-up run, then `runs` timed session.run calls on the same input.
async function ortRun(input, shape, runs = 20) {
  if (!session) throw new Error("ortRun: no model loaded (call ortLoad first)");
  if (!(input instanceof Float32Array)) throw new Error("ortRun: input must be a Float32Array");
  if (!(runs >= 1)) throw new Error("ortRun: runs must be at least 1");
  const feeds = { [session.inputNames[0]]: new ort.Tensor("float32", input, shape) };
  const run = () => step("session.run", session.run(feeds));
  let out = (await run())[session.outputNames[0]];
  const times = [];
  for (let i = 0; i < runs; i++) {
    const t0 = now();
    const results = await run();
    times.push(now() - t0);
    out = results[session.outputNames[0]];
  }
  return {
    median_ms: median(times),
    min_ms: Math.min(...times),
    runs,
    output_dims: [...out.dims],
    output_sample: Array.from(out.data.subarray(0, 16)),
  };
}

// ---- JPEG decode -----------------------------------------------------------------------
// decode: Blob -> ImageBitmap (the browser's decoder, the bitmap stays in the browser).
// decode_pixels: the same plus drawImage onto an OffscreenCanvas and getImageData, i.e.
// until the RGBA pixels are in JS memory, which is what an inference input needs.
// Each includes wrapping the bytes in a Blob, as a viewer does with a message's data.
// Frames should share one size; width/height are those of the last frame.
async function bitmapDecode(jpegs, runs = 5) {
  if (!Array.isArray(jpegs) || jpegs.length === 0) throw new Error("bitmapDecode: expected a non-empty ArrayBuffer[]");
  if (!(runs >= 1)) throw new Error("bitmapDecode: runs must be at least 1");
  const decode = (bytes, i) =>
    step(`createImageBitmap (frame ${i})`, createImageBitmap(new Blob([bytes], { type: "image/jpeg" })));
  const decodeTimes = [];
  const pixelTimes = [];
  let canvas = null;
  let ctx = null;
  let width = 0;
  let height = 0;
  for (let r = 0; r < runs; r++) {
    for (const [i, bytes] of jpegs.entries()) {
      let t0 = now();
      const bitmap = await decode(bytes, i);
      decodeTimes.push(now() - t0);
      ({ width, height } = bitmap);
      bitmap.close();

      t0 = now();
      const bmp = await decode(bytes, i);
      if (!canvas || canvas.width !== bmp.width || canvas.height !== bmp.height) {
        canvas = new OffscreenCanvas(bmp.width, bmp.height);
        // CPU-backed canvas: getImageData is the point, so no GPU readback.
        ctx = canvas.getContext("2d", { willReadFrequently: true });
        if (!ctx) throw new Error("bitmapDecode: OffscreenCanvas 2d context unavailable");
      }
      ctx.drawImage(bmp, 0, 0);
      const pixels = ctx.getImageData(0, 0, bmp.width, bmp.height).data;
      pixelTimes.push(now() - t0);
      bmp.close();
      if (pixels.length !== width * height * 4) throw new Error("bitmapDecode: getImageData returned a short buffer");
    }
  }
  return { decode_median_ms: median(decodeTimes), decode_pixels_median_ms: median(pixelTimes), width, height };
}

// ---- dispatch ------------------------------------------------------------------------
serveOps({ mcapOpen, mcapReadAll, ortLoad, ortRun, bitmapDecode }, "peers-worker");
