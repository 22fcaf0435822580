//! Animation export (`fsp export`): a track as a glTF 2.0 binary (`.glb`) with morph targets and
//! a head animation, or as ARKit blendshape weights in Live Link Face's CSV layout.
//!
//! # Frames
//! [`samples`] turns a track into one [`Sample`] per frame at the frame's `time_s`. A lost frame
//! (NaN FSP, or NaN pose) holds the last good value; lost frames before the first good one take
//! the first good value, so no NaN reaches a file. A track without a single good frame is an
//! error, and so are times that are not finite and strictly increasing.
//!
//! # glTF
//! Units and axes: glTF is metres, y up, the camera looking along −z. fsp's model and camera
//! frames are millimetres, x right, y down, z away from the camera, so a point converts as
//! `(x, −y, −z) / 1000` ([`to_gltf`]), a 180° rotation about x. The scene's frame is the
//! converted camera frame: a glTF camera at the origin with no rotation sees what the video's
//! camera saw. The head node's rotation is `C R C` (C = diag(1, −1, −1), `R = Rz·Ry·Rx` of
//! [`fsp_core::camera::Pose`]) and its translation `C t / 1000`, so that node TRS applied to a
//! converted model point gives the converted camera-frame point `R X + t`.
//!
//! Morph targets: 8, the ±3σ extremes of each FSP mode (as the paper's Figure 1/8 show them), in
//! the order `jaw_opening +3σ, jaw_opening −3σ, lip_rounding +3σ, …` (names in the mesh's
//! `extras.targetNames`, which Blender uses for its shape keys). A frame's weights are exact
//! because the model is linear: `a > 0` gives `w₊ = a/3, w₋ = 0`, `a < 0` gives `w₋ = −a/3`,
//! so every weight is in [0, 1] (the range of every consumer's shape-key sliders) and
//! `mean + Σ w·target = X(a)`. The tracker bounds the FSP to ±3σ by default; a value beyond
//! (from `--fsp-bound`) is clamped to the extreme.
//!
//! # ARKit
//! [`ArkitMap`]: the model's mean shape and each mode's 1σ displacement, expressed as weights of
//! ICT-FaceKit's ARKit-style expression blendshapes (the shapes the model was built from), by
//! least squares on the tracking mesh's vertices. The model's corpus shapes are combinations
//! of those expressions (crates/fsp-core/data/visemes.toml), so its mean and basis lie in their
//! span and the fit is exact to rounding (the table records the relative residual): weights
//! `w(a) = mean + Σ_k a_k c_k` drive an ARKit rig of ICT's face to the fsp model's shape
//! `X(a)`. ARKit's weights live in [0, 1], and that linear map leaves the box (the modes are
//! differences of corpus shapes, so they take some expressions away), so the written weights
//! are the bounded least-squares fit of `X(a)`: `argmin_{w ∈ [0,1]} ‖B w − (X(a) − neutral)‖²`,
//! solved per frame from the stored BᵀB and Bᵀd ([`ArkitMap::weights`]). It equals the linear
//! map wherever that lies in the box; elsewhere the other shapes make up for a bound (lips
//! closed over an open jaw come out as ARKit's `mouthClose`, rather than as a clamped
//! `mouthFunnel < 0`). ARKit shapes that ICT-FaceKit's speech set lacks (eyes, brows, nose,
//! cheek squint, tongue) are 0. Weights of different shapes are in different units: to read
//! which shapes carry a motion, weigh each by its shape's motion at weight 1
//! ([`ArkitMap::shape_norms_mm`]).
//!
//! # Layout
//! This file holds the frames ([`samples`], [`frame_rate`]); `gltf.rs` the glb (its document
//! written through the typed `gltf-json` crate, its rotations with nalgebra); `arkit.rs` the
//! ARKit map and the Live Link Face CSV. Everything is re-exported here.

mod arkit;
mod gltf;

use fsp_core::camera::Pose;
use fsp_io::FrameRecord;

pub use arkit::{
    arkit_csv, arkit_name, head_yaw_pitch_roll, timecode, ArkitMap, ModeMap, ARKIT_MAP_JSON,
    ARKIT_METHOD, ARKIT_NAMES, LIVE_LINK_POSE_COLUMNS,
};
pub use gltf::{
    glb, gltf_rotation, gltf_translation, morph_weights, quaternion, target_names, to_gltf,
    GlbCamera, GlbScene,
};

/// The four facial speech parameters, in track order.
pub use fsp_io::FSP_NAMES;
/// The morph targets are the model at ±`EXTREME_SIGMA` σ of each mode.
pub const EXTREME_SIGMA: f64 = 3.0;

/// Why a track cannot be exported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    #[error("the track has no frame")]
    Empty,
    #[error("the track has no good frame (every frame's FSP are empty: tracking was lost throughout); track the video again, e.g. with landmarks for more frames")]
    NoGoodFrame,
    #[error("frame {frame}'s time_s ({time}) is not finite and after the previous frame's; the track file is damaged: export the original fsp track")]
    BadTime { frame: usize, time: f64 },
    #[error("the embedded ARKit map was made for model {map}, this fsp uses model {model}: rebuild it with `fsp model arkit-map`")]
    StaleMap { map: String, model: String },
}

