//! The linear speech model X(a) = μ + Φa (paper eq. 1).
//!
//! Units: millimetres. Model frame: x towards the image right when the head faces the camera,
//! y down, z away from the camera (into the head), i.e. the OpenCV camera frame of a head seen
//! frontally with an identity rotation. Parameters `a` are in σ units of each mode.
use crate::lipgap::{LipGeometry, Measures};

/// A point on the mesh surface: a triangle and barycentric coordinates (summing to 1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, Default)]
pub struct SurfacePoint {
    pub triangle: u32,
    pub bary: [f32; 3],
}

/// One articulatory mode of the model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, Default)]
pub struct Mode {
    /// `jaw_opening`, `lip_rounding`, `lip_closure`, `lip_raising`, `jaw_advance`, `residual`.
    pub name: String,
    /// Standard deviation of the mode's score over the viseme corpus (in the units of the mode's
    /// articulatory feature: mm for the first five). `basis` is scaled so that one parameter unit
    /// is one σ.
    pub sigma: f32,
    /// Fraction of the corpus variance this mode explains.
    pub variance_explained: f32,
}

/// The facial expressions that are not speech, tracked beside the FSP (so that a smile is a
/// smile, not a jaw movement or a head translation), and the ICT-FaceKit expressions each one
/// is made of, with their weights. A value is the weight of that combination: 0 the adaptation
/// frame's face, 1 the full expression, as ARKit's blendshape weights. The last two are signed:
/// `mouth_left` is half ICT's mouthLeft less half its mouthRight (+1 the mouth pulled to the
/// face's left, −1 to its right), `smile_left` half mouthSmile_L less half mouthSmile_R (the
/// left corner raised more than the right; beside `smile`, a one-sided smile).
pub const EXPRESSION_RECIPES: [(&str, &[(&str, f64)]); N_EXPRESSIONS] = [
    ("smile", &[("mouthSmile_L", 1.0), ("mouthSmile_R", 1.0)]),
    ("frown", &[("mouthFrown_L", 1.0), ("mouthFrown_R", 1.0)]),
    (
        "cheek_raise",
        &[("cheekSquint_L", 1.0), ("cheekSquint_R", 1.0)],
    ),
    ("eye_closure", &[("eyeBlink_L", 1.0), ("eyeBlink_R", 1.0)]),
    (
        "brow_raise",
        &[
            ("browInnerUp_L", 1.0),
            ("browInnerUp_R", 1.0),
            ("browOuterUp_L", 1.0),
            ("browOuterUp_R", 1.0),
        ],
    ),
    ("brow_lower", &[("browDown_L", 1.0), ("browDown_R", 1.0)]),
    ("mouth_left", &[("mouthLeft", 0.5), ("mouthRight", -0.5)]),
    (
        "smile_left",
        &[("mouthSmile_L", 0.5), ("mouthSmile_R", -0.5)],
    ),
];

/// Number of [`EXPRESSION_RECIPES`].
pub const N_EXPRESSIONS: usize = 8;

/// The names of [`EXPRESSION_RECIPES`], in order: the expression columns of a track.
pub const EXPRESSION_NAMES: [&str; N_EXPRESSIONS] = {
    let mut names = [""; N_EXPRESSIONS];
    let mut i = 0;
    while i < N_EXPRESSIONS {
        names[i] = EXPRESSION_RECIPES[i].0;
        i += 1;
    }
    names
};

/// One expression that is not speech ([`EXPRESSION_RECIPES`]): its displacement of every
/// tracking-mesh vertex (mm) at weight 1.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExpressionMode {
    pub name: String,
    pub basis: Vec<[f32; 3]>,
}

/// Kind of each tracking-mesh vertex (how the renderer may treat it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
pub enum VertexKind {
    #[default]
    Skin,
    MouthInterior,
    Teeth,
}

/// How one viseme is reconstructed by the model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, Default)]
pub struct VisemeReport {
    pub name: String,
    /// Code with all modes (σ units).
    pub code: Vec<f64>,
    /// Largest vertex error with 4 and with all modes (mm).
    pub max_error_4_mm: f64,
    pub max_error_all_mm: f64,
    /// Signed midline lip gap of the corpus shape and of its reconstructions (mm).
    pub gap_mm: f64,
    pub gap_4_mm: f64,
    pub gap_all_mm: f64,
    /// Smallest gap over all profiles of the reconstruction with all modes (mm).
    pub min_gap_all_mm: f64,
}

/// What the builder measured; stored in the model file for `fsp model info`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, Default)]
pub struct BuildReport {
    pub corpus_size: usize,
    pub cumulative_variance_4: f64,
    pub cumulative_variance_all: f64,
    /// |r| between the jaw score and the jawOpen weight over the corpus.
    pub jaw_weight_correlation: f64,
    pub visemes: Vec<VisemeReport>,
    /// Signed midline gap of X(a_rest) (mm).
    pub rest_gap_mm: f64,
    /// Number of ICT vertices the tracking mesh was cut from.
    pub source_vertices: usize,
}

