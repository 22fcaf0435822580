#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine with what the demo needs (tools/setup.sh --demo: ffmpeg,
# Mesa's lavapipe Vulkan driver, a check for cargo), builds fsp and runs its demo: a synthetic
# talking face (built-in model, public-domain photo) rendered, tracked and compared with its truth.
# Results land in fsp-demo/ (video.mp4, truth.csv, track.csv, track.json).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh --demo
export WGPU_BACKEND=vulkan NODEVICE_SELECT=1
# The dev profile is optimised (Cargo.toml) and shared with the tests, so this reuses their build.
cargo build --locked --bin fsp
./target/debug/fsp demo --out fsp-demo "$@"
