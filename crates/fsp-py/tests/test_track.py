import math
import threading
import time

import numpy as np
import pytest

import fsp
from conftest import run_fsp


@pytest.fixture(scope="module")
def track(seq, subject):
    return fsp.Tracker(subject).track(seq.frames)


def test_track_arrays_follow_the_truth(seq, track):
    n = len(seq)
    assert len(track) == n
    assert track.fsp.shape == (n, 4) and track.rotation.shape == (n, 3)
    assert track.translation.shape == (n, 3) and track.measures.shape == (n, 4)
    assert track.cost.shape == (n,) and track.converged.dtype == np.bool_
    np.testing.assert_array_equal(track.frame, np.arange(n))
    np.testing.assert_allclose(track.time_s, np.arange(n) / 25.0)
    assert not track.lost.any()
    assert track.summary["frames"] == n and track.summary["lost"] == 0
    # A clean synthetic clip: the mouth is seen on every frame.
    assert track.summary["low_confidence"] == 0 and not track.low_confidence.any()
    assert (track.mouth_outliers < 0.4).all()
    rmse = np.sqrt(np.mean((track.fsp - seq.fsp) ** 2, axis=0))
    assert np.all(rmse < 0.6), rmse
    assert np.max(np.abs(track.rotation - seq.rotation)) < 2.0
    # The tracker moved: the FSP are not the start values throughout.
    assert np.ptp(track.fsp[:, 0]) > 0.05


def test_columns_csv_and_pandas(tmp_path, track):
    cols = track.columns()
    assert list(cols) == list(fsp.CSV_COLUMNS)
    np.testing.assert_array_equal(cols["jaw_opening"], track.fsp[:, 0])
    np.testing.assert_array_equal(cols["rot_y_deg"], track.rotation[:, 1])
    path = tmp_path / "t.csv"
    track.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(fsp.CSV_COLUMNS)
    assert len(lines) == len(track) + 1
    first = lines[1].split(",")
    assert float(first[2]) == pytest.approx(track.fsp[0, 0], abs=1e-12)
    with pytest.raises(fsp.OutputError):
        track.to_csv(tmp_path / "missing" / "t.csv")
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            track.to_pandas()
    else:
        df = track.to_pandas()
        assert list(df.columns) == list(fsp.CSV_COLUMNS) and len(df) == len(track)
        np.testing.assert_array_equal(df["lip_closure"].to_numpy(), track.fsp[:, 2])


def test_step_matches_track(seq, subject, track):
    tracker = fsp.Tracker(subject)
    results = [tracker.step(f) for f in seq.frames]
    np.testing.assert_array_equal(np.array([r.fsp for r in results]), track.fsp)
    np.testing.assert_array_equal(np.array([r.rotation for r in results]), track.rotation)
    np.testing.assert_array_equal(np.array([r.cost for r in results]), track.cost)
    r = results[-1]
    assert r.index == len(seq) - 1 and not r.lost and r.pixels > 1000 and r.iterations >= 1
    assert r.translation.shape == (3,) and isinstance(r.converged, bool)
    # reset() goes back to the start; track() leaves the live state alone.
    tracker.reset()
    again = tracker.step(seq.frames[0])
    np.testing.assert_array_equal(again.fsp, results[0].fsp)
    assert again.index == 0
    tracker.reset(fsp.fit_landmarks(subject, seq.landmarks))
    assert tracker.step(seq.frames[0]).fsp.shape == (4,)


