//! The photometric problem of the tracker (paper §4, eqs. 6–14).
//!
//! Parameters `p = [rx, ry, rz, tx, ty, tz, a0, a1, a2, a3]` (radians, mm, σ units; `R = Rz Ry Rx`).
//! The shape is `X(a) = μ_new + Φ₄ a` (the subject's adapted mean and the first four modes), each
//! vertex is projected by the pinhole camera of the current pyramid level to `[x_px, y_px, z_cam]`,
//! the textured mesh is rendered and compared with the frame:
//!
//! `E(p) = (1/N) Σ_x ρ(|Î(x; p) − I(x)|², σ)`, `ρ(e, σ) = e / (σ + e)` (Geman–McClure, eqs. 8–9),
//!
//! over the N covered pixels. With the renderer's sums `g = Σ w Jᵀr`, `H = Σ w JᵀJ` (w the IRLS
//! weight, `J = ∂r/∂p`) the gradient is `∇E = (2/σ)/N · g` and the Gauss–Newton Hessian
//! `(2/σ)/N · H` (eqs. 13–14; the change of N with p is ignored).
//!
//! `J` comes either from the per-vertex projection Jacobians and the rendered image's gradient
//! ([`JacobianMode::Analytic`], one render) or, as in the paper, from 11 renders at `p` and
//! `p + h_j e_j` ([`JacobianMode::FiniteDifference`], steps [`FD_STEPS`]).
//!
//! A single texture serves skin, mouth interior and teeth: [`TexturedFace::new`] pads the
//! adaptation image below with two uniform patches ([`MOUTH_INTERIOR_RGB`], [`TEETH_RGB`]) and
//! points the uvs of the mouth-interior and teeth vertices at them.

use fsp_core::adapt::Subject;
use fsp_core::camera::{projection_jacobians, Camera, Pose, N_PARAMS};
use fsp_core::lipgap::LipGeometry;
use fsp_core::SpeechModel;
use fsp_render::cpu::{self, CpuRenderOptions, Shading};
use fsp_render::{
    GpuContext, GpuRenderer, Normal as RNormal, RenderError, RenderOutput, RobustParams,
    TextureLayer, VertexJacobian,
};
use image::RgbaImage;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::lm::{Normal, Problem};

pub use crate::multitex::{Reference, ReferenceInfo};
pub use crate::texture::{pad_texture, MOUTH_INTERIOR_RGB, TEETH_RGB};
pub use crate::N_FSP;
/// Finite-difference steps (the paper perturbs "by a small δ" and gives no value): 6e-5 rad,
/// 0.015 mm, 0.0015 σ, a few thousandths of a pixel at GRID's size. Steps 33× larger (0.002
/// rad, 0.5 mm, 0.05 σ, ~0.1–0.3 px), used before, gave much worse synthetic tracking in this
/// mode (`synth_eval jac=fd`, 60 frames: rotation RMSE 2–4° on 3 ICT identities at 360×288
/// against 0.2–0.7° now, and 32 of 60 frames lost at 640×480 against none). Over a larger
/// step more pixels change triangle between the renders (the lips over the teeth and the mouth
/// interior), and there the difference is a colour jump / h, not the shading's derivative. The
/// renders are f32 colour (CPU and GPU), so these steps still change the image far above
/// rounding (on the GPU too: `synth_eval jac=fd backend=gpu`, 20 frames, gave the CPU's
/// errors within 0.02 σ).
pub const FD_STEPS: [f32; N_PARAMS] = [
    6e-5, 6e-5, 6e-5, 0.015, 0.015, 0.015, 0.0015, 0.0015, 0.0015, 0.0015,
];
/// Typical changes of the parameters between frames, used as LM scales: 0.01 rad, 1 mm, 0.1 σ.
pub const PARAM_SCALES: [f64; N_PARAMS] = [0.01, 0.01, 0.01, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1];
/// Points closer to the camera than this (mm) make a parameter vector infeasible.
pub const MIN_DEPTH_MM: f64 = 1.0;

/// How `J = ∂r/∂p` is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JacobianMode {
    /// Image gradient × per-vertex projection Jacobians; one render per evaluation.
    #[default]
    Analytic,
    /// The paper's: forward differences of 11 renders with steps [`FD_STEPS`].
    FiniteDifference,
}

