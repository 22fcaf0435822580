"""The Python package gives the same numbers as the `fsp` command on the same input."""

import json

import numpy as np
import pytest

import fsp
from conftest import read_csv, run_fsp


def assert_same_csv(a, b, tol=1e-9):
    ha, va = read_csv(a)
    hb, vb = read_csv(b)
    assert ha == hb == list(fsp.CSV_COLUMNS)
    assert va.shape == vb.shape and va.shape[0] > 0
    np.testing.assert_allclose(va, vb, rtol=0, atol=tol, equal_nan=True)


def test_track_video_same_as_cli(synth_dir, tmp_path):
    video, lm = synth_dir / "video.mp4", synth_dir / "landmarks0.json"
    cli_csv = tmp_path / "cli.csv"
    run_fsp("track", video, "--landmarks", lm, "--out", cli_csv, "--quiet")

    # The same job from Python, by paths: adapt on frame 0, track the video.
    subject = fsp.adapt(None, str(video), str(lm))
    track = fsp.Tracker(subject).track(video)
    py_csv = tmp_path / "py.csv"
    track.to_csv(py_csv)
    assert_same_csv(cli_csv, py_csv)
    assert py_csv.read_text() == cli_csv.read_text()
    assert len(track) == 10 and not track.lost.any()

    # ... and from numpy arrays: decoded frames, landmarks read with json.
    frames = list(fsp.Video(video))
    doc = json.loads(lm.read_text())
    pts = np.array(doc["points"])
    subject2 = fsp.adapt(None, frames[0], pts, scheme=doc["scheme"])
    np.testing.assert_array_equal(subject2.mean, subject.mean)
    track2 = fsp.Tracker(subject2).track(iter(frames), fps=fsp.Video(video).fps)
    arr_csv = tmp_path / "arrays.csv"
    track2.to_csv(arr_csv)
    assert_same_csv(cli_csv, arr_csv)

    # The numbers are those of the truth too (a loose check: the tracker works).
    _, truth = read_csv(synth_dir / "truth.csv")
    _, cli = read_csv(cli_csv)
    rmse = np.sqrt(np.mean((cli[:, 2:6] - truth[:, 2:6]) ** 2, axis=0))
    assert np.all(rmse < 0.6), rmse


def test_subject_files_shared_with_cli(synth_dir, tmp_path):
    video, lm = synth_dir / "video.mp4", synth_dir / "landmarks0.json"
    cli_subject = tmp_path / "cli_subject.json"
    run_fsp("adapt", video, "--landmarks", lm, "--out", cli_subject)
    py_subject = tmp_path / "py_subject.json"
    fsp.adapt(None, str(video), str(lm)).save(py_subject)
    assert json.loads(py_subject.read_text()) == json.loads(cli_subject.read_text())

    # A subject written by the CLI, tracked from Python, equals `fsp track --subject`.
    cli_csv = tmp_path / "cli.csv"
    run_fsp("track", video, "--subject", cli_subject, "--start", 2, "--end", 7,
            "--out", cli_csv, "--quiet")
    subject = fsp.Subject.load(cli_subject)
    track = fsp.Tracker(subject).track(str(video), start=2, end=7)
    np.testing.assert_array_equal(track.frame, [2, 3, 4, 5, 6])
    py_csv = tmp_path / "py.csv"
    track.to_csv(py_csv)
    assert_same_csv(cli_csv, py_csv)


def test_fit_same_as_cli(synth_dir, tmp_path):
    video, lm = synth_dir / "video.mp4", synth_dir / "landmarks0.json"
    out = tmp_path / "fit.json"
    run_fsp("fit", video, "--landmarks", lm, "--json", out)
    cli = json.loads(out.read_text())
    fit = fsp.fit_landmarks(fsp.SpeechModel.default(), str(lm))
    names = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"]
    np.testing.assert_allclose(fit.fsp, [cli[n] for n in names], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fit.rotation, [cli["rot_x_deg"], cli["rot_y_deg"],
                                              cli["rot_z_deg"]], rtol=0, atol=1e-9)
    assert fit.n_points == cli["n_points"]


