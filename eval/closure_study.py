#!/usr/bin/env python3
"""Where lip closure is lost: the study of docs/closure.md, on the tracks and MediaPipe outputs
that eval/evaluate.py left in its --work folder.

Usage (eval/closure.sh runs it after eval/run.sh):
    closure_study.py --work target/eval --grid ../shared/data/grid-s1 [--out docs/closure.md]
                     [--figures docs] [--resolution target/eval-resolution/results.json]

It measures, on the same words and windows as eval/evaluate.py:
  - an oracle: pose and model modes fitted per frame to MediaPipe's refined landmarks (and to
    FaceLandmarker's), scored by the same tests: the modes' weights and the fitted shape's own
    inner-lip gap; once with every landmark weighted alike, once with the pose from every
    landmark and the modes from the 40 lip landmarks alone;
  - which negative words score as high as the bilabials, for fsp and MediaPipe's refined gap;
  - the tracked model's inner-lip aperture against the refined gap, frame by frame (Pearson r per
    clip), with plots of a few clips;
  - (--resolution) the resolution runs of eval/resolution.py;
  - why the default path (each clip adapted on its own) loses against one subject per speaker:
    each clip's FSP offset against the speaker path, and whether the adapted shapes tell one
    person from another well enough to group a folder by speaker (--others: videos of other
    people).
"""

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import evaluate as ev  # noqa: E402

ROOT = ev.ROOT


def oracle_signals(mesh, mu, phi, names):
    """{signal name: per-frame values (NaN where no face)} of the oracle fits to `mesh`."""
    ok = ~np.isnan(mesh[:, :468]).any((1, 2))
    out = {}
    L = mesh[ok, :468].astype(float)
    if len(L) < 3:
        return out
    for label, idx in (("all landmarks", np.arange(468)), ("lips", np.array(ev.LIPS))):
        a, X, _ = ev.head_frame_fit(L, mu, phi, idx)
        gap = ev.inner_gap(X, dims=3)
        for j, name in enumerate(names[: phi.shape[0]]):
            v = np.full(len(mesh), np.nan)
            v[ok] = a[:, j]
            out[(label, name)] = v
        v = np.full(len(mesh), np.nan)
        v[ok] = gap
        out[(label, "gap")] = v
    return out


def shape_distance(x, y):
    """RMS distance (mm) between two shapes after a similarity alignment of x onto y."""
    mx, my = x.mean(0), y.mean(0)
    A, B = x - mx, y - my
    u, sv, vt = np.linalg.svd(B.T @ A)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    s = (sv * np.diag(d)).sum() / (A ** 2).sum()
    return float(np.sqrt(((s * A @ r.T - B) ** 2).sum(1).mean()))


def pearson(x, y):
    ok = ~(np.isnan(x) | np.isnan(y))
    if ok.sum() < 5 or np.std(x[ok]) == 0 or np.std(y[ok]) == 0:
        return float("nan")
    return float(np.corrcoef(x[ok], y[ok])[0, 1])


def negative_words(values_by_clip, clips, aligns, times, sign):
    """For each negative word of the closure test: its tokens and the share of them scoring
    above the median bilabial onset (signal × sign)."""
    pos, neg, kind, _ = ev.TESTS["closure"]
    pos_scores, by_word = [], {}
    for n, _, al in clips:
        if n not in values_by_clip:
            continue
        sig = sign * values_by_clip[n]
        for s, e, w in aligns[al]:
            if w not in pos and w not in neg:
                continue
            v = sig[ev.window_frames(times[n], s, e, kind)]
            if np.all(np.isnan(v)):
                continue
            x = float(np.nanmax(v))
            if w in pos:
                pos_scores.append(x)
            else:
                by_word.setdefault(w, []).append(x)
    med = float(np.median(pos_scores))
    rows = [(w, len(x), float(np.mean(np.array(x) > med))) for w, x in by_word.items()]
    return sorted(rows, key=lambda r: -r[2])


def oracle_auc(rows, label, k, weighting, signal):
    for lab, kk, w, sig, res in rows:
        if (lab, kk, w) == (label, k, weighting) and signal in sig:
            return next(iter(res.values()))
    return float("nan")


