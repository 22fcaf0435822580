#!/usr/bin/env python3
"""Writes fsp-detect's reference landmarks (tests/fixtures/detect/*.f32) from `fsp landmarks`.

Usage: tools/landmarks_reference.py FSP_BINARY

Runs `FSP landmarks` on each clip of CLIPS (under ../shared/data) and stores every frame's 468
(x, y) as float32 little endian, frame after frame (468 × 2 values a frame, NaN where no face
was found), in tests/fixtures/detect/NAME.f32. tests/detect_reference.rs compares the current
fsp-detect against them. Only the standard library is needed.
"""
import json
import math
import os
import struct
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SHARED = os.path.join(ROOT, "..", "shared", "data")
# name, video under ../shared/data, --frames (tests/detect_reference.rs has the same list)
CLIPS = [
    ("bbaf2n", "grid-s1/video/bbaf2n.mpg", "all"),
    ("demo1_first100", "latentsync/demo1_video.mp4", "0..100"),
    ("d0", "liveportrait/d0.mp4", "all"),
    ("d3", "liveportrait/d3.mp4", "all"),
]


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    fsp = sys.argv[1]
    out_dir = os.path.join(ROOT, "tests", "fixtures", "detect")
    os.makedirs(out_dir, exist_ok=True)
    for name, rel, frames in CLIPS:
        with tempfile.TemporaryDirectory() as tmp:
            js = os.path.join(tmp, "l.json")
            subprocess.run([fsp, "landmarks", os.path.join(SHARED, rel), "--frames", frames,
                            "--quiet", "--out", js], check=True)
            with open(js) as f:
                lm = json.load(f)
        buf = bytearray()
        found = 0
        for i, fr in enumerate(lm["frames"]):
            assert fr["frame"] == i + (0 if frames == "all" else int(frames.split("..")[0]))
            pts = fr.get("points")
            if pts is None:
                buf += struct.pack("<936f", *([math.nan] * 936))
                continue
            assert len(pts) == 468
            found += 1
            buf += struct.pack("<936f", *(v for p in pts for v in p[:2]))
        path = os.path.join(out_dir, name + ".f32")
        with open(path, "wb") as f:
            f.write(buf)
        print(f"{path}: {len(lm['frames'])} frames, a face on {found}")


if __name__ == "__main__":
    main()
