//! Step 7 of the build: the rest parameters a_rest and the build report (how well the model
//! reconstructs the corpus).
use super::decompose::Coder;
use super::numeric::{bisect_decreasing, correlation, synthesize};
use crate::corpus::Corpus;
use crate::ict::IctData;
use crate::lipgap::LipGeometry;
use crate::model::{BuildReport, VisemeReport};

/// The built model's shape space: μ, the σ-scaled basis, the coder and the lip geometry.
pub(super) struct ShapeSpace<'a> {
    pub(super) mean: &'a [[f64; 3]],
    pub(super) basis: &'a [Vec<[f64; 3]>],
    pub(super) coder: &'a Coder,
    pub(super) lips: &'a LipGeometry,
}

/// Step 7: each corpus viseme coded with all modes and reconstructed with 4 and with all
/// modes.
pub(super) fn viseme_reports(
    space: &ShapeSpace,
    corpus: &Corpus,
    shapes: &[Vec<[f64; 3]>],
) -> Vec<VisemeReport> {
    let (mean, basis, lips) = (space.mean, space.basis, space.lips);
    let nm = basis.len();
    let max_err = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| {
                ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    };
    corpus
        .visemes
        .iter()
        .zip(shapes)
        .map(|(v, x)| {
            let code = space.coder.code(x, nm);
            let r4 = synthesize(mean, basis, &code[..4]);
            let ra = synthesize(mean, basis, &code);
            VisemeReport {
                name: v.name.clone(),
                max_error_4_mm: max_err(&r4, x),
                max_error_all_mm: max_err(&ra, x),
                gap_mm: lips.midline_gap(x),
                gap_4_mm: lips.midline_gap(&r4),
                gap_all_mm: lips.midline_gap(&ra),
                min_gap_all_mm: lips.min_gap(&ra),
                code,
            }
        })
        .collect()
}

/// Step 7: a_rest, the rest shape's code on the four FSP, with lip_closure set so that the lips
/// just meet (the paper's rest: jaw and lips closed, neutral spreading, no raising); and the
/// midline gap of X(a_rest).
pub(super) fn rest_parameters(
    space: &ShapeSpace,
    rest_shape: &[[f64; 3]],
    closed_gap_mm: f64,
) -> (Vec<f64>, f64) {
    let (mean, basis, lips) = (space.mean, space.basis, space.lips);
    let nm = basis.len();
    let mut rest = space.coder.code(rest_shape, 4);
    rest.resize(nm, 0.0);
    let rc = bisect_decreasing(rest[2] - 6.0, rest[2] + 6.0, closed_gap_mm, |c| {
        let mut a = rest.clone();
        a[2] = c;
        lips.midline_gap(&synthesize(mean, basis, &a))
    });
    rest[2] = rc;
    let rest_gap_mm = lips.midline_gap(&synthesize(mean, basis, &rest));
    (rest, rest_gap_mm)
}

/// Step 7: the build report: the variance the modes explain (`variance`, per mode), the jaw
/// scores' correlation with the corpus's jawOpen weights, the visemes' reconstructions and the
/// rest gap.
pub(super) fn build_report(
    ict: &IctData,
    corpus: &Corpus,
    variance: &[f64],
    jaw_scores: &[f64],
    visemes: Vec<VisemeReport>,
    rest_gap_mm: f64,
) -> BuildReport {
    let jw: Vec<f64> = corpus
        .visemes
        .iter()
        .map(|v| v.weights.get("jawOpen").copied().unwrap_or(0.0))
        .collect();
    BuildReport {
        corpus_size: corpus.visemes.len(),
        cumulative_variance_4: variance[..4].iter().sum(),
        cumulative_variance_all: variance.iter().sum(),
        jaw_weight_correlation: correlation(jaw_scores, &jw).abs(),
        visemes,
        rest_gap_mm,
        source_vertices: ict.neutral.len(),
    }
}
