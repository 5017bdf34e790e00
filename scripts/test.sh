#!/usr/bin/env bash
# Every test rovmap has: unit and integration tests, the robot_localization
# regression, wasm builds, a bounded fuzzing run, and the benchmarks (printed).
#   bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
FUZZ_SECONDS="${FUZZ_SECONDS:-60}"

step() { echo; echo "=== $* ==="; }

step "toolchain"
rustup target add wasm32-unknown-unknown
cargo --version

step "unit and integration tests (incl. robot_localization's Husky regression)"
cargo test --workspace --release

step "wasm32 builds"
cargo build -p rovmap-core --target wasm32-unknown-unknown
cargo build -p rovmap-wasm --target wasm32-unknown-unknown --release

step "lints"
cargo clippy --workspace --all-targets --release -- -D warnings

step "the page in headless Chromium (Debian's chromium, playwright-core)"
if ! command -v chromium >/dev/null; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
(cd tests/browser && npm ci --no-audit --no-fund)
bash scripts/build-web.sh
position() { sed -n 's/^  position  x \(.*\) m, y \(.*\) m, z \(.*\) m$/\1 \2 \3/p; s/^final pose at .*: x \(.*\) m, y \(.*\) m, z \(.*\) m, yaw.*$/\1 \2 \3/p'; }
husky=$(./target/release/rovmap ekf --config fixtures/robot_localization/husky_bag1_ekf.yaml \
  fixtures/robot_localization/husky_bag1.mcap -o target/husky_ekf | position)
demo=$(./target/release/rovmap pose fixtures/demo.mcap -o target/demo_pose | position)
node tests/browser/smoke.mjs "" $demo "recording=data/husky_bag1.mcap&params=data/husky_bag1_ekf.yaml" $husky
mkdir -p target/detect
./target/release/rovmap detect -o target/detect fixtures/detector/reference/*.jpg > target/detect/native.jsonl
node tests/browser/detection.mjs target/detect/native.jsonl
node tests/browser/app.mjs
large=target/large/large_raw.mcap   # 2.2 GB, rendered by the simulator (about 90 s)
[ -f "$large" ] || { mkdir -p target/large && ./target/release/rovmap sim fixtures/scenarios/large_raw.toml -o "$large"; }
node tests/browser/large.mjs "$PWD/$large"

step "fuzzing open+decode for ${FUZZ_SECONDS} s (findings are saved to fuzz/regressions/)"
cargo run -p rovmap-fuzz --release -- run --seconds "$FUZZ_SECONDS"

step "benchmarks (printed, not asserted)"
ROVMAP_BENCH_QUICK="${ROVMAP_BENCH_QUICK:-1}" cargo bench -p rovmap-core --bench foundation --bench segmentation --bench detection
bash bench/run.sh --frames 5 --runs 5   # the harness: rovmap vs OpenCV, onnxruntime(-web), createImageBitmap, @mcap/core

echo; echo "all checks passed"
