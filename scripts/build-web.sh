#!/usr/bin/env bash
# Builds the page: rovmap-wasm for wasm32, its JS bindings, and the demo data, into www/.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/wasm-toolchain.sh
# wasm-bindgen-cli must match the wasm-bindgen crate in Cargo.lock exactly.
want=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
# No registry ships it prebuilt, so it is compiled once: only the `wasm-bindgen`
# binary, without the default TLS stack (rustls + aws-lc-rs, used only by the
# test runner's downloads): about 3 minutes on 2 cores instead of 15.
if ! wasm-bindgen --version 2>/dev/null | grep -qx "wasm-bindgen $want"; then
  cargo install wasm-bindgen-cli --version "$want" --no-default-features --bin wasm-bindgen
fi
# Its own target directory: cargo locks one for a whole build, and
# scripts/test.sh builds the page while the native tests build and run.
web_target=target/web
cargo build -p rovmap-wasm --target wasm32-unknown-unknown --release --target-dir "$web_target"
# What the page ships besides its own code (uPlot) and binaryen's wasm-opt,
# from the npm registry, pinned by scripts/web-deps/package-lock.json.
(cd scripts/web-deps && npm ci --no-audit --no-fund --silent)
mkdir -p www/vendor
cp scripts/web-deps/node_modules/uplot/dist/uPlot.iife.min.js scripts/web-deps/node_modules/uplot/dist/uPlot.min.css \
  scripts/web-deps/node_modules/uplot/LICENSE www/vendor/
# Lean: no name section (function names, 2.5 MB; release builds carry no
# DWARF), then wasm-opt. npm's binaryen is current; Debian's (108) predates
# the reference-types table wasm-bindgen emits and breaks the module.
bindgen_out=target/wasm-bindgen
wasm-bindgen --target web --no-typescript --remove-name-section --remove-producers-section --out-dir "$bindgen_out" \
  "$web_target/wasm32-unknown-unknown/release/rovmap_wasm.wasm"
mkdir -p www/pkg
cp "$bindgen_out/rovmap_wasm.js" www/pkg/
bash scripts/wasm-opt.sh
mkdir -p www/data
cp fixtures/demo.mcap fixtures/robot_localization/husky_bag1.mcap fixtures/robot_localization/husky_bag1_ekf.yaml \
  fixtures/detector/litter.onnx www/data/
echo "page built in www/"
