#!/usr/bin/env bash
# The page's wasm through binaryen's wasm-opt (npm's binaryen, installed by
# scripts/build-web.sh into scripts/web-deps/): target/wasm-bindgen's module
# -> www/pkg/rovmap_wasm_bg.wasm. Binaryen from npm runs as JS on one thread,
# so its output is kept under target/, keyed by the input's hash, and redone
# only when the wasm changed.
# -O1, by measurement (README, "Where the test run's time goes"): on this
# module -O2 took 230 s and -O1 92 s; the demo replays in the page as fast
# with either, or with none (19.4-20.5 s, 21.5-24.5 s, 19.7 s: the code is
# LLVM's, already optimised); -O1 is 15.9 MB (4.53 MB gzipped), -O2 15.3 MB
# (4.70 MB gzipped), none 19.9 MB (4.80 MB gzipped).
#   bash scripts/wasm-opt.sh
set -euo pipefail
cd "$(dirname "$0")/.."
in=target/wasm-bindgen/rovmap_wasm_bg.wasm
level=-O1
key=$(sha256sum "$in" | cut -c1-16)$level
opt="target/wasm-bindgen/rovmap_wasm_bg.opt-$key.wasm"
if [ ! -f "$opt" ]; then
  rm -f target/wasm-bindgen/rovmap_wasm_bg.opt-*.wasm
  # The features rustc's wasm32 target emits by default, and simd128 (.cargo/config.toml).
  scripts/web-deps/node_modules/.bin/wasm-opt "$level" --enable-simd --enable-bulk-memory --enable-reference-types \
    --enable-nontrapping-float-to-int --enable-sign-ext --enable-mutable-globals --enable-multivalue \
    "$in" -o "$opt.tmp"
  mv "$opt.tmp" "$opt"
fi
cp "$opt" www/pkg/rovmap_wasm_bg.wasm
size() { stat -c %s "$1" | awk '{ printf "%.1f MB", $1 / 1e6 }'; }
echo "wasm: $(size target/web/wasm32-unknown-unknown/release/rovmap_wasm.wasm) from cargo, $(size "$in") from wasm-bindgen (no name section), $(size www/pkg/rovmap_wasm_bg.wasm) after wasm-opt $level"