def test_iterables_and_options(seq, subject, track):
    gen = (f for f in seq.frames[:3])
    t = fsp.Tracker(subject, "analytic", "cpu").track(gen, start=10, fps=50.0)
    np.testing.assert_array_equal(t.frame, [10, 11, 12])
    np.testing.assert_allclose(t.time_s, [0.2, 0.22, 0.24])
    np.testing.assert_array_equal(t.fsp, track.fsp[:3])
    lst = fsp.Tracker(subject).track(list(seq.frames[:2]))
    np.testing.assert_array_equal(lst.fsp, track.fsp[:2])
    one = fsp.Tracker(
        subject, levels=1, iterations=3, fsp_prior=0.0, downscale=2, pose_prediction=0.5
    )
    o = one.options
    assert (o["levels"], o["iterations"], o["downscale"], o["fsp_prior"]) == (1, 3, 2, 0.0)
    assert o["pose_prediction"] == 0.5
    assert fsp.Tracker(subject).options["pose_prediction"] == 1.0
    assert fsp.Tracker(subject).options["prior_rest_frames"] == 25.0
    fixed = fsp.Tracker(subject, prior_rest_frames=math.inf)
    assert fixed.options["prior_rest_frames"] == math.inf
    assert fsp.Tracker(subject).options["lip_contact"] == 0.1
    assert fsp.Tracker(subject, lip_contact=0.0).options["lip_contact"] == 0.0
    # The landmark term, frame by frame and over a clip (the network follows the face).
    lw = fsp.Tracker(subject, landmark_weight=30.0)
    assert lw.options["landmark_weight"] == 30.0
    stepped = [lw.step(f) for f in seq.frames[:3]]
    assert all(np.isfinite(r.fsp).all() for r in stepped)
    assert np.isfinite(lw.track(seq.frames[:3]).fsp).all()
    # The expressions that are not speech: "auto" by default (NaN on a neutral face), weights
    # when on (0 on the first frame, their zero); a bool or "off" / "auto" / "on".
    assert fsp.Tracker(subject).options["expressions"] == "auto"
    assert np.isnan(track.expressions).all() and track.expressions.shape == (len(track), 8)
    assert fsp.Tracker(subject, expressions=False).options["expressions"] == "off"
    assert fsp.Tracker(subject, expressions="ON").options["expressions"] == "on"
    with pytest.raises(ValueError, match="expressions"):
        fsp.Tracker(subject, expressions="sometimes")
    with pytest.raises(ValueError, match="expressions"):
        fsp.Tracker(subject, expressions=3.5)
    ex = fsp.Tracker(subject, expressions=True)
    assert ex.options["expressions"] == "on"
    et = ex.track(seq.frames[:3])
    assert et.expressions.shape == (3, 8) and np.isfinite(et.expressions).all()
    assert (et.expressions[0] == 0).all()
    assert list(et.columns()["smile"]) == list(et.expressions[:, 0])
    assert one.track(seq.frames[:2]).fsp.shape == (2, 4)
    assert "cpu" in one.backend and "Tracker(" in repr(one)
    fd = fsp.Tracker(subject, jacobian="fd", levels=1, iterations=2)
    assert fd.options["jacobian"] == "fd"
    assert fd.step(seq.frames[1]).fsp.shape == (4,)
    init = fsp.Tracker(subject, initial=fsp.fit_landmarks(subject, seq.landmarks))
    assert init.track(seq.frames[:1]).fsp.shape == (1, 4)


def test_tracker_argument_errors(seq, subject):
    with pytest.raises(ValueError, match="jacobian must be"):
        fsp.Tracker(subject, jacobian="numeric")
    with pytest.raises(ValueError, match="backend must be"):
        fsp.Tracker(subject, backend="tpu")
    with pytest.raises(ValueError, match="levels must be 1..=6"):
        fsp.Tracker(subject, levels=0)
    with pytest.raises(ValueError, match="iterations must be at least 1"):
        fsp.Tracker(subject, iterations=0)
    with pytest.raises(ValueError, match="fsp_prior"):
        fsp.Tracker(subject, fsp_prior=float("nan"))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="prior_rest_frames must be a number > 0"):
            fsp.Tracker(subject, prior_rest_frames=bad)
    for bad in (-1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="lip_contact must be a finite number ≥ 0"):
            fsp.Tracker(subject, lip_contact=bad)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="pose_prediction must be a number from 0 to 1"):
            fsp.Tracker(subject, pose_prediction=bad)
    with pytest.raises(ValueError, match="downscale must be"):
        fsp.Tracker(subject, downscale=0)
    with pytest.raises(TypeError):
        fsp.Tracker("not a subject")
    t = fsp.Tracker(subject)
    with pytest.raises(ValueError, match="frame is 100x50, the subject's camera is 360x288"):
        t.step(np.zeros((50, 100, 3), np.uint8))
    with pytest.raises(ValueError, match="frame must be .* got dtype"):
        t.step(seq.frames[0].astype(np.int16))
    frames = [seq.frames[0], seq.frames[1], seq.frames[2][:, :, :1]]
    with pytest.raises(ValueError, match=r"frames\[2\] must be"):
        t.track(frames)
    with pytest.raises(ValueError, match="frames is empty"):
        t.track([])
    with pytest.raises(ValueError, match="frames must be a video path"):
        t.track(42)
    with pytest.raises(ValueError, match="end 1 must be greater than start 2"):
        t.track(seq.frames, start=2, end=1)
    with pytest.raises(ValueError, match="landmarks .* needs frames to be a video path"):
        t.track(seq.frames, landmarks="l.json")
    with pytest.raises(fsp.VideoError, match="does not exist"):
        t.track("/nonexistent/video.mp4")


