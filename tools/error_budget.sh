#!/usr/bin/env bash
# The synthetic tracking error, taken apart: tracks the generator's sequences (ICT identities 0, 5
# and 11, 60 frames, crates/fsp-track/src/synth) first as they are, then with its departures
# from the tracker's assumptions removed one after the other, and prints per row the worst
# FSP RMSE per parameter (σ) and rotation RMSE (degrees, worst axis) over the three
# identities, in both Jacobian modes: the error that each departure adds.
#   bash tools/error_budget.sh            # the table (about 10 minutes on 2 cores)
#   bash tools/error_budget.sh --quick    # analytic Jacobian only (about 3 minutes)
# Needs the ICT-FaceKit data in ../shared/data/ict-facekit (the identities' meshes).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
if [ ! -d ../shared/data/ict-facekit ]; then
  echo "error: ../shared/data/ict-facekit not found: the identities' meshes come from there" >&2
  exit 1
fi
jacs=(analytic fd)
[ "${1:-}" = "--quick" ] && jacs=(analytic)
export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}" NODEVICE_SELECT=1
cargo build -q --locked --release -p fsp-track --example synth_eval
bin=target/release/examples/synth_eval

clean="oracle=1 insub=1 prior=0"
rows=(
  "the full generator (fsp's defaults)|"
  "the exact subject instead of the adapted one|oracle=1"
  "and motion inside the four modes|oracle=1 insub=1"
  "and no FSP prior|$clean"
  "and no Lambert shading|$clean lambert=0"
  "and the head still, the light fixed, no noise|$clean lambert=0 head=0 light=0 noise=0"
  "the same at 720×576 (twice GRID's size)|$clean lambert=0 head=0 light=0 noise=0 w=720 h=576"
  "row 4 with the head still|$clean head=0"
  "row 4 with the light fixed|$clean light=0"
  "row 4 without noise|$clean noise=0"
)

echo "| # | generator | Jacobian | jaw | rounding | closure | raising | rotation (°) | frames lost |"
echo "|---|---|---|---|---|---|---|---|---|"
n=0
for row in "${rows[@]}"; do
  n=$((n + 1))
  label="${row%%|*}"
  cfg="${row#*|}"
  for jac in "${jacs[@]}"; do
    worst=(0 0 0 0 0)
    lost=0
    for id in 0 5 11; do
      # shellcheck disable=SC2086 # cfg is a list of key=value words
      line=$("$bin" identity=$id seed=$((id + 1)) jac=$jac $cfg 2>/dev/null | tail -1)
      # "frames 60 lost 0 median 13.7 ms | fsp rmse a b c d (max m) | rot rmse x y z deg"
      read -r l f1 f2 f3 f4 r1 r2 r3 < <(echo "$line" |
        sed -E 's/.*lost ([0-9]+) .*fsp rmse ([0-9. ]+) \(max.*rot rmse ([0-9. ]+) deg/\1 \2 \3/')
      lost=$((lost + l))
      vals=("$f1" "$f2" "$f3" "$f4" "$(printf '%s\n' "$r1" "$r2" "$r3" | sort -g | tail -1)")
      for k in 0 1 2 3 4; do
        worst[k]=$(printf '%s\n' "${worst[k]}" "${vals[k]}" | sort -g | tail -1)
      done
    done
    printf '| %d | %s | %s | %s | %s | %s | %s | %s | %d |\n' "$n" "$label" "$jac" \
      "${worst[0]}" "${worst[1]}" "${worst[2]}" "${worst[3]}" "${worst[4]}" "$lost"
  done
done
