import numpy as np
import pytest

import fsp


def test_default_model_properties(model):
    assert model.mode_names[:4] == ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"]
    assert model.n_modes == len(model.mode_names) == model.sigma.shape[0] == model.rest.shape[0]
    assert model.sigma.dtype == np.float32 and np.all(model.sigma > 0)
    assert model.rest.dtype == np.float32
    n = model.n_vertices
    assert n > 1000
    assert model.mean.shape == (n, 3) and model.mean.dtype == np.float32
    assert model.basis.shape == (model.n_modes, n, 3)
    t = model.triangles
    assert t.ndim == 2 and t.shape[1] == 3 and t.dtype == np.uint32
    assert t.max() < n
    assert set(model.landmark_schemes) >= {"mediapipe478", "mediapipe468", "multipie68", "named"}
    assert len(model.id) >= 8 and model.id in repr(model)


def test_shape_is_mean_plus_basis(model):
    a = np.array([1.5, -0.5, 0.25, 2.0])
    x = model.shape(a)
    assert x.shape == (model.n_vertices, 3) and x.dtype == np.float32
    expected = model.mean + np.tensordot(a.astype(np.float32), model.basis[:4], axes=1)
    np.testing.assert_allclose(x, expected, atol=1e-4)
    np.testing.assert_array_equal(model.shape([]), model.mean)
    # A list, an int array and a strided view are accepted.
    np.testing.assert_allclose(model.shape([2]), model.shape(np.array([2.0])))
    strided = np.array([1.5, 9, -0.5, 9, 0.25, 9, 2.0, 9])[::2]
    np.testing.assert_array_equal(model.shape(strided), x)


def test_shape_rejects_bad_input(model):
    with pytest.raises(ValueError, match="a must be a vector of at most"):
        model.shape(np.zeros(model.n_modes + 1))
    with pytest.raises(ValueError, match="non-finite"):
        model.shape([np.nan])
    with pytest.raises(ValueError, match="real numbers"):
        model.shape(["x"])
    with pytest.raises(ValueError, match="a must be a vector"):
        model.shape(np.zeros((2, 2)))


def test_model_load_errors(tmp_path):
    with pytest.raises(fsp.ModelError):
        fsp.SpeechModel.load(tmp_path / "missing.bin")
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not a model")
    with pytest.raises(fsp.FspError):
        fsp.SpeechModel.load(bad)


def test_exception_hierarchy():
    for e in (fsp.VideoError, fsp.LandmarksError, fsp.AdaptError, fsp.TrackingError,
              fsp.SubjectFileError, fsp.RenderError, fsp.OutputError, fsp.SynthError,
              fsp.ModelError):
        assert issubclass(e, fsp.FspError)
    assert issubclass(fsp.FspError, Exception)


def test_version_and_columns():
    assert fsp.__version__.count(".") == 2
    assert fsp.CSV_COLUMNS[:6] == ("frame", "time_s", "jaw_opening", "lip_rounding",
                                   "lip_closure", "lip_raising")
    assert fsp.CSV_COLUMNS[20:22] == ("mouth_outliers", "low_confidence")
    assert fsp.CSV_COLUMNS[22:] == fsp.EXPRESSION_NAMES
    assert fsp.EXPRESSION_NAMES[0] == "smile"


def test_stubs_cover_the_api():
    from pathlib import Path
    stub = (Path(fsp.__file__).parent / "_fsp.pyi").read_text()
    assert (Path(fsp.__file__).parent / "py.typed").exists()
    for name in fsp.__all__:
        assert (f"def {name}(" in stub or f"class {name}" in stub or f"{name}:" in stub), name
