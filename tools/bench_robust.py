#!/usr/bin/env python3
"""Long input and tracking loss on synthetic sequences with known truth (issue 11).

Usage:
    tools/bench_robust.py long [--frames 10000] [--work DIR]
    tools/bench_robust.py loss [--frames 200] [--away 50] [--work DIR]

long: `fsp synth` writes an N-frame sequence (streamed, never all in memory); `fsp track` tracks
  its first 1,000 frames and then all N in two runs, and the table gives the peak resident
  memory of each run (wait4's ru_maxrss) and the FSP error against the truth over the first 500
  and the last 500 frames (RMS per FSP, σ units), with the mean LM iterations there.
loss: the face of an N-frame synthetic sequence leaves the image for `away` frames from frame
  N/2 − away/2: the picture slides out to the right over 10 frames (the empty scene, made from
  frame 0's borders, comes in from the left), stays out, and slides back over the last 10. `fsp track`
  (landmarks for frame 0 only, so re-detection is fsp's own landmarker) must flag the frames
  without a face, and the table gives which frames were flagged, the first frame after the
  return that is tracked again (not lost, FSP within 0.5 σ RMS of the truth) and the error
  before and after.

Needs numpy and the fsp CLI (default target/debug/fsp, else `fsp` on PATH) and ffmpeg.
"""

import argparse
import csv
import os
import shutil
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FSP = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"]


def fsp_bin():
    local = os.path.join(ROOT, "target", "debug", "fsp")
    return local if os.path.exists(local) else (shutil.which("fsp") or sys.exit("no fsp CLI"))


