//! `fsp.Tracker`, `fsp.Track`, `fsp.FrameResult`.

use std::path::PathBuf;
use std::sync::Arc;

use fsp_app::job::{track_meta, JobSubject, MetaInputs, Provenance};
use fsp_app::pipeline::{
    check_landmark_size, landmarks_file_relocator, make_backend, project_landmarks, run_passes,
    track_source, BackendKind, Relocator, TrackSummary,
};
use fsp_app::PipelineError;
use fsp_core::camera::Pose;
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::track_file::{
    read_csv, read_json, write_csv, write_json, FrameRecord, TrackMeta, CSV_COLUMNS,
};
use fsp_io::video::{FrameRange, VideoSource};
use fsp_io::SubjectFile;
use fsp_track::multitex::{Textures, TexturesParseError};
use fsp_track::photometric::JacobianMode;
use fsp_track::tracker::{auto_downscale, FrameResult, Tracker, TrackerOptions};
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{as_path, image_arg, rows, vector};
use crate::errors::{self, value};
use crate::media::PyVideo;
use crate::subject::{PyFit, PySubject};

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
/// ``fsp track --pose-prediction``); ``initial`` a :class:`Fit` to start from (default:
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
}

fn parse_jacobian(s: &str) -> PyResult<JacobianMode> {
    match s {
        "analytic" => Ok(JacobianMode::Analytic),
        "fd" | "finite_difference" => Ok(JacobianMode::FiniteDifference),
        _ => Err(value(format!(
            "jacobian must be \"analytic\" or \"fd\", got {s:?}"
        ))),
    }
}

