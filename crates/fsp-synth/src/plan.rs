//! The plan of a sequence before any pixel is drawn: camera, per-frame shape weights, pose, light,
//! and the ground truth — the tracking model's least-squares FSP of each frame's shape and the
//! pose used to render it.
use fsp_core::landmarks::{Landmarks, Scheme};
use fsp_core::{Camera, Pose, SpeechModel};
use nalgebra::{Matrix4, Vector4};

use super::head::{surface_point_on_head, SynthHead, EXPRESSIONS};
use super::motion::{rest_weights, trajectory, Trajectory};
use super::{SynthError, SynthOptions, SynthTruth};

/// Truth FSP are kept within ±this (σ units) by rescaling the expression motion.
pub const FSP_LIMIT: f64 = 1.95;
/// Number of FSP (the tracker's first four modes).
pub const N_FSP: usize = 4;

/// a = a_rest + pinv(Φ₄) (X − X_rest) over the model's vertices (X through `source_index`).
#[derive(Debug, Clone)]
pub struct FspProjector {
    /// pinv(Φ₄), 4 rows of 3 × n_model values.
    rows: Vec<Vec<f64>>,
    source_index: Vec<u32>,
    /// a_rest of the model's first four modes.
    pub rest: [f64; N_FSP],
}

impl FspProjector {
    /// The projector of `model` (its first four modes).
    pub fn new(model: &SpeechModel) -> Result<FspProjector, SynthError> {
        if model.basis.len() < N_FSP {
            return Err(SynthError::Options(format!(
                "the model has {} modes, the FSP need {N_FSP}",
                model.basis.len()
            )));
        }
        let phi: Vec<Vec<f64>> = model.basis[..N_FSP]
            .iter()
            .map(|m| m.iter().flatten().map(|&c| c as f64).collect())
            .collect();
        let mut g = Matrix4::<f64>::zeros();
        for i in 0..N_FSP {
            for j in 0..N_FSP {
                g[(i, j)] = phi[i].iter().zip(&phi[j]).map(|(a, b)| a * b).sum();
            }
        }
        let gi = g
            .try_inverse()
            .ok_or_else(|| SynthError::Options("the model's Φ₄ is rank deficient".into()))?;
        let rows = (0..N_FSP)
            .map(|i| {
                (0..phi[0].len())
                    .map(|c| (0..N_FSP).map(|j| gi[(i, j)] * phi[j][c]).sum())
                    .collect()
            })
            .collect();
        let mut rest = [0.0; N_FSP];
        for (k, r) in rest.iter_mut().enumerate() {
            *r = model.rest.get(k).copied().unwrap_or(0.0) as f64;
        }
        Ok(FspProjector {
            rows,
            source_index: model.source_index.clone(),
            rest,
        })
    }

    /// pinv(Φ₄) applied to a head displacement field (head vertices = ICT vertices).
    pub fn code(&self, delta: &[[f32; 3]]) -> [f64; N_FSP] {
        let mut out = [0.0; N_FSP];
        for (m, &hv) in self.source_index.iter().enumerate() {
            let d = delta[hv as usize];
            for (k, o) in out.iter_mut().enumerate() {
                let r = &self.rows[k][3 * m..3 * m + 3];
                *o += r[0] * d[0] as f64 + r[1] * d[1] as f64 + r[2] * d[2] as f64;
            }
        }
        out
    }

    /// The truth FSP of a head shape `x` given the head's rest shape.
    pub fn fsp(&self, x: &[[f32; 3]], rest_shape: &[[f32; 3]]) -> [f64; N_FSP] {
        let d: Vec<[f32; 3]> = x
            .iter()
            .zip(rest_shape)
            .map(|(a, b)| [a[0] - b[0], a[1] - b[1], a[2] - b[2]])
            .collect();
        let c = self.code(&d);
        std::array::from_fn(|k| self.rest[k] + c[k])
    }
}

/// Everything about a sequence except its pixels.
#[derive(Debug, Clone)]
pub struct SynthPlan {
    pub camera: Camera,
    /// The frontal pose of frame 0 (face centred, its height the requested fraction of the frame).
    pub base_pose: Pose,
    /// The (rescaled) trajectory.
    pub trajectory: Trajectory,
    /// Ground truth per frame.
    pub truth: Vec<SynthTruth>,
    /// Factor applied to the expression motion to keep the truth within ±[`FSP_LIMIT`] (≤ 1).
    pub motion_scale: f64,
}

/// The pose of a frame: the base pose with the rotation and translation offsets.
fn frame_pose(base: &Pose, offset: &([f64; 3], [f64; 3])) -> Pose {
    Pose {
        rotation: offset.0,
        translation: std::array::from_fn(|k| base.translation[k] + offset.1[k]),
    }
}

