#!/usr/bin/env bash
# Sets up everything and serves the page with the bundled recording open:
#   bash scripts/run.sh            (then open http://127.0.0.1:8080/)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build-web.sh
port="${PORT:-8080}"
exec python3 scripts/serve.py --directory www --port "$port"