/// The pose part of a parameter vector.
pub fn pose_of(p: &[f64]) -> Pose {
    Pose {
        rotation: [p[0], p[1], p[2]],
        translation: [p[3], p[4], p[5]],
    }
}

/// The parameter vector of a pose and FSPs.
pub fn params_of(pose: &Pose, fsp: &[f64; N_FSP]) -> [f64; N_PARAMS] {
    let mut p = [0.0; N_PARAMS];
    p[..3].copy_from_slice(&pose.rotation);
    p[3..6].copy_from_slice(&pose.translation);
    p[6..].copy_from_slice(fsp);
    p
}

/// The subject's mesh with its (padded) texture: everything the renderer needs.
#[derive(Debug, Clone)]
pub struct TexturedFace {
    /// μ_new (mm, model frame).
    pub mean: Vec<[f32; 3]>,
    /// Φ_k, k < 4 (mm per σ).
    pub modes: [Vec<[f32; 3]>; N_FSP],
    pub triangles: Vec<[u32; 3]>,
    /// The adaptation image with the mouth-interior and teeth patches below it.
    pub texture: RgbaImage,
    /// Per-vertex uvs into `texture`.
    pub uvs: Vec<[f32; 2]>,
    /// Multi-texture references; when there are any, the tracker blends them instead of
    /// `texture` ([`TexturedFace::layers`], [`TexturedFace::blend_weights`]).
    pub references: Vec<Reference>,
    /// `Φ₄ᵀΦ₄` ([`crate::multitex::shape_gram`]).
    pub gram: [[f64; N_FSP]; N_FSP],
}

impl TexturedFace {
    /// The subject's mesh textured with `image` (the frame it was adapted on, `subject.uv`).
    pub fn new(model: &SpeechModel, subject: &Subject, image: &RgbaImage) -> TexturedFace {
        let (texture, uvs) = pad_texture(image, &subject.uv, &model.kinds);
        let modes: [Vec<[f32; 3]>; N_FSP] = std::array::from_fn(|k| model.basis[k].clone());
        TexturedFace {
            mean: subject.mean.clone(),
            gram: crate::multitex::shape_gram(&modes),
            modes,
            triangles: model.triangles.clone(),
            texture,
            uvs,
            references: Vec::new(),
        }
    }

    /// The texture layers the tracker renders: the references, or the one texture.
    pub fn layers(&self) -> Vec<TextureLayer<'_>> {
        if self.references.is_empty() {
            return vec![self.layer()];
        }
        self.references
            .iter()
            .map(|r| TextureLayer {
                image: &r.texture,
                uvs: &r.uvs,
            })
            .collect()
    }

    /// The layers' weights at FSP `a` (eqs. 15–16; `[1]` with one texture).
    pub fn blend_weights(&self, a: &[f64]) -> Vec<f32> {
        if self.references.is_empty() {
            return vec![1.0];
        }
        crate::multitex::blend_weights(
            &self.gram,
            a,
            self.references.iter().map(|r| (r.fsp, r.lambda)),
        )
    }

    /// `X(a) = μ_new + Φ₄ a`.
    pub fn shape(&self, a: &[f64]) -> Vec<[f32; 3]> {
        // One pass over the vertices, adding the modes in order (the same sums as adding each
        // mode over all vertices in turn); in chunks of [`VERTEX_CHUNK`].
        (0..self.mean.len())
            .into_par_iter()
            .with_min_len(VERTEX_CHUNK)
            .map(|v| {
                let mut x = self.mean[v];
                for (&ak, m) in a.iter().zip(&self.modes) {
                    let ak = ak as f32;
                    for c in 0..3 {
                        x[c] += ak * m[v][c];
                    }
                }
                x
            })
            .collect()
    }

    /// Screen positions `[x_px, y_px, z_cam]` of every vertex at `p`, or `None` when a parameter
    /// is not finite or a vertex is closer than [`MIN_DEPTH_MM`].
    pub fn screen_positions(&self, camera: &Camera, p: &[f64]) -> Option<Vec<[f32; 3]>> {
        if p.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let pose = pose_of(p);
        let shape = self.shape(&p[6..]);
        screen(camera, &pose, &shape)
    }

    /// The texture layer the renderers take.
    pub fn layer(&self) -> TextureLayer<'_> {
        TextureLayer {
            image: &self.texture,
            uvs: &self.uvs,
        }
    }
}

