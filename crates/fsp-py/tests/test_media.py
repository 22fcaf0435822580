import numpy as np
import pytest

import fsp
from conftest import run_fsp


def test_synth_in_memory(seq):
    assert len(seq) == 6 and "Synth(6 frames" in repr(seq)
    assert seq.frames.shape == (6, 288, 360, 3) and seq.frames.dtype == np.uint8
    assert seq.fsp.shape == (6, 4) and seq.rotation.shape == (6, 3)
    assert seq.translation.shape == (6, 3) and seq.landmarks.shape == (468, 2)
    np.testing.assert_allclose(seq.time_s, np.arange(6) / 25.0)
    assert seq.camera["width"] == 360 and seq.fps == 25.0 and seq.motion_scale > 0
    assert seq.frames[1].std() > 10  # an image, not a blank
    assert np.ptp(seq.fsp[:, 0]) > 0  # the truth moves
    small = fsp.synth(2, 64, 48, noise=0.0, supersample=1, seed=5, lighting_change=False,
                      motion=0.0, head_motion=0.0, off_subspace=0.0, face_fraction=0.5, fps=10)
    assert small.frames.shape == (2, 48, 64, 3)
    np.testing.assert_allclose(small.time_s, [0.0, 0.1])
    with pytest.raises(ValueError, match="frames must be at least 1"):
        fsp.synth(frames=0)
    with pytest.raises(ValueError, match="noise"):
        fsp.synth(frames=1, noise=2.0)


def test_render(seq, subject, model):
    img = fsp.render(subject)
    assert img.shape == (288, 360, 3) and img.dtype == np.uint8
    # At the adaptation pose and a_rest, over the frame, it reproduces the frame.
    assert np.abs(img.astype(int) - seq.frames[0]).mean() < 3.0
    black = np.zeros_like(seq.frames[0])
    face = fsp.render(subject, model.rest[:4], subject.rotation, subject.translation,
                      background=black)
    covered = face.any(axis=2)
    assert 0.05 < covered.mean() < 0.9
    turned = fsp.render(subject, rotation=subject.rotation + [0, 20, 0], background=black,
                        supersample=2)
    assert not np.array_equal(turned, face)
    with pytest.raises(ValueError, match="fsp must hold 4 numbers"):
        fsp.render(subject, [0.0, 1.0])
    with pytest.raises(ValueError, match="rotation holds a non-finite"):
        fsp.render(subject, rotation=[0, np.nan, 0])
    with pytest.raises(ValueError, match="background is 10x10"):
        fsp.render(subject, background=np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError, match="supersample"):
        fsp.render(subject, supersample=0)
    with pytest.raises(ValueError, match="behind the camera"):
        fsp.render(subject, translation=[0, 0, -500])


def test_subject_save_load(tmp_path, subject):
    path = tmp_path / "s.json"
    subject.save(path)
    back = fsp.Subject.load(path)
    np.testing.assert_array_equal(back.mean, subject.mean)
    np.testing.assert_array_equal(back.uv, subject.uv)
    np.testing.assert_array_equal(back.texture, subject.texture)
    np.testing.assert_array_equal(back.rotation, subject.rotation)
    assert back.camera == subject.camera and back.origin == subject.origin
    assert back.scale == subject.scale and back.rms_px == subject.rms_px
    assert back.model.id == subject.model.id
    assert fsp.Subject.load(str(path), fsp.SpeechModel.default()).scheme == subject.scheme
    with pytest.raises(fsp.SubjectFileError, match="does not exist"):
        fsp.Subject.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(fsp.SubjectFileError, match="not an fsp subject file"):
        fsp.Subject.load(bad)
    with pytest.raises(fsp.FspError):
        subject.save(tmp_path / "missing" / "s.json")


def test_video_reading(synth_dir):
    v = fsp.Video(synth_dir / "video.mp4")
    assert (v.width, v.height) == (360, 288) and v.fps == 25.0 and v.n_frames == 10
    assert "video.mp4" in str(v.path) and "Video(" in repr(v)
    frames = list(v)
    assert len(frames) == 10 and frames[0].shape == (288, 360, 3)
    assert frames[0].dtype == np.uint8
    part = list(v.frames(3, 5, with_time=True))
    assert [p[0] for p in part] == [3, 4]
    assert part[0][1] == pytest.approx(3 / 25.0)
    np.testing.assert_array_equal(part[0][2], frames[3])
    with pytest.raises(fsp.VideoError, match="does not exist"):
        fsp.Video(synth_dir / "nope.mp4")
    with pytest.raises(fsp.VideoError, match="empty"):
        v.frames(5, 5)


def test_main_runs_the_cli(capfd):
    assert fsp.main(["--version"]) == 0
    assert "fsp " in capfd.readouterr().out
    assert fsp.main(["no-such-command"]) == 2
    assert fsp.main(["track", "/nonexistent.mp4", "--landmarks", "x.json"]) == 1
    assert "error:" in capfd.readouterr().err


def test_console_command():
    p = run_fsp("--help")
    assert "track" in p.stdout and "synth" in p.stdout
    p = run_fsp("fit", "/nonexistent.png", "--landmarks", "/nonexistent.json", check=False)
    assert p.returncode == 1 and "error:" in p.stderr
