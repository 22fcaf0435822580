#!/usr/bin/env python3
"""Milliseconds per frame of fsp's face landmarks and detector beside MediaPipe's, in one run.

Usage:
    tools/bench_landmarks.py [VIDEO ...] [--frames N] [--rounds R] [--fsp-cli FSP]
                             [--baseline DIR [--baseline-cli FSP]]

Both see the same decoded frames (RGB numpy arrays, decoded once beforehand, so decoding is not
timed) and are timed alternately, round after round; the table gives the median over rounds of
the mean time per frame, and its ratio to the MediaPipe row of the same mode (the median of
the rounds' ratios):
  - "follow": a face found once, then followed with the region from the previous frame's
    landmarks: MediaPipe FaceMesh(static_image_mode=False), fsp.Landmarker();
  - "detect": detection + landmarks on every frame: FaceMesh(static_image_mode=True),
    fsp.landmarks() (which runs the landmark network twice: on the detector's region, then on
    the region of those landmarks);
  - "detector": the face detector alone: MediaPipe's
    face_detection.FaceDetection(model_selection=0) (short range, the network fsp embeds),
    fsp.detect_faces();
  - "CLI, all frames" (with --fsp-cli): `FSP landmarks VIDEO --frames all`, the whole process
    (start-up, decoding, writing the JSON) divided by the frames, beside FaceMesh
    (static_image_mode=False) over the same frames in this process (decoded frame by frame,
    only its calls timed). One run of each per round.
FaceMesh runs with refine_landmarks=False (the network fsp embeds).

--baseline DIR: an older fsp package installed with `pip install --target DIR` is loaded too
(as a second module) and timed in the same rounds, rows marked "(baseline)"; --baseline-cli
adds its CLI. So before/after comparisons share the machine's state.

Needs a Python with both mediapipe==0.10.21 and fsp (the fsp-speech wheel), e.g.
    python3 -m venv .venv-mp && .venv-mp/bin/pip install mediapipe==0.10.21 maturin
    MATURIN_PEP517_ARGS="--profile dev" .venv-mp/bin/pip install --no-build-isolation \\
        --force-reinstall --no-deps ./crates/fsp-py
    .venv-mp/bin/python tools/bench_landmarks.py --fsp-cli target/debug/fsp
"""

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.join(HERE, "..", "..", "shared", "data")
DEFAULT_VIDEOS = [
    os.path.join(SHARED, "grid-s1", "video", "bbaf2n.mpg"),
    os.path.join(SHARED, "latentsync", "demo1_video.mp4"),
]


def load_baseline(path):
    """The fsp package under PATH/fsp as module `fsp_baseline`."""
    init = os.path.join(path, "fsp", "__init__.py")
    if not os.path.exists(init):
        sys.exit(f"--baseline {path}: no fsp/__init__.py there (pip install --target {path} WHEEL)")
    spec = importlib.util.spec_from_file_location(
        "fsp_baseline", init, submodule_search_locations=[os.path.dirname(init)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fsp_baseline"] = mod
    spec.loader.exec_module(mod)
    return mod


def decode(fsp, path, n):
    out = []
    for frame in fsp.Video(path):
        out.append(frame)
        if len(out) == n:
            break
    if not out:
        sys.exit(f"{path}: no frame decoded")
    return out


def per_frame_ms(fn, frames):
    t0 = time.perf_counter()
    found = 0
    for f in frames:
        found += fn(f) is not None
    return (time.perf_counter() - t0) * 1000.0 / len(frames), found


def cli_ms(exe, path):
    """Whole-process ms per frame of `exe landmarks path --frames all`, and the frames."""
    import json

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "l.json")
        t0 = time.perf_counter()
        subprocess.run([exe, "landmarks", path, "--frames", "all", "--quiet", "--out", out],
                       check=True)
        dt = time.perf_counter() - t0
        with open(out) as f:
            frames = json.load(f)["frames"]
    found = sum(1 for f in frames if f.get("points"))
    return dt * 1000.0 / len(frames), found, len(frames)


def mp_streamed_ms(mp, fsp, path):
    """FaceMesh (following) over every frame of `path`, only its calls timed."""
    mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=False, max_num_faces=1,
                                           refine_landmarks=False)
    total, n, found = 0.0, 0, 0
    for f in fsp.Video(path):
        t0 = time.perf_counter()
        r = mesh.process(f).multi_face_landmarks
        total += time.perf_counter() - t0
        n += 1
        found += r is not None
    return total * 1000.0 / n, found, n