/// Vertices per parallel task of an evaluation's per-vertex work (shape, projection,
/// Jacobians). Called from outside rayon's pool, those loops cost more to hand to the workers
/// than they saved and ran on one thread; within [`crate::tracker::Tracker::step`], which runs
/// on a worker, a fork is cheap: in chunks of 2048 the synthetic sequence at 360×288 took
/// 11.7–12.8 ms a frame against 12.5–13.2 ms for the loops on one thread (six alternating runs,
/// 2 cores).
pub const VERTEX_CHUNK: usize = 2048;

fn screen(camera: &Camera, pose: &Pose, shape: &[[f32; 3]]) -> Option<Vec<[f32; 3]>> {
    let r = pose.rotation_matrix();
    let t = pose.translation;
    shape
        .par_iter()
        .with_min_len(VERTEX_CHUNK)
        .map(|x| {
            let x = x.map(f64::from);
            let y: [f64; 3] =
                std::array::from_fn(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + t[i]);
            if y[2].is_nan() || y[2] <= MIN_DEPTH_MM {
                return None;
            }
            let uv = camera.project_camera_point(y);
            Some([uv[0] as f32, uv[1] as f32, y[2] as f32])
        })
        .collect()
}

/// Whether the tracker's renders (both backends) skip back-facing triangles. The tracking
/// mesh's visible surface faces the camera (every covered pixel of a frontal view is a front
/// face), and about a third of its triangles face away, hidden behind it; skipping them took
/// about 16 % off the single-thread CPU time of synthetic tracking at 360×288. Where a back
/// face would show (a fold at the silhouette of a head turned by 0.5 rad or more) the surface
/// behind it shows instead.
pub const CULL_BACK_FACES: bool = true;

/// The CPU render of `face` at `positions`, its layers blended with `weights` (back faces
/// culled: [`CULL_BACK_FACES`]).
pub fn cpu_render(
    face: &TexturedFace,
    positions: &[[f32; 3]],
    weights: &[f32],
    size: (u32, u32),
) -> Result<RenderOutput, RenderError> {
    let layers = face.layers();
    let shading = Shading::Textured {
        layers: &layers,
        weights,
    };
    cpu::render(positions, &face.triangles, &shading, &render_options(size))
}

/// The CPU renderer's options for the tracker's renders of a `size` frame (back faces culled:
/// [`CULL_BACK_FACES`]).
fn render_options(size: (u32, u32)) -> CpuRenderOptions {
    CpuRenderOptions {
        cull_back_faces: CULL_BACK_FACES,
        ..CpuRenderOptions::new(size.0, size.1)
    }
}

/// The GPU renderer of `face` on `ctx`, culling as [`render_options`] does.
fn gpu_renderer(ctx: &GpuContext, face: &TexturedFace) -> Result<GpuRenderer, RenderError> {
    let mut renderer = GpuRenderer::new(ctx, face.mean.len(), &face.triangles, &face.layers())?;
    renderer.set_cull_back_faces(CULL_BACK_FACES);
    Ok(renderer)
}

/// What the analytic Jacobian of an evaluation is made from: the per-vertex Jacobians of the
/// projected positions (2 × 10 each, [`projection_jacobians`]) at `pose` and `shape`.
#[derive(Debug)]
pub struct JacobianInputs<'a> {
    pub camera: &'a Camera,
    pub pose: &'a Pose,
    pub shape: &'a [[f32; 3]],
    pub modes: &'a [Vec<[f32; 3]>],
}

impl JacobianInputs<'_> {
    /// The per-vertex Jacobians; with `needed`, only those of the vertices marked (the others
    /// are left zero: a CPU reduction reads only the vertices of the triangles it sees).
    pub fn compute(&self, needed: Option<&[bool]>) -> Vec<VertexJacobian> {
        // In chunks of [`VERTEX_CHUNK`] vertices.
        let mut jac = vec![[[0.0f32; N_PARAMS]; 2]; self.shape.len()];
        jac.par_chunks_mut(VERTEX_CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                let r = c * VERTEX_CHUNK..c * VERTEX_CHUNK + out.len();
                let m = |k: usize| &self.modes[k][r.clone()];
                projection_jacobians(
                    self.camera,
                    self.pose,
                    &self.shape[r.clone()],
                    [m(0), m(1), m(2), m(3)],
                    needed.map(|n| &n[r.clone()]),
                    out,
                );
            });
        jac
    }
}

