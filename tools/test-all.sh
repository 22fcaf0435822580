#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and runs every check and test of fsp.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
export WGPU_BACKEND=vulkan NODEVICE_SELECT=1
start=$(date +%s)
echo "== cargo fmt --check"; cargo fmt --all -- --check
echo "== cargo clippy -D warnings"; cargo clippy --all-targets --locked -- -D warnings
echo "== cargo test"; cargo test --locked
echo "== the README demo (tools/demo.sh)"; bash tools/demo.sh --quiet
echo "== all checks passed in $(( $(date +%s) - start )) s"
