#!/usr/bin/env python3
"""Single- against multi-texture tracking on the same clips (issue: multi-texture appearance).

Reads two `eval/evaluate.py` work folders, one run with `--textures single` and one with
`--textures auto`, and prints one Markdown table: fsp's word-level AUC of each test (from each
folder's results.json) and the frame-to-frame jitter of each FSP over every clip both tracked:
the RMS of the first difference a[t] - a[t-1] (motion and noise together) and of the second
difference a[t+1] - 2 a[t] + a[t-1] (mostly noise: speech moves smoothly at 25 frames/s).

    python eval/textures.py target/eval-single target/eval-multi
"""
import csv
import glob
import json
import math
import os
import sys

FSP = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"]


def read_track(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [[float(r[k]) if r[k] not in ("", "nan", "NaN") else math.nan for k in FSP] for r in rows]


def jitter(tracks):
    """Per FSP: (RMS first difference, RMS second difference) over all clips."""
    d1 = [[] for _ in FSP]
    d2 = [[] for _ in FSP]
    for t in tracks:
        for k in range(len(FSP)):
            a = [row[k] for row in t]
            for i in range(1, len(a)):
                if not (math.isnan(a[i]) or math.isnan(a[i - 1])):
                    d1[k].append(a[i] - a[i - 1])
            for i in range(1, len(a) - 1):
                if not any(math.isnan(x) for x in a[i - 1:i + 2]):
                    d2[k].append(a[i + 1] - 2 * a[i] + a[i - 1])
    rms = lambda v: math.sqrt(sum(x * x for x in v) / len(v)) if v else math.nan
    return [(rms(d1[k]), rms(d2[k])) for k in range(len(FSP))]


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    single, multi = sys.argv[1:]
    for d in (single, multi):
        if not os.path.exists(os.path.join(d, "results.json")):
            sys.exit(f"error: {d}/results.json is missing: run eval/evaluate.py --work {d} first")
    names = lambda d: {os.path.basename(p)[:-4] for p in glob.glob(os.path.join(d, "fsp", "*.csv"))
                       if not p.endswith("summary.csv")}
    common = sorted(names(single) & names(multi))
    if not common:
        sys.exit("error: the two folders have no clip in common")
    res = {d: json.load(open(os.path.join(d, "results.json"))) for d in (single, multi)}
    jit = {d: jitter([read_track(os.path.join(d, "fsp", n + ".csv")) for n in common])
           for d in (single, multi)}
    print(f"{len(common)} clips tracked both ways\n")
    print("| | single texture | multi-texture (auto) |")
    print("|---|---|---|")
    for test in res[single]["auc"]:
        print(f"| AUC {test} | {res[single]['auc'][test]:.3f} | {res[multi]['auc'][test]:.3f} |")
    for k, name in enumerate(FSP):
        s, m = jit[single][k], jit[multi][k]
        print(f"| jitter {name}: RMS Δ / RMS Δ² (σ) | {s[0]:.3f} / {s[1]:.3f} | {m[0]:.3f} / {m[1]:.3f} |")


if __name__ == "__main__":
    main()
