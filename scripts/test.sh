#!/usr/bin/env bash
# Every test rovmap has, and nothing that only prints figures (benchmarks run
# on their own: `bash bench/run.sh`):
#   bash scripts/test.sh
# formatting, the workspace tests (robot_localization's Husky regression
# included), the benches compiled, clippy natively and the core's purity for
# wasm32, the page built once and driven in headless Chromium (the 2.2 GB
# recording opened and seeked included), and a bounded fuzzing run. Each step
# prints its wall time; a table of them ends the run. About 25 minutes on a
# clean clone of a 2-core machine, far less with a warm target/.
set -euo pipefail
cd "$(dirname "$0")/.."
FUZZ_SECONDS="${FUZZ_SECONDS:-60}"

steps=()
step() {
  local name="$1"
  shift
  echo
  echo "=== $name ==="
  local started=$SECONDS
  "$@"
  local took=$((SECONDS - started))
  echo "--- $name: ${took} s"
  steps+=("$(printf '%6d s  %s' "$took" "$name")")
}

toolchain() {
  bash scripts/wasm-toolchain.sh
  rustup component add rustfmt clippy
  cargo --version
}

browser_setup() {
  if ! command -v chromium >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  fi
  (cd tests/browser && npm ci --no-audit --no-fund)
}

# The page against the CLI: the final pose of the demo and of the Husky EKF
# replay, the detections of the reference frames, the whole app, a bag folder.
browser_tests() {
  position() { sed -n 's/^  position  x \(.*\) m, y \(.*\) m, z \(.*\) m$/\1 \2 \3/p; s/^final pose at .*: x \(.*\) m, y \(.*\) m, z \(.*\) m, yaw.*$/\1 \2 \3/p'; }
  local husky demo
  husky=$(./target/release/rovmap ekf --config fixtures/robot_localization/husky_bag1_ekf.yaml \
    fixtures/robot_localization/husky_bag1.mcap -o target/husky_ekf | position)
  demo=$(./target/release/rovmap pose fixtures/demo.mcap -o target/demo_pose | position)
  node tests/browser/smoke.mjs "" $demo "recording=data/husky_bag1.mcap&params=data/husky_bag1_ekf.yaml" $husky
  mkdir -p target/detect
  ./target/release/rovmap detect -o target/detect fixtures/detector/reference/*.jpg > target/detect/native.jsonl
  node tests/browser/detection.mjs target/detect/native.jsonl
  node tests/browser/app.mjs
  # Hostile input: label ids, autosave across recordings, 100k labels; the server's CSP, listings, ranges.
  node tests/browser/hostile.mjs
  node tests/browser/serve.mjs
  # The results MCAP (Foxglove, Lichtblick): validated by @mcap/core and
  # Foxglove's schemas, opened in the page, and the page's own export.
  mkdir -p target/results
  ./target/release/rovmap process fixtures/demo.mcap -o target/results/demo \
    --mcap target/results/demo.mcap --with-source > /dev/null
  node tests/browser/results_mcap.mjs target/results/demo.mcap target/results/demo.layout.json target/results/demo_report.json
  node tests/browser/file_schemas.mjs target/results/demo_report.json target/results/demo_map.json
  node tests/browser/results.mjs "$PWD/target/results/demo.mcap" target/results/demo_report.json
  # The workbench at 1366x768 and 1920x1080: layout, zoomed clicks, plot
  # read-outs, messages, keys (on the same process run's outputs).
  node tests/browser/workbench.mjs target/results/demo
  # The Husky bag cut in three files by tests/cli.rs, opened as one recording.
  node tests/browser/bag.mjs target/tmp/husky_bag fixtures/robot_localization/husky_bag1.mcap
}

large_recording_test() {
  local large
  large=$(bash scripts/large-recording.sh)
  node tests/browser/large.mjs "$PWD/$large"
}

step "toolchain" toolchain
step "formatting (cargo fmt --check)" cargo fmt --all --check
# The page (wasm32 in target/web, wasm-bindgen, wasm-opt) builds beside the
# native steps: a build's serial tail, the tests' runs and wasm-opt (one
# thread) each leave a core idle that the other takes. Its output is shown
# when the run waits for it, before the browser tests.
mkdir -p target
bash scripts/build-web.sh > target/build-web.log 2>&1 &
web_build=$!
trap 'kill "$web_build" 2>/dev/null || true' EXIT
# Builds the release dependencies once, with the features of the whole
# workspace; the binaries the later steps run (rovmap, rovmap-fuzz) are built
# here too, since the integration tests run them.
step "unit and integration tests (robot_localization's Husky regression included)" \
  cargo test --workspace --release
interop_tests() {
  local venv
  venv=$(bash scripts/tool-venv.sh)
  ROVMAP_TOOL_VENV="$venv" cargo test --workspace --release --test interop -- --ignored
}
step "other tools' terms: a Foxglove protobuf twin, evo_ape (PyPI tool venv)" interop_tests
step "benches compile (run them with cargo bench or bench/run.sh)" cargo bench --workspace --no-run
step "clippy, every target" cargo clippy --workspace --all-targets --release -- -D warnings
step "the core's purity: clippy for wasm32 with scripts/clippy-wasm/clippy.toml" \
  env CLIPPY_CONF_DIR=scripts/clippy-wasm cargo clippy -p rovmap-core --lib --target wasm32-unknown-unknown --release -- -D warnings
step "browser set-up (Debian's chromium, playwright-core)" browser_setup
web_build_wait() {
  local rc=0
  wait "$web_build" || rc=$?
  cat target/build-web.log
  return "$rc"
}
step "the page: wasm32 build, wasm-bindgen, wasm-opt (run beside the steps above; the wait for it)" web_build_wait
step "the page in headless Chromium vs the CLI" browser_tests
step "a 2.2 GB recording opened and seeked in the page" large_recording_test
# The fuzzer binary the test step built: `cargo run -p rovmap-fuzz` would
# resolve features for that crate alone (syn without wasm-bindgen's features)
# and rebuild serde, tract and everything above them.
# With the oracle: a message the mcap crate's linear reader recovers and
# rovmap does not fails the step, beside panics, hangs and oversized allocations.
step "fuzzing open+decode for ${FUZZ_SECONDS} s (findings go to fuzz/regressions/)" \
  ./target/release/rovmap-fuzz run --seconds "$FUZZ_SECONDS"

echo
echo "=== wall time per step ==="
printf '%s\n' "${steps[@]}"
printf '%6d s  total\n' "$SECONDS"
echo "all checks passed"
