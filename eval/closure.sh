#!/usr/bin/env bash
# docs/closure.md, where fsp's lip closure is lost (and docs/closure-gap.png), from the tracks and
# MediaPipe outputs of the full evaluation: run `bash eval/run.sh` first (they stay in
# target/eval). Then tracks GRID upsampled ×2 and the LatentSync clip at three resolutions
# (eval/resolution.py, in target/eval-resolution) and writes the study (eval/closure_study.py).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
shared="$root/../shared/data"
[ -d target/eval/mediapipe ] || { echo "error: target/eval has no evaluation: run bash eval/run.sh first" >&2; exit 1; }
.venv/bin/python -c "import matplotlib" 2>/dev/null || .venv/bin/pip install -q --disable-pip-version-check matplotlib
.venv/bin/python eval/resolution.py --work target/eval --grid "$shared/grid-s1" \
  --video "$shared/latentsync/demo1_video.mp4" --out target/eval-resolution/results.json
exec .venv/bin/python eval/closure_study.py --work target/eval --grid "$shared/grid-s1" \
  --figures docs --resolution target/eval-resolution/results.json --out docs/closure.md \
  --others "$shared"/liveportrait/*.mp4 "$shared/latentsync/demo1_video.mp4" "$@"
