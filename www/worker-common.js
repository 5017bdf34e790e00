// What rovmap's two workers share (worker.js, the page's; bench-worker.js,
// the benchmark page's): the wasm module's start, the open recording (one
// WasmSession per worker), reading it by byte range (Blob.slice +
// FileReaderSync for local files, synchronous HTTP range requests for
// same-origin URLs: workers may block), its content id, the `open` op, and
// the message dispatcher.
//
// Messages: {id, op, args} in; {id, ok: true, result}, {id, ok: false, error}
// or, before either, {id, progress: {stage, done, total}} out. An op is
// `(id, ...args) => result` (or a promise of it); ArrayBuffers at
// `result.rgba` and `result.mask` are transferred, not copied.
import init, { WasmSession, bagFileOrder } from "./pkg/rovmap_wasm.js";

/// The wasm module, started once per worker (resolves to its exports).
export const ready = init();
/// The open recording (a WasmSession), or null. Only `open` replaces it.
export let session = null;

/// `(done, total)` callbacks of the wasm calls, as progress messages of call `id`.
export const progressOf = (id, stage) => (done, total) => postMessage({ id, progress: { stage, done, total } });

/// Reads bytes of a same-origin URL with a synchronous range request.
export function urlReader(url) {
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

export function blobReader(blob) {
  const reader = new FileReaderSync();
  return (offset, length) => new Uint8Array(reader.readAsArrayBuffer(blob.slice(offset, offset + length)));
}

/// Reads bytes of several files as one range, one file after the other (a
/// split bag's files); a read may cross from one file into the next.
export function partsReader(blobs) {
  const reader = new FileReaderSync();
  const starts = [];
  let total = 0;
  for (const b of blobs) { starts.push(total); total += b.size; }
  return (offset, length) => {
    const out = new Uint8Array(length);
    let done = 0;
    while (done < length) {
      const at = offset + done;
      let i = starts.length - 1;
      while (i > 0 && starts[i] > at) i--;
      const from = at - starts[i], n = Math.min(blobs[i].size - from, length - done);
      if (n <= 0) throw new Error(`byte ${at} is past the end of the ${total}-byte recording`);
      out.set(new Uint8Array(reader.readAsArrayBuffer(blobs[i].slice(from, from + n))), done);
      done += n;
    }
    return out;
  };
}

/// The recording's identity for autosave: SHA-256 of its size and its first
/// and last MiB (content, not name; cheap for a multi-GB file).
export async function contentId(size, read) {
  const edge = Math.min(size, 1 << 20);
  const head = read(0, edge), tail = read(size - edge, edge);
  const bytes = new Uint8Array(8 + head.length + tail.length);
  new DataView(bytes.buffer).setFloat64(0, size);
  bytes.set(head, 8);
  bytes.set(tail, 8 + head.length);
  const digest = new Uint8Array(await crypto.subtle.digest("SHA-256", bytes));
  return [...digest].map((b) => b.toString(16).padStart(2, "0")).join("");
}

// ---------------------------------------------------------------- the ops and the dispatcher
const ops = {};
const sessionless = new Set(); // ops that run with no recording open

/// Adds ops to this worker's table; `sessionless` names those that need no
/// open recording (every other fails with "no recording is open").
export function addOps(more, { sessionless: names = [] } = {}) {
  Object.assign(ops, more);
  for (const name of names) sessionless.add(name);
}

addOps({
  /// Opens {file} (a File or Blob), {files} (a `ros2 bag record` folder's
  /// files, any order: its MCAP files and metadata.yaml) or {url} (same
  /// origin): {info, contentId, how, openMs}.
  async open(id, { file, files, url }) {
    session?.free();
    session = null;
    let size, read, how, parts = null, metadata = null;
    if (files) {
      const meta = files.find((f) => f.name === "metadata.yaml");
      metadata = meta ? await meta.text() : null;
      const ordered = Array.from(bagFileOrder(files.map((f) => f.name), metadata ?? undefined), (i) => files[i]);
      parts = Float64Array.from(ordered, (f) => f.size);
      size = ordered.reduce((n, f) => n + f.size, 0);
      read = partsReader(ordered);
      how = `${ordered.length} files of a bag (${ordered.map((f) => f.name).join(", ")}), read by byte range`;
    } else if (file) {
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
    if (size < 8) throw new Error(`the file is ${size} bytes long: not a recording`);
    const started = performance.now();
    session = parts
      ? WasmSession.openParts(size, read, progressOf(id, "scanning"), parts, metadata ?? undefined)
      : WasmSession.open(size, read, progressOf(id, "scanning"));
    const openMs = performance.now() - started;
    return { info: session.info(), contentId: await contentId(size, read), how, openMs };
  },
}, { sessionless: ["open"] });

onmessage = async ({ data: { id, op, args } }) => {
  try {
    await ready;
    if (!ops[op]) throw new Error(`unknown operation ${op}`);
    if (!session && !sessionless.has(op)) {
      throw new Error("no recording is open");
    }
    const result = await ops[op](id, ...(args ?? []));
    const transfer = result && typeof result === "object" ? [result.rgba, result.mask].filter(Boolean) : [];
    postMessage({ id, ok: true, result }, transfer);
  } catch (e) {
    postMessage({ id, ok: false, error: String(e?.message ?? e) });
  }
};