/// Where the renders and reductions run.
#[derive(Debug)]
pub enum Backend {
    /// The wgpu renderer (one context, the face's mesh and texture uploaded once).
    Gpu {
        ctx: Box<GpuContext>,
        renderer: Box<GpuRenderer>,
        frame_size: Option<(u32, u32)>,
    },
    /// The plain-CPU reference renderer and reducer (`fsp_render::cpu`).
    Cpu {
        frame: Option<RgbaImage>,
        /// A render made for the gain fit ([`Backend::prime`]), used once by the next
        /// analytic evaluation at the same positions and weights.
        primed: Option<Box<PrimedRender>>,
    },
}

/// A CPU render and what it was made from.
#[derive(Debug)]
pub struct PrimedRender {
    positions: Vec<[f32; 3]>,
    weights: Vec<f32>,
    size: (u32, u32),
    out: RenderOutput,
}

impl PrimedRender {
    /// The render, when it was made from exactly these inputs.
    fn take_if(
        slot: &mut Option<Box<PrimedRender>>,
        positions: &[[f32; 3]],
        weights: &[f32],
        size: (u32, u32),
    ) -> Option<RenderOutput> {
        let p = slot.take()?;
        if p.positions == positions && p.weights == weights && p.size == size {
            return Some(p.out);
        }
        cpu::recycle(p.out);
        None
    }
}

impl Backend {
    /// A GPU backend for `face` on `ctx`.
    pub fn gpu(ctx: GpuContext, face: &TexturedFace) -> Result<Backend, RenderError> {
        let renderer = gpu_renderer(&ctx, face)?;
        Ok(Backend::Gpu {
            ctx: Box::new(ctx),
            renderer: Box::new(renderer),
            frame_size: None,
        })
    }

    /// The CPU reference backend.
    pub fn cpu() -> Backend {
        Backend::Cpu {
            frame: None,
            primed: None,
        }
    }

    /// Short name for reports (`"gpu: <adapter>"` or `"cpu"`).
    pub fn describe(&self) -> String {
        match self {
            Backend::Gpu { ctx, .. } => format!("gpu: {}", ctx.describe()),
            Backend::Cpu { .. } => "cpu".into(),
        }
    }

    /// Uploads `face`'s layers again (after its references changed).
    pub fn set_face(&mut self, face: &TexturedFace) -> Result<(), RenderError> {
        if let Backend::Gpu {
            ctx,
            renderer,
            frame_size,
        } = self
        {
            **renderer = gpu_renderer(ctx, face)?;
            *frame_size = None;
        }
        Ok(())
    }

    /// The frame I the reductions compare against.
    pub fn set_frame(&mut self, frame: &RgbaImage) -> Result<(), RenderError> {
        match self {
            Backend::Gpu {
                ctx,
                renderer,
                frame_size,
            } => {
                renderer.set_frame(ctx, frame)?;
                *frame_size = Some(frame.dimensions());
            }
            Backend::Cpu { frame: f, .. } => *f = Some(frame.clone()),
        }
        Ok(())
    }

    /// Gives the CPU backend a render of the face at `positions` and `weights` into a frame of
    /// `size` (made for the gain fit, [`crate::illumination`]) for its next evaluation (the
    /// analytic render, or the base render of finite differences), used when that evaluation
    /// is at the same positions, weights and frame size: the tracker's LM starts at the
    /// parameters of the gain fit, so that evaluation renders nothing. The GPU backend drops it.
    pub fn prime(
        &mut self,
        positions: Vec<[f32; 3]>,
        weights: Vec<f32>,
        size: (u32, u32),
        out: RenderOutput,
    ) {
        match self {
            Backend::Cpu { primed, .. } => {
                *primed = Some(Box::new(PrimedRender {
                    positions,
                    weights,
                    size,
                    out,
                }))
            }
            Backend::Gpu { .. } => cpu::recycle(out),
        }
    }

