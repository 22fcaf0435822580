#!/usr/bin/env python3
"""fsp on real speech, side by side with MediaPipe: word-level phonetic discrimination (ROC AUC),
model fidelity, landmark agreement, speed and memory. One run prints the whole table and writes
it as Markdown.

Usage (eval/run.sh sets up both Pythons and calls this):
    evaluate.py --mp-python .venv-eval/bin/python --task face_landmarker.task
                [--grid DIR ...] [--video FILE ...] [--clips N | --ci eval/ci.json]
                [--work DIR] [--out docs/benchmarks.md] [--jobs N] [--speed-clips N]

--grid DIR: a folder of GRID clips of one speaker (``video/*.mpg`` + ``align/*.align``, or the
clips and .align files side by side); repeat it for more speakers. fsp runs in two paths:
  - default: every clip as a user runs fsp, ``fsp batch FOLDER --out OUT`` and nothing else (each
    clip adapted on its own);
  - speaker: each speaker's clips with one subject, from a manifest's ``speaker`` column: `fsp
    batch` adapts it on the first face of the speaker's first clip (sorted by name) and re-poses
    it on each clip's first face.
--video FILE: a video without alignments (fidelity, agreement and speed only), tracked on its own.

With --out docs/benchmarks.md (the full run of eval/run.sh; not with --ci) the README's accuracy
and speed tables, between its `<!-- eval:accuracy -->` and `<!-- eval:speed -->` markers and
their `<!-- /eval:... -->` ends, are rewritten from the same run.

Runs in a Python with numpy and fsp (the fsp-speech wheel); MediaPipe runs in --mp-python
(mediapipe==0.10.21) through eval/mp_worker.py. Tracking results and MediaPipe outputs are
cached under --work, so a second run only recomputes the tables.
"""

import argparse
import csv
import datetime
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# --- word classes (eval/README.md gives the phonetics) -------------------------------------
LETTERS_NO_LABIAL = list("acdeghijklnoqrstuxyz")
BILABIAL = {"bin", "blue", "by", "place", "please", "b", "p"}
NO_LABIAL = {"lay", "set", "green", "red", "white", "at", "in", "with", "again", "now", "soon",
             "zero", "one", "two", "three", "six", "eight", "nine", *LETTERS_NO_LABIAL}
LABIODENTAL = {"four", "five", "v"}
ROUNDED = {"two", "blue", "q", "u", "soon", "o"}
SPREAD = {"three", "green", "please", "e", "b", "c", "d", "g", "p", "t", "v", "bin", "in"}
OPEN = {"at", "by", "i", "five", "nine", "white", "y", "now", "r"}
CLOSE = {"three", "green", "e", "please", "b", "c", "d", "g", "p", "t", "v", "two", "blue", "q",
         "u", "soon", "bin", "in"}
# name: (positives, negatives, window, fsp signal)
TESTS = {
    "closure": (BILABIAL, NO_LABIAL, "onset", "lip_closure"),
    "labiodental": (LABIODENTAL, BILABIAL, "onset", "lip_raising"),
    "rounding": (ROUNDED, SPREAD, "middle", "lip_rounding"),
    "jaw": (OPEN, CLOSE, "middle", "jaw_opening"),
}
# fsp's signals for each test: (CSV column, sign); the first is the test's FSP.
FSP_SIGNALS = {
    "closure": [("lip_closure", 1), ("lip_aperture_mm", -1)],
    "labiodental": [("lip_raising", 1)],
    "rounding": [("lip_rounding", 1)],
    "jaw": [("jaw_opening", 1)],
}
# The targets of issue #29, by (test, fsp signal).
TARGETS = {("closure", "lip_closure"): 0.90, ("closure", "lip_aperture_mm"): 0.88,
           ("labiodental", "lip_raising"): 0.88, ("rounding", "lip_rounding"): 0.87,
           ("jaw", "jaw_opening"): 0.87}
# The two ways fsp is run (see the docstring).
PATHS = ("default", "speaker")
# MediaPipe's landmark sets: npz key, label.
MP_MESHES = (("mesh", "FaceMesh"), ("refined", "refined FaceMesh"),
             ("lmk_mesh", "FaceLandmarker"))
SKIP_WORDS = {"sil", "sp"}

# MediaPipe FaceMesh indices.
LIPS = [61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291, 409, 270, 269, 267, 0, 37, 39, 40,
        185, 78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81,
        80, 191]
EYES = (33, 263)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


# --- data -----------------------------------------------------------------------------------
def grid_clips(folder):
    """[(name, video, align)] of a GRID speaker folder."""
    if not os.path.isdir(folder):
        sys.exit(f"error: --grid {folder}: no such folder (give a folder of GRID clips with "
                 "video/NAME.mpg and align/NAME.align)")
    vdir = os.path.join(folder, "video") if os.path.isdir(os.path.join(folder, "video")) else folder
    adir = os.path.join(folder, "align") if os.path.isdir(os.path.join(folder, "align")) else folder
    out = []
    for f in sorted(os.listdir(vdir)):
        stem, ext = os.path.splitext(f)
        if ext.lower() not in (".mpg", ".mp4", ".mov", ".avi", ".mkv"):
            continue
        al = os.path.join(adir, stem + ".align")
        if os.path.exists(al):
            out.append((stem, os.path.join(vdir, f), al))
    if not out:
        sys.exit(f"error: {folder}: no clip with a matching .align file (expected video/NAME.mpg"
                 " and align/NAME.align, or both side by side)")
    return out


