import json

import numpy as np
import pytest

import fsp


def test_adapt_on_synthetic_frame(seq, subject, model):
    assert seq.landmark_scheme == "mediapipe468"
    assert subject.scheme == "mediapipe468"
    assert subject.image_size == (360, 288)
    assert subject.rms_px < 1.0
    assert subject.mean.shape == (model.n_vertices, 3)
    assert subject.uv.shape == (model.n_vertices, 2)
    assert np.all((subject.uv >= -0.1) & (subject.uv <= 1.1))
    np.testing.assert_array_equal(subject.texture, seq.frames[0])
    assert subject.model_id == model.id
    cam = subject.camera
    assert (cam["width"], cam["height"]) == (360, 288) and cam["fx"] == 360
    # The truth's pose at frame 0 (degrees, mm).
    np.testing.assert_allclose(subject.rotation, seq.rotation[0], atol=2.0)
    assert abs(subject.translation[2] - seq.translation[0][2]) < 0.1 * seq.translation[0][2]
    assert subject.origin == {"source": "<array>", "frame": 0, "landmarks": "<array>"}
    assert "mediapipe468" in repr(subject)


def test_adapt_focal_and_explicit_scheme(seq):
    s = fsp.adapt(fsp.SpeechModel.default(), seq.frames[0], seq.landmarks, "mediapipe468",
                  focal=500.0)
    assert s.camera["fx"] == 500.0


def test_adapt_accepts_non_contiguous_arrays(seq, subject):
    img = np.ascontiguousarray(seq.frames[0][:, ::-1])[:, ::-1]  # a negative-stride view
    assert not img.flags["C_CONTIGUOUS"]
    pts = np.asfortranarray(seq.landmarks.astype(np.float32).astype(np.float64))
    s = fsp.adapt(None, img, np.asfortranarray(seq.landmarks))
    np.testing.assert_array_equal(s.mean, subject.mean)
    np.testing.assert_array_equal(s.texture, seq.frames[0])
    s32 = fsp.adapt(None, seq.frames[0], pts)
    assert s32.rms_px < 1.0


FEATURES = {"right_eye_outer": 33, "right_eye_inner": 133, "left_eye_inner": 362,
            "left_eye_outer": 263, "nose_bridge": 168, "nose_tip": 1, "subnasale": 2,
            "mouth_right": 61, "mouth_left": 291, "upper_lip_top": 0, "lower_lip_bottom": 17,
            "chin": 152}


def test_adapt_and_fit_named_subset(seq):
    names = list(FEATURES)
    pts = seq.landmarks[[FEATURES[n] for n in names]]
    s = fsp.adapt(None, seq.frames[0], pts, names=names)
    assert s.scheme == "named" and s.rms_px < 3.0
    fit = fsp.fit_landmarks(s, pts, names=names)
    assert fit.n_points == len(names)
    with pytest.raises(ValueError, match="unknown feature"):
        fsp.adapt(None, seq.frames[0], pts, names=names[:-1] + ["ear"])
    with pytest.raises(ValueError, match="names go with scheme"):
        fsp.adapt(None, seq.frames[0], seq.landmarks, scheme="mediapipe468", names=names)


def test_fit_landmarks_subject_and_model(seq, subject, model):
    fit = fsp.fit_landmarks(subject, seq.landmarks)
    assert fit.converged and fit.n_points > 400 and fit.rms_px < 1.0
    assert fit.fsp.shape == (4,) and fit.rotation.shape == (3,) and fit.translation.shape == (3,)
    np.testing.assert_allclose(fit.rotation, subject.rotation, atol=1.0)
    fm = fsp.fit_landmarks(model, seq.landmarks, image_size=(360, 288))
    assert fm.n_points == fit.n_points and fm.rms_px < 2.0
    # The same as an explicit focal of the default camera.
    f2 = fsp.fit_landmarks(model, seq.landmarks, image_size=(360, 288), focal=360.0)
    np.testing.assert_array_equal(f2.fsp, fm.fsp)
    assert "Fit(" in repr(fit) and fit.iterations >= 1


def test_landmarks_from_file(tmp_path, seq, subject):
    path = tmp_path / "l.json"
    path.write_text(json.dumps({"scheme": "mediapipe468", "image_size": [360, 288],
                                "points": seq.landmarks.tolist()}))
    s = fsp.adapt(None, seq.frames[0], path)
    np.testing.assert_array_equal(s.mean, subject.mean)
    assert s.origin["landmarks"] == str(path)
    fit = fsp.fit_landmarks(None, str(path))
    assert fit.n_points > 400
    with pytest.raises(ValueError, match="come from the landmarks file"):
        fsp.adapt(None, seq.frames[0], path, scheme="mediapipe468")
    wrong = tmp_path / "w.json"
    wrong.write_text(json.dumps({"scheme": "mediapipe468", "image_size": [640, 480],
                                 "points": seq.landmarks.tolist()}))
    with pytest.raises(fsp.LandmarksError, match="640x480"):
        fsp.adapt(None, seq.frames[0], wrong)
    with pytest.raises(fsp.LandmarksError, match="does not exist"):
        fsp.adapt(None, seq.frames[0], tmp_path / "missing.json")


def test_adapt_argument_errors(seq):
    img, pts = seq.frames[0], seq.landmarks
    with pytest.raises(ValueError, match="image must be an .H, W, 3. uint8 RGB array, got dtype"):
        fsp.adapt(None, img.astype(np.float32), pts)
    with pytest.raises(ValueError, match="image must be .* got shape"):
        fsp.adapt(None, img[:, :, 0], pts)
    with pytest.raises(ValueError, match="image must be"):
        fsp.adapt(None, img[:, :, :2], pts)
    bad = pts.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"landmarks\[7\] is not finite"):
        fsp.adapt(None, img, bad)
    with pytest.raises(ValueError, match="landmarks must be a .k, 2. array"):
        fsp.adapt(None, img, np.zeros((468, 3)))
    with pytest.raises(ValueError, match="landmarks has 10 points"):
        fsp.adapt(None, img, pts[:10])
    with pytest.raises(ValueError, match="scheme .* is unknown"):
        fsp.adapt(None, img, pts, scheme="dlib5")
    with pytest.raises(ValueError, match="landmarks: .*468"):
        fsp.adapt(None, img, pts, scheme="mediapipe478")
    with pytest.raises(ValueError, match="focal must be a positive"):
        fsp.adapt(None, img, pts, focal=-1.0)
    with pytest.raises(ValueError, match="focal must be a positive"):
        fsp.adapt(None, img, pts, focal=float("nan"))
    with pytest.raises(ValueError, match="landmarks must hold real numbers"):
        fsp.adapt(None, img, np.array([["a", "b"]] * 468))
    far = pts + 1000.0
    with pytest.raises(ValueError, match="landmarks: .*outside"):
        fsp.adapt(None, img, far)


def test_fit_argument_errors(seq, model):
    with pytest.raises(ValueError, match="image_size"):
        fsp.fit_landmarks(model, seq.landmarks)
    with pytest.raises(ValueError, match="subject_or_model must be a Subject or a SpeechModel"):
        fsp.fit_landmarks(42, seq.landmarks, image_size=(360, 288))
    with pytest.raises(ValueError, match="image_size must be positive"):
        fsp.fit_landmarks(model, seq.landmarks, image_size=(0, 288))