    fn analytic(
        &mut self,
        face: &TexturedFace,
        positions: &[[f32; 3]],
        jacobians: &JacobianInputs,
        weights: &[f32],
        robust: &RobustParams,
    ) -> Result<RNormal, RenderError> {
        match self {
            Backend::Gpu { ctx, renderer, .. } => {
                let jacobians = jacobians.compute(None);
                renderer.reduce_analytic(ctx, positions, weights, &jacobians, robust)
            }
            Backend::Cpu { frame, primed } => {
                let frame = frame.as_ref().ok_or(RenderError::NoFrame)?;
                let size = frame.dimensions();
                let out = match PrimedRender::take_if(primed, positions, weights, size) {
                    Some(out) => out,
                    None => cpu_render(face, positions, weights, size)?,
                };
                if out.viewport.is_empty() {
                    return Ok(RNormal::default());
                }
                // Only the vertices of the triangles seen need their Jacobians.
                let mut needed = vec![false; positions.len()];
                for &t in &out.triangle {
                    if let Some(tri) = face.triangles.get(t as usize) {
                        for &v in tri {
                            needed[v as usize] = true;
                        }
                    }
                }
                let jacobians = jacobians.compute(Some(&needed));
                let n = cpu::reduce_analytic(&out, &face.triangles, &jacobians, frame, robust);
                cpu::recycle(out);
                n
            }
        }
    }

    fn fd(
        &mut self,
        face: &TexturedFace,
        sets: &[Vec<[f32; 3]>],
        weights: &[f32],
        robust: &RobustParams,
    ) -> Result<RNormal, RenderError> {
        match self {
            Backend::Gpu { ctx, renderer, .. } => {
                let refs: Vec<&[[f32; 3]]> = sets.iter().map(|s| s.as_slice()).collect();
                renderer.reduce_fd(ctx, &refs, &FD_STEPS, weights, robust)
            }
            Backend::Cpu { frame, primed } => {
                let frame = frame.as_ref().ok_or(RenderError::NoFrame)?;
                let layers = face.layers();
                let shading = Shading::Textured {
                    layers: &layers,
                    weights,
                };
                let size = frame.dimensions();
                let mut opts = render_options(size);
                let base = match PrimedRender::take_if(primed, &sets[0], weights, size) {
                    Some(out) => out,
                    None => cpu::render(&sets[0], &face.triangles, &shading, &opts)?,
                };
                if base.viewport.is_empty() {
                    return Ok(RNormal::default());
                }
                opts.viewport = Some(base.viewport);
                let mut renders = vec![base];
                for s in &sets[1..] {
                    renders.push(cpu::render(s, &face.triangles, &shading, &opts)?);
                }
                let n = cpu::reduce_fd(&renders, &FD_STEPS, frame, robust);
                renders.into_iter().for_each(cpu::recycle);
                n
            }
        }
    }
}

/// What the last evaluations saw (for the tracker's loss tests).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvaluationStats {
    /// Calls of [`Problem::evaluate`].
    pub evaluations: usize,
    /// Lowest finite cost evaluated (the LM's final point) and its covered-pixel count.
    pub best_cost: Option<f64>,
    pub best_pixels: u64,
    /// Evaluations that were infeasible (behind the camera, nothing covered, render error).
    pub infeasible: usize,
    /// The last render error, if any.
    pub last_error: Option<String>,
}

/// The lips' non-penetration penalty `κ min(0, g(a) − m)²` added to E: g the signed inner-lip
/// gap at the midline of the subject's mesh at FSP a ([`LipGeometry::midline_gap`], the CSV's
/// `lip_aperture_mm`, mm), m = [`LIP_CONTACT_MARGIN_MM`], κ the tracker's
/// [`crate::tracker::TrackerOptions::lip_contact`]. The model's modes are linear, so nothing
/// else stops them from moving the lips through each other. Evaluated at every point LM tries:
/// one gap where the lips are apart (the penalty is then zero), and where they are not, its
/// gradient by central differences of the gap (±[`LIP_CONTACT_STEP`] σ; the gap is piecewise
/// linear in a) and the Gauss–Newton Hessian `2κ ∇g ∇gᵀ`.
#[derive(Debug, Clone)]
pub struct LipContact {
    /// κ (cost per mm²).
    pub kappa: f64,
    /// The lips' triangles, indexed into `vertices`, and the midline: what
    /// [`LipGeometry::midline_gap`] reads (the other fields are left empty).
    lips: LipGeometry,
    /// The mesh vertices the lips' triangles use.
    vertices: Vec<u32>,
}

