//! `fsp.Subject`, `fsp.Fit`, `fsp.adapt`, `fsp.fit_landmarks`, `fsp.render`.

use std::path::PathBuf;
use std::sync::Arc;

use fsp_app::job::{adapt_on_first_face, Provenance};
use fsp_app::pipeline::{
    adapt_on_frame, adapt_points, camera_for, check_landmark_size, fit_points, landmarks_at,
};
use fsp_core::camera::Pose;
use fsp_core::landmarks::{Landmarks, Scheme};
use fsp_core::SpeechModel;
use fsp_io::video::VideoSource;
use fsp_io::{SubjectFile, SubjectOrigin};
use fsp_track::landmark_fit::LandmarkFit;
use fsp_track::photometric::{params_of, TexturedFace};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{
    as_path, check_focal, image_arg, image_out, points_arg, rows, vec_arg, vector,
};
use crate::errors::{self, value};
use crate::model::{or_default, PySpeechModel};

/// Origin text of an argument that was an array.
const FROM_ARRAY: &str = "<array>";

/// A speaker: the model adapted to one face (μ_new), with the frame it was adapted on as
/// texture. Make one with :func:`fsp.adapt`; save it with :meth:`save` and reuse it across
/// clips of that speaker (the file is the one ``fsp adapt`` writes).
///
/// >>> subject = fsp.adapt(None, "video.mp4", "landmarks0.json")   # doctest: +SKIP
/// >>> subject.save("speaker.json")                                # doctest: +SKIP
/// >>> same = fsp.Subject.load("speaker.json")                     # doctest: +SKIP
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Subject", frozen)]
pub struct PySubject {
    pub(crate) file: SubjectFile,
    pub(crate) model: Arc<SpeechModel>,
    /// Where it came from: what a track JSON written from Python records.
    pub(crate) provenance: Provenance,
}

impl PySubject {
    pub(crate) fn adapted(file: SubjectFile, model: Arc<SpeechModel>) -> PySubject {
        PySubject {
            file,
            model,
            provenance: Provenance::Adapted,
        }
    }
}

