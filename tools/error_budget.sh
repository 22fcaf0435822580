#!/usr/bin/env bash
# The synthetic tracking error, taken apart: tracks the generator's sequences (ICT identities 0, 5
# and 11, 60 frames, crates/fsp-synth/src) first as they are, then with its departures
# from the tracker's assumptions removed one after the other, and prints per row the worst
# FSP RMSE per parameter (σ) and rotation RMSE (degrees, worst axis) over the three
# identities, in both Jacobian modes: the error that each departure adds. A second table asks
# whether the truth is the optimum of the paper's photometric error at all when the face moves
# outside the four modes (analytic Jacobian).
#   bash tools/error_budget.sh            # both tables (14 minutes on 2 cores, beside a CI run)
#   bash tools/error_budget.sh --quick    # the first table with the analytic Jacobian only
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
cargo build -q --locked --release -p fsp-app --example synth_eval
bin=target/release/examples/synth_eval

clean="--oracle --in-subspace --fsp-prior 0"
rows=(
  "the full generator (fsp's defaults)|"
  "the exact subject instead of the adapted one|--oracle"
  "and motion inside the four modes|--oracle --in-subspace"
  "and no FSP prior|$clean"
  "and no Lambert shading|$clean --no-lambert"
  "and the head still, the light fixed, no noise|$clean --no-lambert --head-motion 0 --no-light-change --noise 0"
  "the same at 720×576 (twice GRID's size)|$clean --no-lambert --head-motion 0 --no-light-change --noise 0 --width 720 --height 576"
  "row 4 with the head still|$clean --head-motion 0"
  "row 4 with the light fixed|$clean --no-light-change"
  "row 4 without noise|$clean --noise 0"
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
      # shellcheck disable=SC2086 # cfg is a list of options
      line=$("$bin" --identity $id --seed $((id + 1)) --jacobian $jac $cfg 2>/dev/null | tail -1)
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

# Is the truth the optimum of the paper's error? With everything but the motion outside the four
# modes idealised, the photometric cost E (eq. 9, full resolution, the analytic problem) at the
# truth's parameters against E at the tracked ones, frame by frame; and the same with the motion
# projected into the modes. ("NNN cost at truth C at tracked C" lines of synth_eval --compare-cost.)
ideal="--oracle --fsp-prior 0 --no-lambert --head-motion 0 --no-light-change --noise 0"
echo
echo "| motion | identity | frames with E(tracked) < E(truth) | mean E at the truth | mean E tracked | lip raising RMSE (σ) |"
echo "|---|---|---|---|---|---|"
for row in "the full motion|$ideal" "inside the four modes|$ideal --in-subspace"; do
  label="${row%%|*}"
  cfg="${row#*|}"
  for id in 0 5 11; do
    # shellcheck disable=SC2086 # cfg is a list of options
    "$bin" --identity $id --seed $((id + 1)) $cfg --compare-cost 2>/dev/null | awk -v label="$label" -v id=$id '
      /cost at truth/ { n++; t += $5; r += $8; if ($8 < $5) b++ }
      /fsp rmse/ { sub(/.*fsp rmse /, ""); raise = $4 }
      END { printf "| %s | %d | %d of %d | %.4f | %.4f | %s |\n", label, id, b, n, t / n, r / n, raise }'
  done
done
