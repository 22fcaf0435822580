#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine with everything the tests need (tools/setup.sh) and runs
# every check and test of fsp.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
export WGPU_BACKEND=vulkan NODEVICE_SELECT=1
# A one-off build gains nothing from incremental state, which would take ~1.3 GB of disk.
export CARGO_INCREMENTAL=0
start=$(date +%s)
echo "== cargo fmt --check"; cargo fmt --all -- --check
echo "== cargo clippy -D warnings"; cargo clippy --all-targets --locked -- -D warnings
echo "== cargo test"; cargo test --locked
echo "== the README demo (tools/demo.sh)"; bash tools/demo.sh --quiet
echo "== the Python package: wheel into .venv (crates/fsp-py), pytest"
# The dev profile, which shares its build with cargo test (a plain pip install builds release).
MATURIN_PEP517_ARGS="--profile dev" .venv/bin/pip install -q --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./crates/fsp-py
rc=0; .venv/bin/python -m pytest -q crates/fsp-py/tests || rc=$?
# pytest exits 5 when it collected no tests: a failure too.
[ "$rc" -eq 0 ] || { echo "error: pytest failed (exit code $rc)" >&2; exit 1; }
echo "== the evaluation's CI subset (eval/run.sh --ci: 7 GRID clips, fsp beside MediaPipe, AUC floors)"
bash eval/run.sh --ci > target/eval-ci.log 2>&1 || { tail -40 target/eval-ci.log >&2; echo "error: eval/run.sh --ci failed (log: target/eval-ci.log)" >&2; exit 1; }
grep -A7 "^| test " target/eval-ci/benchmarks.md; tail -1 target/eval-ci.log
echo "== all checks passed in $(( $(date +%s) - start )) s"
