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
# What the page ships besides its own code (uPlot), from the npm registry,
# pinned by scripts/web-deps/package-lock.json.
(cd scripts/web-deps && npm ci --no-audit --no-fund --silent)
mkdir -p www/vendor
cp scripts/web-deps/node_modules/uplot/dist/uPlot.iife.min.js scripts/web-deps/node_modules/uplot/dist/uPlot.min.css \
  scripts/web-deps/node_modules/uplot/LICENSE www/vendor/
# Lean: no name section (function names, 2.5 MB; release builds carry no
# DWARF). No wasm-opt, by measurement (README, "Where the test run's time
# goes"): binaryen's -O1 took 92 s on one thread and the page then replayed
# the demo slower (12.0 and 12.1 s against 10.6 and 11.4 s without it; -O2,
# 230 s, as fast as none), for 6 % less gzipped (4.53 MB against 4.80 MB).
wasm-bindgen --target web --no-typescript --remove-name-section --remove-producers-section --out-dir www/pkg \
  "$web_target/wasm32-unknown-unknown/release/rovmap_wasm.wasm"
size() { stat -c %s "$1" | awk '{ printf "%.1f MB", $1 / 1e6 }'; }
echo "wasm: $(size "$web_target/wasm32-unknown-unknown/release/rovmap_wasm.wasm") from cargo, $(size www/pkg/rovmap_wasm_bg.wasm) from wasm-bindgen (no name section)"
mkdir -p www/data
cp fixtures/demo.mcap fixtures/robot_localization/husky_bag1.mcap fixtures/robot_localization/husky_bag1_ekf.yaml \
  fixtures/robot_localization/husky_bag1.bag fixtures/robot_localization/husky_bag1_ekf.test \
  fixtures/detector/litter.onnx www/data/
echo "page built in www/"