def run(cmd):
    """(seconds, peak RSS MiB)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"error: {' '.join(cmd)} failed:\n{err[-3000:]}")
    return time.perf_counter() - t0, ru.ru_maxrss / 1024.0


def table(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) if r[k] not in ("",) else np.nan for r in rows])
            for k in rows[0]}


def rms(track, truth, sel):
    e = np.stack([track[k][sel] - truth[k][sel] for k in FSP], 1)
    return np.sqrt(np.nanmean(e ** 2, 0))


def synth(fsp, out, frames, seed):
    if not os.path.exists(os.path.join(out, "truth.csv")):
        t, _ = run([fsp, "synth", "--out", out, "--frames", str(frames), "--seed", str(seed),
                    "--quiet"])
        print(f"fsp synth: {frames} frames in {t:.0f} s", file=sys.stderr)


def long_input(a):
    fsp = fsp_bin()
    d = os.path.join(a.work, f"long{a.frames}")
    synth(fsp, d, a.frames, 11)
    video, lm = os.path.join(d, "video.mp4"), os.path.join(d, "landmarks0.json")
    truth = table(os.path.join(d, "truth.csv"))
    res = {}
    for n in (1000, a.frames):
        out = os.path.join(d, f"track{n}.csv")
        t, rss = run([fsp, "track", video, "--landmarks", lm, "--end", str(n), "--out", out,
                      "--quiet"])
        res[n] = (t, rss, table(out))
    print(f"| run | frames | seconds | peak memory |")
    print("|---|---|---|---|")
    for n, (t, rss, _) in res.items():
        print(f"| `fsp track --end {n}` | {n} | {t:.0f} | {rss:.0f} MiB |")
    tr = res[a.frames][2]
    n = len(tr["frame"])
    print()
    print("| frames | " + " | ".join(f"{k} RMS (σ)" for k in FSP) + " | lost | mean iterations |")
    print("|---|" + "---|" * (len(FSP) + 2))
    for name, sel in (("first 500", slice(0, 500)), ("last 500", slice(n - 500, n))):
        e = rms(tr, truth, sel)
        lost = int(np.isnan(tr["jaw_opening"][sel]).sum())
        print(f"| {name} | " + " | ".join(f"{x:.3f}" for x in e) +
              f" | {lost} | {np.nanmean(tr['iterations'][sel]):.1f} |")


def shifted_video(src, dst, w, h, lo, hi):
    """Copies src to dst with the picture of frames lo..hi-1 slid out to the right and back."""
    dec = subprocess.Popen(["ffmpeg", "-v", "error", "-i", src, "-f", "rawvideo", "-pix_fmt",
                            "rgb24", "pipe:1"], stdout=subprocess.PIPE)
    enc = subprocess.Popen(["ffmpeg", "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
                            "-s", f"{w}x{h}", "-r", "25", "-i", "pipe:0", "-c:v", "libx264",
                            "-crf", "14", "-pix_fmt", "yuv444p", dst], stdin=subprocess.PIPE)
    first = None
    i = 0
    while True:
        buf = dec.stdout.read(w * h * 3)
        if len(buf) < w * h * 3:
            break
        f = np.frombuffer(buf, np.uint8).reshape(h, w, 3)
        if first is None:
            # The empty scene: the left and right borders of frame 0 (background only),
            # mirrored across the frame.
            edge = np.concatenate([f[:, : w // 8], f[:, -w // 8:]], 1)
            first = np.tile(edge, (1, (w + edge.shape[1] - 1) // edge.shape[1], 1))[:, :w]
        if lo <= i < hi:
            # Slides out to the right over 10 frames, stays out, slides back in over 10.
            off = min(w, w * min(i - lo + 1, hi - i) // 10)
            g = first.copy()
            g[:, off:] = f[:, : w - off]
            f = g
        enc.stdin.write(np.ascontiguousarray(f).tobytes())
        i += 1
    enc.stdin.close()
    dec.wait()
    enc.wait()
    return i


def loss(a):
    fsp = fsp_bin()
    d = os.path.join(a.work, f"loss{a.frames}")
    synth(fsp, d, a.frames, 12)
    lo = a.frames // 2 - a.away // 2
    hi = lo + a.away
    video = os.path.join(d, "away.mp4")
    n = shifted_video(os.path.join(d, "video.mp4"), video, 360, 288, lo, hi)
    truth = table(os.path.join(d, "truth.csv"))
    out = os.path.join(d, "track.csv")
    t, _ = run([fsp, "track", video, "--landmarks", os.path.join(d, "landmarks0.json"),
                "--out", out, "--quiet"])
    tr = table(out)
    lost = np.isnan(tr["jaw_opening"])
    e = np.sqrt(np.mean(np.stack([tr[k] - truth[k] for k in FSP], 1) ** 2, 1))  # NaN if lost
    flagged = np.nonzero(lost)[0]
    good_again = next((i for i in range(hi, n) if not lost[i] and e[i] < 0.5), None)
    print(f"frames {n}; face out of the image on frames {lo}..{hi - 1} ({a.away} frames); "
          f"tracked in {t:.0f} s")
    ranges = []
    for i in flagged:
        if ranges and ranges[-1][1] == i - 1:
            ranges[-1][1] = i
        else:
            ranges.append([i, i])
    print("flagged lost: " + (", ".join(f"{x}..{y}" for x, y in ranges) or "none") +
          f" ({len(flagged)} frames; {int(lost[lo:hi].sum())} of the {a.away} frames of the exit)")
    print(f"first frame after the return tracked again (not lost, FSP RMS < 0.5 σ): "
          f"{good_again}" + (f" ({good_again - hi} frames after the face came back)"
                             if good_again is not None else ""))
    print(f"FSP RMS error (σ): before the exit {np.nanmean(e[:lo]):.3f}, "
          f"after tracking resumed {np.nanmean(e[good_again:]) if good_again else float('nan'):.3f}")
    shift = {i: min(1.0, min(i - lo + 1, hi - i) / 10) for i in range(lo, hi)}
    out = [i for i in range(lo, hi) if shift[i] >= 1.0]
    print(f"frames with the picture entirely out: {len(out)}, flagged lost: "
          f"{int(lost[out].sum())}")
    kept = [f"{i} ({100 * shift[i]:.0f} % out)" for i in range(lo, hi) if not lost[i]]
    print("frames partly or entirely out and NOT flagged: " + (", ".join(kept) or "none"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("long")
    p.add_argument("--frames", type=int, default=10000)
    p.add_argument("--work", default=os.path.join(ROOT, "target", "bench-robust"))
    p = sub.add_parser("loss")
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--away", type=int, default=50)
    p.add_argument("--work", default=os.path.join(ROOT, "target", "bench-robust"))
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    long_input(a) if a.cmd == "long" else loss(a)


if __name__ == "__main__":
    main()