pub(crate) fn parse_backend(s: &str) -> PyResult<BackendKind> {
    match s {
        "auto" => Ok(BackendKind::Auto),
        "gpu" => Ok(BackendKind::Gpu),
        "cpu" => Ok(BackendKind::Cpu),
        _ => Err(value(format!(
            "backend must be \"auto\", \"gpu\" or \"cpu\", got {s:?}"
        ))),
    }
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
    #[pyo3(signature = (subject, jacobian="analytic", backend="auto", *, levels=2, iterations=10, downscale=None, fsp_prior=TrackerOptions::default().fsp_prior, prior_rest_frames=TrackerOptions::default().prior_rest_frames, lip_contact=TrackerOptions::default().lip_contact, pose_prediction=TrackerOptions::default().pose_prediction, initial=None, textures="single"))]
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
        initial: Option<PyRef<'_, PyFit>>,
        textures: &str,
    ) -> PyResult<Self> {
        let jacobian = parse_jacobian(jacobian)?;
        let textures: Textures = textures.parse().map_err(|e: TexturesParseError| {
            value(e.to_string().replacen("--textures", "textures", 1))
        })?;
        let backend = parse_backend(backend)?;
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
        let live = &mut self.live;
        let result = py.detach(|| live.step(&img)).map_err(errors::track)?;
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
    /// "prior_rest_frames", "lip_contact", "pose_prediction", "robust_sigma", "illumination",
    /// "shading", "textures"}``.
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = &self.options;
        let d = PyDict::new(py);
        d.set_item(
            "jacobian",
            match o.jacobian {
                JacobianMode::Analytic => "analytic",
                JacobianMode::FiniteDifference => "fd",
            },
        )?;
        d.set_item("levels", o.levels)?;
        d.set_item("iterations", o.max_iterations)?;
        d.set_item("downscale", o.downscale)?;
        d.set_item("fsp_prior", o.fsp_prior)?;
        d.set_item("prior_rest_frames", o.prior_rest_frames)?;
        d.set_item("lip_contact", o.lip_contact)?;
        d.set_item("pose_prediction", o.pose_prediction)?;
        d.set_item("robust_sigma", o.robust_sigma)?;
        d.set_item("illumination", o.illumination)?;
        d.set_item("shading", o.shading)?;
        d.set_item("textures", o.textures.to_string())?;
        Ok(d)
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

/// What the track JSON of frames given as arrays names as its video.
const FROM_ARRAYS: &str = "(frames given as arrays)";

/// How [`PyTracker::track`] re-initialises after a lost frame.
enum Relocation {
    /// From the per-frame landmarks of this file.
    Landmarks(PathBuf),
    /// Finding face K again, as `fsp track` does.
    Face(usize),
    None,
}

impl PyTracker {
    /// Tracks in-memory frames numbered from `start`, at `fps` (two passes for multi-texture
    /// tracking: the schedule `fsp track` runs on a video).
    fn track_images(
        &self,
        tracker: &mut Tracker,
        images: &[image::RgbImage],
        start: usize,
        fps: f64,
    ) -> Result<(Vec<FrameRecord>, TrackSummary), PipelineError> {
        let model: &SpeechModel = &self.model;
        let mean = &self.file.subject.mean;
        let pass = |tracker: &mut Tracker| {
            let mut records = Vec::with_capacity(images.len());
            let mut summary = TrackSummary::default();
            for (i, img) in images.iter().enumerate() {
                let index = start + i;
                let r = tracker.step(img)?;
                summary.frames += 1;
                summary.lost += usize::from(r.lost);
                records.push(r.to_record(model, mean, index, index as f64 / fps));
            }
            Ok((records, summary))
        };
        let passes = run_passes(model, &self.file, tracker, self.initial, pass, |f| {
            f.checked_sub(start)
                .and_then(|i| images.get(i))
                .cloned()
                .ok_or_else(|| format!("frame {f} is not among the frames given"))
        })?;
        let mut summary = passes.info;
        summary.first_pass_lost = passes.first.map(|(_, s)| s.lost);
        summary.references = passes.references;
        Ok((passes.records, summary))
    }

    /// The track JSON's metadata, as `fsp track` writes it.
    fn meta(
        &self,
        video: &str,
        fps: f64,
        backend: &str,
        summary: &TrackSummary,
        start: usize,
        end: Option<usize>,
    ) -> TrackMeta {
        let subject = JobSubject {
            file: self.file.clone(),
            provenance: self.provenance.clone(),
            initial: self.initial,
        };
        // `fsp track` records the frame it adapted (or re-posed) on, else its --start.
        let adapt_frame = match subject.provenance {
            Provenance::Saved { .. } => start,
            _ => self.file.origin.frame,
        };
        track_meta(
            &self.model,
            &subject,
            MetaInputs {
                video,
                fps,
                options: &self.options,
                backend,
                summary,
                start,
                end,
                adapt_frame,
            },
        )
    }
}

impl PyTracker {
    fn track_video(
        &self,
        py: Python<'_>,
        path: PathBuf,
        start: usize,
        end: Option<usize>,
        relocation: Relocation,
    ) -> PyResult<PyTrack> {
        let source = py
            .detach(|| VideoSource::open(&path))
            .map_err(errors::video)?;
        let info = source.info().clone();
        let reinit = match &relocation {
            Relocation::Landmarks(p) => {
                let l = py
                    .detach(|| Landmarks::load(p))
                    .map_err(errors::landmarks)?;
                check_landmark_size(&l, (info.width, info.height), &path.display().to_string())
                    .map_err(errors::pipeline)?;
                Some(l)
            }
            _ => None,
        };
        let finder = match relocation {
            Relocation::Face(_) => Some(crate::detect::finder()?),
            _ => None,
        };
        let (backend, desc) = make_backend(self.backend).map_err(errors::pipeline)?;
        let (records, summary) = py
            .detach(|| {
                // After a lost frame, re-initialise from the file's landmarks of the frame, or
                // find the face again, as `fsp track` does.
                let mut from_file = reinit.as_ref().map(landmarks_file_relocator);
                let face = match relocation {
                    Relocation::Face(k) => k,
                    _ => 0,
                };
                let mut from_detector = finder.map(|f| fsp_app::faces::relocator(f, face));
                let relocate: Option<&mut Relocator<'_>> =
                    match (&mut from_file, &mut from_detector) {
                        (Some(f), _) => Some(f),
                        (None, Some(d)) => Some(d),
                        (None, None) => None,
                    };
                track_source(
                    &self.model,
                    &source,
                    &self.file,
                    self.initial,
                    FrameRange::new(start, end),
                    self.options.clone(),
                    backend,
                    relocate,
                    |_| {},
                )
            })
            .map_err(errors::pipeline)?;
        let video = path.display().to_string();
        let meta = self.meta(&video, info.fps, &desc, &summary, start, end);
        Ok(PyTrack {
            records,
            summary,
            backend: desc,
            meta: Some(meta),
        })
    }
}

/// The outcome of :meth:`Tracker.step`.
#[derive(Debug)]
#[pyclass(module = "fsp", name = "FrameResult", frozen)]
pub struct PyFrameResult {
    result: FrameResult,
    index: usize,
}

#[pymethods]
impl PyFrameResult {
    /// jaw_opening, lip_rounding, lip_closure, lip_raising (σ units).
    #[getter]
    fn fsp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.result.fsp)
    }

    /// Head rotation (x, y, z), degrees.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.result.pose.rotation.map(f64::to_degrees))
    }

    /// Head translation (mm, camera frame).
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.result.pose.translation)
    }

    /// The photometric cost E at full resolution (mean Geman–McClure ρ, with the FSP prior and the
    /// lip-contact penalty).
    #[getter]
    fn cost(&self) -> f64 {
        self.result.cost
    }

    #[getter]
    fn iterations(&self) -> usize {
        self.result.iterations
    }

    /// Pixels the model covered.
    #[getter]
    fn pixels(&self) -> u64 {
        self.result.pixels
    }

    #[getter]
    fn converged(&self) -> bool {
        self.result.converged
    }

    /// The face was lost on this frame (the next one starts from the last good solution).
    #[getter]
    fn lost(&self) -> bool {
        self.result.lost
    }

    /// 0-based count of the :meth:`Tracker.step` calls.
    #[getter]
    fn index(&self) -> usize {
        self.index
    }

    fn __repr__(&self) -> String {
        let f = self.result.fsp;
        format!(
            "FrameResult(fsp=[{:.3}, {:.3}, {:.3}, {:.3}], cost={:.4}, lost={})",
            f[0], f[1], f[2], f[3], self.result.cost, self.result.lost
        )
    }
}

