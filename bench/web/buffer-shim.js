// @foxglove/wasm-zstd's decompress() calls Node's global `Buffer` (allocUnsafe, from,
// copy). Foxglove's own web build supplies it with webpack's ProvidePlugin and the
// `buffer` package; build.sh does the same with esbuild's --inject, so the decompressor
// runs unmodified, with the same copies Foxglove pays for.
export { Buffer } from "buffer";
