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
cargo build -p rovmap-wasm --target wasm32-unknown-unknown --release
wasm-bindgen --target web --no-typescript --out-dir www/pkg \
  target/wasm32-unknown-unknown/release/rovmap_wasm.wasm
# No wasm-opt: Debian's binaryen (108) predates the reference-types table that
# wasm-bindgen emits and produces a module that fails to instantiate.
mkdir -p www/data
cp fixtures/demo.mcap fixtures/robot_localization/husky_bag1.mcap fixtures/robot_localization/husky_bag1_ekf.yaml \
  fixtures/detector/litter.onnx www/data/
echo "page built in www/ ($(du -h www/pkg/rovmap_wasm_bg.wasm | cut -f1) of wasm)"
