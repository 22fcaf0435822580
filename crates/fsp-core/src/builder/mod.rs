//! The model builder: the viseme corpus and the guided (articulatory) decomposition (paper §3.1).
//!
//! Mode by mode, an articulatory feature — a linear functional w of the shape — gives each
//! corpus shape a score s_i = ⟨w, R_i⟩ on the current residual R (shapes minus the corpus mean);
//! all coordinates are regressed on the score, φ = Σ s_i R_i / Σ s_i², and s_i φ is removed
//! before the next mode. The features, in order:
//! 1. `jaw_opening`: lowering of the lower front incisors (the teeth move with the jaw only);
//! 2. `lip_rounding`: first principal component of mouth width and lip protrusion, signed so
//!    that positive protrudes;
//! 3. `lip_closure`: minus the inner-lip aperture at the midline (between the lip vertices that
//!    touch in the bilabials);
//! 4. `lip_raising`: height of the lip midline points (the upper teeth do not move);
//! 5. `jaw_advance`: forward position of the lower incisors;
//! 6. `residual`: the first principal component of what is left.
//!
//! σ_k is the standard deviation of mode k's scores; the basis stores σ_k φ_k so parameters are in
//! σ units. Variances are sums of squared displacements over the tracking mesh's vertices.
//! A shape is coded by the same sequence (a_k = ⟨w_k, R_k⟩ / σ_k, R_{k+1} = R_k − σ_k a_k φ_k),
//! which reproduces the closure feature exactly and so keeps closed lips closed.
//!
//! The build, in order ([`build_with_corpus`]):
//! 1. the tracking mesh cut from ICT-FaceKit and its lip geometry (`mesh`);
//! 2. the corpus of viseme shapes on that mesh (`shapes`);
//! 3. its centring on the corpus mean (`shapes`);
//! 4. the articulatory features above (`features`);
//! 5. the guided decomposition, mode by mode on the residuals (`decompose`);
//! 6. the σ-scaled basis and the sequential coder (`decompose`);
//! 7. the rest parameters a_rest and the build report (`report`);
//! 8. the Multi-PIE landmark vertices on the tracking mesh (`mesh`);
//! 9. the expressions that are not speech ([`crate::model::EXPRESSION_RECIPES`]): ICT's
//!    displacements on the tracking mesh, summed over each recipe's parts, as they are (not
//!    decomposed, not made orthogonal to the FSP modes: a smile's spreading of the lips belongs
//!    to the smile, not to `lip_rounding`).
mod decompose;
mod features;
mod mesh;
mod numeric;
mod report;
mod shapes;

use crate::corpus::{Corpus, VISEMES_TOML};
use crate::ict::IctData;
use crate::lipgap::LipGeometry;
use crate::model::BuildReport;

/// The vertex kinds belong to the model ([`crate::model::VertexKind`]); re-exported here for the
/// crates that import them from the builder.
pub use crate::model::VertexKind;
pub use decompose::Coder;
pub use numeric::{correlation, synthesize};

/// The names of the modes, in order.
pub const MODE_NAMES: [&str; 6] = [
    "jaw_opening",
    "lip_rounding",
    "lip_closure",
    "lip_raising",
    "jaw_advance",
    "residual",
];

/// Depth of the teeth kept in the tracking mesh, behind the most forward tooth (mm).
const FRONT_TEETH_DEPTH_MM: f64 = 20.0;
/// Lower incisors: within this depth of the most forward lower tooth (mm).
const INCISOR_DEPTH_MM: f64 = 4.0;
/// Lip-gap profiles: offsets from the midline (mm), the central third of the mouth.
pub const PROFILE_OFFSETS_MM: [f64; 5] = [-8.0, -4.0, 0.0, 4.0, 8.0];

/// Errors of the builder.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Corpus(#[from] crate::corpus::CorpusError),
    #[error("model build failed: {0}")]
    Invalid(String),
}

/// Everything the builder makes (before MediaPipe registration and serialisation).
#[derive(Debug, Clone)]
pub struct Built {
    /// ICT index of each tracking-mesh vertex.
    pub source_index: Vec<u32>,
    pub kinds: Vec<VertexKind>,
    pub mean: Vec<[f64; 3]>,
    /// σ-scaled basis, one per mode.
    pub basis: Vec<Vec<[f64; 3]>>,
    pub sigma: Vec<f64>,
    pub variance_explained: Vec<f64>,
    pub rest: Vec<f64>,
    pub triangles: Vec<[u32; 3]>,
    pub lips: LipGeometry,
    pub multipie68: Vec<u32>,
    pub report: BuildReport,
    /// Corpus shapes on the tracking mesh (for tests).
    pub corpus_shapes: Vec<Vec<[f64; 3]>>,
    pub corpus: Corpus,
    /// The sequential coding functionals and regressions (for coding new shapes).
    pub coder: Coder,
    /// The non-speech expressions: name and displacement per tracking-mesh vertex at weight 1.
    pub expressions: Vec<(String, Vec<[f64; 3]>)>,
}

/// Builds the reference speech model from ICT-FaceKit data and the embedded corpus.
pub fn build(ict: &IctData) -> Result<Built, BuildError> {
    build_with_corpus(ict, VISEMES_TOML)
}