/// The speech model. `basis[k][v]` is the displacement (mm) of vertex `v` for one σ of mode `k`.
/// `SpeechModel::default()` is the built-in reference model (embedded, no file needed); reading,
/// writing and the built-in model are in [`crate::format`].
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
    /// What each vertex is (skin, mouth interior, teeth).
    pub kinds: Vec<VertexKind>,
    /// ICT-FaceKit vertex index of each vertex (the mesh is cut from ICT's topology).
    pub source_index: Vec<u32>,
    /// Lip surfaces and measure points (lip gap, width, protrusion, jaw drop).
    pub lips: LipGeometry,
    /// What the builder measured on the corpus.
    pub report: BuildReport,
    /// The expressions that are not speech ([`EXPRESSION_NAMES`]; empty in a model file of
    /// format 1).
    pub expressions: Vec<ExpressionMode>,
}

/// The default model, built by `fsp model build` from ICT-FaceKit Light and committed.
pub const DEFAULT_MODEL_BYTES: &[u8] = include_bytes!("../../../assets/fsp-model.bin");

impl SpeechModel {
    pub fn n_vertices(&self) -> usize {
        self.mean.len()
    }
    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }
    /// Names of the modes.
    pub fn mode_names(&self) -> Vec<&str> {
        self.modes.iter().map(|m| m.name.as_str()).collect()
    }

    /// X(a) = μ + Φa. `a` may hold fewer values than there are modes: the rest are 0.
    pub fn shape(&self, a: &[f32]) -> Vec<[f32; 3]> {
        shape_from(&self.mean, &self.basis, a)
    }

    /// X(a) with `mean` in place of μ (e.g. a subject's μ_new), in f64.
    pub fn shape_with_mean_f64(&self, mean: &[[f32; 3]], a: &[f64]) -> Vec<[f64; 3]> {
        let mut x: Vec<[f64; 3]> = mean.iter().map(|p| p.map(|c| c as f64)).collect();
        for (k, &ak) in a.iter().enumerate().take(self.basis.len()) {
            if ak == 0.0 {
                continue;
            }
            for (xv, d) in x.iter_mut().zip(&self.basis[k]) {
                for c in 0..3 {
                    xv[c] += ak * d[c] as f64;
                }
            }
        }
        x
    }

    /// The rest shape X(a_rest).
    pub fn rest_shape(&self) -> Vec<[f32; 3]> {
        self.shape(&self.rest)
    }

    /// The correspondence table of a landmark scheme, if the model has one.
    pub fn landmark_map(&self, scheme: &str) -> Option<&[Option<SurfacePoint>]> {
        let scheme = if scheme == "mediapipe468" {
            "mediapipe478"
        } else {
            scheme
        };
        self.landmarks
            .iter()
            .find(|(s, _)| s == scheme)
            .map(|(_, v)| v.as_slice())
    }

    /// [`landmark_map`](Self::landmark_map) with exactly the scheme's points: the first 468 of
    /// the 478 for `mediapipe468`.
    pub fn scheme_points(&self, scheme: &str) -> Option<&[Option<SurfacePoint>]> {
        let map = self.landmark_map(scheme)?;
        Some(if scheme == "mediapipe468" {
            &map[..468.min(map.len())]
        } else {
            map
        })
    }

    /// Surface points of landmarks given by feature name (the `named` scheme): each name of
    /// [`crate::landmarks::FEATURE_NAMES`] is taken at its MediaPipe landmark's place; unknown
    /// names give `None`.
    pub fn named_map(&self, names: &[String]) -> Vec<Option<SurfacePoint>> {
        let mp = self.landmark_map("mediapipe478");
        names
            .iter()
            .map(|n| {
                let k = crate::landmarks::feature_index(n)?;
                *mp?.get(crate::landmarks::MEDIAPIPE468_INDEX[k])?
            })
            .collect()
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

    /// Articulatory measures (mm) of X(a) for a mean shape (μ or a subject's μ_new), protrusion
    /// and jaw drop relative to that mean's rest shape.
    pub fn measures(&self, mean: &[[f32; 3]], a: &[f64]) -> Measures {
        let rest: Vec<f64> = self.rest.iter().map(|&x| x as f64).collect();
        let x = self.shape_with_mean_f64(mean, a);
        let r = self.shape_with_mean_f64(mean, &rest);
        self.lips.measures(&x, Some(&r))
    }
}

fn shape_from(mean: &[[f32; 3]], basis: &[Vec<[f32; 3]>], a: &[f32]) -> Vec<[f32; 3]> {
    let mut x = mean.to_vec();
    for (k, &ak) in a.iter().enumerate().take(basis.len()) {
        if ak == 0.0 {
            continue;
        }
        for (xv, d) in x.iter_mut().zip(&basis[k]) {
            xv[0] += ak * d[0];
            xv[1] += ak * d[1];
            xv[2] += ak * d[2];
        }
    }
    x
}