class AlignError(ValueError):
    """A GRID .align file that cannot be read."""


def read_align(path):
    """[(start_s, end_s, word)] without sil/sp (GRID times: 1/1000 of a 25 fps frame).

    Raises AlignError naming the file and line for a malformed line (or undecodable bytes).
    """
    try:
        with open(path, encoding="utf-8") as f:
            return parse_align(f.read(), path)
    except UnicodeDecodeError as e:
        raise AlignError(f"{path}: not a text file ({e})") from None


def parse_align(text, path="<align>"):
    """read_align on the text of a file."""
    words = []
    for n, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if (len(parts) != 3 or not all(re.fullmatch(r"[0-9]+", x) for x in parts[:2])
                or int(parts[1]) < int(parts[0])):
            raise AlignError(f"{path}:{n}: expected 'START END WORD' with integer times "
                             f"(1/25000 s), START <= END; got {line.strip()!r}")
        s, e, w = int(parts[0]) / 25000.0, int(parts[1]) / 25000.0, parts[2].lower()
        if w not in SKIP_WORDS:
            words.append((s, e, w))
    return words


def window_frames(t, start, end, kind):
    """Indices of frames (times t) in a word's scoring window."""
    if kind == "onset":
        lo, hi = start - 0.060, start + 0.100
    else:
        d = end - start
        lo, hi = start + 0.2 * d, end - 0.2 * d
    idx = np.nonzero((t >= lo - 1e-9) & (t <= hi + 1e-9))[0]
    if idx.size == 0:  # a window shorter than a frame: the nearest frame
        idx = np.array([int(np.argmin(np.abs(t - 0.5 * (lo + hi))))])
    return idx


def auc(pos, neg):
    """ROC AUC of scores pos against neg (ties count half)."""
    pos, neg = np.asarray(pos, float), np.asarray(neg, float)
    if pos.size == 0 or neg.size == 0:
        return float("nan")
    gt = (pos[:, None] > neg[None, :]).sum()
    eq = (pos[:, None] == neg[None, :]).sum()
    return float((gt + 0.5 * eq) / (pos.size * neg.size))


# --- running the two systems ------------------------------------------------------------------
def batch_options(jobs, textures, options):
    """The fsp batch options the evaluation was asked for (none by default)."""
    extra = [] if jobs is None else ["--jobs", str(jobs)]
    return extra + ([] if textures == "single" else ["--textures", textures]) + list(options)


def read_summary(out, returncode):
    if returncode not in (0, 1):
        sys.exit(f"error: fsp batch exited with {returncode}")
    summary = {}
    with open(os.path.join(out, "summary.csv")) as f:
        for row in csv.DictReader(f):
            summary[os.path.splitext(os.path.basename(row["video"]))[0]] = row
    return summary


def run_fsp_default(fsp_bin, speakers, videos, work, extra):
    """The default path: every clip in one folder (links), `fsp batch FOLDER --out OUT`."""
    folder = os.path.join(work, "clips")
    os.makedirs(folder, exist_ok=True)
    for v in [v for clips in speakers for _, v, _ in clips] + list(videos):
        link = os.path.join(folder, os.path.basename(v))
        if not os.path.lexists(link):
            os.symlink(os.path.abspath(v), link)
    out = os.path.join(work, "fsp-default")
    cmd = [fsp_bin, "batch", folder, "--out", out] + extra
    log(f"default path: {' '.join(cmd)}")
    return out, read_summary(out, subprocess.run(cmd).returncode)


def run_fsp_speaker(fsp_bin, speakers, work, extra):
    """The speaker path: one subject per speaker, from a manifest's `speaker` column (`fsp
    batch` adapts each speaker on the first face of its first clip and re-poses it on each)."""
    out = os.path.join(work, "fsp-speaker")
    os.makedirs(out, exist_ok=True)
    rows = [(v, f"speaker{k}") for k, clips in enumerate(speakers) for _, v, _ in clips]
    manifest = os.path.join(work, "manifest.csv")
    with open(manifest, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["video", "speaker"])
        w.writerows([os.path.abspath(v), s] for v, s in rows)
    cmd = [fsp_bin, "batch", manifest, "--out", out] + extra
    log(f"speaker path, {len(rows)} videos: {' '.join(cmd)}")
    return out, read_summary(out, subprocess.run(cmd).returncode)


def run_mediapipe(mp_python, task, video, cache):
    if not os.path.exists(cache):
        cmd = [mp_python, os.path.join(HERE, "mp_worker.py"), video, "--facemesh", "--refined",
               "--landmarker", task, "--out", cache + ".tmp.npz"]
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if r.returncode != 0:
            sys.exit(f"error: MediaPipe failed on {video}:\n{r.stderr[-2000:]}")
        os.replace(cache + ".tmp.npz", cache)
    d = np.load(cache)
    return {k: d[k] for k in d.files}


# Runs argv[1:], passes its stdout through, and prints its wall seconds and peak RSS (KiB) as one
# JSON line on stderr. A child's ru_maxrss starts from what its parent held when it forked (the
# exec takes the old address space's high-water mark), so the timed process is started from this
# small launcher rather than from the evaluation, which holds every clip's landmarks.
LAUNCHER = """
import json, os, subprocess, sys, time
t0 = time.perf_counter()
p = subprocess.Popen(sys.argv[1:], stderr=subprocess.DEVNULL)
_, status, ru = os.wait4(p.pid, 0)
json.dump({"wall": time.perf_counter() - t0, "maxrss_kib": ru.ru_maxrss,
           "code": os.waitstatus_to_exitcode(status)}, sys.stderr)
"""