/// [`LipContact`] keeps the gap at least this (mm), so that the gap of the mesh stays ≥ 0 where
/// the penalty acts (it is soft: a small part of the margin is given up).
pub const LIP_CONTACT_MARGIN_MM: f64 = 0.05;
/// The central-difference step (σ) of [`LipContact`]'s gradient.
pub const LIP_CONTACT_STEP: f64 = 0.05;

impl LipContact {
    /// The penalty with weight `kappa` on the lips of `lips` (the model's).
    pub fn new(kappa: f64, lips: &LipGeometry) -> LipContact {
        let mut vertices: Vec<u32> = (lips.upper_triangles.iter())
            .chain(&lips.lower_triangles)
            .flatten()
            .copied()
            .collect();
        vertices.sort_unstable();
        vertices.dedup();
        let local = |t: &[u32; 3]| t.map(|v| vertices.binary_search(&v).unwrap() as u32);
        let lips = LipGeometry {
            upper_triangles: lips.upper_triangles.iter().map(local).collect(),
            lower_triangles: lips.lower_triangles.iter().map(local).collect(),
            midline_x: lips.midline_x,
            ..LipGeometry::default()
        };
        LipContact {
            kappa,
            lips,
            vertices,
        }
    }

    /// The midline gap (mm) of `face` at FSP `a` (NaN where the midline misses the lips).
    pub fn gap(&self, face: &TexturedFace, a: &[f64]) -> f64 {
        let x: Vec<[f64; 3]> = self
            .vertices
            .iter()
            .map(|&v| {
                let v = v as usize;
                let mut q = face.mean[v].map(f64::from);
                for (ak, m) in a.iter().zip(&face.modes) {
                    for c in 0..3 {
                        q[c] += ak * f64::from(m[v][c]);
                    }
                }
                q
            })
            .collect();
        self.lips.midline_gap(&x)
    }

    /// Adds the penalty, its gradient and its Gauss–Newton Hessian at FSP `a` (the parameters'
    /// last four) to `out`.
    fn add_to(&self, face: &TexturedFace, a: &[f64], out: &mut Normal) {
        let h = self.gap(face, a) - LIP_CONTACT_MARGIN_MM;
        if h.is_nan() || h >= 0.0 {
            return;
        }
        let mut dg = [0.0; N_FSP];
        for (k, d) in dg.iter_mut().enumerate() {
            let (mut lo, mut hi) = (a.to_vec(), a.to_vec());
            lo[k] -= LIP_CONTACT_STEP;
            hi[k] += LIP_CONTACT_STEP;
            *d = (self.gap(face, &hi) - self.gap(face, &lo)) / (2.0 * LIP_CONTACT_STEP);
        }
        if dg.iter().all(|d| d.is_finite()) {
            add_one_sided(self.kappa, h, &dg, out);
        }
    }
}

/// Adds `κ h²`, `2κ h ∇h` and `2κ ∇h ∇hᵀ` (on the FSP) to `out`, for h < 0.
fn add_one_sided(kappa: f64, h: f64, dh: &[f64; N_FSP], out: &mut Normal) {
    out.cost += kappa * h * h;
    for i in 0..N_FSP {
        out.g[6 + i] += 2.0 * kappa * h * dh[i];
        for j in 0..N_FSP {
            out.h[(6 + i, 6 + j)] += 2.0 * kappa * dh[i] * dh[j];
        }
    }
}

/// `E(p)` of eq. 9 and its normal equations for [`crate::lm::minimize`], at one pyramid level.
#[derive(Debug)]
pub struct PhotometricProblem<'a> {
    face: &'a TexturedFace,
    camera: Camera,
    backend: &'a mut Backend,
    mode: JacobianMode,
    robust: RobustParams,
    /// Weight β of the FSP prior β Σ (a_k − c_k)² added to E (0 = none), and its centre c.
    prior: f64,
    prior_centre: [f64; N_FSP],
    /// The lips' non-penetration penalty, if any ([`LipContact`]).
    contact: Option<&'a LipContact>,
    /// Statistics since construction (or [`PhotometricProblem::reset_stats`]).
    pub stats: EvaluationStats,
}