/// Per-frame results of :meth:`Tracker.track`, the rows of ``fsp track``'s CSV. Lost frames
/// hold NaN.
///
/// >>> track.fsp[:, 0]          # jaw opening per frame      # doctest: +SKIP
/// >>> track.to_csv("out.csv")  # the CLI's CSV              # doctest: +SKIP
/// >>> df = track.to_pandas()                                # doctest: +SKIP
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Track", frozen)]
pub struct PyTrack {
    records: Vec<FrameRecord>,
    summary: TrackSummary,
    backend: String,
    /// The track JSON's metadata: None for a track read from a CSV.
    meta: Option<TrackMeta>,
}

impl PyTrack {
    fn f64s<const N: usize>(&self, f: impl Fn(&FrameRecord) -> [f64; N]) -> Vec<[f64; N]> {
        self.records.iter().map(f).collect()
    }
    fn col(&self, f: impl Fn(&FrameRecord) -> f64) -> Vec<f64> {
        self.records.iter().map(f).collect()
    }
}

#[pymethods]
impl PyTrack {
    fn __len__(&self) -> usize {
        self.records.len()
    }

    /// Multi-texture tracking: the reference textures blended, as dicts
    /// ``{"viseme": str, "frame": int, "fsp": [4 floats], "rotation": [3 floats, radians] or
    /// None, "translation": [3 floats, mm] or None}`` (None: the subject's own texture and
    /// uvs); empty with one texture.
    #[getter]
    fn references<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyList>> {
        let out = pyo3::types::PyList::empty(py);
        for r in &self.summary.references {
            let d = pyo3::types::PyDict::new(py);
            d.set_item("viseme", &r.viseme)?;
            d.set_item("frame", r.frame)?;
            d.set_item("fsp", r.fsp.to_vec())?;
            d.set_item("rotation", r.pose.map(|p| p.rotation.to_vec()))?;
            d.set_item("translation", r.pose.map(|p| p.translation.to_vec()))?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// Frame numbers (int64).
    #[getter]
    fn frame<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let v: Vec<i64> = self.records.iter().map(|r| r.frame as i64).collect();
        vector(py, &v)
    }

    /// Presentation times (s).
    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.col(|r| r.time_s))
    }

    /// (n, 4): jaw_opening, lip_rounding, lip_closure, lip_raising (σ units).
    #[getter]
    fn fsp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.f64s(|r| r.fsp()))
    }

    /// (n, 3) head rotation (x, y, z), degrees.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.f64s(|r| [r.rot_x_deg, r.rot_y_deg, r.rot_z_deg]))
    }

    /// (n, 3) head translation (mm, camera frame).
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.f64s(|r| [r.tx, r.ty, r.tz]))
    }

    #[getter]
    fn cost<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.col(|r| r.cost))
    }

    /// LM convergence per frame (bool).
    #[getter]
    fn converged<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.records.iter().map(|r| r.converged).collect();
        vector(py, &v)
    }

    /// Lost frames (bool).
    #[getter]
    fn lost<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.records.iter().map(FrameRecord::is_lost).collect();
        vector(py, &v)
    }

    /// (n, 4) lip_aperture_mm, lip_width_mm, lip_protrusion_mm, jaw_drop_mm.
    #[getter]
    fn measures<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(
            py,
            &self.f64s(|r| {
                [
                    r.lip_aperture_mm,
                    r.lip_width_mm,
                    r.lip_protrusion_mm,
                    r.jaw_drop_mm,
                ]
            }),
        )
    }

    /// ``{"frames", "lost", "reinitialised", "backend"}``.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("frames", self.summary.frames)?;
        d.set_item("lost", self.summary.lost)?;
        d.set_item("reinitialised", self.summary.reinitialised)?;
        d.set_item("backend", &self.backend)?;
        Ok(d)
    }

    /// Every CSV column (``fsp.CSV_COLUMNS``, in order) as a numpy array.
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let rs = &self.records;
        for name in CSV_COLUMNS {
            match name {
                "frame" => d.set_item(name, self.frame(py))?,
                "iterations" => {
                    let v: Vec<u32> = rs.iter().map(|r| r.iterations).collect();
                    d.set_item(name, vector(py, &v))?
                }
                "pixels" => {
                    let v: Vec<u64> = rs.iter().map(|r| r.pixels).collect();
                    d.set_item(name, vector(py, &v))?
                }
                "converged" => d.set_item(name, self.converged(py))?,
                _ => {
                    let v: Vec<f64> = rs.iter().map(|r| float_column(r, name)).collect();
                    d.set_item(name, vector(py, &v))?
                }
            }
        }
        Ok(d)
    }

    /// Reads a CSV written by ``fsp track`` (or :meth:`to_csv`) or its JSON (by extension).
    ///
    /// >>> track = fsp.Track.load("out/bbaf2n.csv")            # doctest: +SKIP
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let (meta, records) = py
            .detach(|| {
                if json {
                    read_json(&path).map(|(m, r)| (Some(m), r))
                } else {
                    read_csv(&path).map(|r| (None, r))
                }
            })
            .map_err(errors::output)?;
        let summary = TrackSummary {
            frames: records.len(),
            lost: records.iter().filter(|r| r.is_lost()).count(),
            ..TrackSummary::default()
        };
        Ok(PyTrack {
            records,
            summary,
            backend: "file".to_string(),
            meta,
        })
    }

    /// The landmarks of ``scheme`` (``"mediapipe468"``, ``"mediapipe478"``, ``"multipie68"``)
    /// projected from ``subject``'s model at each frame's FSP and pose: an (n, k, 2) float64
    /// array of pixels, NaN on lost frames and for points the model has no counterpart of.
    /// The fitted model read as a landmark detector, comparable point by point with one.
    #[pyo3(signature = (subject, scheme="mediapipe468"))]
    fn landmarks<'py>(
        &self,
        py: Python<'py>,
        subject: PyRef<'_, PySubject>,
        scheme: &str,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let s = &subject.file.subject;
        let model = &subject.model;
        let k = crate::model::scheme_points(model, scheme)?.len();
        let out = py.detach(|| {
            let mut out = Array3::<f64>::from_elem((self.records.len(), k, 2), f64::NAN);
            for (i, r) in self.records.iter().enumerate() {
                if r.is_lost() {
                    continue;
                }
                let p = project_landmarks(model, &s.mean, &r.fsp(), &r.pose(), &s.camera, scheme)
                    .expect("scheme checked");
                for (j, q) in p.iter().enumerate() {
                    out[[i, j, 0]] = q[0];
                    out[[i, j, 1]] = q[1];
                }
            }
            out
        });
        Ok(out.into_pyarray(py))
    }

    /// Writes ``fsp track``'s CSV (atomically).
    fn to_csv(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| write_csv(&path, &self.records))
            .map_err(errors::output)
    }

    /// Writes ``fsp track --json``'s JSON (atomically): the rows and the metadata (video,
    /// camera, the subject embedded, the options), so that ``fsp render`` and ``fsp export``
    /// read it. A track read from a CSV has no metadata to write.
    ///
    /// >>> track.save_json("clip.json")                          # doctest: +SKIP
    fn save_json(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let Some(meta) = &self.meta else {
            return Err(value(
                "this track was read from a CSV, which has no metadata (video, camera, subject): save the JSON of a track tracked here or read from a JSON",
            ));
        };
        py.detach(|| write_json(&path, meta, &self.records))
            .map_err(errors::output)
    }

    /// The columns as a ``pandas.DataFrame`` (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pd = py.import("pandas").map_err(|e| {
            pyo3::exceptions::PyImportError::new_err(format!(
                "Track.to_pandas needs pandas: pip install pandas ({e})"
            ))
        })?;
        pd.getattr("DataFrame")?.call1((self.columns(py)?,))
    }

    fn __repr__(&self) -> String {
        format!(
            "Track({} frames, {} lost, backend {:?})",
            self.summary.frames, self.summary.lost, self.backend
        )
    }
}

fn float_column(r: &FrameRecord, name: &str) -> f64 {
    match name {
        "time_s" => r.time_s,
        "jaw_opening" => r.jaw_opening,
        "lip_rounding" => r.lip_rounding,
        "lip_closure" => r.lip_closure,
        "lip_raising" => r.lip_raising,
        "rot_x_deg" => r.rot_x_deg,
        "rot_y_deg" => r.rot_y_deg,
        "rot_z_deg" => r.rot_z_deg,
        "tx" => r.tx,
        "ty" => r.ty,
        "tz" => r.tz,
        "cost" => r.cost,
        "lip_aperture_mm" => r.lip_aperture_mm,
        "lip_width_mm" => r.lip_width_mm,
        "lip_protrusion_mm" => r.lip_protrusion_mm,
        "jaw_drop_mm" => r.jaw_drop_mm,
        _ => f64::NAN,
    }
}