def test_long_calls_release_the_gil(seq, subject):
    tracker = fsp.Tracker(subject)
    # Long enough to see the other thread run (tracking got faster: twice the sequence once
    # took under 0.2 s).
    frames = np.concatenate([seq.frames] * 8)
    done = {}

    def work():
        t0 = time.perf_counter()
        tracker.track(frames)
        done["s"] = time.perf_counter() - t0

    th = threading.Thread(target=work)
    ticks = 0
    th.start()
    while th.is_alive():
        ticks += 1
        time.sleep(0.005)
    th.join()
    # While Rust tracks, this thread keeps running (about one tick per 5 ms).
    assert done["s"] > 0.2
    assert ticks > 0.3 * done["s"] / 0.005, (ticks, done)


def test_track_load_reads_back_csv_and_json(tmp_path, track, synth_dir):
    path = tmp_path / "t.csv"
    track.to_csv(path)
    back = fsp.Track.load(path)
    assert len(back) == len(track)
    np.testing.assert_array_equal(back.fsp, track.fsp)
    np.testing.assert_array_equal(back.rotation, track.rotation)
    # The CLI's CSV and JSON of one run read back to the same track.
    video, lm = synth_dir / "video.mp4", synth_dir / "landmarks0.json"
    run_fsp("track", video, "--landmarks", lm, "--out", tmp_path / "c.csv",
            "--json", tmp_path / "c.json", "--end", 4, "--quiet")
    c, j = fsp.Track.load(tmp_path / "c.csv"), fsp.Track.load(tmp_path / "c.json")
    assert len(c) == len(j) == 4
    np.testing.assert_allclose(j.fsp, c.fsp, rtol=1e-12)
    with pytest.raises(fsp.OutputError, match="missing.csv"):
        fsp.Track.load(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,nothing\n1,2\n")
    with pytest.raises(fsp.OutputError, match="bad.csv"):
        fsp.Track.load(bad)


def test_track_landmarks_land_on_the_truth(seq, subject, track):
    # The synthetic truth's landmarks of frame 0 come from the full ICT mesh the generator
    # renders, not from the tracking model: the projected track must land within a few pixels.
    pts = track.landmarks(subject, seq.landmark_scheme)
    assert pts.shape == (len(track), len(seq.landmarks), 2)
    err = np.linalg.norm(pts[0] - seq.landmarks, axis=1)
    assert np.nanmedian(err) < 3.0, np.nanmedian(err)
    # They move with the track: frame 0 and the last frame differ.
    assert np.nanmax(np.abs(pts[-1] - pts[0])) > 0.1
    with pytest.raises(ValueError, match="no landmarks of scheme"):
        track.landmarks(subject, "dlib5")


def test_landmark_points_are_linear_in_the_modes(model):
    mu = model.landmark_points("mediapipe468")
    assert mu.shape == (468, 3) and not np.isnan(mu).any()
    e0 = model.landmark_points("mediapipe468", [1.0])
    two = model.landmark_points("mediapipe468", [2.0, 0.0, -1.0])
    e2 = model.landmark_points("mediapipe468", [0.0, 0.0, 1.0])
    np.testing.assert_allclose(two, mu + 2 * (e0 - mu) - (e2 - mu), atol=1e-3)
    # The jaw mode moves the chin (152) down (+y: the model's y axis points down), the
    # forehead (10) hardly.
    assert (e0 - mu)[152, 1] > 1.0 and abs((e0 - mu)[10, 1]) < 0.1
    assert model.landmark_points("multipie68").shape == (68, 3)
    with pytest.raises(ValueError, match="no landmarks of scheme"):
        model.landmark_points("dlib5")
