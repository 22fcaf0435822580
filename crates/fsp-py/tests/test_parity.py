"""Python and `fsp track` run one job (fsp-app): the same face search, relocation, schedule,
option checks and track file, so the same video gives the same bytes."""

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import fsp
from conftest import run_fsp

SHARED = Path(__file__).resolve().parents[3].parent / "shared" / "data"
GRID = SHARED / "grid-s1" / "video" / "bbaf2n.mpg"


def grid_clip():
    assert GRID.is_file(), f"{GRID} is missing: these tests need ../shared/data beside the clone"
    return GRID


@pytest.fixture(scope="module")
def two_faces(tmp_path_factory):
    """12 frames of a GRID clip with the speaker twice: full size on the left, 0.7x on the
    right (lossless FFV1, so that both sides decode the same pixels)."""
    frames = list(fsp.Video(str(grid_clip())))[:12]
    rows = (np.arange(140) * 200 / 140).astype(int)
    out = []
    for f in frames:
        face = f[88:288, 55:255]
        small = face[rows][:, rows]
        canvas = np.full((220, 420, 3), 120, np.uint8)
        canvas[:200, :200] = face
        canvas[30:170, 260:400] = small
        out.append(canvas)
    path = tmp_path_factory.mktemp("two") / "two.mkv"
    cmd = ["ffmpeg", "-v", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", "420x220",
           "-r", "25", "-i", "-", "-c:v", "ffv1", "-pix_fmt", "bgr0", str(path)]
    subprocess.run(cmd, input=np.stack(out).tobytes(), check=True)
    return path


@pytest.mark.parametrize("face", [0, 1])
def test_python_track_is_the_cli_track(two_faces, tmp_path, face):
    cli_csv, cli_json = tmp_path / "cli.csv", tmp_path / "cli.json"
    run_fsp("track", two_faces, "--face", face, "--out", cli_csv, "--json", cli_json, "--quiet")

    subject = fsp.adapt(None, str(two_faces), face=face)
    track = fsp.Tracker(subject).track(str(two_faces), face=face)
    py_csv, py_json = tmp_path / "py.csv", tmp_path / "py.json"
    track.to_csv(py_csv)
    track.save_json(py_json)

    assert py_csv.read_bytes() == cli_csv.read_bytes()
    cli, py = json.loads(cli_json.read_text()), json.loads(py_json.read_text())
    # Nothing names the caller: the video path is the one both were given.
    assert py == cli
    assert len(track) == 12 and not track.lost.any()

    # A JSON written from Python feeds `fsp render` and `fsp export`.
    rendered = tmp_path / "render.mp4"
    run_fsp("render", py_json, "--video", two_faces, "--out", rendered, "--quiet")
    assert rendered.stat().st_size > 0
    glb = tmp_path / "track.glb"
    run_fsp("export", "gltf", py_json, "--out", glb)
    assert glb.stat().st_size > 0


def test_faces_differ(two_faces, tmp_path):
    """face=1 really is the other face (the test above would pass if both tracked face 0)."""
    s0 = fsp.adapt(None, str(two_faces), face=0)
    s1 = fsp.adapt(None, str(two_faces), face=1)
    assert s1.translation[2] > 1.2 * s0.translation[2]
    assert s0.origin["landmarks"] == s1.origin["landmarks"] == "(found by fsp's face landmarker)"


BAD = [("levels", 9), ("iterations", 0), ("downscale", 17), ("fsp_prior", -1.0),
       ("prior_rest_frames", 0.0), ("lip_contact", -0.5), ("pose_prediction", 2.0),
       ("landmark_weight", -1.0)]


@pytest.mark.parametrize("name,bad", BAD)
def test_option_checks_are_one_check(seq, subject, tmp_path, name, bad):
    """Each bad value through `fsp track` and `fsp.Tracker`: one message, the option spelled
    as each front door spells it."""
    with pytest.raises(ValueError) as e:
        fsp.Tracker(subject, **{name: bad})
    py = str(e.value)
    assert py.startswith(f"{name} must be"), py
    flag = "--" + name.replace("_", "-")
    p = run_fsp("track", tmp_path / "none.mp4", flag, bad, "--out", tmp_path / "o.csv",
                check=False)
    assert p.returncode == 1, p.stderr
    m = re.search(rf"{flag} must be[^\n]*", p.stderr)
    assert m, p.stderr
    assert m.group(0) == flag + py[len(name):]


def test_save_json_needs_metadata(tmp_path, seq, subject):
    track = fsp.Tracker(subject).track(seq.frames)
    track.to_csv(tmp_path / "t.csv")
    with pytest.raises(ValueError, match="read from a CSV"):
        fsp.Track.load(str(tmp_path / "t.csv")).save_json(tmp_path / "t.json")
    assert not (tmp_path / "t.json").exists()
    # Arrays give a JSON too, read back with its rows.
    track.save_json(tmp_path / "a.json")
    back = fsp.Track.load(str(tmp_path / "a.json"))
    np.testing.assert_array_equal(back.fsp, track.fsp)