#[pymethods]
impl PySubject {
    /// Writes the subject file (JSON, texture embedded; atomically).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.file.save(&path))
            .map_err(|e| errors::pipeline(e.into()))
    }

    /// Reads a subject file written by :meth:`save` or ``fsp adapt``; it must belong to
    /// ``model`` (default: the built-in model).
    #[staticmethod]
    #[pyo3(signature = (path, model=None))]
    fn load(
        py: Python<'_>,
        path: PathBuf,
        model: Option<PyRef<'_, PySpeechModel>>,
    ) -> PyResult<PySubject> {
        let model = or_default(model);
        let file = py
            .detach(|| SubjectFile::load(&path, &model))
            .map_err(|e| errors::pipeline(e.into()))?;
        let provenance = Provenance::Saved { file: path };
        Ok(PySubject {
            file,
            model,
            provenance,
        })
    }

    /// The subject a track JSON of ``fsp track --json`` or ``fsp batch`` carries (the one the
    /// clip was tracked with; its texture is the face cut from the adaptation frame, black
    /// elsewhere). Enough to draw it, compute :meth:`fsp.Track.landmarks`, or :meth:`save` it
    /// for tracking other clips of the speaker (``fsp track --subject``).
    ///
    /// >>> subject = fsp.Subject.from_track("out/bbaf2n.json")     # doctest: +SKIP
    #[staticmethod]
    #[pyo3(signature = (path, model=None))]
    fn from_track(
        py: Python<'_>,
        path: PathBuf,
        model: Option<PyRef<'_, PySpeechModel>>,
    ) -> PyResult<PySubject> {
        let model = or_default(model);
        let (meta, _) = py
            .detach(|| fsp_io::track_file::read_json(&path))
            .map_err(errors::output)?;
        let file = SubjectFile::from_track_meta(&meta, &model).map_err(|e| {
            errors::SubjectFileError::new_err(format!("the track {} {e}", path.display()))
        })?;
        let provenance = Provenance::Saved { file: path };
        Ok(PySubject {
            file,
            model,
            provenance,
        })
    }

    /// The model the subject was adapted from.
    #[getter]
    fn model(&self) -> PySpeechModel {
        PySpeechModel {
            inner: self.model.clone(),
        }
    }

    /// μ_new: (n, 3) float32, millimetres, model frame.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        rows(py, &self.file.subject.mean)
    }

    /// Texture coordinates of each vertex in :attr:`texture`, in [0, 1]: (n, 2) float32.
    #[getter]
    fn uv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        rows(py, &self.file.subject.uv)
    }

    /// The frame adapted on: (H, W, 3) uint8.
    #[getter]
    fn texture<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<u8>> {
        image_out(py, self.file.texture.clone())
    }

    /// Head rotation on the adaptation frame (x, y, z), degrees.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.file.subject.pose.rotation.map(f64::to_degrees))
    }

    /// Head translation on the adaptation frame (mm, camera frame).
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.file.subject.pose.translation)
    }

    /// Subject size / model size.
    #[getter]
    fn scale(&self) -> f64 {
        self.file.subject.scale
    }

    /// Landmark reprojection RMS after adaptation (px).
    #[getter]
    fn rms_px(&self) -> f64 {
        self.file.subject.rms_px
    }

    /// The landmark scheme adapted from.
    #[getter]
    fn scheme(&self) -> String {
        self.file.subject.scheme.clone()
    }

    #[getter]
    fn model_id(&self) -> String {
        self.file.subject.model_id.clone()
    }

    /// (width, height) of the video the subject is for.
    #[getter]
    fn image_size(&self) -> (u32, u32) {
        let c = &self.file.subject.camera;
        (c.width, c.height)
    }

    /// The pinhole camera: ``{"fx", "fy", "cx", "cy", "width", "height"}`` (pixels).
    #[getter]
    fn camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        camera_dict(py, &self.file.subject.camera)
    }

    /// Where it was adapted: ``{"source", "frame", "landmarks"}``.
    #[getter]
    fn origin<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = &self.file.origin;
        let d = PyDict::new(py);
        d.set_item("source", &o.source)?;
        d.set_item("frame", o.frame)?;
        d.set_item("landmarks", &o.landmarks)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let (w, h) = self.image_size();
        format!(
            "Subject({} landmarks, {w}x{h}, scale {:.3}, rms {:.2} px, adapted on {} frame {})",
            self.file.subject.scheme,
            self.file.subject.scale,
            self.file.subject.rms_px,
            self.file.origin.source,
            self.file.origin.frame
        )
    }
}

/// FSP and head pose fitted to landmarks (:func:`fsp.fit_landmarks`).
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Fit", frozen)]
pub struct PyFit {
    pub(crate) fit: LandmarkFit,
}

#[pymethods]
impl PyFit {
    /// jaw_opening, lip_rounding, lip_closure, lip_raising (σ units).
    #[getter]
    fn fsp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.fit.fsp)
    }

    /// Head rotation (x, y, z), degrees.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.fit.pose.rotation.map(f64::to_degrees))
    }

    /// Head translation (mm, camera frame).
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.fit.pose.translation)
    }

    /// Reprojection RMS over the landmarks used (px).
    #[getter]
    fn rms_px(&self) -> f64 {
        self.fit.rms_px
    }

    /// Landmarks used.
    #[getter]
    fn n_points(&self) -> usize {
        self.fit.n_points
    }

    /// The final Levenberg–Marquardt run met a convergence test.
    #[getter]
    fn converged(&self) -> bool {
        self.fit.report.termination.converged()
    }

    #[getter]
    fn iterations(&self) -> usize {
        self.fit.report.iterations
    }

    fn __repr__(&self) -> String {
        let f = self.fit.fsp;
        format!(
            "Fit(fsp=[{:.3}, {:.3}, {:.3}, {:.3}], rms_px={:.2}, n_points={}, converged={})",
            f[0],
            f[1],
            f[2],
            f[3],
            self.fit.rms_px,
            self.fit.n_points,
            self.converged()
        )
    }
}

