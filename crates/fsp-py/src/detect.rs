//! `fsp.landmarks`, `fsp.detect_faces`, `fsp.Landmarker`: fsp's own face detector and 468-point
//! landmarks (crate `fsp-detect`: MediaPipe's BlazeFace and FaceMesh networks).

use std::sync::OnceLock;

use fsp_detect::{FaceFinder, FaceFollower, FaceLandmarks};

use numpy::{PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::image_arg;
use crate::errors::{self, NoFaceError};

/// The networks, loaded on first use and shared by every call and thread.
fn shared() -> Result<&'static FaceFinder, &'static String> {
    static FINDER: OnceLock<Result<FaceFinder, String>> = OnceLock::new();
    FINDER
        .get_or_init(|| FaceFinder::new().map_err(|e| e.to_string()))
        .as_ref()
}

/// The shared networks, or the error of loading them.
pub(crate) fn finder() -> PyResult<&'static FaceFinder> {
    shared().map_err(|e| errors::LandmarksError::new_err(format!("loading the face networks: {e}")))
}

fn detect_err(e: fsp_detect::DetectError) -> PyErr {
    errors::LandmarksError::new_err(e.to_string())
}

/// (468, 2) float64 pixel coordinates, or (468, 3) with the network's relative depth.
fn points_out<'py>(py: Python<'py>, l: &FaceLandmarks, z: bool) -> Bound<'py, PyArray2<f64>> {
    let cols = if z { 3 } else { 2 };
    let data: Vec<f64> = l
        .points
        .iter()
        .flat_map(|p| p[..cols].iter().map(|&v| f64::from(v)))
        .collect();
    numpy::PyArray1::from_vec(py, data)
        .reshape([l.points.len(), cols])
        .expect("468 points")
}

/// The 468 face landmarks (scheme ``mediapipe468``, the points of MediaPipe's FaceMesh with
/// ``refine_landmarks=False``) of face ``face`` in ``image`` ((H, W, 3) uint8 RGB): 0 is the
/// largest face, 1 the next, ... Returns a (468, 2) float64 array of pixel coordinates (x
/// right, y down), or (468, 3) with ``z=True`` (relative depth, same pixel scale), ready for
/// :func:`fsp.adapt` and :func:`fsp.fit_landmarks`. Raises :class:`fsp.NoFaceError` when the
/// image shows no such face.
///
/// >>> points = fsp.landmarks(frame)                     # doctest: +SKIP
/// >>> subject = fsp.adapt(None, frame, points)          # doctest: +SKIP
#[pyfunction]
#[pyo3(signature = (image, face=0, *, z=false))]
pub fn landmarks<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    face: usize,
    z: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let img = image_arg(image, "image")?;
    let finder = finder()?;
    let found = py.detach(|| finder.find(&img, face)).map_err(detect_err)?;
    match found {
        Some(l) => Ok(points_out(py, &l, z)),
        None => Err(NoFaceError::new_err(no_face_message(face, &img))),
    }
}

/// The (x, y) landmarks of face `face` in `img`, or `NoFaceError`.
pub(crate) fn find_points(
    py: Python<'_>,
    img: &image::RgbImage,
    face: usize,
) -> PyResult<Vec<[f64; 2]>> {
    let finder = finder()?;
    let found = py.detach(|| finder.find(img, face)).map_err(detect_err)?;
    found
        .map(|l| l.xy())
        .ok_or_else(|| NoFaceError::new_err(no_face_message(face, img)))
}

fn no_face_message(face: usize, img: &image::RgbImage) -> String {
    let (w, h) = img.dimensions();
    if face == 0 {
        format!("no face found in the {w}x{h} image: check that it shows a face, frontal enough and not too small")
    } else {
        format!("face {face} (counting from 0, largest first) not found in the {w}x{h} image: fewer faces were detected (see fsp.detect_faces)")
    }
}

/// The faces the detector finds in ``image`` ((H, W, 3) uint8 RGB), largest first: a list of
/// dicts with ``box`` (x0, y0, x1, y1 in pixels), ``score`` (0..1) and ``keypoints`` (a (6, 2)
/// array: the subject's right eye, left eye, nose tip, mouth, right and left ear tragion).
#[pyfunction]
pub fn detect_faces<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let img = image_arg(image, "image")?;
    let finder = finder()?;
    let faces = py.detach(|| finder.detect(&img)).map_err(detect_err)?;
    faces
        .iter()
        .map(|d| {
            let dict = PyDict::new(py);
            let [cx, cy] = d.centre.map(f64::from);
            let [w, h] = d.size.map(f64::from);
            dict.set_item(
                "box",
                (cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0),
            )?;
            dict.set_item("score", f64::from(d.score))?;
            let kp: Vec<f64> = d
                .keypoints
                .iter()
                .flat_map(|k| [f64::from(k[0]), f64::from(k[1])])
                .collect();
            dict.set_item(
                "keypoints",
                numpy::PyArray1::from_vec(py, kp).reshape([6, 2])?,
            )?;
            Ok(dict)
        })
        .collect()
}

/// Landmarks through consecutive video frames, as MediaPipe's FaceMesh does on a video: the
/// face is detected once, then followed with the region from the previous frame's landmarks
/// (cheaper than :func:`fsp.landmarks` on every frame) until it is lost, then detected again.
///
/// >>> lm = fsp.Landmarker()                              # doctest: +SKIP
/// >>> for frame in fsp.Video("clip.mp4"):                # doctest: +SKIP
/// ...     points = lm(frame)                             # (468, 2), or None: no face
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Landmarker")]
pub struct PyLandmarker {
    follower: FaceFollower,
    z: bool,
}

#[pymethods]
impl PyLandmarker {
    /// ``face``: which face to detect (0 = the largest); ``z``: return (468, 3) points.
    #[new]
    #[pyo3(signature = (face=0, *, z=false))]
    fn new(face: usize, z: bool) -> PyResult<PyLandmarker> {
        finder()?;
        Ok(PyLandmarker {
            follower: FaceFollower::new(face),
            z,
        })
    }

    /// The landmarks on the next frame ((H, W, 3) uint8 RGB): a (468, 2) float64 array, or
    /// None when the frame shows no face.
    fn __call__<'py>(
        &mut self,
        py: Python<'py>,
        frame: &Bound<'py, PyAny>,
    ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let img = image_arg(frame, "frame")?;
        let finder = finder()?;
        let follower = &mut self.follower;
        let found = py
            .detach(|| follower.next(finder, &img))
            .map_err(detect_err)?;
        Ok(found.map(|l| points_out(py, &l, self.z)))
    }

    /// Forget the followed face: the next frame is detected afresh (e.g. after a cut).
    fn reset(&mut self) {
        self.follower.reset();
    }

    /// Whether a face is being followed.
    #[getter]
    fn following(&self) -> bool {
        self.follower.following()
    }

    fn __repr__(&self) -> String {
        format!(
            "Landmarker(face={}, following={})",
            self.follower.face,
            self.follower.following()
        )
    }
}
