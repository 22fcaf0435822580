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
/// (not tracked there, a track written before them, a lost frame).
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame's smile widens the projected mouth (MediaPipe's corners 61 and 291); a frame
    /// without expressions (NaN: not tracked there) projects the subject's mesh as it is.
    #[test]
    fn a_frames_smile_moves_its_projected_landmarks() {
        let model = SpeechModel::builtin();
        let camera = Camera::default_for(640, 480);
        let mut r = FrameRecord::lost(0, 0.0);
        let rest = model.rest.iter().map(|&v| f64::from(v)).collect::<Vec<_>>();
        (r.jaw_opening, r.lip_rounding, r.lip_closure, r.lip_raising) =
            (rest[0], rest[1], rest[2], rest[3]);
        (r.rot_x_deg, r.rot_y_deg, r.rot_z_deg) = (0.0, 0.0, 0.0);
        (r.tx, r.ty, r.tz) = (0.0, 0.0, 550.0);
        let width = |r: &FrameRecord| {
            let p = record_landmarks(model, &model.mean, r, &camera, "mediapipe468").unwrap();
            (p[61][0] - p[291][0]).abs()
        };
        let plain = width(&r);
        let same = project_landmarks(
            model,
            &model.mean,
            &r.fsp(),
            &r.pose(),
            &camera,
            "mediapipe468",
        )
        .unwrap();
        assert_eq!((same[61][0] - same[291][0]).abs(), plain);
        (
            r.smile,
            r.frown,
            r.cheek_raise,
            r.eye_closure,
            r.brow_raise,
            r.brow_lower,
            r.mouth_left,
            r.smile_left,
        ) = (0.8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let smiling = width(&r);
        assert!(smiling > plain * 1.05, "{plain} px → {smiling} px");
    }
}
