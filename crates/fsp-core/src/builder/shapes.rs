//! Steps 2 and 3 of the build: the corpus of viseme shapes (blendshape mixes on the tracking
//! mesh, bilabials closed to the contact gap) and its centring on the corpus mean.
use std::collections::BTreeMap;

use super::mesh::MeshBlendshapes;
use super::numeric::{axpy, bisect_decreasing, sqnorm};
use crate::corpus::Corpus;
use crate::lipgap::LipGeometry;

/// The corpus shapes on the tracking mesh, and the rest shape.
pub(super) struct CorpusShapes {
    /// One shape per corpus viseme, in corpus order.
    pub(super) shapes: Vec<Vec<[f64; 3]>>,
    /// The corpus's rest weights as a shape (lips not closed).
    pub(super) rest: Vec<[f64; 3]>,
}

/// Step 2: assembles the corpus: each viseme is the neutral face plus its weighted ICT
/// expressions; a bilabial's lips are then closed with `mouthClose` until the midline gap is the
/// corpus's contact gap.
pub(super) fn corpus_shapes(
    corpus: &Corpus,
    blend: &MeshBlendshapes,
    lips: &LipGeometry,
) -> CorpusShapes {
    let close = blend.expression("mouthClose");
    let shape_of = |weights: &BTreeMap<String, f64>, close_lips: bool| {
        viseme_shape(
            weights,
            close_lips,
            blend,
            &close,
            lips,
            corpus.closed_gap_mm,
        )
    };
    let shapes = corpus
        .visemes
        .iter()
        .map(|v| shape_of(&v.weights, v.close_lips))
        .collect();
    let rest = shape_of(&corpus.rest.weights, false);
    CorpusShapes { shapes, rest }
}

fn viseme_shape(
    v_weights: &BTreeMap<String, f64>,
    close_lips: bool,
    blend: &MeshBlendshapes,
    close: &[[f64; 3]],
    lips: &LipGeometry,
    gap: f64,
) -> Vec<[f64; 3]> {
    let mut x = blend.neutral.to_vec();
    for (name, &w) in v_weights {
        axpy(&mut x, w, &blend.expression(name));
    }
    if close_lips {
        let c = bisect_decreasing(0.0, 1.0, gap, |c| {
            let mut y = x.clone();
            axpy(&mut y, c, close);
            lips.midline_gap(&y)
        });
        axpy(&mut x, c, close);
    }
    x
}

/// The corpus centred on its mean.
pub(super) struct Centred {
    /// μ, the mean of the corpus shapes.
    pub(super) mean: Vec<[f64; 3]>,
    /// R_i = X_i − μ, one per corpus shape.
    pub(super) resid: Vec<Vec<[f64; 3]>>,
    /// Σ |R_i|², the corpus variance the modes' shares are fractions of.
    pub(super) total: f64,
}

/// Step 3: centres the corpus (shapes of `nv` vertices): the mean shape μ and the residuals
/// R_i = X_i − μ.
pub(super) fn centre(shapes: &[Vec<[f64; 3]>], nv: usize) -> Centred {
    let ns = shapes.len();
    let mut mean = vec![[0.0; 3]; nv];
    for s in shapes {
        axpy(&mut mean, 1.0 / ns as f64, s);
    }
    let resid: Vec<Vec<[f64; 3]>> = shapes
        .iter()
        .map(|s| {
            s.iter()
                .zip(&mean)
                .map(|(x, m)| [x[0] - m[0], x[1] - m[1], x[2] - m[2]])
                .collect()
        })
        .collect();
    let total: f64 = resid.iter().map(|r| sqnorm(r)).sum();
    Centred { mean, resid, total }
}