impl<'a> PhotometricProblem<'a> {
    /// The problem for the frame last given to `backend.set_frame`, seen by `camera` (the
    /// camera of that frame's resolution).
    pub fn new(
        face: &'a TexturedFace,
        camera: Camera,
        backend: &'a mut Backend,
        mode: JacobianMode,
        robust: RobustParams,
    ) -> PhotometricProblem<'a> {
        PhotometricProblem {
            face,
            camera,
            backend,
            mode,
            robust,
            prior: 0.0,
            prior_centre: [0.0; N_FSP],
            contact: None,
            stats: EvaluationStats::default(),
        }
    }

    /// Adds the Gaussian prior `β Σ_k (a_k − c_k)²` (σ units) to E: it keeps weakly observed FSP
    /// (lip raising, σ ≈ 1 mm) from drifting to their bounds. The tracker centres it on the
    /// model's rest FSP `a_rest`.
    pub fn with_prior(mut self, beta: f64, centre: [f64; N_FSP]) -> Self {
        self.prior = beta;
        self.prior_centre = centre;
        self
    }

    /// Adds the lips' non-penetration penalty ([`LipContact`]) to E.
    pub fn with_lip_contact(mut self, contact: Option<&'a LipContact>) -> Self {
        self.contact = contact;
        self
    }

    pub fn reset_stats(&mut self) {
        self.stats = EvaluationStats::default();
    }

    /// The renderer's raw sums (Σρ, Σ w Jᵀr, Σ w JᵀJ, N) at `p`; `None` when infeasible.
    pub fn reduce(&mut self, p: &[f64]) -> Result<Option<RNormal>, RenderError> {
        if p.iter().any(|v| !v.is_finite()) {
            return Ok(None);
        }
        let pose = pose_of(p);
        let shape = self.face.shape(&p[6..]);
        let Some(base) = screen(&self.camera, &pose, &shape) else {
            return Ok(None);
        };
        // The blending weights at this evaluation's FSP, held constant within it.
        let weights = self.face.blend_weights(&p[6..]);
        let n = match self.mode {
            JacobianMode::Analytic => {
                let jac = JacobianInputs {
                    camera: &self.camera,
                    pose: &pose,
                    shape: &shape,
                    modes: &self.face.modes,
                };
                self.backend
                    .analytic(self.face, &base, &jac, &weights, &self.robust)?
            }
            JacobianMode::FiniteDifference => {
                let mut sets = Vec::with_capacity(N_PARAMS + 1);
                sets.push(base);
                for (j, h) in FD_STEPS.iter().enumerate() {
                    let mut q = p.to_vec();
                    q[j] += f64::from(*h);
                    match self.face.screen_positions(&self.camera, &q) {
                        Some(s) => sets.push(s),
                        None => return Ok(None),
                    }
                }
                self.backend.fd(self.face, &sets, &weights, &self.robust)?
            }
        };
        Ok((n.count > 0).then_some(n))
    }
}