/// The scheme of an array of `k` points: given, named, or guessed from `k`.
fn scheme_of(scheme: Option<&str>, names: &Option<Vec<String>>, k: usize) -> PyResult<Scheme> {
    let valid = "mediapipe478, mediapipe468, multipie68 or named";
    match (scheme, names) {
        (Some(s), _) => {
            let s = Scheme::from_name(s)
                .map_err(|_| value(format!("scheme {s:?} is unknown: give {valid}")))?;
            if s == Scheme::Named && names.is_none() {
                return Err(value("scheme \"named\" needs names=[...], one feature name per landmark"));
            }
            Ok(s)
        }
        (None, Some(_)) => Ok(Scheme::Named),
        (None, None) => match k {
            478 => Ok(Scheme::MediaPipe478),
            468 => Ok(Scheme::MediaPipe468),
            68 => Ok(Scheme::MultiPie68),
            _ => Err(value(format!(
                "landmarks has {k} points, which is no known scheme: pass scheme= ({valid}) or names=[...]"
            ))),
        },
    }
}

/// Landmarks from a file path or a `(k, 2)` array, and the points of `frame`; the text is the
/// origin recorded in subjects.
pub(crate) fn landmarks_arg(
    obj: &Bound<'_, PyAny>,
    scheme: Option<&str>,
    names: Option<Vec<String>>,
    image_size: Option<(u32, u32)>,
    frame: usize,
) -> PyResult<(Landmarks, Vec<[f64; 2]>, String)> {
    if let Some(path) = as_path(obj) {
        if scheme.is_some() || names.is_some() {
            return Err(value(
                "scheme and names come from the landmarks file: leave them out when landmarks is a path",
            ));
        }
        let l = obj
            .py()
            .detach(|| Landmarks::load(&path))
            .map_err(errors::landmarks)?;
        if let Some(size) = image_size {
            check_landmark_size(&l, size, "the image").map_err(errors::pipeline)?;
        }
        let points = landmarks_at(&l, frame).map_err(errors::pipeline)?.to_vec();
        return Ok((l, points, path.display().to_string()));
    }
    let points = points_arg(obj, "landmarks")?;
    let scheme = scheme_of(scheme, &names, points.len())?;
    let Some((w, h)) = image_size else {
        return Err(value(
            "image_size=(width, height) is needed for landmarks given as an array with a model",
        ));
    };
    let mut l = Landmarks::image(scheme, [w, h], points.clone());
    if scheme == Scheme::Named {
        l.names = names;
    } else if names.is_some() {
        return Err(value(format!(
            "names go with scheme \"named\", not {scheme}"
        )));
    }
    l.validate().map_err(|e| value(format!("landmarks: {e}")))?;
    Ok((l, points, FROM_ARRAY.into()))
}

