//! `fsp.Tracker`, `fsp.Track`, `fsp.FrameResult`.
//!
//! Here the `Tracker` class; its whole-clip tracking in `run`, the option strings in `options`,
//! `FrameResult` in `frame` and `Track` (numpy columns, CSV/JSON) in `result`.

mod frame;
mod options;
mod result;
mod run;

use std::path::PathBuf;
use std::sync::Arc;

use fsp_app::job::Provenance;
use fsp_app::pipeline::{make_backend, BackendKind};
use fsp_core::camera::Pose;
use fsp_core::SpeechModel;
use fsp_io::SubjectFile;
use fsp_track::multitex::{Textures, TexturesParseError};
use fsp_track::tracker::{auto_downscale, Tracker, TrackerOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{as_path, image_arg};
use crate::errors::{self, value};
use crate::media::PyVideo;
use crate::subject::{PyFit, PySubject};

pub use frame::PyFrameResult;
pub(crate) use options::parse_backend;
pub use result::PyTrack;

use options::{options_dict, parse_expressions, parse_jacobian};
use run::{Relocation, FROM_ARRAYS};

/// The photometric tracker of one subject (paper §4).
///
/// ``jacobian`` is ``"analytic"`` (one render per iteration) or ``"fd"`` (the paper's finite
/// differences); ``backend`` ``"auto"`` (a hardware GPU when there is one, else the CPU
/// renderer), ``"gpu"`` or ``"cpu"``; ``levels`` pyramid levels, ``iterations`` LM iterations
/// per level, ``downscale`` the working-resolution factor (default max(W, H) // 640, at least 1),
/// ``fsp_prior`` the weight of the FSP prior, ``prior_rest_frames`` a_rest's weight in frames
/// in the prior's moving centre (``math.inf``: the centre stays at a_rest; as
/// ``fsp track --prior-rest-frames``), ``lip_contact`` the weight of the lips'
/// non-penetration penalty (0: off; as ``fsp track --lip-contact``), ``pose_prediction`` the
/// fraction (0 to 1) of the head pose's last frame-to-frame change added to where each frame's search starts (as
/// ``fsp track --pose-prediction``), ``max_mouth_outliers`` the share of the mouth (0 to 1)
/// outside the image or unmatched above which a frame is flagged ``low_confidence`` (as
/// ``fsp track --max-mouth-outliers``), ``landmark_weight`` the weight of the landmark term
/// (the lips of fsp's embedded Face Landmarker network on every frame drawn on the model's; 0:
/// the photometric error alone; as ``fsp track --landmark-weight``), ``expressions`` when the
/// expressions that are not speech (smile, frown, cheeks, eyelids, brows, the mouth pulled
/// sideways) are tracked beside the FSP: ``"auto"`` (the default: a clip where the face holds
/// one, frown and cheek_raise aside, at 0.4 for 12 frames is tracked with them throughout, as
/// ``fsp track`` does; :meth:`step` turns them on from that frame), ``"on"`` (or ``True``),
/// ``"off"`` (or ``False``), as ``fsp track --expressions``
/// (:attr:`Track.expressions`); ``initial`` a :class:`Fit` to start from (default:
/// the subject's adaptation pose and a_rest). The defaults are those of ``fsp track``.
///
/// :meth:`track` tracks a whole clip from that start, as ``fsp track`` does; :meth:`step`
/// tracks one frame from the previous one, for live use.
///
/// >>> tracker = fsp.Tracker(subject)                      # doctest: +SKIP
/// >>> track = tracker.track("clip.mp4")                   # doctest: +SKIP
/// >>> track.fsp.shape                                     # doctest: +SKIP
/// (75, 4)
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Tracker")]
pub struct PyTracker {
    file: SubjectFile,
    model: Arc<SpeechModel>,
    options: TrackerOptions,
    backend: BackendKind,
    initial: Option<(Pose, [f64; 4])>,
    /// Where the subject came from (the track JSON's `meta.subject`).
    provenance: Provenance,
    /// The tracker `step` uses (made at construction, which checks the options).
    live: Tracker,
    live_backend: String,
    frames_stepped: usize,
    /// The landmarks `step` gives the landmark term (when `landmark_weight` > 0).
    guide: Option<fsp_app::pipeline::Guide>,
}

impl PyTracker {
    fn new_tracker(&self, py: Python<'_>) -> PyResult<(Tracker, String)> {
        make_tracker(
            py,
            &self.file,
            &self.model,
            &self.options,
            self.backend,
            self.initial,
        )
    }
}

fn make_tracker(
    py: Python<'_>,
    file: &SubjectFile,
    model: &SpeechModel,
    options: &TrackerOptions,
    backend: BackendKind,
    initial: Option<(Pose, [f64; 4])>,
) -> PyResult<(Tracker, String)> {
    py.detach(|| {
        let (choice, desc) = make_backend(backend).map_err(errors::pipeline)?;
        let mut t = Tracker::new(
            model,
            &file.subject,
            &file.texture,
            file.subject.camera,
            choice,
            options.clone(),
        )
        .map_err(errors::track)?;
        if let Some((pose, fsp)) = initial {
            t.reinit(pose, fsp);
        }
        Ok((t, desc))
    })
}

#[pymethods]
impl PyTracker {
    #[new]
    #[pyo3(signature = (subject, jacobian="analytic", backend="auto", *, levels=2, iterations=10, downscale=None, fsp_prior=TrackerOptions::default().fsp_prior, prior_rest_frames=TrackerOptions::default().prior_rest_frames, lip_contact=TrackerOptions::default().lip_contact, pose_prediction=TrackerOptions::default().pose_prediction, max_mouth_outliers=TrackerOptions::default().max_mouth_outliers, landmark_weight=TrackerOptions::default().landmark_weight, expressions=None, initial=None, textures="single"))]
    fn py_new(
        py: Python<'_>,
        subject: PyRef<'_, PySubject>,
        jacobian: &str,
        backend: &str,
        levels: usize,
        iterations: usize,
        downscale: Option<u32>,
        fsp_prior: f64,
        prior_rest_frames: f64,
        lip_contact: f64,
        pose_prediction: f64,
        max_mouth_outliers: f64,
        landmark_weight: f64,
        expressions: Option<&Bound<'_, PyAny>>,
        initial: Option<PyRef<'_, PyFit>>,
        textures: &str,
    ) -> PyResult<Self> {
        let jacobian = parse_jacobian(jacobian)?;
        let textures: Textures = textures.parse().map_err(|e: TexturesParseError| {
            value(e.to_string().replacen("--textures", "textures", 1))
        })?;
        let backend = parse_backend(backend)?;
        let expressions = parse_expressions(expressions)?;
        let file = subject.file.clone();
        let cam = file.subject.camera;
        let mut options = TrackerOptions {
            jacobian,
            levels,
            max_iterations: iterations,
            fsp_prior,
            prior_rest_frames,
            lip_contact,
            pose_prediction,
            max_mouth_outliers,
            landmark_weight,
            expressions,
            downscale: downscale.unwrap_or(1),
            textures,
            ..TrackerOptions::default()
        };
        // The check `fsp track` makes: the same messages, the option named as Python spells it.
        options.validate().map_err(|e| value(e.to_string()))?;
        if downscale.is_none() {
            options.downscale = auto_downscale(cam.width, cam.height);
        }
        let initial = initial.map(|f| (f.fit.pose, f.fit.fsp));
        let model = subject.model.clone();
        let (live, live_backend) = make_tracker(py, &file, &model, &options, backend, initial)?;
        Ok(PyTracker {
            file,
            model,
            options,
            backend,
            initial,
            provenance: subject.provenance.clone(),
            live,
            live_backend,
            frames_stepped: 0,
            guide: None,
        })
    }

    /// Tracks a clip from the tracker's start (the live :meth:`step` state is left alone).
    ///
    /// ``frames`` is the path of a video (or folder of numbered images, or image), a
    /// :class:`Video`, or any iterable of (H, W, 3) uint8 arrays of the subject's image size.
    /// For a video, ``start``/``end`` choose the frames (end exclusive) and ``landmarks`` (the
    /// path of per-frame landmarks JSON) re-initialises the tracker after a lost frame, as
    /// ``fsp track --landmarks`` does; without it (and with ``redetect=True``, the default) fsp
    /// finds face ``face`` (0 = the largest) again after a lost frame, as ``fsp track --face``
    /// does; times come from the container. The track then writes the JSON of
    /// ``fsp track --json`` (:meth:`Track.save_json`). For arrays, frame ``i`` is numbered ``start + i`` at time ``(start + i) / fps``.
    ///
    /// >>> track = fsp.Tracker(subject).track("clip.mp4")      # doctest: +SKIP
    /// >>> track.to_csv("clip.csv")                            # doctest: +SKIP
    #[pyo3(signature = (frames, *, start=0, end=None, landmarks=None, fps=25.0, redetect=true, face=0))]
    fn track(
        &self,
        py: Python<'_>,
        frames: &Bound<'_, PyAny>,
        start: usize,
        end: Option<usize>,
        landmarks: Option<PathBuf>,
        fps: f64,
        redetect: bool,
        face: usize,
    ) -> PyResult<PyTrack> {
        if let Some(e) = end {
            if e <= start {
                return Err(value(format!(
                    "end {e} must be greater than start {start} (start inclusive, end exclusive)"
                )));
            }
        }
        let video_path = match frames.cast::<PyVideo>() {
            Ok(v) => Some(v.get().source.path().to_path_buf()),
            Err(_) => as_path(frames),
        };
        if let Some(path) = video_path {
            let relocation = match landmarks {
                Some(l) => Relocation::Landmarks(l),
                None if redetect => Relocation::Face(face),
                None => Relocation::None,
            };
            return self.track_video(py, path, start, end, relocation);
        }
        if landmarks.is_some() {
            return Err(value(
                "landmarks (re-initialisation after a lost frame) needs frames to be a video path",
            ));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(value(format!("fps must be positive, got {fps}")));
        }
        let iter = frames.try_iter().map_err(|_| {
            value("frames must be a video path, a Video or an iterable of (H, W, 3) uint8 arrays")
        })?;
        let (mut tracker, desc) = self.new_tracker(py)?;
        let cam = self.file.subject.camera;
        let mut images = Vec::new();
        for (i, item) in iter.enumerate() {
            let name = format!("frames[{i}]");
            let img = image_arg(&item?, &name)?;
            if img.dimensions() != (cam.width, cam.height) {
                return Err(value(format!(
                    "{name} is {}x{}, the subject's camera is {}x{}",
                    img.width(),
                    img.height(),
                    cam.width,
                    cam.height
                )));
            }
            images.push(img);
        }
        if images.is_empty() {
            return Err(value("frames is empty"));
        }
        let (records, summary) = py
            .detach(|| self.track_images(&mut tracker, &images, start, fps))
            .map_err(errors::pipeline)?;
        let meta = self.meta(FROM_ARRAYS, fps, &desc, &summary, start, end);
        Ok(PyTrack {
            records,
            summary,
            backend: desc,
            meta: Some(meta),
        })
    }

    /// Tracks one frame ((H, W, 3) uint8) from the previous one's solution (after a lost
    /// frame: from the last good one).
    ///
    /// >>> for frame in fsp.Video("clip.mp4"):                  # doctest: +SKIP
    /// ...     r = tracker.step(frame)
    /// ...     print(r.fsp, r.lost)
    fn step(&mut self, py: Python<'_>, frame: &Bound<'_, PyAny>) -> PyResult<PyFrameResult> {
        if self.options.textures.is_multi() {
            return Err(value(
                "step() tracks frame by frame with one texture, and blended textures need the whole clip twice (a first pass chooses the reference frames): use track(), or a Tracker with textures=\"single\"",
            ));
        }
        let img = image_arg(frame, "frame")?;
        let cam = self.file.subject.camera;
        if img.dimensions() != (cam.width, cam.height) {
            return Err(value(format!(
                "frame is {}x{}, the subject's camera is {}x{}",
                img.width(),
                img.height(),
                cam.width,
                cam.height
            )));
        }
        if self.live.wants_landmarks() && self.guide.is_none() {
            let guide = fsp_app::pipeline::Guide::new()
                .map_err(|e| errors::pipeline(fsp_app::pipeline::PipelineError::Landmarker(e)))?;
            self.guide = Some(guide);
        }
        let (live, guide) = (&mut self.live, &mut self.guide);
        let (model, file) = (&self.model, &self.file);
        let result = py
            .detach(|| {
                let (r, _) =
                    fsp_app::pipeline::step_guided(model, file, live, guide.as_mut(), &img)?;
                Ok::<_, fsp_app::pipeline::PipelineError>(r)
            })
            .map_err(errors::pipeline)?;
        let index = self.frames_stepped;
        self.frames_stepped += 1;
        Ok(PyFrameResult { result, index })
    }

    /// Restarts :meth:`step` from ``fit`` (e.g. :func:`fit_landmarks` on the current frame), or
    /// from the tracker's start when ``fit`` is None.
    #[pyo3(signature = (fit=None))]
    fn reset(&mut self, py: Python<'_>, fit: Option<PyRef<'_, PyFit>>) -> PyResult<()> {
        match fit {
            Some(f) => self.live.reinit(f.fit.pose, f.fit.fsp),
            None => {
                let (t, d) = self.new_tracker(py)?;
                self.live = t;
                self.live_backend = d;
                self.frames_stepped = 0;
                self.guide = None;
            }
        }
        Ok(())
    }

    /// The renderer :meth:`step` uses.
    #[getter]
    fn backend(&self) -> String {
        self.live_backend.clone()
    }

    /// The options in force: ``{"jacobian", "levels", "iterations", "downscale", "fsp_prior",
    /// "prior_rest_frames", "lip_contact", "pose_prediction", "max_mouth_outliers", "landmark_weight", "expressions", "robust_sigma", "illumination",
    /// "shading", "textures"}``.
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        options_dict(py, &self.options)
    }

    fn __repr__(&self) -> String {
        format!(
            "Tracker({}x{}, backend {:?}, {} levels, {} iterations per level)",
            self.file.subject.camera.width,
            self.file.subject.camera.height,
            self.live_backend,
            self.options.levels,
            self.options.max_iterations
        )
    }
}