def test_subject_from_a_track_json_is_the_one_tracked_with(synth_dir, tmp_path):
    video, lm = synth_dir / "video.mp4", synth_dir / "landmarks0.json"
    subject_file = tmp_path / "s.json"
    run_fsp("adapt", video, "--landmarks", lm, "--out", subject_file)
    out_json = tmp_path / "t.json"
    run_fsp("track", video, "--subject", subject_file, "--end", 3, "--out", tmp_path / "t.csv",
            "--json", out_json, "--quiet")
    saved = fsp.Subject.load(subject_file)
    embedded = fsp.Subject.from_track(out_json)
    np.testing.assert_array_equal(embedded.mean, saved.mean)
    track = fsp.Track.load(out_json)
    np.testing.assert_array_equal(track.landmarks(embedded), track.landmarks(saved))
    # It saves as a subject file that loads and tracks, its texture the frame's face.
    resaved = tmp_path / "resaved.json"
    embedded.save(resaved)
    again = fsp.Subject.load(resaved)
    np.testing.assert_array_equal(again.mean, saved.mean)
    assert again.texture.shape == saved.texture.shape
    np.testing.assert_array_equal(again.uv, saved.uv)
    run_fsp("track", video, "--subject", resaved, "--end", 2, "--out", tmp_path / "t2.csv",
            "--quiet")
    # A track without one (a CSV's JSON twin stripped of it) names the fix.
    doc = json.loads(out_json.read_text())
    del doc["meta"]["subject"]["embedded"]
    stripped = tmp_path / "stripped.json"
    stripped.write_text(json.dumps(doc))
    try:
        fsp.Subject.from_track(stripped)
    except fsp.SubjectFileError as e:
        assert "holds no subject" in str(e) and "--subject" in str(e)
    else:
        raise AssertionError("a track without a subject was accepted")


def test_multi_texture_from_python_matches_the_cli(synth_dir, tmp_path):
    """Tracker(..., textures="auto") blends reference textures as `fsp track --textures auto`
    does, on a video path and on arrays; bad specifications raise ValueError."""
    video, lm = synth_dir / "video.mp4", synth_dir / "landmarks0.json"
    cli_csv = tmp_path / "cli.csv"
    run_fsp("track", video, "--landmarks", lm, "--out", cli_csv, "--quiet", "--textures", "auto")
    subject = fsp.adapt(None, str(video), str(lm))
    tracker = fsp.Tracker(subject, textures="auto")
    assert tracker.options["textures"] == "auto"
    track = tracker.track(video)
    py_csv = tmp_path / "py.csv"
    track.to_csv(py_csv)
    assert py_csv.read_text() == cli_csv.read_text()
    refs = track.references
    assert len(refs) >= 2 and refs[0]["viseme"] == "rest" and refs[0]["frame"] == 0
    assert all(len(r["fsp"]) == 4 for r in refs)
    # The rest reference is the subject's own texture (no pose); the others were projected.
    assert refs[0]["rotation"] is None and refs[0]["translation"] is None
    assert all(len(r["rotation"]) == 3 and len(r["translation"]) == 3 for r in refs[1:])
    # From arrays: the same references and numbers.
    frames = list(fsp.Video(video))
    track2 = fsp.Tracker(subject, textures="auto").track(iter(frames), fps=fsp.Video(video).fps)
    assert [(r["viseme"], r["frame"]) for r in track2.references] == [
        (r["viseme"], r["frame"]) for r in refs]
    np.testing.assert_allclose(track2.fsp, track.fsp, atol=1e-4)
    # One texture tracks differently and names no references.
    single = fsp.Tracker(subject).track(video)
    assert single.references == []
    assert not np.allclose(single.fsp, track.fsp)
    with pytest.raises(ValueError, match="FRAME:VISEME"):
        fsp.Tracker(subject, textures="0:rest,3:zz")
    with pytest.raises(ValueError, match="use track()"):
        fsp.Tracker(subject, textures="auto").step(frames[1])
