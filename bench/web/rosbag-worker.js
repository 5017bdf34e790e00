// Module worker that times Foxglove's ROS 1 bag reader (@foxglove/rosbag, with
// @foxglove/wasm-bz2 and @foxglove/wasm-lz4 for compressed chunks) for bench.html,
// against rovmap's wasm (bench-worker.js `benchBag`). Built by build.sh into
// OUT_DIR/peers/; bench.html creates it with
// `new Worker('peers/rosbag-worker.js', { type: 'module' })`.
//
// A worker of its own, apart from peers-worker.js, because this code evaluates
// strings as JavaScript: @foxglove/rosmsg's lexer (moo) calls `Function` when the
// module loads, and wasm-bz2's embind glue calls `new Function` in Bzip2.init().
// Under bench.html's CSP (no 'unsafe-eval') it cannot start; bench/run.mjs serves
// this one file with 'unsafe-eval' added to its script-src (a worker's CSP is its
// own response's), as Foxglove's app allows it. Every other script keeps the CSP.
//
// Protocol as peers-worker.js: in `{id, op, args}`, out `{id, ok: true, result}` or
// `{id, ok: false, error}`; ops run one at a time. Times: ms from performance.now().

import { Bag } from "@foxglove/rosbag";
import { BlobReader } from "@foxglove/rosbag/web";
import Bzip2 from "@foxglove/wasm-bz2";
import decompressLZ4 from "@foxglove/wasm-lz4";
import { median, now, serveOps, step, withTimeout } from "./worker-ops.js";

const LOAD_TIMEOUT_MS = 60_000;

// As Foxglove's BagIterableSource sets up a .bag: bz2 chunks by wasm-bz2 (`small: false`),
// lz4 chunks by wasm-lz4, each given the uncompressed size the chunk header declares.
// Only the decompressors the bag needs are loaded; loading is not part of any `ms`.
let bzip2 = null;
async function decompressors(compressions) {
  const out = {};
  if (compressions.includes("bz2")) {
    bzip2 ??= await withTimeout(step("loading wasm-bz2 (Bzip2.init)", Bzip2.init()), LOAD_TIMEOUT_MS, "loading wasm-bz2");
    out.bz2 = (buffer, size) => bzip2.decompress(buffer, size, { small: false });
  }
  if (compressions.includes("lz4")) {
    await withTimeout(step("loading wasm-lz4", decompressLZ4.isLoaded), LOAD_TIMEOUT_MS, "loading wasm-lz4");
    out.lz4 = (buffer, size) => decompressLZ4(buffer, size);
  }
  return out;
}

// The compressions the bag's chunks use, from each chunk record's header (not timed).
async function compressionsOf(file) {
  const bag = new Bag(new BlobReader(file), { parse: false });
  await step("Bag.open", bag.open());
  const names = new Set();
  for (const info of bag.chunkInfos) {
    const head = new Uint8Array(await file.slice(info.chunkPosition, info.chunkPosition + 4096).arrayBuffer());
    const headerLength = new DataView(head.buffer).getUint32(0, true);
    const header = new TextDecoder("latin1").decode(head.subarray(4, 4 + Math.min(headerLength, head.length - 4)));
    names.add(/compression=(none|bz2|lz4)/.exec(header)?.[1] ?? "unknown");
  }
  return [...names].sort();
}

// The full read, `runs` times after a warm-up: open the bag (`Bag.open`: its header,
// then the connections and chunk infos of the index) over a BlobReader (Blob.slice +
// arrayBuffer per read, Foxglove's reader for a local file), then every message of
// every connection in log-time order by `bag.messageIterator()` (Foxglove's path; each
// chunk read with its index data, decompressed, and each message's bytes sliced out)
// with `parse: false`, so each message's raw bytes, as rovmap's readAll gives them.
async function rosbagReadAll(file, runs = 5) {
  if (!(file instanceof Blob)) throw new Error(`rosbagReadAll: expected a File or Blob, got ${typeof file}`);
  const compression = await compressionsOf(file);
  const decompress = await decompressors(compression);
  const once = async () => {
    const t0 = now();
    const bag = new Bag(new BlobReader(file), { parse: false, decompress });
    await step("Bag.open", bag.open());
    const opened = now();
    let messages = 0;
    let bytes = 0;
    for await (const event of bag.messageIterator()) {
      messages += 1;
      bytes += event.data.byteLength;
    }
    return { ms: now() - t0, open_ms: opened - t0, messages, bytes };
  };
  const first = await step("messageIterator", once());
  const ms = [];
  const openMs = [];
  for (let r = 0; r < runs; r++) {
    const run = await step("messageIterator", once());
    if (run.messages !== first.messages || run.bytes !== first.bytes) throw new Error("two reads of the bag disagree");
    ms.push(run.ms);
    openMs.push(run.open_ms);
  }
  return {
    median_ms: median(ms),
    min_ms: Math.min(...ms),
    open_median_ms: median(openMs),
    runs,
    messages: first.messages,
    bytes: first.bytes,
    compression,
  };
}

serveOps({ rosbagReadAll }, "rosbag-worker");
