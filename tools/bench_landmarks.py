#!/usr/bin/env python3
"""Milliseconds per frame of fsp's face landmarks beside MediaPipe FaceMesh, in one run.

Usage:
    tools/bench_landmarks.py [VIDEO ...] [--frames N] [--rounds R]

Both see the same decoded frames (RGB numpy arrays, decoded once beforehand, so decoding is not
timed) and are timed alternately, round after round; the table gives the median over rounds of
the mean time per frame:
  - "follow": a face found once, then followed with the region from the previous frame's
    landmarks: MediaPipe FaceMesh(static_image_mode=False), fsp.Landmarker();
  - "detect": detection + landmarks on every frame: FaceMesh(static_image_mode=True),
    fsp.landmarks() (which runs the landmark network twice: on the detector's region, then on
    the region of those landmarks);
  - fsp.detect_faces() alone.
FaceMesh runs with refine_landmarks=False (the network fsp embeds).

Needs a Python with both mediapipe==0.10.21 and fsp (the fsp-speech wheel), e.g.
    python3 -m venv .venv-mp && .venv-mp/bin/pip install mediapipe==0.10.21
    .venv/bin/maturin build -m crates/fsp-py/Cargo.toml -o target/wheels
    .venv-mp/bin/pip install --no-deps --force-reinstall target/wheels/fsp_speech-*.whl
    .venv-mp/bin/python tools/bench_landmarks.py
"""

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.join(HERE, "..", "..", "shared", "data")
DEFAULT_VIDEOS = [
    os.path.join(SHARED, "grid-s1", "video", "bbaf2n.mpg"),
    os.path.join(SHARED, "latentsync", "demo1_video.mp4"),
]


def decode(path, n):
    import fsp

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


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("videos", nargs="*", default=DEFAULT_VIDEOS)
    ap.add_argument("--frames", type=int, default=50, help="frames per video (default 50)")
    ap.add_argument("--rounds", type=int, default=3, help="timing rounds (default 3)")
    args = ap.parse_args()
    try:
        import mediapipe as mp
        import fsp
    except ImportError as e:
        sys.exit(f"error: {e}: this script needs mediapipe==0.10.21 and fsp in one Python (see --help)")

    def mp_follow():
        mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=False, max_num_faces=1,
                                               refine_landmarks=False)
        return lambda f: mesh.process(f).multi_face_landmarks

    def mp_detect():
        mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1,
                                               refine_landmarks=False)
        return lambda f: mesh.process(f).multi_face_landmarks

    def fsp_follow():
        lm = fsp.Landmarker()
        return lm

    def fsp_detect():
        return _fsp_landmarks

    def _fsp_landmarks(f):
        try:
            return fsp.landmarks(f)
        except fsp.NoFaceError:
            return None

    def fsp_faces():
        return lambda f: fsp.detect_faces(f) or None

    methods = [
        ("MediaPipe FaceMesh", "follow", mp_follow),
        ("fsp.Landmarker", "follow", fsp_follow),
        ("MediaPipe FaceMesh", "detect", mp_detect),
        ("fsp.landmarks", "detect", fsp_detect),
        ("fsp.detect_faces", "detector only", fsp_faces),
    ]
    print(f"# landmarks: ms per frame, median of {args.rounds} rounds; {os.cpu_count()} cores")
    print()
    print("| video | size | frames | method | mode | ms/frame | faces found |")
    print("|---|---|---|---|---|---:|---:|")
    for path in args.videos:
        frames = decode(path, args.frames)
        h, w = frames[0].shape[:2]
        # Warm up both (model loading is not timed).
        for _, _, make in methods:
            make()(frames[0])
        times = {i: [] for i in range(len(methods))}
        found = {}
        for _ in range(args.rounds):
            for i, (_, _, make) in enumerate(methods):
                fn = make()
                ms, n = per_frame_ms(fn, frames)
                times[i].append(ms)
                found[i] = n
        for i, (name, mode, _) in enumerate(methods):
            print(f"| {os.path.basename(path)} | {w}x{h} | {len(frames)} | {name} | {mode} | "
                  f"{statistics.median(times[i]):.1f} | {found[i]}/{len(frames)} |")


if __name__ == "__main__":
    main()