/// As [`build`], with another corpus file's text. The steps are those of the module docs.
pub fn build_with_corpus(ict: &IctData, corpus_text: &str) -> Result<Built, BuildError> {
    let corpus = Corpus::parse(corpus_text, |e| ict.expression(e).is_some())?;
    // 1. The tracking mesh, the expressions on it and the lip geometry.
    let mesh = mesh::tracking_mesh(ict);
    let blend = mesh::MeshBlendshapes::new(ict, &mesh);
    let lips = mesh::lip_geometry(ict, &mesh, &blend.neutral, &blend.expression("jawOpen"))?;
    // 2. The corpus shapes.
    let corpus_shapes = shapes::corpus_shapes(&corpus, &blend, &lips);
    let nv = blend.neutral.len();
    // 3. Centring.
    let shapes::Centred {
        mean,
        mut resid,
        total,
    } = shapes::centre(&corpus_shapes.shapes, nv);
    // 4. The articulatory features.
    let features = features::Features::new(&corpus, &corpus_shapes.shapes, &blend.neutral, &lips)?;
    // 5. The guided decomposition.
    let decompose::Decomposition {
        functionals,
        regressions,
        sigma,
        variance,
        scores,
    } = decompose::guided_decomposition(&features, &mut resid, total, nv)?;
    // 6. The σ-scaled basis and the coder.
    let basis = decompose::scaled_basis(&regressions, &sigma);
    let coder = Coder {
        mean: mean.clone(),
        functionals,
        regressions,
        sigma: sigma.clone(),
    };
    // 7. The rest parameters and the report.
    let space = report::ShapeSpace {
        mean: &mean,
        basis: &basis,
        coder: &coder,
        lips: &lips,
    };
    let visemes = report::viseme_reports(&space, &corpus, &corpus_shapes.shapes);
    let (rest, rest_gap_mm) =
        report::rest_parameters(&space, &corpus_shapes.rest, corpus.closed_gap_mm);
    let report = report::build_report(ict, &corpus, &variance, &scores[0], visemes, rest_gap_mm);
    // 8. The Multi-PIE landmark vertices.
    let multipie68 = mesh::multipie_on_mesh(ict, &mesh)?;
    // 9. The expressions that are not speech.
    let expressions = crate::model::EXPRESSION_RECIPES
        .iter()
        .map(|(name, parts)| {
            let mut d = vec![[0.0; 3]; nv];
            for (part, weight) in *parts {
                let e = ict.expressions.get(*part).ok_or_else(|| {
                    BuildError::Invalid(format!("ICT-FaceKit's {part}.obj was not read"))
                })?;
                numeric::axpy(&mut d, *weight, &mesh::restrict(e, &mesh.source));
            }
            Ok((name.to_string(), d))
        })
        .collect::<Result<Vec<_>, BuildError>>()?;
    Ok(Built {
        expressions,
        source_index: mesh.source,
        kinds: mesh.kinds,
        mean,
        basis,
        sigma,
        variance_explained: variance,
        rest,
        triangles: mesh.triangles,
        lips,
        multipie68,
        report,
        corpus_shapes: corpus_shapes.shapes,
        corpus,
        coder,
    })
}

impl Built {
    /// Assembles the speech model: modes, f32 arrays, landmark tables (Multi-PIE from ICT's
    /// landmark vertices; MediaPipe from the registered canonical mesh, when given).
    pub fn into_model(
        self,
        mediapipe478: Option<Vec<Option<crate::model::SurfacePoint>>>,
    ) -> crate::model::SpeechModel {
        use crate::model::{Mode, SpeechModel, SurfacePoint};
        let f32s = |v: &[[f64; 3]]| v.iter().map(|p| p.map(|c| c as f32)).collect::<Vec<_>>();
        let modes = MODE_NAMES
            .iter()
            .enumerate()
            .map(|(k, n)| Mode {
                name: n.to_string(),
                sigma: self.sigma[k] as f32,
                variance_explained: self.variance_explained[k] as f32,
            })
            .collect();
        // A Multi-PIE point is a vertex: the first triangle using it, with weight 1 on it.
        let multipie = self
            .multipie68
            .iter()
            .map(|&v| {
                self.triangles.iter().enumerate().find_map(|(ti, t)| {
                    t.iter().position(|&x| x == v).map(|k| {
                        let mut bary = [0.0f32; 3];
                        bary[k] = 1.0;
                        SurfacePoint {
                            triangle: ti as u32,
                            bary,
                        }
                    })
                })
            })
            .collect();
        let mut landmarks = vec![("multipie68".to_string(), multipie)];
        if let Some(mp) = mediapipe478 {
            landmarks.push(("mediapipe478".to_string(), mp));
        }
        let mut m = SpeechModel {
            id: String::new(),
            modes,
            mean: f32s(&self.mean),
            basis: self.basis.iter().map(|b| f32s(b)).collect(),
            rest: self.rest.iter().map(|&x| x as f32).collect(),
            triangles: self.triangles,
            landmarks,
            kinds: self.kinds,
            source_index: self.source_index,
            lips: self.lips,
            report: self.report,
            expressions: self
                .expressions
                .iter()
                .map(|(name, d)| crate::model::ExpressionMode {
                    name: name.clone(),
                    basis: f32s(d),
                })
                .collect(),
        };
        m.id = crate::format::content_id(&m);
        m
    }
}
