"""fsp.landmarks, fsp.detect_faces, fsp.Landmarker and tracking that finds the face itself,
against MediaPipe FaceMesh's points on the same frames (tests/fixtures, made with
tools/mediapipe_landmarks.py)."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import fsp

ROOT = Path(__file__).resolve().parents[3]
CLIP = ROOT / ".." / "shared" / "data" / "grid-s1" / "video" / "bbaf2n.mpg"
FIXTURES = ROOT / "tests" / "fixtures"


@pytest.fixture(scope="module")
def frames():
    assert CLIP.exists(), f"{CLIP} is missing: the tests need ../shared/data"
    out = []
    for f in fsp.Video(str(CLIP)):
        out.append(f)
        if len(out) == 20:
            break
    return out


@pytest.fixture(scope="module")
def reference():
    """MediaPipe FaceMesh's (468, 2) points per frame of bbaf2n."""
    d = json.loads((FIXTURES / "bbaf2n.mediapipe468.json").read_text())
    return {f["frame"]: np.array(f["points"]) for f in d["frames"] if f["points"] is not None}


def error(ours, ref):
    """Mean point distance as a fraction of the outer-eye-corner distance (33-263)."""
    eye = np.linalg.norm(ref[33] - ref[263])
    return np.linalg.norm(ours - ref, axis=1).mean() / eye


def test_landmarks_agree_with_mediapipe(frames, reference):
    p = fsp.landmarks(frames[0])
    assert p.shape == (468, 2) and p.dtype == np.float64
    assert error(p, reference[0]) < 0.02
    pz = fsp.landmarks(frames[0], z=True)
    assert pz.shape == (468, 3)
    np.testing.assert_allclose(pz[:, :2], p)


def test_landmarker_follows_the_face(frames, reference):
    lm = fsp.Landmarker()
    assert not lm.following
    errs = []
    for i, f in enumerate(frames):
        p = lm(f)
        assert p is not None, f"frame {i}: no face"
        errs.append(error(p, reference[i]))
    assert lm.following
    assert np.mean(errs) < 0.02, errs
    # A grey frame: no face, and the follower lets go.
    assert lm(np.full_like(frames[0], 100)) is None
    assert not lm.following
    assert lm(frames[0]) is not None


def test_detect_faces(frames, reference):
    faces = fsp.detect_faces(frames[0])
    assert len(faces) == 1
    x0, y0, x1, y1 = faces[0]["box"]
    eyes = (reference[0][33] + reference[0][263]) / 2
    assert x0 < eyes[0] < x1 and y0 < eyes[1] < y1
    assert 0.5 < faces[0]["score"] <= 1.0
    assert faces[0]["keypoints"].shape == (6, 2)
    assert fsp.detect_faces(np.zeros((120, 160, 3), np.uint8)) == []


def test_no_face_and_bad_images(frames):
    with pytest.raises(fsp.NoFaceError, match="no face found in the 160x120 image"):
        fsp.landmarks(np.full((120, 160, 3), 90, np.uint8))
    with pytest.raises(fsp.NoFaceError, match="face 1"):
        fsp.landmarks(frames[0], face=1)
    assert issubclass(fsp.NoFaceError, fsp.LandmarksError)
    with pytest.raises(ValueError, match="uint8"):
        fsp.landmarks(frames[0].astype(np.float32))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        fsp.landmarks(frames[0][:, :, 0])
    # Non-contiguous input gives the same points.
    flipped = np.ascontiguousarray(frames[0][:, ::-1])[:, ::-1]
    np.testing.assert_allclose(fsp.landmarks(flipped), fsp.landmarks(frames[0]))


def test_adapt_and_track_without_landmarks(frames, tmp_path):
    subject = fsp.adapt(None, frames[0])
    assert subject.scheme == "mediapipe468"
    assert subject.rms_px < 2.0
    with pytest.raises(fsp.NoFaceError):
        fsp.adapt(None, np.full_like(frames[0], 90))
    # A cut: 8 frames, 3 grey ones, then 8 frames moved 30 px right. Tracking a video path
    # finds the face again after the grey frames.
    d = tmp_path / "cut"
    d.mkdir()
    seq = frames[:8] + [np.full_like(frames[0], 100)] * 3
    for f in frames[11:19]:
        moved = np.zeros_like(f)
        moved[:, 30:] = f[:, :-30]
        seq.append(moved)
    h, w = seq[0].shape[:2]
    subprocess.run(
        ["ffmpeg", "-v", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
         "-i", "-", str(d / "f%03d.png")],
        input=b"".join(f.tobytes() for f in seq), check=True)
    track = fsp.Tracker(subject, backend="cpu").track(str(d))
    lost = np.flatnonzero(track.lost)
    assert set(range(8, 11)) <= set(lost.tolist()), lost
    assert lost.max() < 13, f"tracking did not resume after the cut: lost {lost}"
    assert np.isnan(track.fsp[9]).all()
    assert track.summary["reinitialised"] >= 1
    assert track.translation[14:, 0].mean() - track.translation[:8, 0].mean() > 5.0
    # Without re-detection the face is not found again.
    off = fsp.Tracker(subject, backend="cpu").track(str(d), redetect=False)
    assert np.asarray(off.lost)[11:].all()
