#!/usr/bin/env bash
# Every test rovmap has, and nothing that only prints figures (benchmarks run
# on their own: `bash bench/run.sh`):
#   bash scripts/test.sh
# formatting, the workspace tests (robot_localization's Husky regression
# included) with clippy and the core's purity linted as they build, the
# benches compiled, the page built once and driven in headless Chromium (the
# 2.2 GB recording opened and seeked included), and a bounded fuzzing run.
# Each step prints its wall time; a table of them ends the run (README,
# "Where the test run's time goes"): 1086-1785 s on a clean clone of a 2-core
# machine (1682, 1702 and 1664 s at the last three), 367 s after one application-layer
# file changed.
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

# The page in headless Chromium, a step per file (each one's time in the
# table). First what the browser files compare against: the CLI's final poses
# of the demo and of the Husky EKF replay, the detections of the reference
# frames, and the results MCAP of the demo (Foxglove, Lichtblick).
browser_inputs() {
  position() { sed -n 's/^  position  x \(.*\) m, y \(.*\) m, z \(.*\) m$/\1 \2 \3/p; s/^final pose at .*: x \(.*\) m, y \(.*\) m, z \(.*\) m, yaw.*$/\1 \2 \3/p'; }
  mkdir -p target/detect target/results
  ./target/release/rovmap ekf --config fixtures/robot_localization/husky_bag1_ekf.yaml \
    fixtures/robot_localization/husky_bag1.mcap -o target/husky_ekf | position > target/husky_ekf.position
  ./target/release/rovmap ekf --config fixtures/robot_localization/husky_bag1_ekf.test \
    fixtures/robot_localization/husky_bag1.bag -o target/husky_ros1_test | position > target/husky_ros1_test.position
  ./target/release/rovmap pose fixtures/demo.mcap -o target/demo_pose | position > target/demo_pose.position
  ./target/release/rovmap detect -o target/detect fixtures/detector/reference/*.jpg > target/detect/native.jsonl
  ./target/release/rovmap process fixtures/demo.mcap -o target/results/demo \
    --mcap target/results/demo.mcap --with-source > /dev/null
  # The paper's lab's form (a ROS 1 bag, its launch file and profile), rendered, and the CLI on it.
  mkdir -p target/lab
  ./target/release/rovmap-sim fixtures/scenarios/lab_form.toml -o target/lab/lab.bag 2> /dev/null
  ./target/release/rovmap process target/lab/lab.bag --profile target/lab/lab_profile.toml -o target/lab/cli > /dev/null
  # The demo scenario's first 15 s, for the page's replay on one worker and on three (workers.mjs).
  ./target/release/rovmap-sim fixtures/scenarios/demo.toml --duration 15 -o target/browser-workers-demo.mcap 2> /dev/null
  tail -1 target/lab/cli_pose.tum | awk '{ print $2, $3, $4 }' > target/lab/cli.position
}
browser_smoke() {
  # shellcheck disable=SC2046 # the positions are three words each
  node tests/browser/smoke.mjs "recording=data/husky_bag1.mcap&params=data/husky_bag1_ekf.yaml" $(cat target/husky_ekf.position) \
    "recording=data/husky_bag1.bag&params=data/husky_bag1_ekf.test" $(cat target/husky_ros1_test.position)
}
browser_results() {
  # Validated by @mcap/core and Foxglove's schemas, opened in the page, and the page's own export.
  node tests/browser/results_mcap.mjs target/results/demo.mcap target/results/demo.layout.json target/results/demo_report.json
  node tests/browser/file_schemas.mjs target/results/demo_report.json target/results/demo_map.json
  node tests/browser/results.mjs "$PWD/target/results/demo.mcap" target/results/demo_report.json
}
large_recording_test() {
  wait_for large-recording > /dev/null
  node tests/browser/large.mjs "$PWD/target/large/large_raw.mcap"
}

step "toolchain" toolchain
step "formatting (cargo fmt --check)" cargo fmt --all --check
# Beside the native steps, from the start: the page (wasm32 in target/web,
# then wasm-bindgen: a build's serial tail and the tests' runs, one thread,
# each leave a core idle that it takes), and what is only
# downloaded (the PyPI tool venv, Debian's chromium and playwright-core),
# which would otherwise hold both cores idle. Each one's output is shown when
# the run waits for it.
mkdir -p target
declare -A job_pid=()
background() {
  local name="$1"
  shift
  rm -f "target/$name.rc"
  # (The status is written as the job's shell exits, so also when errexit ends it.)
  # shellcheck disable=SC2064 # the job's name now, its status then
  { trap "echo \$? > 'target/$name.rc'" EXIT; "$@"; } > "target/$name.log" 2>&1 &
  job_pid[$name]=$!
}
# A job's exit status, from a job started by another (bash's `wait` takes
# only the calling shell's own children): polls for its status file.
job_status() {
  local name="$1"
  until [ -f "target/$name.rc" ]; do sleep 1; done
  return "$(cat "target/$name.rc")"
}
wait_for() {
  local name="$1" rc=0
  wait "${job_pid[$name]}" || rc=$?
  cat "target/$name.log"
  return "$rc"
}
trap 'kill "${job_pid[@]}" 2>/dev/null || true' EXIT
# The page's build is run.sh's, unlinted (so `scripts/run.sh` reuses it).
background build-web env -u RUSTC_WORKSPACE_WRAPPER -u CLIPPY_ARGS bash scripts/build-web.sh
background tool-venv bash scripts/tool-venv.sh
background browser-setup browser_setup
# Clippy lints the workspace's crates as they are built, not in a check build
# of its own (which compiled every dependency a second time, in check mode):
# what `cargo clippy` does, with rustc's own build. Every target of every
# crate (the tests, examples and benches) with -D warnings,
# and the core's purity (crates/core/clippy.toml, which clippy reads for the
# core's crates alone, rovmap-core and its layer crates under crates/core/: no
# file, clock, thread, socket, process or environment in their libraries). Every cargo command below runs with it, so none rebuilds another's
# crates.
RUSTC_WORKSPACE_WRAPPER="$(rustup which clippy-driver)"
export RUSTC_WORKSPACE_WRAPPER
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
# Builds the release dependencies once, with the features of the whole
# workspace; the binaries the later steps run (rovmap, rovmap-sim,
# rovmap-fuzz) are built here too, since the integration tests run them, and
# the benches (harness = false: the same build `cargo bench` makes; run them
# with cargo bench or bench/run.sh).
step "build: the workspace's tests, binaries and benches, clippy on every target as they build" \
  cargo test --workspace --release --no-run --all-targets
# Beside the tests, with the binaries just built (they fill the core a test
# binary's last test leaves idle): the CLI's outputs the browser steps compare
# with and the other tools' terms. (Cargo holds the build folder's lock while
# it compiles, not while tests run.)
background browser-inputs browser_inputs
interop_tests() {
  job_status tool-venv || { cat target/tool-venv.log; return 1; }
  ROVMAP_TOOL_VENV="$PWD/target/tool-venv" cargo test --workspace --release --test interop -- --ignored
}
background interop interop_tests
step "unit and integration tests (robot_localization's Husky regression included)" \
  cargo test --workspace --release
step "other tools' terms: a Foxglove protobuf twin, evo_ape (PyPI tool venv; run beside the tests: the wait for it)" wait_for interop
step "browser set-up (Debian's chromium, playwright-core; run beside the steps above: the wait for it)" wait_for browser-setup
step "the page: wasm32 build, wasm-bindgen (run beside the steps above; the wait for it)" wait_for build-web
step "browser: what the page is compared with (rovmap ekf, pose, detect, process; run beside the steps above: the wait for it)" \
  wait_for browser-inputs
# The fuzzer beside the browser steps, which leave a core idle while a page
# waits or a worker replays alone. The binary is the test step's: `cargo run
# -p rovmap-fuzz` would resolve features for that crate alone (syn without
# wasm-bindgen's features) and rebuild serde, tract and everything above them.
# With the oracle: a message the mcap crate's linear reader recovers and
# rovmap does not fails the step, beside panics, hangs and oversized allocations.
background fuzz ./target/release/rovmap-fuzz run --seconds "$FUZZ_SECONDS"
# The 2.2 GB recording (rendered once, kept in target/large/) beside the
# browser files too: the tests' step leaves no core idle (about 2 %), the
# browser files a fifth of both (a page waiting, a worker replaying alone).
background large-recording bash scripts/large-recording.sh
# The browser files in two lanes side by side, balanced by their times (145
# and 143 s in a warm run at 1051583): a page that waits, or a worker replaying alone,
# leaves a core the other lane takes. Each lane's files run one after the
# other, each one's time goes to the table.
lane() {
  local name="$1" command started
  shift
  : > "target/$name.times"
  for command in "$@"; do
    echo "=== $name: $command ==="
    started=$SECONDS
    eval "$command" || { echo "FAILED in $name: $command"; return 1; }
    printf '%6d s    %s: %s\n' $((SECONDS - started)) "$name" "$command" >> "target/$name.times"
  done
}
# The demo's detections and segmentations, kept by app.mjs's first replay (a fresh page's) for
# the files whose subject is not detection (harness.mjs, keepReplayCaches):
# lane 2 reaches them after app.mjs's first replay.
export ROVMAP_SHARED_REPLAY_CACHES="$PWD/target/browser-replay-caches.json"
rm -f "$ROVMAP_SHARED_REPLAY_CACHES"
background browser-lane-1 lane browser-lane-1 \
  "node tests/browser/app.mjs target/results/demo_report.json \$(cat target/demo_pose.position)" \
  "node tests/browser/detection.mjs target/detect/native.jsonl" \
  "node tests/browser/serve.mjs" \
  "node tests/browser/namespace.mjs fixtures/robot_localization/husky_bag1.mcap fixtures/robot_localization/husky_bag1_ekf.yaml \$(cat target/husky_ekf.position)" \
  browser_results
background browser-lane-2 lane browser-lane-2 \
  browser_smoke \
  "node tests/browser/bag.mjs target/tmp/husky_bag fixtures/robot_localization/husky_bag1.mcap target/tmp/husky_ros1_split fixtures/robot_localization/husky_bag1.bag" \
  "node tests/browser/lab_bag.mjs target/lab/lab.bag target/lab/lab_profile.toml target/lab/cli_report.json \$(cat target/lab/cli.position)" \
  "node tests/browser/hostile.mjs" \
  "node tests/browser/workbench.mjs target/results/demo" \
  "node tests/browser/workers.mjs target/browser-workers-demo.mcap"
browser_lanes() {
  local rc=0
  wait_for browser-lane-1 || rc=1
  wait_for browser-lane-2 || rc=1
  local line
  while IFS= read -r line; do steps+=("$line"); done < <(cat target/browser-lane-1.times target/browser-lane-2.times)
  return "$rc"
}
step "the page in headless Chromium (the files below in two lanes side by side)" browser_lanes
step "fuzzing open+decode for ${FUZZ_SECONDS} s (findings go to fuzz/regressions/; run beside the browser steps: the wait for it)" \
  wait_for fuzz
step "a 2.2 GB recording opened and seeked in the page (rendered beside the browser files)" large_recording_test

echo
echo "=== wall time per step ==="
printf '%s\n' "${steps[@]}"
printf '%6d s  total\n' "$SECONDS"
echo "all checks passed"
