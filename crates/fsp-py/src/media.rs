//! `fsp.synth`, `fsp.Video`, and `fsp.main` (the `fsp` command).

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use fsp_io::video::{FrameRange, FrameReader, VideoSource};
use fsp_synth::{synthesize, SynthOptions};
use numpy::ndarray::Array4;
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArray3, PyArray4};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{image_out, rows, vector};
use crate::errors::{self, value};

/// A synthetic talking-face sequence with its truth (:func:`fsp.synth`).
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Synth", frozen)]
pub struct PySynth {
    /// (n, H, W, 3) uint8 frames.
    #[pyo3(get)]
    frames: Py<PyArray4<u8>>,
    /// (n,) presentation times (s).
    #[pyo3(get)]
    time_s: Py<PyArray1<f64>>,
    /// (n, 4) true FSP (σ units).
    #[pyo3(get)]
    fsp: Py<PyArray2<f64>>,
    /// (n, 3) true head rotation, degrees.
    #[pyo3(get)]
    rotation: Py<PyArray2<f64>>,
    /// (n, 3) true head translation (mm).
    #[pyo3(get)]
    translation: Py<PyArray2<f64>>,
    /// (468, 2) MediaPipe-468 landmarks of frame 0, projected from the head.
    #[pyo3(get)]
    landmarks: Py<PyArray2<f64>>,
    /// The scheme of :attr:`landmarks`: ``"mediapipe468"``.
    #[pyo3(get)]
    landmark_scheme: String,
    #[pyo3(get)]
    fps: f64,
    /// Factor the expression motion was scaled by to keep the truth within bounds.
    #[pyo3(get)]
    motion_scale: f64,
    /// ``{"fx", "fy", "cx", "cy", "width", "height"}``.
    #[pyo3(get)]
    camera: Py<PyDict>,
}

#[pymethods]
impl PySynth {
    fn __len__(&self, py: Python<'_>) -> usize {
        self.frames.bind(py).shape()[0]
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let s = self.frames.bind(py).shape().to_vec();
        format!(
            "Synth({} frames of {}x{} at {} fps)",
            s[0], s[2], s[1], self.fps
        )
    }
}

/// Renders a synthetic talking-face sequence with known FSP and pose (what ``fsp synth``
/// writes, kept in memory): the accuracy yardstick of the tracker.
///
/// >>> s = fsp.synth(frames=10)
/// >>> s.frames.shape, s.fsp.shape
/// ((10, 288, 360, 3), (10, 4))
/// >>> subject = fsp.adapt(None, s.frames[0], s.landmarks)
#[pyfunction]
#[pyo3(signature = (frames=60, width=360, height=288, *, fps=25.0, noise=2.0/255.0, seed=1, lighting_change=true, supersample=3, face_fraction=0.4, motion=1.0, off_subspace=1.0, head_motion=1.0))]
pub fn synth(
    py: Python<'_>,
    frames: usize,
    width: u32,
    height: u32,
    fps: f64,
    noise: f64,
    seed: u64,
    lighting_change: bool,
    supersample: u32,
    face_fraction: f64,
    motion: f64,
    off_subspace: f64,
    head_motion: f64,
) -> PyResult<PySynth> {
    let opts = SynthOptions {
        frames,
        width,
        height,
        fps,
        noise,
        seed,
        lighting_change,
        supersample,
        face_fraction,
        motion,
        off_subspace,
        head_motion,
        ..SynthOptions::default()
    };
    opts.validate().map_err(|e| value(e.to_string()))?;
    let (w, h) = (width as usize, height as usize);
    let (pixels, seq) = py
        .detach(|| {
            let mut pixels = Vec::with_capacity(frames * w * h * 3);
            let seq = synthesize(&opts, |f| {
                pixels.extend_from_slice(f.image.as_raw());
                Ok(())
            })?;
            Ok((pixels, seq))
        })
        .map_err(errors::synth)?;
    let n = seq.truth.len();
    let frames = Array4::from_shape_vec((n, h, w, 3), pixels)
        .map_err(|e| value(e.to_string()))?
        .into_pyarray(py);
    let t = &seq.truth;
    let lm = seq.landmarks0.frames[0].1.clone().unwrap_or_default();
    let c = seq.camera;
    let camera = crate::subject::camera_dict(py, &c)?;
    let times: Vec<f64> = t.iter().map(|x| x.time_s).collect();
    let fsp: Vec<[f64; 4]> = t.iter().map(|x| x.fsp).collect();
    let rot: Vec<[f64; 3]> = t.iter().map(|x| x.rotation_deg()).collect();
    let tr: Vec<[f64; 3]> = t.iter().map(|x| x.pose.translation).collect();
    Ok(PySynth {
        frames: frames.unbind(),
        time_s: vector(py, &times).unbind(),
        fsp: rows(py, &fsp).unbind(),
        rotation: rows(py, &rot).unbind(),
        translation: rows(py, &tr).unbind(),
        landmarks: rows(py, &lm).unbind(),
        landmark_scheme: seq.landmarks0.scheme.name().to_string(),
        fps,
        motion_scale: seq.motion_scale,
        camera: camera.unbind(),
    })
}

