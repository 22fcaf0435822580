#!/usr/bin/env python3
"""Writes small seed inputs for the fuzz targets into fuzz/corpus/<target>/ (not committed).

Run from the repository root: python3 fuzz/make_seeds.py
"""
import base64
import json
import struct
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"


def seed(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def png(w, h, rgb=(90, 60, 30)):
    """An 8-bit RGB PNG of one colour."""

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    raw = b"".join(b"\0" + bytes(rgb) * w for _ in range(h))
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )


# ---- landmarks_json ----
frame0 = (ROOT / "tests/fixtures/bbaf2n.frame0.mediapipe468.json").read_text()
seed("landmarks_json", "mediapipe468-image.json", frame0)
video = json.loads((ROOT / "tests/fixtures/bbaf2n.mediapipe468.json").read_text())
video["frames"] = video["frames"][:2] + [{"frame": 7, "points": None}]
seed("landmarks_json", "mediapipe468-frames.json", json.dumps(video))
grid68 = [[(i % 20) * 5.0, (i // 20) * 3.5] for i in range(68)]
seed(
    "landmarks_json",
    "multipie68.json",
    json.dumps({"scheme": "multipie68", "image_size": [100, 100], "points": grid68}),
)
seed(
    "landmarks_json",
    "named.json",
    json.dumps(
        {
            "scheme": "named",
            "image_size": [640, 480],
            "names": ["nose_tip", "chin", "mouth_left"],
            "frames": [{"frame": 0, "points": [[320, 240], [321, 400], [350, 330]]},
                       {"frame": 3, "points": None}],
        }
    ),
)

# ---- model_file: a 3-vertex, 1-triangle model (the payload; the target wraps it) ----
model = (ROOT / "assets/fsp-model.bin").read_bytes()
payload = model[20:-32]
hl = struct.unpack("<I", payload[:4])[0]
header = json.loads(payload[4 : 4 + hl])
n_modes = len(header["modes"])
header["n_vertices"] = 3
header["n_triangles"] = 1
header["landmarks"] = [
    ["multipie68", [{"triangle": 0, "bary": [0.2, 0.3, 0.5]}, None]],
    ["mediapipe478", [None, {"triangle": 0, "bary": [1.0, 0.0, 0.0]}]],
]
header["lips"] = {
    "upper_triangles": [[0, 1, 2]],
    "lower_triangles": [[0, 1, 2]],
    "midline_x": 0.0,
    "profile_offsets": [-1.0, 0.0, 1.0],
    "corners": [0, 1],
    "midline": [0, 1, 2, 0],
    "lower_incisors": [2],
}
header["report"]["visemes"] = header["report"]["visemes"][:1]
hj = json.dumps(header, separators=(",", ":")).encode()
vertices = [[0.0, 0.0, 0.0], [10.0, 0.0, 1.0], [0.0, 10.0, 2.0]]
arrays = b"".join(struct.pack("<3f", *v) for v in vertices)
for k in range(n_modes):
    arrays += b"".join(struct.pack("<3f", 0.1 * k, -0.2, 0.3) for _ in vertices)
arrays += struct.pack("<3I", 0, 1, 2) + bytes([0, 1, 2]) + struct.pack("<3I", 7, 8, 9)
tiny = struct.pack("<I", len(hj)) + hj + arrays
seed("model_file", "tiny-payload.bin", tiny)
seed("model_file", "builtin-head.bin", model[:4096])

# ---- track_csv / track_json ----
columns = ("frame,time_s,jaw_opening,lip_rounding,lip_closure,lip_raising,rot_x_deg,rot_y_deg,"
           "rot_z_deg,tx,ty,tz,cost,iterations,pixels,converged,lip_aperture_mm,lip_width_mm,"
           "lip_protrusion_mm,jaw_drop_mm").split(",")
rows = [
    [0, 0, 0.5, -0.25, 0.33, 2.5e-7, -3.5, 12, 0, 1.25, -40, 600.1, 0.0123, 7, 18234, 1, 4.5, 51, 1.1, 6.75],
    [1, 0.04, "", "", "", "", "", "", "", "", "", "", "", 0, 0, 0, "", "", "", ""],
    [2, 0.08, 1e-300, -1e300, 0, 0, 0, 0, 0, 0, 0, 0, 0, 4294967295, 18446744073709551615, 0, 0, 0, 0, 0],
]
csv = ",".join(columns) + "\n" + "".join(",".join(str(c) for c in r) + "\n" for r in rows)
seed("track_csv", "three-rows.csv", csv)
frames = []
for r in rows:
    f = {c: (None if v == "" else v) for c, v in zip(columns, r)}
    f["converged"] = bool(f["converged"])
    frames.append(f)
meta = {
    "fsp_version": "0.1.0",
    "model_id": "abc123",
    "video": "clip.mp4",
    "width": 360,
    "height": 288,
    "fps": 25.0,
    "camera": {"fx": 360.0, "fy": 360.0, "cx": 180.0, "cy": 144.0},
    "subject": {"adapted_on": {"frame": 0}},
    "options": {"levels": 2, "backend": "cpu"},
}
seed("track_json", "three-rows.json", json.dumps({"meta": meta, "columns": columns, "frames": frames}))

# ---- subject_file: for the target's 3-vertex model (id fuzz000000000000), a 4x3 texture ----
subject = {
    "format": "fsp-subject",
    "version": 1,
    "fsp_version": "0.1.0",
    "origin": {"source": "clip.mp4", "frame": 0, "landmarks": "l.json"},
    "texture_png": base64.b64encode(png(4, 3)).decode(),
    "subject": {
        "model_id": "fuzz000000000000",
        "mean": vertices,
        "uv": [[0.1, 0.2], [0.5, 0.5], [0.9, 0.8]],
        "pose": {"rotation": [0.1, -0.2, 0.0], "translation": [1.0, 2.0, 600.0]},
        "scale": 1.0,
        "camera": {"fx": 4.0, "fy": 4.0, "cx": 2.0, "cy": 1.5, "width": 4, "height": 3},
        "rms_px": 0.5,
        "scheme": "mediapipe468",
    },
}
seed("subject_file", "tiny.json", json.dumps(subject))
print(f"seeds written under {CORPUS}")

# ---- manifest_csv ----
seed("manifest_csv", "three-columns.csv",
     "\ufeffvideo,landmarks,subject\nclips/a.mp4,a.json,\n\"b, c.mpg\",,s.json\n\n/abs/d.mov,,\n")
seed("manifest_csv", "video-only.csv", "Video\nx.mp4\n")

# ---- align_grid ----
seed("align_grid", "bbaf2n.align",
     "0 23750 sil\n23750 29500 bin\n29500 34000 blue\n34000 35500 at\n35500 41000 f\n"
     "41000 47250 two\n47250 53000 now\n53000 74500 sil\n")
seed("align_grid", "blank-lines.align", "\ufeff0 100 sil\n\n100 100 sp\r\n100 250 x\n")

# ---- textgrid ----
for name in ("bbaf2n.long.TextGrid", "bbaf2n.short.TextGrid"):
    fixture = ROOT / "tests/fixtures/plot" / name
    if fixture.exists():
        seed("textgrid", name, fixture.read_bytes())
long_tg = ('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0 \nxmax = 1 \n'
           'tiers? <exists> \nsize = 2 \nitem []: \n    item [1]:\n        class = "IntervalTier" \n'
           '        name = "words" \n        xmin = 0 \n        xmax = 1 \n        intervals: size = 2 \n'
           '        intervals [1]:\n            xmin = 0 \n            xmax = 0.5 \n'
           '            text = "say ""hi""" \n        intervals [2]:\n            xmin = 0.5 \n'
           '            xmax = 1 \n            text = "" \n    item [2]:\n        class = "TextTier" \n'
           '        name = "p" \n        xmin = 0 \n        xmax = 1 \n        points: size = 1 \n'
           '        points [1]:\n            number = 0.7 \n            mark = "x" \n')
seed("textgrid", "long.TextGrid", long_tg)
seed("textgrid", "long-utf16.TextGrid", b"\xff\xfe" + long_tg.replace("hi", "h\u0129").encode("utf-16-le"))
seed("textgrid", "short.TextGrid",
     'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n"IntervalTier"\n"w"\n'
     '0\n1\n2\n0\n0.5\n"a"\n0.5\n1\n"sil"\n')
print("align seeds written")