def timed(cmd):
    """Runs cmd; (wall seconds, peak RSS MiB of the process, stdout)."""
    r = subprocess.run([sys.executable, "-c", LAUNCHER] + cmd, capture_output=True, text=True)
    try:
        info = json.loads(r.stderr.strip().splitlines()[-1])
    except (ValueError, IndexError):
        sys.exit(f"error: timing {' '.join(cmd)} failed: {r.stderr[-2000:]}")
    if info["code"] != 0:
        sys.exit(f"error: {' '.join(cmd)} exited with {info['code']}")
    return info["wall"], info["maxrss_kib"] / 1024.0, r.stdout


def long_input(clips, work):
    """The clips concatenated into one video (ffmpeg's concat filter, H.264 at CRF 12) for the
    speed table: (name, path, frames)."""
    path = os.path.join(work, "long", f"first{len(clips)}.mp4")
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        cmd = ["ffmpeg", "-v", "error", "-nostdin", "-y"]
        for _, v, _ in clips:
            cmd += ["-i", v]
        cmd += ["-filter_complex", "".join(f"[{i}:v:0]" for i in range(len(clips))) +
                f"concat=n={len(clips)}:v=1:a=0[v]", "-map", "[v]", "-c:v", "libx264",
                "-crf", "12", "-preset", "fast", path + ".tmp.mp4"]
        subprocess.run(cmd, check=True)
        os.replace(path + ".tmp.mp4", path)
    out = subprocess.run(["ffprobe", "-v", "error", "-select_streams", "v:0", "-count_frames",
                          "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0", path],
                         capture_output=True, text=True, check=True)
    return f"{clips[0][0]}…{clips[-1][0]} ({len(clips)} clips)", path, int(out.stdout.strip())


def speed_runs(fsp_bin, mp_python, task, clips, work):
    """Whole-process ms per frame and peak memory, the systems alternating clip by clip."""
    rows = []
    for name, video, n_frames in clips:
        tmp = os.path.join(work, "speed")
        os.makedirs(tmp, exist_ok=True)
        res = {}
        wall, rss, _ = timed([fsp_bin, "track", video, "--out", os.path.join(tmp, name + ".csv"),
                              "--quiet"])
        res["fsp track"] = (wall, rss, None)
        for kind, args in (("MediaPipe FaceMesh", ["--facemesh"]),
                           ("MediaPipe FaceLandmarker", ["--landmarker", task])):
            wall, rss, out = timed([mp_python, os.path.join(HERE, "mp_worker.py"), video] + args)
            info = json.loads(out.strip().splitlines()[-1])
            inner = info["facemesh_s"] if "--facemesh" in args else info["landmarker_s"]
            res[kind] = (wall, rss, inner / max(info["frames"], 1))
        rows.append((name, n_frames, res))
    return rows


# --- signals ----------------------------------------------------------------------------------
def gap_label(mesh_label):
    return f"inner-lip gap 13-14 ({mesh_label})"


def mp_signals(mp):
    """MediaPipe's signals: each landmark set's inner-lip gap and mouth width (divided by the
    outer-eye-corner distance) and the mouth, jaw and cheek blendshapes."""
    sig = {}
    for key, label in MP_MESHES:
        m = mp[key][:, :, :2].astype(float)
        eye = np.linalg.norm(m[:, EYES[0]] - m[:, EYES[1]], axis=1)
        sig[gap_label(label)] = inner_gap(m)
        sig[f"mouth width 61-291 ({label})"] = np.linalg.norm(m[:, 61] - m[:, 291], axis=1) / eye
    for j, name in enumerate(mp["blend_names"]):
        name = str(name)
        if name.startswith(("mouth", "jaw", "cheekPuff")):
            sig[name] = mp["blend"][:, j].astype(float)
    return sig


def word_scores(signal, t, words, test):
    """The test's positive and negative words' scores: the signal's maximum in each word's
    window."""
    pos, neg, kind, _ = TESTS[test]
    p, n = [], []
    for s, e, w in words:
        if w not in pos and w not in neg:
            continue
        v = signal[window_frames(t, s, e, kind)]
        if np.all(np.isnan(v)):
            continue
        x = float(np.nanmax(v))
        if w in pos:
            p.append(x)
        if w in neg:
            n.append(x)
    return p, n


# --- model fidelity ---------------------------------------------------------------------------
def procrustes(src, dst):
    """Per frame similarity (s, R, t) with dst ≈ s R src + t; src (F,n,3), dst (F,n,3)."""
    ms, md = src.mean(1, keepdims=True), dst.mean(1, keepdims=True)
    a, b = src - ms, dst - md
    u, sv, vt = np.linalg.svd(np.einsum("fni,fnj->fij", b, a))
    d = np.sign(np.linalg.det(u @ vt))
    fix = np.ones((len(d), 3))
    fix[:, 2] = d
    r = (u * fix[:, None, :]) @ vt
    s = (sv * fix).sum(1) / (a ** 2).sum((1, 2))
    t = md[:, 0] - s[:, None] * np.einsum("fij,fj->fi", r, ms[:, 0])
    return s, r, t


