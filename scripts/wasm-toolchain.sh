#!/usr/bin/env bash
# What building rovmap-core for wasm32 needs besides Rust: the target, and
# clang (Debian's), which compiles libzstd (zstd-sys, C) for wasm32; gcc cannot.
#   bash scripts/wasm-toolchain.sh
set -euo pipefail
rustup target add wasm32-unknown-unknown >/dev/null
if ! command -v clang >/dev/null; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq clang >/dev/null
fi
