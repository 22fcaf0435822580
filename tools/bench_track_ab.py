#!/usr/bin/env python3
"""Two fsp builds' `fsp track VIDEO` side by side, whole process against whole process: the
builds alternate run by run (ABAB...), and the table gives each one's best wall time, its
ms/frame and the ratio new / old.

    git worktree add ../fsp-old <commit> && (cd ../fsp-old && cargo build --bin fsp)
    python3 tools/bench_track_ab.py ../fsp-old/target/debug/fsp target/debug/fsp VIDEO [--rounds 3]

Issue #29's speed check is this on 750 GRID frames (the first 10 clips of `eval/`'s list
concatenated, as `eval/evaluate.py --long-clips 10` makes them). Extra arguments after `--` go
to both `fsp track` runs.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time


def run(binary, video, extra, out):
    t0 = time.perf_counter()
    p = subprocess.run([binary, "track", video, "--quiet", "--out", out, *extra],
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"error: {binary} track {video} failed (exit {p.returncode}):\n{p.stderr}")
    return wall


def frames(csv):
    with open(csv) as f:
        return sum(1 for _ in f) - 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", help="the fsp binary before the change")
    ap.add_argument("new", help="the fsp binary after it")
    ap.add_argument("video")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each build (default 3)")
    ap.add_argument("extra", nargs="*", help="options for fsp track (after --)")
    a = ap.parse_args()
    for b in (a.old, a.new):
        if not os.access(b, os.X_OK):
            sys.exit(f"error: {b} is not an executable fsp binary")
    if not os.path.exists(a.video):
        sys.exit(f"error: no video {a.video}")
    walls = {"old": [], "new": []}
    with tempfile.TemporaryDirectory() as tmp:
        n = {}
        for r in range(a.rounds):
            for name in ("old", "new"):
                out = os.path.join(tmp, f"{name}.csv")
                walls[name].append(run(getattr(a, name), a.video, a.extra, out))
                n[name] = frames(out)
                print(f"round {r + 1}: {name} {walls[name][-1]:.2f} s", file=sys.stderr)
    best = {k: min(v) for k, v in walls.items()}
    print(f"`fsp track {os.path.basename(a.video)}`, {n['new']} frames, best of {a.rounds}, "
          "the builds alternating\n")
    print("| build | best wall (s) | ms/frame | all runs (s) |")
    print("|---|---|---|---|")
    for name in ("old", "new"):
        runs = ", ".join(f"{w:.2f}" for w in walls[name])
        print(f"| {name} ({getattr(a, name)}) | {best[name]:.2f} | "
              f"{1000 * best[name] / n[name]:.1f} | {runs} |")
    print(f"\nratio new / old: {best['new'] / best['old']:.3f}")


if __name__ == "__main__":
    main()
