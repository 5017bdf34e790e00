#!/usr/bin/env bash
# Renders a large recording for the page's open/seek check and the benchmark
# harness, once: it streams to its file and is kept under target/large/ until
# its scenario changes. Prints the recording's path.
#   large=$(bash scripts/large-recording.sh)       # 2.2 GB MCAP, raw 1080p rgb8 frames (fixtures/scenarios/large_raw.toml, ~90 s)
#   large=$(bash scripts/large-recording.sh lab)   # 20.6 GB ROS 1 bag in the paper's lab's form (large_lab_bag.toml, ~10 min)
#   long=$(bash scripts/large-recording.sh long)   # a 2-hour MCAP at the lab's message rates (long_2h.toml, ~25 min)
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-mcap}" in
  mcap) scenario=fixtures/scenarios/large_raw.toml large=target/large/large_raw.mcap ;;
  lab) scenario=fixtures/scenarios/large_lab_bag.toml large=target/large/lab_large.bag ;;
  long) scenario=fixtures/scenarios/long_2h.toml large=target/large/long_2h.mcap ;;
  *) echo "usage: $0 [mcap|lab|long]" >&2; exit 2 ;;
esac
stamp="${large%.*}.scenario"
if [ ! -f "$large" ] || ! cmp -s "$scenario" "$stamp"; then
  mkdir -p target/large
  [ -x target/release/rovmap-sim ] || cargo build --release --workspace >&2
  ./target/release/rovmap-sim "$scenario" -o "$large" >&2
  cp "$scenario" "$stamp"
fi
echo "$large"