/// Adapts the model to a speaker from landmarks on one image (paper §3.2): the subject that
/// :class:`fsp.Tracker` tracks.
///
/// ``image`` is an (H, W, 3) uint8 array, or the path of a video or image file (then frame
/// ``frame`` of it is used, as ``fsp adapt`` does). ``landmarks`` is a (k, 2) array of pixel
/// coordinates (``scheme`` mediapipe478, mediapipe468 or multipie68, guessed from k when left
/// out; or ``names=[...]`` of features) or the path of a landmarks JSON file (its points for
/// ``frame``). ``focal`` is the camera's focal length in pixels (default max(W, H)).
/// Without landmarks fsp finds face ``face`` (0 = the largest) itself: in an array, on it; in
/// a video, on the first frame from ``frame`` on that shows it (at most 250 frames), exactly as
/// ``fsp track`` and ``fsp adapt`` do (:attr:`Subject.origin` says which frame).
///
/// >>> subject = fsp.adapt(None, image, points)          # doctest: +SKIP
/// >>> subject = fsp.adapt(model, "clip.mp4", "clip.landmarks.json", frame=10)  # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (model, image, landmarks=None, scheme=None, focal=None, *, names=None, frame=0, face=0))]
pub fn adapt(
    py: Python<'_>,
    model: Option<PyRef<'_, PySpeechModel>>,
    image: &Bound<'_, PyAny>,
    landmarks: Option<&Bound<'_, PyAny>>,
    scheme: Option<&str>,
    focal: Option<f64>,
    names: Option<Vec<String>>,
    frame: usize,
    face: usize,
) -> PyResult<PySubject> {
    check_focal(focal)?;
    let model = or_default(model);
    let (texture, source_name) = match as_path(image) {
        Some(path) => {
            let source = py
                .detach(|| VideoSource::open(&path))
                .map_err(errors::video)?;
            if let (Some(lpath), None, None) = (landmarks.and_then(as_path), scheme, &names) {
                // Exactly `fsp adapt`.
                let l = py
                    .detach(|| Landmarks::load(&lpath))
                    .map_err(errors::landmarks)?;
                let file = py
                    .detach(|| adapt_on_frame(&model, &source, &l, &lpath, frame, focal))
                    .map_err(errors::pipeline)?;
                return Ok(PySubject::adapted(file, model));
            }
            if landmarks.is_none() && scheme.is_none() && names.is_none() {
                // Exactly `fsp track` and `fsp adapt` without landmarks: the first frame from
                // `frame` on that shows face `face`.
                let finder = crate::detect::finder()?;
                let (file, _) = py
                    .detach(|| {
                        adapt_on_first_face(&model, finder, &source, frame, None, face, focal)
                    })
                    .map_err(errors::pipeline)?;
                return Ok(PySubject::adapted(file, model));
            }
            let f = py
                .detach(|| source.read_frame(frame))
                .map_err(errors::video)?;
            (f.image, path.display().to_string())
        }
        None => (image_arg(image, "image")?, FROM_ARRAY.to_string()),
    };
    let size = texture.dimensions();
    let (l, points, lsource) = match landmarks {
        Some(obj) => landmarks_arg(obj, scheme, names, Some(size), frame)?,
        None => {
            if scheme.is_some() || names.is_some() {
                return Err(value(
                    "scheme and names describe given landmarks: leave them out, or pass landmarks",
                ));
            }
            let points = crate::detect::find_points(py, &texture, face)?;
            let l = Landmarks::image(Scheme::MediaPipe468, [size.0, size.1], points.clone());
            (l, points, "(found by fsp's face landmarker)".to_string())
        }
    };
    let camera = camera_for(size.0, size.1, focal);
    let subject = py
        .detach(|| adapt_points(&model, &l, &points, &camera))
        .map_err(errors::pipeline)?;
    let file = SubjectFile {
        subject,
        texture,
        origin: SubjectOrigin {
            source: source_name,
            frame,
            landmarks: lsource,
        },
    };
    Ok(PySubject::adapted(file, model))
}

/// Fits the four FSP and the head pose to landmarks of one image (paper §3.2), like
/// ``fsp fit``. ``subject_or_model`` is a :class:`Subject` (its μ_new and camera are used) or a
/// :class:`SpeechModel` (its mean; ``image_size=(W, H)`` is then needed unless ``landmarks`` is
/// a file). ``landmarks`` as in :func:`adapt`.
///
/// >>> fit = fsp.fit_landmarks(fsp.SpeechModel.default(), points, image_size=(360, 288))  # doctest: +SKIP
/// >>> fit.fsp, fit.rotation, fit.rms_px                                                  # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (subject_or_model, landmarks, scheme=None, image_size=None, focal=None, *, names=None, frame=0))]
pub fn fit_landmarks(
    py: Python<'_>,
    subject_or_model: &Bound<'_, PyAny>,
    landmarks: &Bound<'_, PyAny>,
    scheme: Option<&str>,
    image_size: Option<(u32, u32)>,
    focal: Option<f64>,
    names: Option<Vec<String>>,
    frame: usize,
) -> PyResult<PyFit> {
    check_focal(focal)?;
    if let Some((w, h)) = image_size {
        if w == 0 || h == 0 {
            return Err(value(format!(
                "image_size must be positive, got ({w}, {h})"
            )));
        }
    }
    let (model, mean, subject_camera) = if let Ok(s) = subject_or_model.cast::<PySubject>() {
        let s = s.get();
        (
            s.model.clone(),
            Some(s.file.subject.mean.clone()),
            Some(s.file.subject.camera),
        )
    } else if let Ok(m) = subject_or_model.cast::<PySpeechModel>() {
        (m.get().inner.clone(), None, None)
    } else if subject_or_model.is_none() {
        (crate::model::builtin(), None, None)
    } else {
        return Err(value(format!(
            "subject_or_model must be a Subject or a SpeechModel, got {}",
            subject_or_model.get_type().name()?
        )));
    };
    let size = image_size.or(subject_camera.map(|c| (c.width, c.height)));
    let (l, points, _) = landmarks_arg(landmarks, scheme, names, size, frame)?;
    let camera = match subject_camera {
        Some(c) if image_size.is_none() && focal.is_none() => c,
        _ => camera_for(l.image_size[0], l.image_size[1], focal),
    };
    let fit = py
        .detach(|| fit_points(&model, mean.as_deref(), &l, &points, &camera, None))
        .map_err(errors::pipeline)?;
    Ok(PyFit { fit })
}

