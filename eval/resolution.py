#!/usr/bin/env python3
"""Does resolution limit fsp's lip closure? Runs for docs/closure.md (eval/closure.sh runs it).

Usage:
    resolution.py --work target/eval --grid ../shared/data/grid-s1 --video demo1_video.mp4
                  [--clips N] [--out target/eval-resolution/results.json]

  - GRID upsampled ×2 (ffmpeg bicubic, near-lossless H.264) against GRID as it is, on the first
    N clips, both tracked as a user runs fsp (`fsp batch FOLDER --out OUT`): closure AUCs and the
    frame-by-frame correlation of `lip_aperture_mm` with refined FaceMesh's gap (from the
    original clips, in --work/mediapipe, left there by eval/evaluate.py);
  - the --video (1080×1920) tracked at `--downscale` 1, 3 and 6: the correlation only (it has
    no alignment).
Writes a JSON that eval/closure_study.py reads.
"""

import argparse
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import evaluate as ev  # noqa: E402
from closure_study import pearson  # noqa: E402


def refined_gap(mp):
    """Refined FaceMesh's inner-lip gap over the eye-corner distance, and its points (x, y)."""
    return ev.inner_gap(mp["refined"]), mp["refined"][:, :, :2].astype(float)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", default=os.path.join(ev.ROOT, "target", "eval"))
    ap.add_argument("--grid", required=True)
    ap.add_argument("--video")
    ap.add_argument("--clips", type=int, default=40)
    ap.add_argument("--fsp", default=os.path.join(ev.ROOT, "target", "debug", "fsp"))
    ap.add_argument("--out", default=os.path.join(ev.ROOT, "target", "eval-resolution",
                                                   "results.json"))
    a = ap.parse_args()
    import fsp

    res_dir = os.path.dirname(os.path.abspath(a.out))
    clips = ev.grid_clips(a.grid)[: a.clips]
    mp = {}
    for n, _, _ in clips:
        f = os.path.join(a.work, "mediapipe", n + ".npz")
        if not os.path.exists(f):
            sys.exit(f"error: {f} missing: run eval/run.sh first (it leaves MediaPipe's outputs "
                     "there)")
        d = np.load(f)
        mp[n] = {k: d[k] for k in d.files}
    rows = []
    for factor in (1, 2):
        folder = os.path.join(res_dir, f"grid-x{factor}")
        out = os.path.join(res_dir, f"fsp-x{factor}")
        os.makedirs(folder, exist_ok=True)
        for n, v, _ in clips:
            dst = os.path.join(folder, n + (".mpg" if factor == 1 else ".mp4"))
            if os.path.exists(dst):
                continue
            if factor == 1:
                os.symlink(os.path.abspath(v), dst)
            else:
                subprocess.run(["ffmpeg", "-v", "error", "-nostdin", "-y", "-i", v, "-an",
                                "-vf", f"scale=iw*{factor}:ih*{factor}:flags=bicubic",
                                "-c:v", "libx264", "-crf", "12", "-preset", "fast", dst + ".tmp.mp4"],
                               check=True)
                os.replace(dst + ".tmp.mp4", dst)
        ev.log(f"GRID ×{factor}: fsp batch {folder}")
        subprocess.run([a.fsp, "batch", folder, "--out", out], check=False)
        scores = {col: ([], []) for col, _ in ev.FSP_SIGNALS["closure"]}
        rs, widths = [], []
        for n, _, al in clips:
            path = os.path.join(out, n + ".csv")
            if not os.path.exists(path):
                continue
            tr = fsp.Track.load(path).columns()
            words = ev.read_align(al)
            for col, sgn in ev.FSP_SIGNALS["closure"]:
                p, q = ev.word_scores(sgn * tr[col], tr["time_s"], words, "closure")
                scores[col][0].extend(p)
                scores[col][1].extend(q)
            gap, r = refined_gap(mp[n])
            tm = np.arange(len(gap)) / float(mp[n]["fps"])
            rs.append(pearson(np.interp(tm, tr["time_s"], tr["lip_aperture_mm"]), gap))
            widths.append(factor * np.nanmedian(np.linalg.norm(r[:, 61] - r[:, 291], axis=1)))
        rows.append({"input": f"GRID, first {len(clips)} clips, ×{factor}" +
                     (" (bicubic)" if factor > 1 else ""),
                     "tracked": f"{360 * factor}×{288 * factor}, fsp's default downscale",
                     "mouth_px": float(np.median(widths)), "r": float(np.nanmedian(rs)),
                     "auc_closure": ev.auc(*scores["lip_closure"]),
                     "auc_aperture": ev.auc(*scores["lip_aperture_mm"])})
    if a.video:
        name = os.path.splitext(os.path.basename(a.video))[0]
        d = np.load(os.path.join(a.work, "mediapipe", name + ".npz"))
        m = {k: d[k] for k in d.files}
        gap, r = refined_gap(m)
        width = float(np.nanmedian(np.linalg.norm(r[:, 61] - r[:, 291], axis=1)))
        tm = np.arange(len(gap)) / float(m["fps"])
        for k in (1, 3, 6):
            csv_path = os.path.join(res_dir, f"{name}-d{k}.csv")
            if not os.path.exists(csv_path):
                ev.log(f"{name} at --downscale {k}")
                subprocess.run([a.fsp, "track", a.video, "--downscale", str(k), "--out", csv_path,
                                "--quiet"], check=True)
            tr = fsp.Track.load(csv_path).columns()
            w, h = (int(x) for x in m["size"])
            rows.append({"input": f"{name} ({w}×{h})", "tracked": f"--downscale {k} "
                         f"({w // k}×{h // k})", "mouth_px": width / k,
                         "r": pearson(np.interp(tm, tr["time_s"], tr["lip_aperture_mm"]), gap)})
    about = ("Each input tracked as a user runs fsp; mouth width: the median of refined "
             "FaceMesh's 61–291 distance at the tracked resolution; r: the median over clips "
             "of the Pearson correlation of fsp's `lip_aperture_mm` with refined FaceMesh's "
             "inner-lip gap (13–14, over the eye-corner distance), frame by frame. Closure AUCs "
             "as in `eval/README.md` (GRID only). Command: `eval/resolution.py` (run by "
             "`eval/closure.sh`).")
    with open(a.out + ".tmp", "w") as f:
        json.dump({"about": about, "rows": rows}, f, indent=1)
    os.replace(a.out + ".tmp", a.out)
    for row in rows:
        print(row)


if __name__ == "__main__":
    main()
