//! `fsp.Track`: per-frame results as numpy arrays, the projected landmarks, and the CSV and JSON
//! files of `fsp track`.

use std::path::PathBuf;

use fsp_app::pipeline::{record_landmarks, TrackSummary};
use fsp_io::track_file::{
    read_csv, read_json, write_csv, write_json, FrameRecord, TrackMeta, CSV_COLUMNS,
};
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{rows, vector};
use crate::errors::{self, value};
use crate::subject::PySubject;

/// Per-frame results of :meth:`Tracker.track`, the rows of ``fsp track``'s CSV. Lost frames
/// hold NaN.
///
/// >>> track.fsp[:, 0]          # jaw opening per frame      # doctest: +SKIP
/// >>> track.to_csv("out.csv")  # the CLI's CSV              # doctest: +SKIP
/// >>> df = track.to_pandas()                                # doctest: +SKIP
#[derive(Debug)]
#[pyclass(module = "fsp", name = "Track", frozen)]
pub struct PyTrack {
    pub(super) records: Vec<FrameRecord>,
    pub(super) summary: TrackSummary,
    pub(super) backend: String,
    /// The track JSON's metadata: None for a track read from a CSV.
    pub(super) meta: Option<TrackMeta>,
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

    /// (n, 8): the expressions that are not speech — smile, frown, cheek_raise, eye_closure,
    /// brow_raise, brow_lower, mouth_left, smile_left (``fsp.EXPRESSION_NAMES``; weights, 0 = the adaptation frame's
    /// face, 1 = the full expression); NaN where they were not tracked
    /// (``expressions="off"``, ``"auto"`` on a clip without them) and on lost frames.
    #[getter]
    fn expressions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows(py, &self.f64s(|r| r.expressions()))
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

    /// Frames whose mouth the model did not match (bool: hidden, or a broad smile): their values
    /// are of low confidence.
    #[getter]
    fn low_confidence<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.records.iter().map(|r| r.low_confidence).collect();
        vector(py, &v)
    }

    /// Share of the mouth that was outside the image or whose pixels were outliers of the robust
    /// error, per frame (NaN where lost).
    #[getter]
    fn mouth_outliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.col(|r| r.mouth_outliers))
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

    /// ``{"frames", "lost", "low_confidence", "reinitialised", "backend"}``.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("frames", self.summary.frames)?;
        d.set_item("lost", self.summary.lost)?;
        d.set_item("low_confidence", self.summary.low_confidence)?;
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
                "low_confidence" => d.set_item(name, self.low_confidence(py))?,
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
            low_confidence: records.iter().filter(|r| r.low_confidence).count(),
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
    /// projected from ``subject``'s model at each frame's FSP, pose and expressions (when the
    /// track has them): an (n, k, 2) float64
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
                let p =
                    record_landmarks(model, &s.mean, r, &s.camera, scheme).expect("scheme checked");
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
        "mouth_outliers" => r.mouth_outliers,
        "smile" => r.smile,
        "frown" => r.frown,
        "cheek_raise" => r.cheek_raise,
        "eye_closure" => r.eye_closure,
        "brow_raise" => r.brow_raise,
        "brow_lower" => r.brow_lower,
        "mouth_left" => r.mouth_left,
        "smile_left" => r.smile_left,
        _ => f64::NAN,
    }
}
