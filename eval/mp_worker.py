#!/usr/bin/env python3
"""MediaPipe on one video, for fsp's evaluation (run by eval/evaluate.py in the MediaPipe venv).

Usage:
    mp_worker.py VIDEO [--facemesh] [--refined] [--landmarker TASK] [--out OUT.npz]

Frames are decoded by an ffmpeg pipe (as fsp decodes them), one at a time, and given to
  - FaceMesh (``--facemesh``): mediapipe.solutions.face_mesh.FaceMesh(static_image_mode=False,
    max_num_faces=1, refine_landmarks=False), 468 landmarks (the network fsp-detect embeds);
  - refined FaceMesh (``--refined``): the same with refine_landmarks=True (the attention mesh,
    whose lips and eyes are refined), 478 landmarks;
  - FaceLandmarker (``--landmarker TASK``): the Tasks API in VIDEO mode with blendshapes, from
    ``face_landmarker.task`` (the model file users download from Google; see eval/README.md).
``--out`` writes an npz: ``mesh`` (F, 468, 3), ``refined`` (F, 478, 3) and ``lmk_mesh``
(F, 478, 3, FaceLandmarker's landmarks) float32 pixels (x, y, z·width; NaN where no face; each
only when its model ran), ``blend`` (F, 52) float32 and ``blend_names``, ``fps``, ``size``. It
always prints one JSON line: frames, and the seconds spent in each model's calls (decoding
excluded).
Needs mediapipe==0.10.21 (its wheel ships FaceMesh, so it runs offline) and ffmpeg.
"""

import argparse
import json
import subprocess
import sys
import time

import numpy as np


def probe(video):
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-select_streams", "v:0", "-show_entries",
         "stream=width,height,avg_frame_rate", "-of", "json", video],
        capture_output=True, text=True)
    streams = json.loads(out.stdout or "{}").get("streams", [])
    if out.returncode != 0 or not streams:
        sys.exit(f"error: {video}: no video stream ffprobe can read ({out.stderr.strip()})")
    s = streams[0]
    num, _, den = s.get("avg_frame_rate", "25/1").partition("/")
    fps = float(num) / float(den or 1) if float(num or 0) > 0 else 25.0
    return int(s["width"]), int(s["height"]), fps


def frames(video, w, h):
    p = subprocess.Popen(
        ["ffmpeg", "-v", "error", "-nostdin", "-i", video, "-map", "0:v:0", "-f", "rawvideo",
         "-pix_fmt", "rgb24", "-fps_mode", "passthrough", "pipe:1"],
        stdout=subprocess.PIPE)
    n = w * h * 3
    while True:
        buf = p.stdout.read(n)
        if len(buf) < n:
            break
        yield np.frombuffer(buf, np.uint8).reshape(h, w, 3)
    p.wait()


def points(landmarks, k, w, h):
    """The first k landmarks in pixels (x, y, z·width)."""
    return [(p.x * w, p.y * h, p.z * w) for p in landmarks[:k]]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("video")
    ap.add_argument("--facemesh", action="store_true")
    ap.add_argument("--refined", action="store_true")
    ap.add_argument("--landmarker", metavar="TASK")
    ap.add_argument("--out", metavar="OUT.npz")
    a = ap.parse_args()
    import mediapipe as mp

    w, h, fps = probe(a.video)
    mesh_model = None
    if a.facemesh:
        mesh_model = mp.solutions.face_mesh.FaceMesh(
            static_image_mode=False, max_num_faces=1, refine_landmarks=False)
    refined_model = None
    if a.refined:
        refined_model = mp.solutions.face_mesh.FaceMesh(
            static_image_mode=False, max_num_faces=1, refine_landmarks=True)
    lmk = None
    if a.landmarker:
        from mediapipe.tasks import python as mp_tasks
        from mediapipe.tasks.python import vision
        opts = vision.FaceLandmarkerOptions(
            base_options=mp_tasks.BaseOptions(model_asset_path=a.landmarker),
            running_mode=vision.RunningMode.VIDEO, num_faces=1,
            output_face_blendshapes=True)
        lmk = vision.FaceLandmarker.create_from_options(opts)
    mesh, refined, lmk_mesh, blend, names = [], [], [], [], None
    t_mesh = t_refined = t_lmk = 0.0
    for i, f in enumerate(frames(a.video, w, h)):
        if mesh_model is not None:
            t0 = time.perf_counter()
            r = mesh_model.process(f)
            t_mesh += time.perf_counter() - t0
            if r.multi_face_landmarks:
                mesh.append(points(r.multi_face_landmarks[0].landmark, 468, w, h))
            else:
                mesh.append(np.full((468, 3), np.nan))
        if refined_model is not None:
            t0 = time.perf_counter()
            r = refined_model.process(f)
            t_refined += time.perf_counter() - t0
            refined.append(points(r.multi_face_landmarks[0].landmark, 478, w, h)
                           if r.multi_face_landmarks else np.full((478, 3), np.nan))
        if lmk is not None:
            img = mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(f))
            t0 = time.perf_counter()
            r = lmk.detect_for_video(img, int(round(i * 1000.0 / fps)))
            t_lmk += time.perf_counter() - t0
            if r.face_blendshapes:
                cats = r.face_blendshapes[0]
                names = names or [c.category_name for c in cats]
                blend.append([c.score for c in cats])
            else:
                blend.append(None)
            lmk_mesh.append(points(r.face_landmarks[0], 478, w, h)
                            if r.face_landmarks else np.full((478, 3), np.nan))
    n = max(len(mesh), len(refined), len(blend))
    if n == 0:
        sys.exit(f"error: {a.video}: no frame decoded")
    if a.out:
        nb = len(names) if names else 52
        b = np.array([x if x is not None else [np.nan] * nb for x in blend], np.float32)
        arrays = {"blend": b.reshape(-1, nb), "blend_names": np.array(names or []), "fps": fps,
                  "size": np.array([w, h])}
        for key, pts, k in (("mesh", mesh, 468), ("refined", refined, 478),
                            ("lmk_mesh", lmk_mesh, 478)):
            if pts:
                arrays[key] = np.array(pts, np.float32).reshape(-1, k, 3)
        np.savez_compressed(a.out, **arrays)
    print(json.dumps({"frames": n, "facemesh_s": t_mesh, "refined_s": t_refined,
                      "landmarker_s": t_lmk}))


if __name__ == "__main__":
    main()
