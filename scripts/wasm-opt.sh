#!/usr/bin/env bash
# The page's wasm through binaryen's wasm-opt (npm's binaryen, installed by
# scripts/build-web.sh into scripts/web-deps/): target/wasm-bindgen's module
# -> www/pkg/rovmap_wasm_bg.wasm. It takes minutes on this module (binaryen
# as JS, one thread), so its output is kept under target/, keyed by the
# input's hash, and redone only when the wasm changed.
#   bash scripts/wasm-opt.sh
set -euo pipefail
cd "$(dirname "$0")/.."
in=target/wasm-bindgen/rovmap_wasm_bg.wasm
key=$(sha256sum "$in" | cut -c1-16)
opt="target/wasm-bindgen/rovmap_wasm_bg.opt-$key.wasm"
if [ ! -f "$opt" ]; then
  rm -f target/wasm-bindgen/rovmap_wasm_bg.opt-*.wasm
  # The features rustc's wasm32 target emits by default, and simd128 (.cargo/config.toml).
  scripts/web-deps/node_modules/.bin/wasm-opt -O2 --enable-simd --enable-bulk-memory --enable-reference-types \
    --enable-nontrapping-float-to-int --enable-sign-ext --enable-mutable-globals --enable-multivalue \
    "$in" -o "$opt.tmp"
  mv "$opt.tmp" "$opt"
fi
cp "$opt" www/pkg/rovmap_wasm_bg.wasm
size() { stat -c %s "$1" | awk '{ printf "%.1f MB", $1 / 1e6 }'; }
echo "wasm: $(size target/web/wasm32-unknown-unknown/release/rovmap_wasm.wasm) from cargo, $(size "$in") from wasm-bindgen (no name section), $(size www/pkg/rovmap_wasm_bg.wasm) after wasm-opt -O2"
