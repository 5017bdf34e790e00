#!/usr/bin/env bash
# rovmap's benchmark harness, set up from nothing: builds rovmap (native and
# wasm), the browser peers (npm: onnxruntime-web, @mcap/core, @foxglove/rosbag),
# installs the native peers (pip: OpenCV, onnxruntime, rosbags) if missing,
# renders the 2.2 GB recording and the lab-form ROS 1 bag, makes the
# YOLOv8n-sized model, then runs bench/run.mjs.
#   bash bench/run.sh [--write bench/RESULTS.md] [--frames N] [--runs N]
set -euo pipefail
cd "$(dirname "$0")/.."

if ! python3 -c "import cv2, numpy, onnx, onnxruntime" 2>/dev/null; then
  python3 -m pip --version >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-pip >/dev/null; }
  python3 -m pip install --quiet numpy onnx onnxruntime opencv-python-headless \
    || python3 -m pip install --quiet --break-system-packages numpy onnx onnxruntime opencv-python-headless
fi
# rosbags, pinned: the native peer of the ROS 1 bag rows (bench/bag_peer.py).
rosbags=0.11.9
if ! python3 -c "import importlib.metadata as m, sys; sys.exit(m.version('rosbags') != '$rosbags')" 2>/dev/null; then
  python3 -m pip install --quiet "rosbags==$rosbags" \
    || python3 -m pip install --quiet --break-system-packages "rosbags==$rosbags"
fi
command -v chromium >/dev/null || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }
[ -d tests/browser/node_modules ] || (cd tests/browser && npm ci --no-audit --no-fund)

cargo build --release --workspace   # the same features as the test run: nothing rebuilt after it
bash scripts/build-web.sh
bash bench/web/build.sh www   # the browser peers, into www/peers/ (not committed)
large=$(bash scripts/large-recording.sh)   # 2.2 GB, rendered once by the simulator
mkdir -p target/bench/bags
# The ROS 1 bags of the full-read rows: the lab form rendered by the simulator
# (uncompressed chunks, raw images; again when the scenario changes), the same
# messages re-written with lz4 chunks by rosbags, and robot_localization's
# original regression bag (bz2 chunks, real data) from shared/.
bags=target/bench/bags
if [ ! -f $bags/lab.bag ] || ! cmp -s fixtures/scenarios/lab_form.toml $bags/lab.scenario; then
  ./target/release/rovmap-sim fixtures/scenarios/lab_form.toml -o $bags/lab.bag >&2
  cp fixtures/scenarios/lab_form.toml $bags/lab.scenario
  rm -f $bags/lab_lz4.bag
fi
[ -f $bags/lab_lz4.bag ] || python3 bench/bag_peer.py lz4 $bags/lab.bag $bags/lab_lz4.bag >/dev/null
bag_list=$bags/lab.bag,$bags/lab_lz4.bag
husky=../shared/data/robot_localization/husky_bag1.bag
if [ -f $husky ]; then
  install -m 644 $husky $bags/husky_bag1.bag
  bag_list=$bag_list,$bags/husky_bag1.bag
else
  echo "bench/run.sh: $husky not found: its rows are left out" >&2
fi
python3 bench/make_yolov8n.py target/bench/yolov8n.onnx >&2
# Dynamic int8, the way `yolo export int8=True` and most user scripts make it.
python3 -c 'import sys; from onnxruntime.quantization import QuantType, quantize_dynamic; quantize_dynamic(sys.argv[1], sys.argv[2], weight_type=QuantType.QUInt8)' \
  target/bench/yolov8n.onnx target/bench/yolov8n_int8.onnx
node bench/run.mjs --large "$large" --bags "$bag_list" --yolov8n target/bench/yolov8n.onnx --yolov8n-int8 target/bench/yolov8n_int8.onnx "$@"
