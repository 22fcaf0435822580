#!/usr/bin/env python3
"""Two builds' tracking benchmarks side by side, in ABBA order so that a drift of the machine's
speed cancels, and one table of the medians per row and their ratio.

    cargo build --workspace --benches      # in each checkout; the binary is
                                           # target/debug/deps/tracking-<hash>
    python3 tools/bench_ab.py OLD_BINARY NEW_BINARY [--pairs 2] [--frames 40]

The CPU renderer only (WGPU_BACKEND=dx12 finds no adapter on Linux); accuracy columns must be
the same for both builds, and the script says when they are not.
"""
import argparse
import os
import statistics
import subprocess
import sys


def rows(text):
    """{(size, jacobian): (wall ms, cpu ms, accuracy cells)} of one benchmark table."""
    out, size = {}, None
    for line in text.splitlines():
        if not line.startswith("| ") or "| cpu |" not in line:
            continue
        c = [x.strip() for x in line.strip().strip("|").split("|")]
        size = c[0] or size
        if c[2] == "FD / analytic":
            continue  # the ratio row
        try:
            out[(size, c[2])] = (float(c[3]), float(c[4]), tuple(c[5:]))
        except ValueError:
            continue
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--pairs", type=int, default=2, help="ABBA blocks (each runs both twice)")
    ap.add_argument("--frames", type=int, default=40)
    a = ap.parse_args()
    env = dict(os.environ, WGPU_BACKEND="dx12", NODEVICE_SELECT="1")
    runs = {"old": [], "new": []}
    for k, which in enumerate(["old", "new", "new", "old"] * a.pairs):
        print(f"run {k + 1} of {4 * a.pairs}: {which}", file=sys.stderr)
        p = subprocess.run([getattr(a, which), str(a.frames)], env=env, capture_output=True,
                           text=True, check=True)
        runs[which].append(rows(p.stdout))
    print("| size | jacobian | ms/frame old | ms/frame new | new/old | CPU ms old | CPU ms new | new/old | accuracy |")
    print("|---|---|---|---|---|---|---|---|---|")
    for key in runs["old"][0]:
        o = [r[key] for r in runs["old"] if key in r]
        n = [r[key] for r in runs["new"] if key in r]
        wo, wn = statistics.median(x[0] for x in o), statistics.median(x[0] for x in n)
        co, cn = statistics.median(x[1] for x in o), statistics.median(x[1] for x in n)
        same = len({x[2] for x in o} | {x[2] for x in n}) == 1
        print(f"| {key[0]} | {key[1]} | {wo:g} | {wn:g} | {wn / wo:.3f} | {co:.1f} | {cn:.1f} | "
              f"{cn / co:.3f} | {'same' if same else 'DIFFERENT'} |")


if __name__ == "__main__":
    main()
