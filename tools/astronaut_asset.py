#!/usr/bin/env python3
"""Make assets/astronaut.png (the face of scikit-image's public-domain astronaut photo, NASA) and
assets/astronaut.landmarks.json (its MediaPipe FaceMesh landmarks in fsp's single-image format).

Usage (from the repository root):
    python3 -m venv .venv-mp && .venv-mp/bin/pip install mediapipe==0.10.21 scikit-image
    .venv-mp/bin/python tools/astronaut_asset.py

The crop (box 128,16–328,216 of the 512×512 original, scaled to 320×320) keeps the hair, face and
neck. Used by fsp-track's synthetic ground-truth generator (`synth`) as the head's texture.
"""

import json
import os
import sys

import numpy as np
from PIL import Image
import skimage.data

BOX = (128, 16, 328, 216)
SIZE = 320


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    assets = os.path.join(root, "assets")
    photo = Image.fromarray(skimage.data.astronaut()).crop(BOX).resize((SIZE, SIZE), Image.LANCZOS)
    photo.save(os.path.join(assets, "astronaut.png"), optimize=True)

    import mediapipe as mp

    rgb = np.asarray(photo.convert("RGB"))
    with mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1,
                                         refine_landmarks=False) as mesh:
        result = mesh.process(rgb)
    if not result.multi_face_landmarks:
        sys.exit("MediaPipe found no face in the crop")
    lms = result.multi_face_landmarks[0].landmark
    points = [[round(p.x * SIZE, 2), round(p.y * SIZE, 2)] for p in lms]
    doc = {"scheme": "mediapipe468", "image_size": [SIZE, SIZE], "points": points}
    with open(os.path.join(assets, "astronaut.landmarks.json"), "w") as f:
        f.write(json.dumps(doc, separators=(",", ":")) + "\n")
    print(f"assets/astronaut.png {SIZE}x{SIZE}, {len(points)} landmarks", file=sys.stderr)


if __name__ == "__main__":
    main()