/// A video file ffmpeg reads, a folder of numbered images, or one image. Iterating gives its
/// frames as (H, W, 3) uint8 arrays, decoded one at a time.
///
/// >>> video = fsp.Video("clip.mp4")                          # doctest: +SKIP
/// >>> video.width, video.height, video.fps                   # doctest: +SKIP
/// >>> first = next(iter(video))                              # doctest: +SKIP
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Video", frozen)]
pub struct PyVideo {
    pub(crate) source: VideoSource,
}

#[pymethods]
impl PyVideo {
    #[new]
    fn py_new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let source = py
            .detach(|| VideoSource::open(&path))
            .map_err(errors::video)?;
        Ok(PyVideo { source })
    }

    #[getter]
    fn path(&self) -> PathBuf {
        self.source.path().to_path_buf()
    }

    #[getter]
    fn width(&self) -> u32 {
        self.source.info().width
    }

    #[getter]
    fn height(&self) -> u32 {
        self.source.info().height
    }

    #[getter]
    fn fps(&self) -> f64 {
        self.source.info().fps
    }

    /// Number of frames, when the container says (or estimated from the duration).
    #[getter]
    fn n_frames(&self) -> Option<u64> {
        self.source.info().estimated_frames()
    }

    /// Frames ``start..end`` (end exclusive, None = to the end).
    #[pyo3(signature = (start=0, end=None, *, with_time=false))]
    fn frames(
        &self,
        py: Python<'_>,
        start: usize,
        end: Option<usize>,
        with_time: bool,
    ) -> PyResult<PyFrameIter> {
        let reader = py
            .detach(|| self.source.frames(FrameRange::new(start, end)))
            .map_err(errors::video)?;
        Ok(PyFrameIter {
            reader: Mutex::new(reader),
            with_time,
        })
    }

    fn __iter__(&self, py: Python<'_>) -> PyResult<PyFrameIter> {
        self.frames(py, 0, None, false)
    }

    fn __repr__(&self) -> String {
        let i = self.source.info();
        format!(
            "Video({:?}, {}x{}, {} fps)",
            self.source.path().display().to_string(),
            i.width,
            i.height,
            i.fps
        )
    }
}

/// The frames of a :class:`Video`: (H, W, 3) uint8 arrays, or ``(index, time_s, array)`` with
/// ``with_time=True``.
#[derive(Debug)]
#[pyclass(module = "fsp", name = "FrameIter")]
pub struct PyFrameIter {
    reader: Mutex<FrameReader>,
    with_time: bool,
}

#[pymethods]
impl PyFrameIter {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let reader = self
            .reader
            .get_mut()
            .map_err(|_| value("the video reader failed"))?;
        match py.detach(|| reader.next()) {
            None => Ok(None),
            Some(Err(e)) => Err(errors::video(e)),
            Some(Ok(f)) => {
                let img: Bound<'py, PyArray3<u8>> = image_out(py, f.image);
                if self.with_time {
                    Ok(Some((f.index, f.time_s, img).into_pyobject(py)?.into_any()))
                } else {
                    Ok(Some(img.into_any()))
                }
            }
        }
    }
}

/// The ``fsp`` command: runs the CLI (the same ``run`` as the Rust binary) on ``args``
/// (default ``sys.argv[1:]``) and returns its exit code (0 success, 1 failure, 2 usage error).
///
/// >>> fsp.main(["--version"])                                # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (args=None))]
pub fn main(py: Python<'_>, args: Option<Vec<OsString>>) -> PyResult<i32> {
    let mut argv: Vec<OsString> = vec!["fsp".into()];
    match args {
        Some(a) => argv.extend(a),
        None => {
            let sys_argv: Vec<OsString> = py.import("sys")?.getattr("argv")?.extract()?;
            argv.extend(sys_argv.into_iter().skip(1));
            // As the console command, let Ctrl-C stop the run (Python's handler would only set
            // a flag that nobody reads while Rust works).
            if let Ok(signal) = py.import("signal") {
                if let (Ok(sigint), Ok(dfl)) = (signal.getattr("SIGINT"), signal.getattr("SIG_DFL"))
                {
                    let _ = signal.call_method1("signal", (sigint, dfl));
                }
            }
        }
    }
    let code = py.detach(|| fsp_cli::run(argv));
    Ok((0..=255u8)
        .find(|&k| ExitCode::from(k) == code)
        .map_or(1, i32::from))
}
