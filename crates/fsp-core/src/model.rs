//! The linear speech model X(a) = μ + Φa (paper eq. 1).
//!
//! Units: millimetres. Model frame: x towards the image right when the head faces the camera,
//! y down, z away from the camera (into the head), i.e. the OpenCV camera frame of a head seen
//! frontally with an identity rotation. Parameters `a` are in σ units of each mode.

/// A point on the mesh surface: a triangle and barycentric coordinates (summing to 1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfacePoint {
    pub triangle: u32,
    pub bary: [f32; 3],
}

/// One articulatory mode of the model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mode {
    /// `jaw_opening`, `lip_rounding`, `lip_closure`, `lip_raising`, `jaw_advance`, `residual`.
    pub name: String,
    /// Standard deviation of the mode's score over the viseme corpus (score units: mm of the
    /// mode's articulatory feature). `basis` is scaled so that one parameter unit is one σ.
    pub sigma: f32,
    /// Fraction of the corpus variance this mode explains.
    pub variance_explained: f32,
}

/// The speech model. `basis[k][v]` is the displacement (mm) of vertex `v` for one σ of mode `k`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeechModel {
    /// Content id: hex SHA-256 prefix of the model file's payload.
    pub id: String,
    pub modes: Vec<Mode>,
    /// μ, the corpus mean shape (mm, model frame).
    pub mean: Vec<[f32; 3]>,
    /// Φ, one column of per-vertex displacements per mode.
    pub basis: Vec<Vec<[f32; 3]>>,
    /// a_rest: jaw and lips closed, neutral spreading, no raising (σ units).
    pub rest: Vec<f32>,
    pub triangles: Vec<[u32; 3]>,
    /// Landmark correspondences: scheme name → one surface point per landmark (None when the
    /// landmark has no counterpart on the tracking mesh, e.g. MediaPipe's iris points).
    pub landmarks: Vec<(String, Vec<Option<SurfacePoint>>)>,
}

impl SpeechModel {
    pub fn n_vertices(&self) -> usize {
        self.mean.len()
    }
    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }

    /// X(a) = μ + Φa. `a` may hold fewer values than there are modes: the rest are 0.
    pub fn shape(&self, a: &[f32]) -> Vec<[f32; 3]> {
        let mut x = self.mean.clone();
        for (k, &ak) in a.iter().enumerate().take(self.basis.len()) {
            if ak == 0.0 {
                continue;
            }
            for (xv, d) in x.iter_mut().zip(&self.basis[k]) {
                xv[0] += ak * d[0];
                xv[1] += ak * d[1];
                xv[2] += ak * d[2];
            }
        }
        x
    }

    /// The correspondence table of a landmark scheme, if the model has one.
    pub fn landmark_map(&self, scheme: &str) -> Option<&[Option<SurfacePoint>]> {
        self.landmarks
            .iter()
            .find(|(s, _)| s == scheme)
            .map(|(_, v)| v.as_slice())
    }

    /// Evaluates a surface point on a shape (e.g. one returned by [`SpeechModel::shape`]).
    pub fn surface_point(&self, shape: &[[f32; 3]], p: &SurfacePoint) -> [f32; 3] {
        let t = self.triangles[p.triangle as usize];
        let mut out = [0.0f32; 3];
        for (i, &vi) in t.iter().enumerate() {
            for c in 0..3 {
                out[c] += p.bary[i] * shape[vi as usize][c];
            }
        }
        out
    }
}
