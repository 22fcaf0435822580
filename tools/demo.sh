#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds fsp and runs it on the built-in default model.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
export WGPU_BACKEND=vulkan NODEVICE_SELECT=1
cargo build --release --locked --bin fsp
./target/release/fsp model info