def head_frame_fit(L, mu, phi, fit_idx):
    """Per frame a similarity pose from every landmark, then the modes' weights from the
    landmarks `fit_idx`, alternating, with one constant shape offset per clip (the speaker's
    identity, which the model's mean does not have). L (F, n, 3) pixels; mu (n, 3) and phi
    (k, n, 3) mm. Returns the weights (F, k), the fitted shape and the landmarks, both in the
    head's frame (F, n, 3)."""
    k = phi.shape[0]
    A = phi[:, fit_idx].reshape(k, -1).T
    a = np.zeros((len(L), k))
    c = np.zeros_like(mu)
    for _ in range(15):
        shape = mu + c + np.einsum("fk,knj->fnj", a, phi)
        s, r, t = procrustes(shape, L)
        P = np.einsum("fji,fnj->fni", r, L - t[:, None, :]) / s[:, None, None]  # head frame
        c = (P - mu - np.einsum("fk,knj->fnj", a, phi)).mean(0)
        y = (P - mu - c)[:, fit_idx].reshape(len(L), -1)
        a = np.linalg.lstsq(A, y.T, rcond=None)[0].T
    return a, mu + c + np.einsum("fk,knj->fnj", a, phi), P


def inner_gap(points, dims=2):
    """The inner-lip gap (landmarks 13–14) over the outer-eye-corner distance (33–263), per
    frame, of MediaPipe points (F, n, ≥dims): in the image (x, y: dims=2) or in 3-D (dims=3,
    e.g. a fitted shape in the head's frame)."""
    m = points[:, :, :dims].astype(float)
    eye = np.linalg.norm(m[:, EYES[0]] - m[:, EYES[1]], axis=1)
    return np.linalg.norm(m[:, 13] - m[:, 14], axis=1) / eye


def fidelity(mesh, mu, phi):
    """1 - residual / total variance of the 40 lip landmarks in the head's frame.

    mesh: (F, 468, 3) MediaPipe pixels (x right, y down, z away from the camera); mu (468, 3)
    and phi (k, 468, 3) the model's landmark points and mode bases (mm; also right-handed with
    y down, so a rotation, scale and shift take one to the other). Per frame a similarity
    pose and k mode weights are fitted to all 468 points, with one constant shape offset per
    clip (the speaker's identity, which the model's mean does not have); the lips are then taken
    into the head's frame (the pose undone). Returns (fidelity, frames used).
    """
    ok = ~np.isnan(mesh).any((1, 2))
    L = mesh[ok].astype(float)
    if len(L) < 3:
        return float("nan"), 0
    _, X, P = head_frame_fit(L, mu, phi, np.arange(len(mu)))
    resid = P - X
    lip = P[:, LIPS]
    total = ((lip - lip.mean(0)) ** 2).sum()
    return float(1.0 - (resid[:, LIPS] ** 2).sum() / total), int(len(L))


def real_video_row(track, dist, refined, size):
    """The real-video agreement figures of one clip: `track` its columns, `dist` the per-frame
    lip distance over the eye-corner distance (NaN where fsp or FaceMesh has no face), `refined`
    refined FaceMesh's points (F, 478, 3) on the same frames, `size` the frame's (w, h)."""
    seen = ~np.isnan(refined[:, :, :2]).any((1, 2))
    lost = seen & np.isnan(track["jaw_opening"][: len(seen)])
    ok = seen & ~lost & ~np.isnan(dist)
    lips = refined[:, LIPS, :2]
    with np.errstate(invalid="ignore"):
        inside = seen & ((lips >= 0) & (lips <= np.asarray(size, float))).all((1, 2))
    fsp_vals = np.stack([track[c][: len(seen)] for c in
                         ("jaw_opening", "lip_rounding", "lip_closure", "lip_raising")], 1)
    scored = inside & ~lost
    return {"frames": int(seen.sum()), "mean": float(np.mean(dist[ok])) if ok.any() else np.nan,
            "over5": float(np.mean(dist[ok] > 0.05)) if ok.any() else np.nan,
            "lost": int(lost.sum()), "lost_share": float(lost.sum() / max(seen.sum(), 1)),
            "beyond": float(np.mean((np.abs(fsp_vals[scored]) > 2.7).any(1)))
            if scored.any() else np.nan}


# --- the report ---------------------------------------------------------------------------------
def machine():
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            m = re.search(r"model name\s*:\s*(.*)", f.read())
            cpu = m.group(1).strip() if m else cpu
    except OSError:
        pass
    return f"{platform.system()} {platform.machine()}, {cpu}, {os.cpu_count()} cores, no GPU used"


def versions(fsp_bin, mp_python):
    v = {}
    v["fsp"] = subprocess.run([fsp_bin, "--version"], capture_output=True,
                              text=True).stdout.strip().removeprefix("fsp ")
    try:
        v["fsp commit"] = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                                         capture_output=True, text=True).stdout.strip() or "?"
    except OSError:
        v["fsp commit"] = "?"
    v["mediapipe"] = subprocess.run(
        [mp_python, "-c", "import mediapipe; print(mediapipe.__version__)"],
        capture_output=True, text=True).stdout.strip()
    v["python"] = platform.python_version()
    ff = subprocess.run(["ffmpeg", "-version"], capture_output=True, text=True).stdout
    v["ffmpeg"] = ff.split("\n")[0].replace("ffmpeg version ", "").split(" ")[0]
    return v


def fmt(x, d=3):
    return "—" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{d}f}"


# --- the README's two tables ------------------------------------------------------------------
README = os.path.join(ROOT, "README.md")
# The README's tables follow the report written here (the full run's, not --ci's).
BENCHMARKS = os.path.join(ROOT, "docs", "benchmarks.md")
README_TABLES = ("accuracy", "speed")
TEST_LABELS = {"closure": "bilabial closure", "labiodental": "labiodental [f v]",
               "rounding": "lip rounding", "jaw": "jaw opening"}


