//! `fsp.SpeechModel`.

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use fsp_core::landmarks::Scheme;
use fsp_core::SpeechModel;
use numpy::ndarray::Array3;
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;

use crate::convert::{rows, vec_upto, vector};
use crate::errors;

/// The built-in model, shared by every object that uses it.
pub(crate) fn builtin() -> Arc<SpeechModel> {
    static M: OnceLock<Arc<SpeechModel>> = OnceLock::new();
    M.get_or_init(|| Arc::new(SpeechModel::builtin().clone()))
        .clone()
}

/// The model's points of landmark scheme `scheme` ([`SpeechModel::scheme_points`]), or a
/// ValueError naming the schemes it has.
pub(crate) fn scheme_points<'m>(
    m: &'m SpeechModel,
    scheme: &str,
) -> PyResult<&'m [Option<fsp_core::model::SurfacePoint>]> {
    m.scheme_points(scheme).ok_or_else(|| {
        errors::value(format!(
            "the model has no landmarks of scheme {scheme:?}; use one of {:?}",
            m.landmarks.iter().map(|l| &l.0).collect::<Vec<_>>()
        ))
    })
}

/// `model` or the built-in one.
pub(crate) fn or_default(model: Option<PyRef<'_, PySpeechModel>>) -> Arc<SpeechModel> {
    model.map_or_else(builtin, |m| m.inner.clone())
}

/// The linear speech model X(a) = μ + Φ a (millimetres, a in σ units).
///
/// >>> import fsp
/// >>> model = fsp.SpeechModel.default()
/// >>> model.mode_names[:4]
/// ['jaw_opening', 'lip_rounding', 'lip_closure', 'lip_raising']
/// >>> model.shape(model.rest).shape == (model.n_vertices, 3)
/// True
#[derive(Debug)]
#[pyclass(module = "fsp", name = "SpeechModel", frozen)]
pub struct PySpeechModel {
    pub(crate) inner: Arc<SpeechModel>,
}

#[pymethods]
impl PySpeechModel {
    /// The built-in reference model (embedded in the package).
    #[staticmethod]
    #[pyo3(name = "default")]
    fn default_model() -> Self {
        PySpeechModel { inner: builtin() }
    }

    /// Reads a model file written by ``fsp model build``.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let m = py
            .detach(|| SpeechModel::load(&path))
            .map_err(errors::model)?;
        Ok(PySpeechModel { inner: Arc::new(m) })
    }

    /// Content id of the model (subjects record it).
    #[getter]
    fn id(&self) -> String {
        self.inner.id.clone()
    }

    /// Names of the modes, FSP first.
    #[getter]
    fn mode_names(&self) -> Vec<String> {
        self.inner.modes.iter().map(|m| m.name.clone()).collect()
    }

    /// σ of each mode (float32, in the units of its articulatory feature).
    #[getter]
    fn sigma<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let s: Vec<f32> = self.inner.modes.iter().map(|m| m.sigma).collect();
        vector(py, &s)
    }

    /// a_rest, the parameters of the closed, neutral mouth (float32, σ units).
    #[getter]
    fn rest<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        vector(py, &self.inner.rest)
    }

    /// μ, the mean shape: (n, 3) float32, millimetres.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        rows(py, &self.inner.mean)
    }

    /// Φ: (modes, n, 3) float32, millimetres per σ.
    #[getter]
    fn basis<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        let m = &self.inner;
        let flat: Vec<f32> = m.basis.iter().flatten().flatten().copied().collect();
        Array3::from_shape_vec((m.basis.len(), m.n_vertices(), 3), flat)
            .expect("basis shape")
            .into_pyarray(py)
    }

    /// Triangles: (t, 3) uint32 vertex indices.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u32>> {
        rows(py, &self.inner.triangles)
    }

    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices()
    }

    #[getter]
    fn n_modes(&self) -> usize {
        self.inner.n_modes()
    }

    /// The landmark schemes ``adapt`` and ``fit_landmarks`` take with this model.
    #[getter]
    fn landmark_schemes(&self) -> Vec<&'static str> {
        let m = &self.inner;
        Scheme::ALL
            .into_iter()
            .filter(|s| match s {
                Scheme::Named => m.landmark_map("mediapipe478").is_some(),
                s => m.landmark_map(s.name()).is_some(),
            })
            .map(Scheme::name)
            .collect()
    }

    /// X(a) = μ + Φ a: (n, 3) float32. ``a`` holds at most ``n_modes`` values (the rest are 0).
    ///
    /// >>> model = fsp.SpeechModel.default()
    /// >>> open_jaw = model.shape([2.0])  # jaw opening +2σ
    fn shape<'py>(
        &self,
        py: Python<'py>,
        a: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let a: Vec<f32> = vec_upto(a, "a", self.inner.n_modes())?
            .into_iter()
            .map(|v| v as f32)
            .collect();
        let x = py.detach(|| self.inner.shape(&a));
        Ok(rows(py, &x))
    }

    /// The model's points for the landmarks of ``scheme`` on X(a) (default: the mean shape):
    /// (k, 3) float32 in mm, NaN rows for landmarks the model has no counterpart of. They are
    /// linear in ``a``, so ``landmark_points(s, e_k) - landmark_points(s)`` is mode k's basis
    /// there (how a fit of the landmarks with more modes than the tracker's is set up).
    ///
    /// >>> model = fsp.SpeechModel.default()
    /// >>> model.landmark_points("mediapipe468").shape
    /// (468, 3)
    #[pyo3(signature = (scheme, a=None))]
    fn landmark_points<'py>(
        &self,
        py: Python<'py>,
        scheme: &str,
        a: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let m = &self.inner;
        let map = scheme_points(m, scheme)?;
        let a: Vec<f32> = match a {
            Some(a) => vec_upto(a, "a", m.n_modes())?
                .into_iter()
                .map(|v| v as f32)
                .collect(),
            None => Vec::new(),
        };
        let shape = py.detach(|| m.shape(&a));
        let x: Vec<[f32; 3]> = map
            .iter()
            .map(|sp| match sp {
                Some(sp) => m.surface_point(&shape, sp),
                None => [f32::NAN; 3],
            })
            .collect();
        Ok(rows(py, &x))
    }

    fn __repr__(&self) -> String {
        format!(
            "SpeechModel(id={:?}, {} vertices, modes {:?})",
            self.inner.id,
            self.inner.n_vertices(),
            self.inner.mode_names()
        )
    }
}