impl Problem for PhotometricProblem<'_> {
    fn n_params(&self) -> usize {
        N_PARAMS
    }

    fn evaluate(&mut self, p: &DVector<f64>) -> Normal {
        self.stats.evaluations += 1;
        let n = match self.reduce(p.as_slice()) {
            Ok(Some(n)) => n,
            Ok(None) => {
                self.stats.infeasible += 1;
                return Normal::infeasible(N_PARAMS);
            }
            Err(e) => {
                self.stats.infeasible += 1;
                self.stats.last_error = Some(e.to_string());
                return Normal::infeasible(N_PARAMS);
            }
        };
        let count = n.count as f64;
        let k = 2.0 / f64::from(self.robust.sigma) / count;
        let cost = n.e_sum / count;
        let h = n.h_full();
        let mut out = Normal {
            cost,
            g: DVector::from_iterator(N_PARAMS, n.g.iter().map(|v| k * v)),
            h: DMatrix::from_fn(N_PARAMS, N_PARAMS, |i, j| k * h[i][j]),
        };
        if self.prior > 0.0 {
            for i in 6..N_PARAMS {
                let a = p[i] - self.prior_centre[i - 6];
                out.cost += self.prior * a * a;
                out.g[i] += 2.0 * self.prior * a;
                out.h[(i, i)] += 2.0 * self.prior;
            }
        }
        if let Some(c) = self.contact {
            c.add_to(self.face, &p.as_slice()[6..], &mut out);
        }
        let cost = out.cost;
        if cost.is_finite() && self.stats.best_cost.is_none_or(|b| cost < b) {
            self.stats.best_cost = Some(cost);
            self.stats.best_pixels = n.count;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// The penalty κ h² of a linear h = h₀ + dh·a where h < 0, added by [`add_one_sided`].
    fn added(h0: f64, dh: [f64; N_FSP], a: [f64; N_FSP]) -> Normal {
        let mut out = Normal {
            cost: 0.0,
            g: DVector::zeros(N_PARAMS),
            h: DMatrix::zeros(N_PARAMS, N_PARAMS),
        };
        let h = h0 + dh.iter().zip(&a).map(|(d, x)| d * x).sum::<f64>();
        if h < 0.0 {
            add_one_sided(0.1, h, &dh, &mut out);
        }
        out
    }

    /// The one-sided penalty's gradient is its cost's derivative (central differences) and its
    /// Hessian `2κ dh dhᵀ` (exact: the cost is quadratic there), on the FSP only.
    #[test]
    fn lip_contact_penalty_has_its_costs_gradient() {
        let (h0, dh) = (-0.4, [1.3, -0.2, -0.9, 0.5]);
        let a = [-0.5, 0.3, 0.4, -0.2];
        let n = added(h0, dh, a);
        assert!(n.cost > 0.0);
        for k in 0..N_FSP {
            let e = 1e-5;
            let (mut lo, mut hi) = (a, a);
            lo[k] -= e;
            hi[k] += e;
            let fd = (added(h0, dh, hi).cost - added(h0, dh, lo).cost) / (2.0 * e);
            assert!(
                (n.g[6 + k] - fd).abs() < 1e-7,
                "dE/da_{k}: {} vs {fd}",
                n.g[6 + k]
            );
            for j in 0..N_FSP {
                let want = 2.0 * 0.1 * dh[k] * dh[j];
                assert!((n.h[(6 + k, 6 + j)] - want).abs() < 1e-12);
            }
        }
        assert!(
            (0..6).all(|i| n.g[i] == 0.0 && n.h[(i, i)] == 0.0),
            "the pose is untouched"
        );
    }

    /// On three shapes of the built-in model, the compact lip mesh gives the gap that the model's
    /// measures give on the whole mesh, and the penalty is on exactly where that gap is below
    /// the margin.
    #[test]
    fn lip_contact_gap_is_the_csv_aperture() {
        let model = SpeechModel::builtin();
        let face = TexturedFace {
            mean: model.mean.clone(),
            modes: std::array::from_fn(|k| model.basis[k].clone()),
            triangles: model.triangles.clone(),
            texture: RgbaImage::new(1, 1),
            uvs: vec![[0.0; 2]; model.mean.len()],
            references: Vec::new(),
            gram: [[0.0; N_FSP]; N_FSP],
        };
        let c = LipContact::new(0.1, &model.lips);
        // Near a_rest (1.1 mm apart), open (13.7 mm), and the lips 6.9 mm through each other.
        let shapes = [
            [-1.5, 0.0, 0.0, -1.7],
            [1.0, 0.5, -0.5, 0.0],
            [-2.5, 0.0, 1.5, 0.5],
        ];
        assert!(
            c.gap(&face, &shapes[2]) < 0.0,
            "the case must have the lips through"
        );
        for a in shapes {
            let want = model.measures(&model.mean, &a).lip_aperture_mm;
            let got = c.gap(&face, &a);
            assert!((got - want).abs() < 1e-9, "{a:?}: {got} vs {want}");
            let mut out = Normal {
                cost: 0.0,
                g: DVector::zeros(N_PARAMS),
                h: DMatrix::zeros(N_PARAMS, N_PARAMS),
            };
            c.add_to(&face, &a, &mut out);
            eprintln!("{a:?}: gap {got:.3} mm, penalty {:.5}", out.cost);
            assert_eq!(
                out.cost > 0.0,
                got < LIP_CONTACT_MARGIN_MM,
                "{a:?}: gap {got}"
            );
        }
    }
}
