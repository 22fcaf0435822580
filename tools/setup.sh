#!/usr/bin/env bash
# Installs what fsp needs on a fresh Debian 12 machine: ffmpeg (video in and out), Mesa's
# lavapipe Vulkan driver (headless rendering without a GPU), and the Rust toolchain's components.
set -euo pipefail
need=()
command -v ffmpeg >/dev/null 2>&1 || need+=(ffmpeg)
dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 || need+=(mesa-vulkan-drivers)
dpkg -s libvulkan1 >/dev/null 2>&1 || need+=(libvulkan1)
command -v python3 >/dev/null 2>&1 || need+=(python3)
command -v blender >/dev/null 2>&1 || need+=(blender)  # the glTF export test imports into Blender
dpkg -s python3-numpy >/dev/null 2>&1 || need+=(python3-numpy)  # Debian's Blender lacks it; its glTF importer needs it
python3 -c "import ensurepip, venv" >/dev/null 2>&1 || need+=(python3-venv)
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "installing ${need[*]} …" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
command -v cargo >/dev/null 2>&1 || { echo "error: cargo not found: install Rust from https://rustup.rs" >&2; exit 1; }
rustup component list --installed 2>/dev/null | grep -q clippy || rustup component add clippy rustfmt >/dev/null 2>&1 || true
# The Python package's build and test tools (maturin, numpy, pytest; ray for fsp.ray's tests)
# in .venv (git-ignored);
# then `.venv/bin/pip install --no-build-isolation ./crates/fsp-py` installs fsp for Python.
root="$(cd "$(dirname "$0")/.." && pwd)"
[ -x "$root/.venv/bin/python" ] || python3 -m venv "$root/.venv"
"$root/.venv/bin/pip" install -q --disable-pip-version-check maturin numpy pytest "ray==2.61.0"