/// Renders the subject's textured face with FSP ``fsp`` (default a_rest) at ``rotation``
/// (degrees) and ``translation`` (mm; default: the adaptation pose) over ``background`` (an
/// (H, W, 3) uint8 array of the subject's image size; default: its texture), with the CPU
/// reference renderer, ``supersample``² samples per pixel. Returns (H, W, 3) uint8.
///
/// >>> r = tracker.step(frame)                                       # doctest: +SKIP
/// >>> img = fsp.render(subject, r.fsp, r.rotation, r.translation, background=frame)  # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (subject, fsp=None, rotation=None, translation=None, *, background=None, supersample=1))]
pub fn render<'py>(
    py: Python<'py>,
    subject: PyRef<'py, PySubject>,
    fsp: Option<&Bound<'py, PyAny>>,
    rotation: Option<&Bound<'py, PyAny>>,
    translation: Option<&Bound<'py, PyAny>>,
    background: Option<&Bound<'py, PyAny>>,
    supersample: u32,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let file: &SubjectFile = &subject.file;
    let s = &file.subject;
    let model: &SpeechModel = &subject.model;
    let a = match fsp {
        Some(v) => vec_arg::<4>(v, "fsp")?,
        None => std::array::from_fn(|k| f64::from(model.rest[k])),
    };
    let rotation = match rotation {
        Some(v) => vec_arg::<3>(v, "rotation")?.map(f64::to_radians),
        None => s.pose.rotation,
    };
    let translation = match translation {
        Some(v) => vec_arg::<3>(v, "translation")?,
        None => s.pose.translation,
    };
    if !(1..=8).contains(&supersample) {
        return Err(value(format!(
            "supersample must be 1..=8, got {supersample}"
        )));
    }
    let cam = s.camera;
    let bg = match background {
        Some(b) => {
            let img = image_arg(b, "background")?;
            if img.dimensions() != (cam.width, cam.height) {
                return Err(value(format!(
                    "background is {}x{}, the subject's camera is {}x{}",
                    img.width(),
                    img.height(),
                    cam.width,
                    cam.height
                )));
            }
            img
        }
        None => file.texture.clone(),
    };
    let pose = Pose {
        rotation,
        translation,
    };
    let out = py.detach(|| {
        let tex = image::DynamicImage::ImageRgb8(file.texture.clone()).to_rgba8();
        let face = TexturedFace::new(model, s, &tex);
        let positions = face.screen_positions(&cam, &params_of(&pose, &a))?;
        let bg = image::DynamicImage::ImageRgb8(bg).to_rgba8();
        Some(fsp_render::images::textured_cpu(
            &positions,
            &face.triangles,
            &[face.layer()],
            &[1.0],
            &bg,
            supersample,
        ))
    });
    let img = out
        .ok_or_else(|| value("rotation/translation put part of the face behind the camera"))?
        .map_err(errors::render)?;
    Ok(image_out(
        py,
        image::DynamicImage::ImageRgba8(img).to_rgb8(),
    ))
}

/// A camera as Python sees it: ``{"fx", "fy", "cx", "cy", "width", "height"}`` (pixels).
pub(crate) fn camera_dict<'py>(
    py: Python<'py>,
    c: &fsp_core::Camera,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("fx", c.fx)?;
    d.set_item("fy", c.fy)?;
    d.set_item("cx", c.cx)?;
    d.set_item("cy", c.cy)?;
    d.set_item("width", c.width)?;
    d.set_item("height", c.height)?;
    Ok(d)
}
