#!/usr/bin/env bash
# Builds the browser-peer workers for bench.html into OUT_DIR/peers/:
#   peers-worker.js                 the esbuild bundle (ESM, browser, minified)
#   rosbag-worker.js                @foxglove/rosbag's bundle (the same way)
#   ort-wasm-simd-threaded.wasm     onnxruntime-web's wasm runtime (glue is in the bundle)
#   wasm-zstd-*.wasm                @foxglove/wasm-zstd (emitted by esbuild)
#   module-*.wasm, wasm-lz4-*.wasm  @foxglove/wasm-bz2 and @foxglove/wasm-lz4 (likewise)
# Everything is same-origin; peers-worker.js is eval-free, so it runs under
# bench.html's CSP. rosbag-worker.js is not (see its head): bench/run.mjs serves
# it with 'unsafe-eval'.
#
#   bench/web/build.sh OUT_DIR
set -euo pipefail

[[ $# -eq 1 && -n $1 ]] || { echo "usage: $0 OUT_DIR" >&2; exit 2; }
out=$(realpath -m "$1")/peers
cd "$(dirname "$0")"

# Install the pinned packages when missing or older than the lockfile.
if [[ ! -f node_modules/.package-lock.json || package-lock.json -nt node_modules/.package-lock.json ]]; then
  npm ci --no-audit --no-fund --loglevel=error
fi

rm -rf "$out" # no stale hashed assets from an earlier version
mkdir -p "$out"

# --loader:.wasm=file  @foxglove/wasm-zstd (and wasm-bz2, wasm-lz4) does `require("./wasm-zstd.wasm")` for a URL
#                      (the webpack convention); esbuild emits the file beside the bundle
#                      and returns its relative path, which the worker resolves against
#                      its own URL.
# --external:fs,path   its emscripten glue requires these only on its Node path.
# --inject             supplies the `Buffer` global it uses (see buffer-shim.js).
npx --no-install esbuild peers-worker.js rosbag-worker.js \
  --bundle --format=esm --platform=browser --target=es2022 --minify \
  --loader:.wasm=file --asset-names='[name]-[hash]' \
  --external:fs --external:path \
  --inject:buffer-shim.js \
  --log-level=warning \
  --outdir="$out"

cp node_modules/onnxruntime-web/dist/ort-wasm-simd-threaded.wasm "$out/"