def fsp_methods(fsp, tag):
    def follow():
        return fsp.Landmarker()

    def detect():
        def run(f):
            try:
                return fsp.landmarks(f)
            except fsp.NoFaceError:
                return None
        return run

    def faces():
        return lambda f: fsp.detect_faces(f) or None

    return [
        (f"fsp.Landmarker{tag}", "follow", follow),
        (f"fsp.landmarks{tag}", "detect", detect),
        (f"fsp.detect_faces{tag}", "detector", faces),
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("videos", nargs="*", default=DEFAULT_VIDEOS)
    ap.add_argument("--frames", type=int, default=50, help="frames per video (default 50)")
    ap.add_argument("--rounds", type=int, default=3, help="timing rounds (default 3)")
    ap.add_argument("--fsp-cli", help="an fsp binary: adds the `fsp landmarks --frames all` rows")
    ap.add_argument("--baseline", metavar="DIR", help="an older fsp package (pip --target DIR)")
    ap.add_argument("--baseline-cli", metavar="FSP", help="the older build's fsp binary")
    args = ap.parse_args()
    try:
        import mediapipe as mp
        import fsp
    except ImportError as e:
        sys.exit(f"error: {e}: this script needs mediapipe==0.10.21 and fsp in one Python (see --help)")
    base = load_baseline(args.baseline) if args.baseline else None

    def mp_follow():
        mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=False, max_num_faces=1,
                                               refine_landmarks=False)
        return lambda f: mesh.process(f).multi_face_landmarks

    def mp_detect():
        mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1,
                                               refine_landmarks=False)
        return lambda f: mesh.process(f).multi_face_landmarks

    def mp_detector():
        det = mp.solutions.face_detection.FaceDetection(model_selection=0)
        return lambda f: det.process(f).detections

    methods = [
        ("MediaPipe FaceMesh", "follow", mp_follow),
        ("MediaPipe FaceMesh", "detect", mp_detect),
        ("MediaPipe FaceDetection (short range)", "detector", mp_detector),
    ]
    methods += fsp_methods(fsp, "")
    if base is not None:
        methods += fsp_methods(base, " (baseline)")
    clis = [(f"fsp landmarks --frames all", args.fsp_cli)] if args.fsp_cli else []
    if args.baseline_cli:
        clis.append(("fsp landmarks --frames all (baseline)", args.baseline_cli))
    print(f"# landmarks: ms per frame, median of {args.rounds} rounds; {os.cpu_count()} cores")
    print()
    print("| video | size | frames | method | mode | ms/frame | vs MediaPipe | faces found |")
    print("|---|---|---|---|---|---:|---:|---:|")
    for path in args.videos:
        frames = decode(fsp, path, args.frames)
        h, w = frames[0].shape[:2]
        # Warm up (model loading is not timed).
        for _, _, make in methods:
            make()(frames[0])
        times = {i: [] for i in range(len(methods))}
        found = {}
        cli_times = {name: [] for name, _ in clis}
        cli_found = {}
        mp_all = []
        for _ in range(args.rounds):
            for i, (_, _, make) in enumerate(methods):
                fn = make()
                ms, n = per_frame_ms(fn, frames)
                times[i].append(ms)
                found[i] = n
            if clis:
                ms, n, total = mp_streamed_ms(mp, fsp, path)
                mp_all.append(ms)
                cli_found["mp"] = (n, total)
                for name, exe in clis:
                    ms, n, total = cli_ms(exe, path)
                    cli_times[name].append(ms)
                    cli_found[name] = (n, total)
        # The ratio is the median over rounds of each round's ratio to the MediaPipe row of the
        # same mode in that round (the two timed a few seconds apart), steadier than the ratio
        # of the medians when the machine's load changes between rounds.
        ref = {mode: times[i] for i, (name, mode, _) in enumerate(methods)
               if name.startswith("MediaPipe")}

        def ratio(ts, rs):
            return statistics.median(t / r for t, r in zip(ts, rs))

        base_name = os.path.basename(path)
        for i, (name, mode, _) in enumerate(methods):
            t = statistics.median(times[i])
            print(f"| {base_name} | {w}x{h} | {len(frames)} | {name} | {mode} | {t:.2f} | "
                  f"{ratio(times[i], ref[mode]):.2f} | {found[i]}/{len(frames)} |")
        if clis:
            t_mp = statistics.median(mp_all)
            n, total = cli_found["mp"]
            print(f"| {base_name} | {w}x{h} | {total} | MediaPipe FaceMesh (its calls) | "
                  f"CLI, all frames | {t_mp:.2f} | 1.00 | {n}/{total} |")
            for name, _ in clis:
                t = statistics.median(cli_times[name])
                n, total = cli_found[name]
                print(f"| {base_name} | {w}x{h} | {total} | {name} (whole process) | "
                      f"CLI, all frames | {t:.2f} | {ratio(cli_times[name], mp_all):.2f} | "
                      f"{n}/{total} |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