impl SynthPlan {
    /// Plans a sequence of `opts` for `head`, the truth projected with `model`'s first 4 modes.
    pub fn new(
        head: &SynthHead,
        model: &SpeechModel,
        opts: &SynthOptions,
    ) -> Result<SynthPlan, SynthError> {
        opts.validate()?;
        let camera = Camera::default_for(opts.width, opts.height);
        let rest_shape = head.rest_shape();
        let base_pose = frontal_pose(model, &rest_shape, &camera, opts.face_fraction)?;
        let mut traj = trajectory(
            opts.seed,
            opts.frames,
            opts.fps,
            opts.motion,
            crate::motion::HeadMotion {
                scale: opts.head_motion,
                amplitude_deg: opts.rotation_amplitude_deg,
                limit_deg: opts.rotation_limit_deg,
            },
            opts.off_subspace,
            opts.lighting_change,
        );
        let proj = FspProjector::new(model)?;
        let codes: Vec<[f64; N_FSP]> = head
            .expressions
            .iter()
            .map(|e| proj.code(&e.delta))
            .collect();
        let rest_w = rest_weights();
        let delta_a = |w: &[f32; EXPRESSIONS.len()]| -> [f64; N_FSP] {
            let mut a = [0.0; N_FSP];
            for (e, c) in codes.iter().enumerate() {
                let dw = (w[e] - rest_w[e]) as f64;
                for k in 0..N_FSP {
                    a[k] += dw * c[k];
                }
            }
            a
        };
        // Largest s ≤ 1 with |a_rest + s Δa| ≤ FSP_LIMIT on every frame and mode.
        let mut s: f64 = 1.0;
        for w in &traj.weights {
            let da = delta_a(w);
            for k in 0..N_FSP {
                let r = proj.rest[k];
                if da[k] > 1e-12 {
                    s = s.min((FSP_LIMIT - r) / da[k]);
                } else if da[k] < -1e-12 {
                    s = s.min((-FSP_LIMIT - r) / da[k]);
                }
            }
        }
        let s = s.max(0.0);
        if s < 1.0 {
            for w in &mut traj.weights {
                for e in 0..EXPRESSIONS.len() {
                    w[e] = rest_w[e] + (s as f32) * (w[e] - rest_w[e]);
                }
            }
        }
        let truth = traj
            .weights
            .iter()
            .zip(&traj.pose_offsets)
            .enumerate()
            .map(|(k, (w, off))| {
                let da = delta_a(w);
                SynthTruth {
                    frame: k,
                    time_s: k as f64 / opts.fps,
                    fsp: std::array::from_fn(|i| proj.rest[i] + da[i]),
                    pose: frame_pose(&base_pose, off),
                }
            })
            .collect();
        Ok(SynthPlan {
            camera,
            base_pose,
            trajectory: traj,
            truth,
            motion_scale: s,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.truth.len()
    }

    /// True for a plan of no frames.
    pub fn is_empty(&self) -> bool {
        self.truth.is_empty()
    }

    /// Landmarks (scheme mediapipe468) of frame `k`: the model's MediaPipe table evaluated on the
    /// head's frame shape (model triangles → ICT vertices through `source_index`), projected.
    pub fn landmarks(
        &self,
        head: &SynthHead,
        model: &SpeechModel,
        k: usize,
    ) -> Result<Landmarks, SynthError> {
        let shape = head.shape(&self.trajectory.weights[k]);
        let table = model
            .landmark_map("mediapipe468")
            .ok_or_else(|| SynthError::Options("the model has no MediaPipe table".into()))?;
        let pose = &self.truth[k].pose;
        let mut points = Vec::with_capacity(468);
        for (i, sp) in table.iter().take(468).enumerate() {
            let x = sp
                .and_then(|sp| surface_point_on_head(model, &shape, &sp))
                .ok_or_else(|| {
                    SynthError::Options(format!("MediaPipe landmark {i} has no model point"))
                })?;
            let p = pose.project(&self.camera, x.map(|c| c as f64));
            points.push(p);
        }
        let lm = Landmarks::image(
            Scheme::MediaPipe468,
            [self.camera.width, self.camera.height],
            points,
        );
        lm.validate()?;
        Ok(lm)
    }
}

/// MediaPipe's forehead-top (10) and chin (152) landmarks span the face height.
const FOREHEAD: usize = 10;
const CHIN: usize = 152;

fn frontal_pose(
    model: &SpeechModel,
    rest: &[[f32; 3]],
    camera: &Camera,
    face_fraction: f64,
) -> Result<Pose, SynthError> {
    let table = model
        .landmark_map("mediapipe468")
        .ok_or_else(|| SynthError::Options("the model has no MediaPipe table".into()))?;
    let at = |i: usize| {
        table
            .get(i)
            .copied()
            .flatten()
            .and_then(|sp| surface_point_on_head(model, rest, &sp))
            .map(|p| Vector4::new(p[0] as f64, p[1] as f64, p[2] as f64, 0.0))
            .ok_or_else(|| SynthError::Head(format!("no point for MediaPipe landmark {i}")))
    };
    let (top, chin) = (at(FOREHEAD)?, at(CHIN)?);
    let height_mm = (chin - top).norm();
    let c = (top + chin) * 0.5;
    let depth = camera.fy * height_mm / (face_fraction * camera.height as f64);
    Ok(Pose {
        rotation: [0.0; 3],
        translation: [-c[0], -c[1], depth - c[2]],
    })
}
