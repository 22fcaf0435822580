#!/usr/bin/env python3
"""Run MediaPipe FaceMesh on every frame of a video and write fsp's landmarks JSON.

Usage:
    tools/mediapipe_landmarks.py VIDEO OUT.json [--refine] [--frame N] [--max-frames N] [--decimals D]

Output (fsp's video landmarks format, pixels, origin top-left):
    {"scheme": "mediapipe468", "image_size": [w, h],
     "frames": [{"frame": i, "points": [[x, y], ...] | null}, ...]}
With --frame N only frame N is processed and a single-image file is written:
    {"scheme": ..., "image_size": [w, h], "points": [[x, y], ...]}
--refine turns on refine_landmarks (irises, scheme mediapipe478; the larger attention model).

Needs mediapipe==0.10.21 (the newest release whose wheel ships the FaceMesh models, so it runs
offline) and the ffmpeg/ffprobe programs (frames are decoded through an ffmpeg pipe, exactly as
fsp's Rust decoder does). Set up once with:
    python3 -m venv .venv-mp && .venv-mp/bin/pip install mediapipe==0.10.21
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile


def probe_size(video):
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-select_streams", "v:0", "-show_entries",
         "stream=width,height", "-of", "json", video],
        check=True, capture_output=True, text=True).stdout
    streams = json.loads(out).get("streams", [])
    if not streams:
        sys.exit(f"{video}: no video stream")
    return int(streams[0]["width"]), int(streams[0]["height"])


def frames(video, width, height):
    """Yields RGB frames (numpy uint8 h×w×3) decoded by ffmpeg, one per container frame."""
    import numpy as np

    cmd = ["ffmpeg", "-hide_banner", "-nostdin", "-loglevel", "error", "-i", video, "-an",
           "-fps_mode", "passthrough", "-f", "rawvideo", "-pix_fmt", "rgb24", "pipe:1"]
    size = width * height * 3
    with subprocess.Popen(cmd, stdout=subprocess.PIPE) as proc:
        while True:
            buf = proc.stdout.read(size)
            if len(buf) < size:
                break
            yield np.frombuffer(buf, dtype=np.uint8).reshape(height, width, 3)
    if proc.returncode != 0:
        sys.exit(f"ffmpeg failed decoding {video}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("video")
    ap.add_argument("out")
    ap.add_argument("--refine", action="store_true", help="478 points with irises")
    ap.add_argument("--frame", type=int, help="write a single-image file for this frame")
    ap.add_argument("--max-frames", type=int, help="stop after this many frames (video files)")
    ap.add_argument("--decimals", type=int, default=2, help="round pixel coordinates (default 2)")
    args = ap.parse_args()

    import mediapipe as mp

    width, height = probe_size(args.video)
    scheme = "mediapipe478" if args.refine else "mediapipe468"
    n_points = 478 if args.refine else 468
    records = []
    with mp.solutions.face_mesh.FaceMesh(static_image_mode=False, max_num_faces=1,
                                         refine_landmarks=args.refine) as mesh:
        for i, rgb in enumerate(frames(args.video, width, height)):
            if args.frame is not None and i > args.frame:
                break
            if args.max_frames is not None and i >= args.max_frames:
                break
            result = mesh.process(rgb)
            points = None
            if result.multi_face_landmarks:
                lms = result.multi_face_landmarks[0].landmark
                assert len(lms) == n_points, (len(lms), n_points)
                points = [[round(p.x * width, args.decimals), round(p.y * height, args.decimals)]
                          for p in lms]
            records.append({"frame": i, "points": points})

    doc = {"scheme": scheme, "image_size": [width, height]}
    if args.frame is not None:
        if len(records) <= args.frame or records[args.frame]["points"] is None:
            sys.exit(f"no face on frame {args.frame} of {args.video}")
        doc["points"] = records[args.frame]["points"]
    else:
        doc["frames"] = records
    text = json.dumps(doc, separators=(",", ":"))
    out_dir = os.path.dirname(os.path.abspath(args.out))
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".mediapipe-", suffix=".json")
    with os.fdopen(fd, "w") as f:
        f.write(text + "\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, args.out)
    found = sum(r["points"] is not None for r in records)
    print(f"{args.out}: {scheme}, {found}/{len(records)} frames with a face", file=sys.stderr)


if __name__ == "__main__":
    main()