/// One frame, ready to export: no NaN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub frame: usize,
    pub time_s: f64,
    /// FSP (σ units).
    pub fsp: [f64; 4],
    /// Head pose, model frame → camera frame (radians, mm).
    pub pose: Pose,
    /// The expressions that are not speech (`smile` … `smile_left`, weights), 0 where the track
    /// has none (not tracked there, a file written before them); held like the FSP.
    pub expressions: [f64; fsp_core::model::N_EXPRESSIONS],
    /// True when the frame's values were held from another frame (a lost frame).
    pub held: bool,
}

/// The track's frames with lost values held (see the module docs).
pub fn samples(records: &[FrameRecord]) -> Result<Vec<Sample>, ExportError> {
    if records.is_empty() {
        return Err(ExportError::Empty);
    }
    let fsp_of = |r: &FrameRecord| {
        let a = r.fsp();
        a.iter().all(|v| v.is_finite()).then_some(a)
    };
    let pose_of = |r: &FrameRecord| {
        let p = r.pose();
        let finite = p
            .rotation
            .iter()
            .chain(&p.translation)
            .all(|v| v.is_finite());
        finite.then_some(p)
    };
    let first_fsp = records
        .iter()
        .find_map(fsp_of)
        .ok_or(ExportError::NoGoodFrame)?;
    // A track whose FSP are measured always has a pose; a frontal head 600 mm away otherwise.
    let first_pose = records
        .iter()
        .find_map(pose_of)
        .unwrap_or(Pose::frontal(600.0));
    let (mut fsp, mut pose) = (first_fsp, first_pose);
    let mut expressions = [0.0; fsp_core::model::N_EXPRESSIONS];
    let mut prev_time = f64::NEG_INFINITY;
    let mut out = Vec::with_capacity(records.len());
    for r in records {
        if !r.time_s.is_finite() || r.time_s <= prev_time {
            return Err(ExportError::BadTime {
                frame: r.frame,
                time: r.time_s,
            });
        }
        prev_time = r.time_s;
        let (f, p) = (fsp_of(r), pose_of(r));
        if let Some(f) = f {
            fsp = f;
        }
        if let Some(p) = p {
            pose = p;
        }
        if f.is_some() {
            let e = r.expressions();
            expressions = if e.iter().all(|v| v.is_finite()) {
                e
            } else {
                [0.0; fsp_core::model::N_EXPRESSIONS]
            };
        }
        out.push(Sample {
            frame: r.frame,
            time_s: r.time_s,
            fsp,
            pose,
            expressions,
            held: f.is_none() || p.is_none(),
        });
    }
    Ok(out)
}

/// The frame rate of `samples`: `fps` when given and positive, else 1 / the median frame step.
pub fn frame_rate(samples: &[Sample], fps: Option<f64>) -> f64 {
    if let Some(f) = fps.filter(|f| f.is_finite() && *f > 0.0) {
        return f;
    }
    let mut steps: Vec<f64> = samples
        .windows(2)
        .map(|w| (w[1].time_s - w[0].time_s) / (w[1].frame as f64 - w[0].frame as f64).max(1.0))
        .collect();
    if steps.is_empty() {
        return 25.0;
    }
    steps.sort_by(f64::total_cmp);
    1.0 / steps[steps.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(frame: usize, t: f64, a: [f64; 4]) -> FrameRecord {
        let mut r = FrameRecord::lost(frame, t);
        [r.jaw_opening, r.lip_rounding, r.lip_closure, r.lip_raising] = a;
        [r.rot_x_deg, r.rot_y_deg, r.rot_z_deg] = [5.0, -10.0, 3.0];
        [r.tx, r.ty, r.tz] = [10.0, -20.0, 600.0];
        r
    }

    #[test]
    fn lost_frames_hold_the_last_good_value_and_leading_ones_the_first() {
        let nan = f64::NAN;
        let recs = [
            FrameRecord::lost(0, 0.0),
            rec(1, 0.04, [1.0, 2.0, 3.0, 0.5]),
            FrameRecord::lost(2, 0.08),
            rec(3, 0.12, [-1.0, 0.0, 0.0, 0.0]),
        ];
        let s = samples(&recs).unwrap();
        assert_eq!(s[0].fsp, [1.0, 2.0, 3.0, 0.5]);
        assert_eq!(s[2].fsp, [1.0, 2.0, 3.0, 0.5]);
        assert!(s[0].held && s[2].held && !s[1].held);
        assert_eq!(s[2].pose, s[1].pose);
        assert_eq!(s[3].fsp, [-1.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            samples(&[FrameRecord::lost(0, 0.0)]),
            Err(ExportError::NoGoodFrame)
        );
        let back = [rec(0, 0.1, [0.0; 4]), rec(1, 0.1, [0.0; 4])];
        assert!(matches!(
            samples(&back),
            Err(ExportError::BadTime { frame: 1, .. })
        ));
        assert!(samples(&[rec(0, nan, [0.0; 4])]).is_err());
    }
}