def plot_clips(names, runs, mp, out_png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.6 * len(names)), squeeze=False)
    for ax, n in zip(axes[:, 0], names):
        gap = ev.inner_gap(mp[n]["refined"])
        tm = np.arange(len(gap)) / float(mp[n]["fps"])
        ax.plot(tm, gap, "k",
                label="refined FaceMesh gap 13–14 / eye distance")
        ax.set_ylabel("gap / eye")
        ax2 = ax.twinx()
        for path, colour in (("default", "tab:orange"), ("speaker", "tab:blue")):
            tr = runs[path][n]
            ax2.plot(tr["time_s"], tr["lip_aperture_mm"], color=colour,
                     label=f"fsp lip_aperture_mm ({path})")
        ax2.set_ylabel("mm")
        ax.set_title(n)
        lines = ax.get_legend_handles_labels()
        lines2 = ax2.get_legend_handles_labels()
        ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("s")
    fig.tight_layout()
    fig.savefig(out_png, dpi=80)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", default=os.path.join(ROOT, "target", "eval"))
    ap.add_argument("--grid", required=True)
    ap.add_argument("--out", help="write the study (Markdown) here")
    ap.add_argument("--figures", help="folder for the figure (closure-gap.png)")
    ap.add_argument("--resolution", help="results.json of eval/resolution.py")
    ap.add_argument("--plot-clips", default="bbaf2n,pbav2n,bwbt8p")
    ap.add_argument("--others", nargs="*", default=[],
                    help="videos of other people, for the identity test of the default path")
    a = ap.parse_args()
    import fsp

    clips = ev.grid_clips(a.grid)
    aligns = {al: ev.read_align(al) for _, _, al in clips}
    mp, runs, times = {}, {p: {} for p in ev.PATHS}, {}
    for n, _, _ in clips:
        f = os.path.join(a.work, "mediapipe", n + ".npz")
        csvs = [os.path.join(a.work, f"fsp-{p}", n + ".csv") for p in ev.PATHS]
        if not os.path.exists(f) or not all(os.path.exists(c) for c in csvs):
            continue
        d = np.load(f)
        mp[n] = {k: d[k] for k in d.files}
        times[n] = np.arange(len(mp[n]["mesh"])) / float(mp[n]["fps"])
        for p, c in zip(ev.PATHS, csvs):
            runs[p][n] = fsp.Track.load(c).columns()
    clips = [c for c in clips if c[0] in mp]
    if not clips:
        sys.exit(f"error: {a.work} holds no tracks and MediaPipe outputs of {a.grid}'s clips: "
                 "run eval/run.sh first")
    ev.log(f"{len(clips)} clips")

    model = fsp.SpeechModel.default()
    mu = model.landmark_points("mediapipe468").astype(float)
    phi = np.stack([model.landmark_points("mediapipe468", np.eye(model.n_modes)[k]) - mu
                    for k in range(model.n_modes)]).astype(float)
    names = list(model.mode_names)

    def test_aucs(signals_by_clip, test, sign=1, t=None):
        """The test's AUC of per-clip signals (frame times `t`, default MediaPipe's)."""
        t = t or times
        p_all, q_all = [], []
        for n, _, al in clips:
            if n in signals_by_clip:
                p, q = ev.word_scores(sign * signals_by_clip[n], t[n], aligns[al], test)
                p_all += p
                q_all += q
        return ev.auc(p_all, q_all)

    # 1. Oracles.
    oracle = {}
    for key, label in (("refined", "refined FaceMesh"), ("lmk_mesh", "FaceLandmarker")):
        for k in (4, 6):
            per_clip = {n: oracle_signals(mp[n][key], mu, phi[:k], names) for n, _, _ in clips}
            for sig in per_clip[clips[0][0]]:
                oracle[(label, k) + sig] = {n: v[sig] for n, v in per_clip.items() if sig in v}
        ev.log(f"oracle on {label} done")
    test_signal = {"closure": names[2], "labiodental": names[3], "rounding": names[1],
                   "jaw": names[0]}
    oracle_rows = []
    for (label, k, weighting, sig), values in oracle.items():
        if sig == "gap":
            oracle_rows.append((label, k, weighting, "fitted shape's gap 13–14 (negated)",
                                {"closure": test_aucs(values, "closure", -1)}))
        elif sig in test_signal.values():
            test = [t for t, s in test_signal.items() if s == sig][0]
            oracle_rows.append((label, k, weighting, f"`{sig}` weight", {test: test_aucs(values, test)}))
    mp_gap = {key: {n: ev.inner_gap(mp[n][key]) for n, _, _ in clips} for key, _ in ev.MP_MESHES}

    # 2. Negative words.
    neg = {
        "fsp `lip_closure`, default path": negative_words(
            {n: runs["default"][n]["lip_closure"] for n in runs["default"]}, clips, aligns,
            {n: runs["default"][n]["time_s"] for n in runs["default"]}, 1),
        "fsp `lip_closure`, speaker path": negative_words(
            {n: runs["speaker"][n]["lip_closure"] for n in runs["speaker"]}, clips, aligns,
            {n: runs["speaker"][n]["time_s"] for n in runs["speaker"]}, 1),
        "refined FaceMesh gap (negated)": negative_words(mp_gap["refined"], clips, aligns, times,
                                                         -1),
    }

    # 3. Frame-by-frame correlation with the refined gap.
    corr = {}
    for path in ev.PATHS:
        for col in ("lip_aperture_mm", "lip_closure"):
            rs = [pearson(np.interp(times[n], runs[path][n]["time_s"], runs[path][n][col]),
                          mp_gap["refined"][n]) for n, _, _ in clips]
            corr[(path, col)] = rs
    rs = [pearson(mp_gap["mesh"][n], mp_gap["refined"][n]) for n, _, _ in clips]
    corr[("MediaPipe", "FaceMesh (unrefined) gap")] = rs
    rs = [pearson(mp_gap["lmk_mesh"][n], mp_gap["refined"][n]) for n, _, _ in clips]
    corr[("MediaPipe", "FaceLandmarker gap")] = rs
    plotted = [n for n in a.plot_clips.split(",") if n in mp]
    if a.figures and plotted:
        os.makedirs(a.figures, exist_ok=True)
        plot_clips(plotted, runs, mp, os.path.join(a.figures, "closure-gap.png"))

    # 4. The default path against the speaker path: per-clip offsets.
    cols = [test_signal[t] for t in ("jaw", "rounding", "closure", "labiodental")]
    offsets = {c: [] for c in cols}
    firsts = {c: [] for c in cols}
    first_default = {c: [] for c in cols}
    spread = {c: [] for c in cols}
    for n, _, _ in clips:
        d, sp = runs["default"][n], runs["speaker"][n]
        if np.isnan(sp[cols[0]][:3]).all() or np.isnan(d[cols[0]][:3]).all():
            continue
        for c in cols:
            offsets[c].append(float(np.nanmean(d[c] - sp[c])))
            firsts[c].append(float(np.nanmean(sp[c][:3])))
            first_default[c].append(float(np.nanmean(d[c][:3])))
            spread[c].append(float(np.nanstd(sp[c])))

    # 5. Identity: can the adapted shapes group a folder by speaker?
    identity = None
    if a.others:
        shapes, is_grid = [], []
        for n, v, _ in clips[:40]:
            shapes.append(np.asarray(fsp.adapt(None, v).mean, float))
            is_grid.append(True)
        for v in a.others:
            shapes.append(np.asarray(fsp.adapt(None, v).mean, float))
            is_grid.append(False)
        mu_vertices = np.asarray(model.mean, float)
        sel = mu_vertices[:, 1] < np.quantile(mu_vertices[:, 1], 0.5)
        g = np.array(is_grid)
        identity = {}
        for label, mask in (("whole face", np.ones(len(sel), bool)), ("upper half", sel)):
            D = np.array([[shape_distance(x[mask], y[mask]) for y in shapes] for x in shapes])
            iu = np.triu_indices(g.sum(), 1)
            same = D[np.ix_(g, g)][iu]
            cross = D[np.ix_(g, ~g)].ravel()
            oo = D[np.ix_(~g, ~g)][np.triu_indices((~g).sum(), 1)]
            identity[label] = (same.max(), np.percentile(same, 95), cross.min(), oo.min())
        ev.log("identity test done")

    # The report.
    n_words = sum(len(aligns[al]) for _, _, al in clips)
    L = []
    add = L.append
    add("# Where lip closure is lost")
    add("")
    add(f"Written by `eval/closure.sh` from the tracks and MediaPipe outputs of `eval/run.sh` "
        f"({len(clips)} GRID s1 clips, {n_words} words; the tests, words and windows of "
        "`eval/README.md`).")
    add("")
    add("## Closure AUC of each signal")
    add("")
    add("| signal | closure AUC |")
    add("|---|---|")
    for path in ev.PATHS:
        for col, sgn in ev.FSP_SIGNALS["closure"]:
            vals = {n: runs[path][n][col] for n in runs[path]}
            tt = {n: runs[path][n]["time_s"] for n in runs[path]}
            add(f"| fsp {path} path, `{'' if sgn > 0 else '-'}{col}` | "
                f"{ev.fmt(test_aucs(vals, 'closure', sgn, tt))} |")
    for key, label in ev.MP_MESHES:
        add(f"| MediaPipe {label}, inner-lip gap 13–14 (negated) | "
            f"{ev.fmt(test_aucs(mp_gap[key], 'closure', -1))} |")
    add("")
    add("## Oracle: the model fitted to MediaPipe's landmarks, frame by frame")
    add("")
    add("Per frame a similarity pose (from all 468 landmarks, x, y, z) and the model's first k "
        "modes, with one constant identity offset per clip; modes from all landmarks alike, or "
        "from the 40 lip landmarks alone. Scored by the test of each mode (closure: `lip_closure`"
        " and the fitted shape's own inner-lip gap; labiodental: `lip_raising`; rounding: "
        "`lip_rounding`; jaw: `jaw_opening`).")
    add("")
    add("| landmarks | modes | modes fitted to | signal | test | AUC |")
    add("|---|---|---|---|---|---|")
    for label, k, weighting, sig, res in oracle_rows:
        for test, val in res.items():
            add(f"| {label} | {k} | {weighting} | {sig} | {test} | {ev.fmt(val)} |")
    add("")
    add("## Negative words that score as high as the bilabials")
    add("")
    add("Share of each negative word's tokens whose onset score is above the median bilabial "
        "onset's (0.5 would be indistinguishable from a bilabial); the ten highest.")
    add("")
    heads = list(neg)
    add("| rank | " + " | ".join(heads) + " |")
    add("|---|" + "---|" * len(heads))
    for i in range(10):
        cells = []
        for h in heads:
            if i < len(neg[h]):
                w, cnt, share = neg[h][i]
                cells.append(f"{w} ({cnt}): {share:.2f}")
            else:
                cells.append("")
        add(f"| {i + 1} | " + " | ".join(cells) + " |")
    add("")
    add("## Frame by frame against the refined gap")
    add("")
    add("Pearson r per clip between each signal and refined FaceMesh's inner-lip gap (13–14, "
        "divided by the eye-corner distance), over the clip's frames.")
    add("")
    add("| signal | median r | 10th percentile | 90th percentile |")
    add("|---|---|---|---|")
    for (who, col), rs in corr.items():
        rs = np.array([r for r in rs if not np.isnan(r)])
        if rs.size:
            add(f"| {who}: `{col}` | {np.median(rs):.3f} | {np.percentile(rs, 10):.3f} | "
                f"{np.percentile(rs, 90):.3f} |")
    if a.figures and plotted:
        add("")
        add(f"![fsp's aperture against the refined gap on {', '.join(plotted)}](closure-gap.png)")
    if a.resolution and os.path.exists(a.resolution):
        res = json.load(open(a.resolution))
        add("")
        add("## Resolution")
        add("")
        add(res["about"])
        add("")
        add("| input | tracked at | mouth width (px) | r with refined gap | closure AUC "
            "`lip_closure` | closure AUC `-lip_aperture_mm` |")
        add("|---|---|---|---|---|---|")
        for row in res["rows"]:
            add(f"| {row['input']} | {row['tracked']} | {row['mouth_px']:.0f} | "
                f"{ev.fmt(row.get('r'))} | {ev.fmt(row.get('auc_closure'))} | "
                f"{ev.fmt(row.get('auc_aperture'))} |")
    add("")
    add("## The default path against one subject per speaker")
    add("")
    add("Per clip: the mean difference of each FSP between the default path (adapted on the clip's "
        "own first face) and the speaker path (one subject for the speaker), and the speaker "
        "path's FSP on the clip's first three frames (the adaptation frame's state).")
    add("")
    add("| FSP | offset: mean (σ) | offset: std over clips (σ) | FSP's std within a clip (σ) | "
        "r(offset, speaker path's first frames) | default path's first frames: std over clips (σ) |")
    add("|---|---|---|---|---|---|")
    for c in cols:
        o, f = np.array(offsets[c]), np.array(firsts[c])
        add(f"| `{c}` | {o.mean():.2f} | {o.std():.2f} | {np.mean(spread[c]):.2f} | "
            f"{np.corrcoef(o, f)[0, 1]:.2f} | {np.std(first_default[c]):.2f} |")
    if identity:
        add("")
        add(f"Identity: the adapted shape (`fsp.adapt`, μ_new) of the first 40 GRID s1 clips and "
            f"of {len(a.others)} videos of other people ({', '.join(os.path.basename(v) for v in a.others)}), "
            "RMS distance in mm after a similarity alignment:")
        add("")
        add("| vertices | same speaker: largest | same speaker: 95th percentile | "
            "s1 against another: smallest | two others: smallest |")
        add("|---|---|---|---|---|")
        for label, (mx, p95, cmin, omin) in identity.items():
            add(f"| {label} | {mx:.2f} | {p95:.2f} | {cmin:.2f} | {omin:.2f} |")
    add("")
    add("## Reading")
    add("")
    fsp_closure = {path: test_aucs({n: runs[path][n]["lip_closure"] for n in runs[path]},
                                   "closure", 1,
                                   {n: runs[path][n]["time_s"] for n in runs[path]})
                   for path in ev.PATHS}
    best6 = oracle_auc(oracle_rows, "refined FaceMesh", 6, "lips", "lip_closure")
    best4 = max(oracle_auc(oracle_rows, "refined FaceMesh", 4, w, "lip_closure")
                for w in ("all landmarks", "lips"))
    ref_gap = test_aucs(mp_gap["refined"], "closure", -1)
    add(f"- Given MediaPipe's refined landmarks, the four-mode model's `lip_closure` reaches "
        f"{best4:.3f} at best, against {ref_gap:.3f} for the refined gap itself; with the two "
        f"further modes of the model (`jaw_advance`, `residual`) fitted to the lips it reaches "
        f"{best6:.3f}. The four speech modes cannot make every lip shape of speech, and what they "
        "cannot make is pushed into `lip_closure`: the closure FSP is then contaminated, whoever "
        "tracks it. Tracking the six modes did not lift the photometric tracker's `lip_closure` "
        "(by less than 0.01, `docs/design-notes.md`): what the oracle has and the pixels lack is "
        "the lips' landmark information itself. fsp now reads it: the landmark term draws the "
        f"model's lips to Face Landmarker's on every frame (`docs/tracking.md`), and fsp's "
        f"`lip_closure` reaches {fsp_closure['default']:.3f} (default path) and "
        f"{fsp_closure['speaker']:.3f} (speaker path), still below the four-mode oracle; a larger "
        "weight lifts it further at the labiodentals' cost (`docs/design-notes.md`).")
    add("- The negative words that pass for bilabials in fsp's `lip_closure` are those with lip "
        "rounding or protrusion towards closure ([w] of *white*, *one*, *with*, *y*; [r] of "
        "*red*, *green*); the refined gap keeps them apart.")
    add("- fsp's `lip_aperture_mm` follows the refined gap frame by frame about as closely as "
        "MediaPipe's own landmark sets do (median r above); what it lacks is the last millimetre, "
        "where contact is decided: in the figure, where the refined gap drops to zero at a "
        "closure, fsp's aperture often stays up to two millimetres open. Doubling GRID's resolution does not change the closure AUCs "
        "and the LatentSync clip's correlation hardly changes between `--downscale` 1 and 6 "
        "(Resolution): the limit is not the pixels.")
    add("- The default path's FSP carry the clip's adaptation frame as their zero: the offset "
        "against the speaker path follows the speaker path's own state on those frames (r "
        "above), while the default path always reads the rest FSP there. Grouping a folder by "
        "speaker automatically would remove it, but the adapted shapes of one speaker's clips "
        "are not reliably closer to each other than to another person's (Identity), so fsp "
        "does not group folders: a manifest's `speaker` column does it.")
    report = "\n".join(L) + "\n"
    print(report)
    if a.out:
        with open(a.out + ".tmp", "w") as f:
            f.write(report)
        os.replace(a.out + ".tmp", a.out)
        ev.log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
