#!/usr/bin/env bash
# Renders the 2.2 GB recording the large-recording browser test and the
# benchmark harness read (fixtures/scenarios/large_raw.toml, raw 1080p frames),
# once: it streams to its file (about 90 s on one core) and is kept under
# target/large/ until the scenario changes. Prints the recording's path.
#   large=$(bash scripts/large-recording.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
scenario=fixtures/scenarios/large_raw.toml
large=target/large/large_raw.mcap
stamp=target/large/large_raw.scenario
if [ ! -f "$large" ] || ! cmp -s "$scenario" "$stamp"; then
  mkdir -p target/large
  [ -x target/release/rovmap-sim ] || cargo build --release --workspace >&2
  ./target/release/rovmap-sim "$scenario" -o "$large" >&2
  cp "$scenario" "$stamp"
fi
echo "$large"