def readme_markers(name):
    return f"<!-- eval:{name} -->", f"<!-- /eval:{name} -->"


def check_readme_markers(text, path=README):
    """Exits with a message unless `text` holds each table's markers once, in order."""
    for name in README_TABLES:
        start, end = readme_markers(name)
        i, j = text.find(start), text.find(end)
        if text.count(start) != 1 or text.count(end) != 1 or j < i:
            sys.exit(f"error: {path} must hold `{start}` and then `{end}` once each: the "
                     f"evaluation rewrites its {name} table between them")


def readme_tables(disc, speed, n_words, n_clips, n_speakers, machine_text):
    """{name: Markdown} of the README's accuracy table (word-level AUCs) and speed table."""
    acc = [f"Word-level ROC AUC over the {n_words} aligned words of {n_clips} GRID clips of "
           f"{n_speakers} speaker{'s' if n_speakers != 1 else ''}; fsp as a user runs it "
           "(`fsp batch DIR`: each clip adapted on its own) and with one subject per speaker (a "
           "manifest's `speaker` column). "
           "MediaPipe's column is its best signal for each test over both signs, refined "
           "landmarks included, chosen on these words (which favours it).",
           "",
           "| test | words (+/−) | fsp signal | fsp, `fsp batch DIR` | fsp, `speaker` column "
           "| MediaPipe's best signal |",
           "|---|---|---|---|---|---|"]
    for test, d in disc.items():
        sname, val, sign = d["best"]
        peer = "—" if sname is None else f"{fmt(val)} ({'' if sign == '+' else sign}{sname})"
        for col, sgn in FSP_SIGNALS[test]:
            acc.append(f"| {TEST_LABELS.get(test, test)} | {d['n_pos']}/{d['n_neg']} | "
                       f"`{'' if sgn > 0 else '-'}{col}` | {fmt(d['fsp']['default'][col])} | "
                       f"{fmt(d['fsp']['speaker'][col])} | {peer} |")
    kinds = list(speed[0][2]) if speed else []
    spd = ["Milliseconds per frame and peak memory, whole process against whole process (decoding, "
           "model loading, face detection and, for fsp, adaptation included), the systems "
           f"alternating clip by clip; {machine_text}.",
           "",
           "| clip (frames) | " + " | ".join(kinds) + " |",
           "|---|" + "---|" * len(kinds)]
    for name, nf, res in speed:
        cells = [f"{1000 * res[k][0] / nf:.1f} ms, {res[k][1]:.0f} MiB" for k in kinds]
        spd.append(f"| {name} ({nf}) | " + " | ".join(cells) + " |")
    return {"accuracy": "\n".join(acc), "speed": "\n".join(spd)}


