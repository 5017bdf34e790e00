#!/usr/bin/env bash
# The Python tools the interoperability tests drive, from PyPI, in a venv
# under target/ (reused when present):
#   bash scripts/tool-venv.sh    # prints the venv's path
# mcap, mcap-ros2-support and mcap-protobuf-support with
# foxglove-schemas-protobuf write the protobuf twin of a recording
# (tools/protobuf_twin.py); evo checks rovmap's TUM files.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/tool-venv
packages=(mcap==1.6.0 mcap-ros2-support==0.6.0 mcap-protobuf-support==0.6.0 foxglove-schemas-protobuf==0.4.0 evo==1.38.1)
stamp="$venv/.packages"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "${packages[*]}" ]; then
  python3 -m venv "$venv" >&2
  "$venv/bin/pip" install -q --disable-pip-version-check "${packages[@]}" >&2
  echo "${packages[*]}" > "$stamp"
fi
echo "$PWD/$venv"
