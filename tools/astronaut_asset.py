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


# MediaPipe's inner lip contour (upper then lower), and the outer lip contour.
INNER_LIPS = [78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308, 324, 318, 402, 317, 14, 87, 178,
              88, 95]
OUTER_LIPS = [61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291, 375, 321, 405, 314, 17, 84, 181,
              91, 146]


def close_mouth(photo, points):
    """Paints the smile's open mouth (teeth) with the lips' colour, softly, so that the photo
    suits a mesh whose lips are closed at rest (the landmarks stay those of the original)."""
    from PIL import ImageDraw, ImageFilter

    inner = Image.new("L", photo.size, 0)
    ImageDraw.Draw(inner).polygon([tuple(points[i]) for i in INNER_LIPS], fill=255)
    outer = Image.new("L", photo.size, 0)
    ImageDraw.Draw(outer).polygon([tuple(points[i]) for i in OUTER_LIPS], fill=255)
    rgb = np.asarray(photo.convert("RGB")).astype(np.float32)
    ring = (np.asarray(outer) > 0) & ~(np.asarray(inner.filter(ImageFilter.MaxFilter(5))) > 0)
    lip = np.median(rgb[ring], axis=0) * 0.85
    mask = np.asarray(inner.filter(ImageFilter.MaxFilter(3)).filter(ImageFilter.GaussianBlur(1.5)))
    a = (mask.astype(np.float32) / 255.0)[..., None]
    out = rgb * (1 - a) + lip * a
    return Image.fromarray(out.round().clip(0, 255).astype(np.uint8))


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    assets = os.path.join(root, "assets")
    photo = Image.fromarray(skimage.data.astronaut()).crop(BOX).resize((SIZE, SIZE), Image.LANCZOS)

    import mediapipe as mp

    rgb = np.asarray(photo.convert("RGB"))
    with mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1,
                                         refine_landmarks=False) as mesh:
        result = mesh.process(rgb)
    if not result.multi_face_landmarks:
        sys.exit("MediaPipe found no face in the crop")
    lms = result.multi_face_landmarks[0].landmark
    points = [[round(p.x * SIZE, 2), round(p.y * SIZE, 2)] for p in lms]
    close_mouth(photo, points).save(os.path.join(assets, "astronaut.png"), optimize=True)
    doc = {"scheme": "mediapipe468", "image_size": [SIZE, SIZE], "points": points}
    with open(os.path.join(assets, "astronaut.landmarks.json"), "w") as f:
        f.write(json.dumps(doc, separators=(",", ":")) + "\n")
    print(f"assets/astronaut.png {SIZE}x{SIZE}, {len(points)} landmarks", file=sys.stderr)


if __name__ == "__main__":
    main()