def write_readme_tables(tables, path=README):
    """Replaces the text between each table's markers in `path` (nothing else), atomically."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    check_readme_markers(text, path)
    for name, body in tables.items():
        start, end = readme_markers(name)
        i, j = text.index(start) + len(start), text.index(end)
        text = text[:i] + "\n" + body + "\n" + text[j:]
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(path + ".tmp", path)
    log(f"wrote the accuracy and speed tables of {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grid", action="append", default=[], metavar="DIR",
                    help="GRID clips of one speaker (repeat for more speakers)")
    ap.add_argument("--video", action="append", default=[], metavar="FILE",
                    help="a video without alignments (fidelity, agreement, speed)")
    ap.add_argument("--clips", type=int, help="only the first N clips of each speaker")
    ap.add_argument("--ci", metavar="JSON", help="CI subset: clips and AUC floors from this file")
    ap.add_argument("--mp-python", required=True, help="a Python with mediapipe==0.10.21")
    ap.add_argument("--task", required=True, help="face_landmarker.task")
    ap.add_argument("--fsp", default=os.path.join(ROOT, "target", "debug", "fsp"))
    ap.add_argument("--work", default=os.path.join(ROOT, "target", "eval"))
    ap.add_argument("--out", help="write the report (Markdown) here")
    ap.add_argument("--jobs", type=int, help="fsp batch --jobs (default: fsp's, the number of cores)")
    ap.add_argument("--textures", default="single", choices=["single", "auto"],
                    help="fsp's appearance model (fsp track --textures)")
    ap.add_argument("--fsp-option", action="append", default=[], metavar="OPT",
                    help="a fitting option for fsp batch, e.g. --fsp-option=--fsp-prior=0.0005 "
                         "(repeatable; the timed runs keep the defaults; use a fresh --work, "
                         "as tracks already in it are kept)")
    ap.add_argument("--speed-clips", type=int, default=2,
                    help="GRID clips timed whole-process")
    ap.add_argument("--speed-videos", type=int, default=1,
                    help="the first N --video files timed whole-process")
    ap.add_argument("--long-clips", type=int, default=0,
                    help="also time the first N clips of the first speaker concatenated into one "
                         "video (long input: start-up no longer hides the per-frame cost)")
    a = ap.parse_args()
    import fsp

    with_readme = bool(a.out) and not a.ci and os.path.abspath(a.out) == BENCHMARKS
    if with_readme:  # before the long work
        with open(README, encoding="utf-8") as f:
            check_readme_markers(f.read())

    for p in (a.fsp, a.mp_python, a.task):
        if not os.path.exists(p):
            sys.exit(f"error: {p} does not exist (eval/run.sh builds and downloads what is needed)")
    floors = None
    if a.ci:
        with open(a.ci) as f:
            ci = json.load(f)
        floors = ci["floors"]
    if not a.grid:
        sys.exit("error: give at least one --grid DIR of GRID clips with .align files")
    speakers = []
    for g in a.grid:
        clips = grid_clips(g)
        if a.ci:
            clips = [c for c in clips if c[0] in set(ci["clips"])]
            if not clips:
                sys.exit(f"error: {g}: none of the CI clips {ci['clips']} is there")
        elif a.clips:
            clips = clips[: a.clips]
        speakers.append(clips)
    try:  # every alignment is read before the long work, so a bad one fails at once
        aligns = {al: read_align(al) for clips in speakers for _, _, al in clips}
    except (AlignError, OSError) as e:
        sys.exit(f"error: {e}")
    if a.ci and os.path.isdir(a.work):
        shutil.rmtree(a.work)  # the CI subset always tracks afresh: nothing cached may hide a drop
    os.makedirs(a.work, exist_ok=True)
    t_start = time.time()

    # 1. fsp tracks everything in both paths (cached: fsp batch resumes).
    extra = batch_options(a.jobs, a.textures, a.fsp_option)
    runs = {"default": run_fsp_default(a.fsp, speakers, a.video, a.work, extra),
            "speaker": run_fsp_speaker(a.fsp, speakers, a.work, extra)}

    # 2. MediaPipe on every clip (cached).
    every = [(n, v, al) for clips in speakers for n, v, al in clips]
    every += [(os.path.splitext(os.path.basename(v))[0], v, None) for v in a.video]
    mp_dir = os.path.join(a.work, "mediapipe")
    os.makedirs(mp_dir, exist_ok=True)
    mp = {}
    for i, (n, v, _) in enumerate(every):
        if i % 10 == 0:
            log(f"MediaPipe: {i}/{len(every)}")
        mp[n] = run_mediapipe(a.mp_python, a.task, v, os.path.join(mp_dir, n + ".npz"))

    # 3. Word-level discrimination.
    # A clip failed in either path is left out of both, so that they score the same words
    # (a --video is tracked in the default path only: it has no speaker).
    grid_names = {n for clips in speakers for n, *_ in clips}
    failed = sorted({n for n, *_ in every for path, (_, summary) in runs.items()
                     if (n in grid_names or path == "default")
                     and summary.get(n, {}).get("status", "failed") == "failed"})
    scores = {t: {} for t in TESTS}

    def add_scores(test, key, signal, t, words):
        d = scores[test].setdefault(key, ([], []))
        p, q = word_scores(signal, t, words, test)
        d[0].extend(p)
        d[1].extend(q)

    n_words = 0
    for spk, clips in enumerate(speakers):
        for n, v, al in clips:
            if n in failed:
                continue
            words = aligns[al]
            n_words += len(words)
            for path, (out_dir, _) in runs.items():
                tr = fsp.Track.load(os.path.join(out_dir, n + ".csv")).columns()
                for test in TESTS:
                    for col, sgn in FSP_SIGNALS[test]:
                        add_scores(test, ("fsp", path, col), sgn * tr[col], tr["time_s"], words)
            tm = np.arange(len(mp[n]["mesh"])) / float(mp[n]["fps"])
            # Each sign scored as fsp's are: the window's maximum of the signed signal (the
            # smallest gap of a closure's onset is the maximum of the negated gap).
            for sname, sig in mp_signals(mp[n]).items():
                for test in TESTS:
                    for sign, k in (("+", 1), ("−", -1)):
                        add_scores(test, (sname, sign), k * sig, tm, words)
    disc = {}
    for test in TESTS:
        best = (None, -1.0, "+")
        for key, (p, q) in scores[test].items():
            if key[0] == "fsp":
                continue
            val = auc(p, q)
            if not np.isnan(val) and val > best[1]:
                best = (key[0], val, key[1])
        first = scores[test][("fsp", "speaker", FSP_SIGNALS[test][0][0])]
        disc[test] = {
            "fsp": {path: {col: auc(*scores[test][("fsp", path, col)])
                           for col, _ in FSP_SIGNALS[test]} for path in PATHS},
            "n_pos": len(first[0]), "n_neg": len(first[1]), "best": best,
            "gap": {label: max(auc(*scores[test][(gap_label(label), sign)]) for sign in "+−")
                    for _, label in MP_MESHES}}

    # 4. Fidelity (MediaPipe landmarks fitted by the model, 4 and 6 modes) and agreement.
    model = fsp.SpeechModel.default()
    mu = model.landmark_points("mediapipe468").astype(float)
    phi = np.stack([model.landmark_points("mediapipe468", np.eye(model.n_modes)[k]) - mu
                    for k in range(model.n_modes)]).astype(float)
    groups = {"GRID": [n for clips in speakers for n, *_ in clips if n not in failed]}
    for v in a.video:
        n = os.path.splitext(os.path.basename(v))[0]
        if n not in failed:
            groups[n] = [n]
    fid, agree, real = {}, {}, {}
    subjects = {}
    for g, names in groups.items():
        num = {4: 0.0, 6: 0.0, "frames": 0}
        dists = {path: [] for path in PATHS}
        for n in names:
            mesh = mp[n]["mesh"]
            for k in (4, 6):
                f, used = fidelity(mesh, mu, phi[:k])
                num[k] += f * used
            num["frames"] += int((~np.isnan(mesh).any((1, 2))).sum())
            for path, (out_dir, _) in runs.items():
                if n not in grid_names and path != "default":
                    continue
                meta = json.load(open(os.path.join(out_dir, n + ".json")))["meta"]
                sfile = meta["subject"].get("file")
                if sfile:
                    subj = subjects.setdefault(sfile, fsp.Subject.load(sfile))
                else:  # tracked on its own: the subject it adapted, re-made from the same frame
                    subj = fsp.adapt(None, meta["video"],
                                     frame=meta["subject"]["adapted_on"]["frame"])
                tr = fsp.Track.load(os.path.join(out_dir, n + ".csv"))
                pl = tr.landmarks(subj, "mediapipe468")[:, LIPS]
                m = mp[n]["refined"][: len(pl)].astype(float)
                eye = np.linalg.norm(m[:, EYES[0], :2] - m[:, EYES[1], :2], axis=1)
                d = np.linalg.norm(pl - m[:, LIPS, :2], axis=2).mean(1) / eye
                dists[path].extend(d[~np.isnan(d)].tolist())
                if g != "GRID":
                    real[n] = real_video_row(tr.columns(), d, mp[n]["refined"][: len(pl)],
                                             mp[n]["size"])
                    # The same measure for MediaPipe's other network, Face Landmarker (whose
                    # lips drive fsp's landmark term): how far two of MediaPipe's own
                    # landmark sets lie apart on this clip.
                    fl = mp[n]["lmk_mesh"][: len(pl), LIPS, :2].astype(float)
                    dl = np.linalg.norm(fl - m[:, LIPS, :2], axis=2).mean(1) / eye
                    real[n]["landmarker"] = float(np.nanmean(dl)) if (~np.isnan(dl)).any() \
                        else float("nan")
        fid[g] = {k: num[k] / max(num["frames"], 1) for k in (4, 6)}
        agree[g] = {path: (float(np.mean(d)) if d else float("nan"),
                           float(np.percentile(d, 95)) if d else float("nan"), len(d))
                    for path, d in dists.items() if d}

    # 5. Speed and memory, whole process against whole process.
    speed_list = [(n, v, len(mp[n]["mesh"])) for n, v, _ in speakers[0][: a.speed_clips]]
    speed_list += [(os.path.splitext(os.path.basename(v))[0], v,
                    len(mp[os.path.splitext(os.path.basename(v))[0]]["mesh"]))
                   for v in a.video[: a.speed_videos]]
    if a.long_clips:
        speed_list.append(long_input(speakers[0][: a.long_clips], a.work))
    log(f"timing {len(speed_list)} clips, whole process")
    speed = speed_runs(a.fsp, a.mp_python, a.task, speed_list, a.work)

    # 6. The report.
    ver = versions(a.fsp, a.mp_python)
    lines = []
    add = lines.append
    add("# fsp on real speech, beside MediaPipe")
    add("")
    add(f"Written by `eval/run.sh` on {datetime.date.today().isoformat()}: "
        f"{machine()}.  ")
    add("Versions: " + ", ".join(f"{k} {v}" for k, v in ver.items()) + ".  ")
    if a.fsp_option or a.textures != "single":
        add(f"fsp batch options (both paths): "
            f"`{' '.join(['--textures', a.textures] + a.fsp_option)}`.  ")
    n_clips = sum(len(c) for c in speakers)
    rel = lambda p: os.path.relpath(os.path.abspath(p), ROOT)  # noqa: E731
    summaries = [r for _, summary in runs.values() for r in summary.values()]
    fresh = sum(1 for r in summaries if r["status"] == "done")
    add(f"Data: {n_clips} GRID clips of {len(speakers)} speaker(s) "
        f"({', '.join(map(rel, a.grid))}), {n_words} aligned words" +
        (f"; {', '.join(map(rel, a.video))}" if a.video else "") +
        f". Failed to track: {', '.join(failed) if failed else 'none'}. "
        f"This run: {time.time() - t_start:.0f} s, {fresh} of {len(summaries)} tracks (both "
        "paths) made in it" +
        (f" (the others reused from {rel(a.work)})." if fresh < len(summaries) else "."))
    add("")
    add("## Word-level phonetic discrimination (ROC AUC over words, ties count half)")
    add("")
    add("fsp in two paths: **default**, as a user runs it (`fsp batch DIR --out OUT`, nothing "
        "else: each clip adapted on its own), and **speaker**, one subject per speaker (a manifest "
        "with a `speaker` column: adapted on the first face of its first clip, re-posed on each). "
        "fsp's signal has its "
        "sign fixed by the model's convention (`-lip_aperture_mm`: the inner-lip aperture, "
        "negated). MediaPipe's column is its best signal for that test over both signs, among the "
        "inner-lip gap and mouth width of FaceMesh (`refine_landmarks=False`, the network "
        "fsp-detect embeds), refined FaceMesh (`refine_landmarks=True`) and FaceLandmarker, and "
        "FaceLandmarker's blendshapes, chosen on these words (which favours it). The last three "
        "columns are each landmark set's inner-lip gap (13–14, either sign). Targets: issue #29.")
    add("")
    add("| test | words (+/−) | fsp signal | fsp default | fsp speaker | target | MediaPipe best "
        "signal | its AUC | gap FaceMesh | gap refined | gap FaceLandmarker |")
    add("|---|---|---|---|---|---|---|---|---|---|---|")
    for test, d in disc.items():
        sname, val, sign = d["best"]
        if sname is None:
            sname, val, sign = "(no words)", float("nan"), ""
        gaps = " | ".join(fmt(d["gap"][label]) for _, label in MP_MESHES)
        for col, sgn in FSP_SIGNALS[test]:
            add(f"| {test} | {d['n_pos']}/{d['n_neg']} | `{'' if sgn > 0 else '-'}{col}` | "
                f"**{fmt(d['fsp']['default'][col])}** | **{fmt(d['fsp']['speaker'][col])}** | "
                f"≥ {TARGETS[(test, col)]:.2f} | {sign}{sname} | {fmt(val)} | {gaps} |")
    add("")
    add("## Model fidelity: lip-landmark variance explained (MediaPipe FaceMesh landmarks)")
    add("")
    add("Per frame: a similarity pose and the first k modes fitted to the 468 landmarks (one "
        "constant identity offset per clip); the 40 lip landmarks in the head's frame; "
        "fidelity = 1 − residual variance / variance about the clip's mean. Target: ≥ 0.80 with 4.")
    add("")
    add("| data | frames | 4 modes (FSP) | 6 modes |")
    add("|---|---|---|---|")
    for g in groups:
        nf = sum(int((~np.isnan(mp[n]["mesh"]).any((1, 2))).sum()) for n in groups[g])
        add(f"| {g} | {nf} | {fmt(fid[g][4])} | {fmt(fid[g][6])} |")
    add("")
    add("## Agreement: fsp's projected lip landmarks against refined FaceMesh's")
    add("")
    add("Mean distance over the 40 lip points, divided by the outer-eye-corner distance (33–263), "
        "against FaceMesh with `refine_landmarks=True`.")
    add("")
    add("| data | path | frames | mean | 95th percentile |")
    add("|---|---|---|---|---|")
    for g, by_path in agree.items():
        for path, (m, p95, nf) in by_path.items():
            add(f"| {g} | {path} | {nf} | {fmt(100 * m, 2)} % | {fmt(100 * p95, 2)} % |")
    add("")
    if real:
        add("## Real video: fsp's lips against refined FaceMesh's, clip by clip")
        add("")
        add("Each --video as a user runs it (`fsp batch FOLDER`). Over the frames where refined "
            "FaceMesh finds a face: the mean distance of fsp's 40 projected lip landmarks from "
            "FaceMesh's, divided by the outer-eye-corner distance (frames fsp marks lost left "
            "out), the share of those frames beyond 5 %, the frames fsp lost, and the share of "
            "the frames where FaceMesh has all 40 lip points inside the image on which an FSP "
            "lies beyond ±2.7σ. Targets (issue #32): mean ≤ 2.5 %, ≤ 5 % of frames beyond 5 %, "
            "lost ≤ 2 %, FSP beyond ±2.7σ on ≤ 1 %. The last column is the same mean for "
            "MediaPipe's other network, Face Landmarker (whose lips fsp's landmark term follows), "
            "against refined FaceMesh: how far MediaPipe's own two landmark sets disagree.")
        add("")
        add("| video | FaceMesh frames | mean | frames > 5 % | fsp lost | FSP beyond ±2.7σ "
            "| Face Landmarker's mean |")
        add("|---|---|---|---|---|---|---|")
        for n, r in real.items():
            add(f"| {n} | {r['frames']} | {fmt(100 * r['mean'], 2)} % | "
                f"{fmt(100 * r['over5'], 1)} % | {r['lost']} ({fmt(100 * r['lost_share'], 1)} %) | "
                f"{fmt(100 * r['beyond'], 1)} % | {fmt(100 * r['landmarker'], 2)} % |")
        add("")
    add("## Speed and memory, whole process against whole process")
    add("")
    add("Each run is one process from start to exit on one clip (decoding, model loading, face "
        "detection and, for fsp, adaptation included), the systems alternating clip by clip. "
        "The last column is the time inside the model's calls alone.")
    add("")
    add("| clip | frames | system | ms/frame | peak memory | ms/frame in calls |")
    add("|---|---|---|---|---|---|")
    for name, nf, res in speed:
        for kind, (wall, rss, inner) in res.items():
            add(f"| {name} | {nf} | {kind} | {1000 * wall / nf:.1f} | {rss:.0f} MiB | "
                f"{fmt(1000 * inner, 1) if inner is not None else '—'} |")
    add("")
    report = "\n".join(lines) + "\n"
    print(report)
    if a.out:
        os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
        with open(a.out + ".tmp", "w") as f:
            f.write(report)
        os.replace(a.out + ".tmp", a.out)
        log(f"wrote {a.out}")
    if with_readme:
        write_readme_tables(readme_tables(disc, speed, n_words, n_clips, len(speakers), machine()))
    with open(os.path.join(a.work, "results.json"), "w") as f:
        json.dump({"auc": {t: d["fsp"] for t, d in disc.items()},
                   "mediapipe_gap": {t: d["gap"] for t, d in disc.items()},
                   "mediapipe_best": {t: d["best"] for t, d in disc.items()},
                   "fidelity": fid, "agreement": agree}, f, indent=1)
    if floors:
        low = [f"{path} path, {t}: AUC {disc[t]['fsp'][path][FSP_SIGNALS[t][0][0]]:.3f} < "
               f"floor {fl}" for path in PATHS for t, fl in floors[path].items()
               if not disc[t]["fsp"][path][FSP_SIGNALS[t][0][0]] >= fl]
        if low:
            sys.exit("error: the evaluation fell below its floors (eval/ci.json): " + "; ".join(low))
        log("all AUCs at or above their floors in " + a.ci)


if __name__ == "__main__":
    main()
