#!/usr/bin/env bash
# Installs what fsp needs on a fresh Debian 12 machine (with Rust from rustup.rs).
#
#   bash tools/setup.sh --demo   what `fsp demo` needs (tools/demo.sh): ffmpeg (video in and out),
#                                Mesa's lavapipe Vulkan driver (headless rendering without a GPU),
#                                and a check that cargo is there.
#   bash tools/setup.sh          that, and what the tests need (tools/test-all.sh, eval/run.sh):
#                                clippy and rustfmt, Blender and python3-numpy (the glTF export
#                                test imports into Blender), and .venv with the Python package's
#                                build and test tools.
set -euo pipefail
demo=0
case "${1:-}" in
  "") ;;
  --demo) demo=1 ;;
  *) echo "usage: bash tools/setup.sh [--demo]" >&2; exit 2 ;;
esac
need=()
command -v ffmpeg >/dev/null 2>&1 || need+=(ffmpeg)
dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 || need+=(mesa-vulkan-drivers)
dpkg -s libvulkan1 >/dev/null 2>&1 || need+=(libvulkan1)
if [ "$demo" -eq 0 ]; then
  command -v python3 >/dev/null 2>&1 || need+=(python3)
  command -v blender >/dev/null 2>&1 || need+=(blender)  # the glTF export test imports into Blender
  dpkg -s python3-numpy >/dev/null 2>&1 || need+=(python3-numpy)  # Debian's Blender lacks it; its glTF importer needs it
  python3 -c "import ensurepip, venv" >/dev/null 2>&1 || need+=(python3-venv)
fi
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "installing ${need[*]} …" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
command -v cargo >/dev/null 2>&1 || { echo "error: cargo not found: install Rust from https://rustup.rs" >&2; exit 1; }
[ "$demo" -eq 1 ] && exit 0
rustup component list --installed 2>/dev/null | grep -q clippy || rustup component add clippy rustfmt >/dev/null 2>&1 || true
# The Python package's build and test tools (maturin, numpy, pytest; ray for fsp.ray's tests)
# in .venv (git-ignored); tools/test-all.sh and eval/run.sh then install fsp into it with
# `MATURIN_PEP517_ARGS="--profile dev" .venv/bin/pip install --no-build-isolation ./crates/fsp-py`.
root="$(cd "$(dirname "$0")/.." && pwd)"
[ -x "$root/.venv/bin/python" ] || python3 -m venv "$root/.venv"
"$root/.venv/bin/pip" install -q --disable-pip-version-check maturin numpy pytest "ray==2.61.0"
