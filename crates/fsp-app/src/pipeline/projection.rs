//! The fitted model read as a landmark detector: its landmarks projected per frame, and their
//! lip errors against reference landmarks.

use fsp_core::camera::{Camera, Pose};
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::FrameRecord;

/// The landmarks of `scheme` projected from the subject's shape `mean + Φ₄ fsp` at `pose`
/// (NaN where the model has no counterpart): the fitted model seen as a landmark detector.
pub fn project_landmarks(
    model: &SpeechModel,
    mean: &[[f32; 3]],
    fsp: &[f64; 4],
    pose: &Pose,
    camera: &Camera,
    scheme: &str,
) -> Option<Vec<[f64; 2]>> {
    let map = model.scheme_points(scheme)?;
    let shape: Vec<[f32; 3]> = model
        .shape_with_mean_f64(mean, fsp)
        .iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    Some(
        map.iter()
            .map(|sp| match sp {
                Some(sp) => pose.project(camera, model.surface_point(&shape, sp).map(f64::from)),
                None => [f64::NAN; 2],
            })
            .collect(),
    )
}

pub use fsp_core::landmarks::{MEDIAPIPE_LIPS, MEDIAPIPE_OUTER_EYE_CORNERS};

/// The subject's mesh `mean` with a frame's expressions that are not speech added
/// (`mean + Σ_j e_j Ψ_j`, the mesh the tracker fitted); `mean` itself when the record has none
/// (`--expressions off`, a track written before them, a lost frame).
pub fn expressed_mean<'a>(
    model: &SpeechModel,
    mean: &'a [[f32; 3]],
    record: &FrameRecord,
) -> std::borrow::Cow<'a, [[f32; 3]]> {
    let e = record.expressions();
    if model.expressions.len() != e.len() || e.iter().any(|v| !v.is_finite()) {
        return std::borrow::Cow::Borrowed(mean);
    }
    let mut out = vec![[0.0f32; 3]; mean.len()];
    fsp_track::expressions::apply(mean, &model.expressions, &e, &mut out);
    std::borrow::Cow::Owned(out)
}

/// [`project_landmarks`] of a track's frame: its FSP, pose and expressions.
pub fn record_landmarks(
    model: &SpeechModel,
    mean: &[[f32; 3]],
    record: &FrameRecord,
    camera: &Camera,
    scheme: &str,
) -> Option<Vec<[f64; 2]>> {
    let mesh = expressed_mean(model, mean, record);
    project_landmarks(model, &mesh, &record.fsp(), &record.pose(), camera, scheme)
}

/// Per frame of `records`: the largest distance between the projected lip points and `reference`'s
/// (MediaPipe 468/478 landmarks of the same frames), divided by the reference's outer-eye-corner
/// distance; with `outer_only`, the outer contour alone (the first 20 of [`MEDIAPIPE_LIPS`]).
/// `None` for a lost frame or one without reference landmarks.
pub fn lip_errors(
    model: &SpeechModel,
    mean: &[[f32; 3]],
    camera: &Camera,
    records: &[FrameRecord],
    reference: &Landmarks,
    outer_only: bool,
) -> Vec<(usize, Option<f64>)> {
    let lips = if outer_only {
        &MEDIAPIPE_LIPS[..20]
    } else {
        &MEDIAPIPE_LIPS[..]
    };
    records
        .iter()
        .map(|r| {
            if r.is_lost() {
                return (r.frame, None);
            }
            let Some(refp) = reference.frame(r.frame) else {
                return (r.frame, None);
            };
            let Some(p) = record_landmarks(model, mean, r, camera, "mediapipe468") else {
                return (r.frame, None);
            };
            let worst = lip_distances(&p, refp, lips).fold(0.0, f64::max);
            (r.frame, Some(worst))
        })
        .collect()
}

/// The distance of each point `lips` of `ours` from the same point of `reference` (both
/// MediaPipe 468/478 landmarks of one frame), divided by the reference's outer-eye-corner
/// distance.
pub fn lip_distances<'a>(
    ours: &'a [[f64; 2]],
    reference: &'a [[f64; 2]],
    lips: &'a [usize],
) -> impl Iterator<Item = f64> + 'a {
    let [a, b] = MEDIAPIPE_OUTER_EYE_CORNERS.map(|k| reference[k]);
    let eye = (a[0] - b[0]).hypot(a[1] - b[1]);
    lips.iter()
        .map(move |&k| (ours[k][0] - reference[k][0]).hypot(ours[k][1] - reference[k][1]) / eye)
}
