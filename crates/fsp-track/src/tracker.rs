//! The per-frame tracking loop (paper §4): coarse-to-fine LM on the photometric problem, starting
//! from the previous frame's solution, its head pose moved on by the last frame-to-frame change
//! ([`TrackerOptions::pose_prediction`]), with loss detection and restart from the last good one.
//!
//! Pyramid: level 0 is the coarsest; level `l` of `L` is the frame box-filtered by
//! `k = 2^(L−1−l)` (k × k blocks, the remainder cropped), seen by the camera with `fx, fy, cx, cy`
//! divided by k (pixel centres at `i + 0.5` map exactly). The default `L = 2` is half and full
//! resolution.
//!
//! A frame is marked lost ([`FrameResult::lost`]) when, at full resolution:
//! * the cost is not finite or the final point is infeasible;
//! * the model covers fewer than `min_pixel_fraction` (30 %) of the pixels it covered on the
//!   first tracked frame;
//! * an FSP is pinned at its ±3σ bound;
//! * more than `max_outside_fraction` (20 %) of the projected vertices lie outside the image;
//! * the cost (mean Geman–McClure ρ ∈ [0, 1)) exceeds `max_cost` (default 0.6: most covered
//!   pixels are then outliers, residuals beyond √σ).
//!
//! The next frame then starts from the last good solution ([`Tracker::reinit`] sets it from a
//! landmark fit).
//!
//! A frame whose mouth the model does not match (hidden by a hand, a microphone or the frame's
//! edge, or in a broad smile) is not lost but flagged [`FrameResult::low_confidence`]
//! ([`crate::occlusion`]): its values are kept, and the next frame starts from its head pose
//! and the FSP of the last frame that was not flagged.

use fsp_core::adapt::{adapt, AdaptError, Subject};
use fsp_core::camera::{Camera, Pose, N_PARAMS};
use fsp_core::SpeechModel;
use fsp_render::{GpuContext, RenderError, RobustParams};
use image::RgbImage;
use nalgebra::DVector;

use crate::expressions::ExpressionFit;
use crate::illumination::{fit_gain, Normals};
use crate::lm::{minimize, Bounds, LmConfig, LmError};
use crate::occlusion::{mouth_outlier_share, MouthRegion};
use crate::photometric::{
    cpu_render, params_of, pose_of, Backend, LandmarkTargets, LandmarkTerm, LipContact,
    PhotometricProblem, Reference, ReferenceInfo, TexturedFace, N_FSP, PARAM_SCALES,
};
use fsp_core::landmarks::{MEDIAPIPE_LIPS, MEDIAPIPE_OUTER_EYE_CORNERS};
use fsp_io::FrameRecord;

pub use crate::frames::{auto_downscale, downsample, scaled_camera};
pub use crate::options::{
    ExpressionTracking, OptionError, TrackerOptions, COST_TOLERANCE, DEFAULT_LANDMARK_WEIGHT,
    DEFAULT_LIP_CONTACT, DEFAULT_POSE_PREDICTION, DEFAULT_PRIOR_REST_FRAMES, STEP_TOLERANCE,
};

/// Number of the model's expressions that are not speech ([`fsp_core::model::EXPRESSION_NAMES`]).
pub use fsp_core::model::N_EXPRESSIONS;

/// FSP bound (σ units).
pub const FSP_BOUND: f64 = 3.0;

/// Which backend a tracker renders with.
#[derive(Debug)]
pub enum BackendChoice {
    Gpu(Box<GpuContext>),
    Cpu,
}

/// Errors of the tracker (losing the face is not one: see [`FrameResult::lost`]).
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    #[error("render: {0}")]
    Render(#[from] RenderError),
    #[error("solver: {0}")]
    Lm(#[from] LmError),
    #[error("frame is {got:?}, the camera expects {expected:?}")]
    FrameSize {
        got: (u32, u32),
        expected: (u32, u32),
    },
    #[error("invalid option {0}")]
    Option(&'static str),
    #[error("invalid option: {0}")]
    OptionRange(#[from] OptionError),
}

/// Outcome of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameResult {
    pub fsp: [f64; N_FSP],
    pub pose: Pose,
    /// E at full resolution (eq. 9): the photometric error alone (the FSP prior, the
    /// lip-contact penalty and the landmark term left out).
    pub cost: f64,
    /// LM iterations over all levels.
    pub iterations: usize,
    /// Covered pixels at full resolution.
    pub pixels: u64,
    /// The LM met a convergence test at the last level.
    pub converged: bool,
    pub lost: bool,
    /// Share of the mouth region that is outside the image or whose pixels are outliers of the
    /// robust error, at the start of the last pyramid level ([`crate::occlusion`]); NaN when it
    /// covers no pixel.
    pub mouth_outliers: f64,
    /// `mouth_outliers` above [`TrackerOptions::max_mouth_outliers`]: the mouth is hidden or in
    /// a shape the model cannot make. The values are kept but are of low confidence.
    pub low_confidence: bool,
    /// The expressions that are not speech, in [`fsp_core::model::EXPRESSION_NAMES`]'s order
    /// (weights, [`crate::expressions`]); NaN when they are not tracked
    /// ([`TrackerOptions::expressions`] off, a model without them).
    pub expressions: [f64; N_EXPRESSIONS],
}

impl FrameResult {
    /// The CSV row: rotations in degrees, measures from `model.measures(mean, fsp)`; a lost
    /// frame is [`FrameRecord::lost`].
    pub fn to_record(
        &self,
        model: &SpeechModel,
        mean: &[[f32; 3]],
        frame: usize,
        time_s: f64,
    ) -> FrameRecord {
        if self.lost {
            return FrameRecord::lost(frame, time_s);
        }
        let m = model.measures(mean, &self.fsp);
        let [rx, ry, rz] = self.pose.rotation.map(f64::to_degrees);
        let [tx, ty, tz] = self.pose.translation;
        FrameRecord {
            frame,
            time_s,
            jaw_opening: self.fsp[0],
            lip_rounding: self.fsp[1],
            lip_closure: self.fsp[2],
            lip_raising: self.fsp[3],
            rot_x_deg: rx,
            rot_y_deg: ry,
            rot_z_deg: rz,
            tx,
            ty,
            tz,
            cost: self.cost,
            iterations: self.iterations as u32,
            pixels: self.pixels,
            converged: self.converged,
            lip_aperture_mm: m.lip_aperture_mm,
            lip_width_mm: m.lip_width_mm,
            lip_protrusion_mm: m.lip_protrusion_mm,
            jaw_drop_mm: m.jaw_drop_mm,
            mouth_outliers: self.mouth_outliers,
            low_confidence: self.low_confidence,
            smile: self.expressions[0],
            frown: self.expressions[1],
            cheek_raise: self.expressions[2],
            eye_closure: self.expressions[3],
            brow_raise: self.expressions[4],
            brow_lower: self.expressions[5],
            mouth_left: self.expressions[6],
            smile_left: self.expressions[7],
        }
    }
}

/// Adapts `model` to landmarks synthesised by projecting its mediapipe points (rest shape) at
/// `pose`: a subject for synthetic tests and benchmarks.
pub fn synthetic_subject(
    model: &SpeechModel,
    camera: &Camera,
    pose: &Pose,
) -> Result<Subject, AdaptError> {
    let map = model
        .landmark_map("mediapipe468")
        .ok_or_else(|| AdaptError::UnknownScheme("mediapipe468".into()))?;
    let rest = model.rest_shape();
    let pts: Vec<[f64; 2]> = map[..468]
        .iter()
        .map(|sp| match sp {
            Some(sp) => pose.project(camera, model.surface_point(&rest, sp).map(f64::from)),
            None => [f64::NAN; 2],
        })
        .collect();
    // Unmapped points are ignored by adapt only if mapped ones are finite; replace NaN by 0.
    let pts: Vec<[f64; 2]> = pts
        .into_iter()
        .map(|q| if q[0].is_finite() { q } else { [0.0, 0.0] })
        .collect();
    adapt(model, "mediapipe468", &pts, camera)
}

/// Camera-frame vertex normals of `face` at parameters `p`.
fn camera_normals(face: &TexturedFace, p: &[f64]) -> Vec<[f32; 3]> {
    let x = face.shape(&p[6..]);
    let pose = pose_of(p);
    let r = pose.rotation_matrix();
    let t = pose.translation;
    // On one thread: splitting this and `vertex_normals` across the cores (as the photometric
    // problem's per-vertex work is) changed the frame time by less than the machine's noise
    // (11.3–12.6 against 11.6–13.7 ms, six alternating runs), so it is not done.
    let cam: Vec<[f32; 3]> = x
        .iter()
        .map(|v| {
            let v = v.map(f64::from);
            std::array::from_fn(|i| {
                (r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] + t[i]) as f32
            })
        })
        .collect();
    fsp_render::images::vertex_normals(&cam, &face.triangles)
}

/// Σ_k w_k n_k per vertex.
fn blend_normals(normals: &[Vec<[f32; 3]>], weights: &[f32]) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; normals.first().map_or(0, Vec::len)];
    for (n, &w) in normals.iter().zip(weights) {
        for (o, v) in out.iter_mut().zip(n) {
            for c in 0..3 {
                o[c] += w * v[c];
            }
        }
    }
    out
}

/// What [`Tracker::step`] carries from frame to frame (the next start, the last good solution,
/// the pose's velocity, the prior's running centre): [`Tracker::state`] and
/// [`Tracker::set_state`] track a frame again as if the first try had not been made.
#[derive(Debug, Clone)]
pub struct TrackState {
    /// Start of the next frame.
    current: [f64; N_PARAMS],
    /// Last good solution.
    good: [f64; N_PARAMS],
    /// The pose (rotation, translation) of `good` minus that of the frame before, when both
    /// frames were tracked.
    velocity: Option<[f64; 6]>,
    /// Whether the last frame was tracked (not lost, not restarted since).
    tracked_last: bool,
    first_pixels: Option<u64>,
    /// Sum and number of the FSP of the frames tracked so far (the prior's centre).
    fsp_sum: [f64; N_FSP],
    fsp_n: f64,
}

impl TrackState {
    /// Before the first frame: at `start`, nothing tracked yet.
    fn at(start: [f64; N_PARAMS]) -> TrackState {
        TrackState {
            current: start,
            good: start,
            velocity: None,
            tracked_last: false,
            first_pixels: None,
            fsp_sum: [0.0; N_FSP],
            fsp_n: 0.0,
        }
    }
}

/// The photometric tracker of one subject.
#[derive(Debug)]
pub struct Tracker {
    face: TexturedFace,
    camera: Camera,
    backend: Backend,
    options: TrackerOptions,
    config: Vec<LmConfig>,
    /// What carries from frame to frame.
    state: TrackState,
    /// The model's rest FSP (centre of the prior).
    rest: [f64; N_FSP],
    /// Where tracking starts (the subject's pose, `a_rest`).
    start: [f64; N_PARAMS],
    /// Camera-frame vertex normals at `start`, where the texture was taken.
    normals0: Vec<[f32; 3]>,
    /// The same for each reference texture, at its own alignment (multi-texture tracking).
    reference_normals: Vec<Vec<[f32; 3]>>,
    /// The lips' non-penetration penalty ([`TrackerOptions::lip_contact`]), when on.
    lip_contact: Option<LipContact>,
    /// The triangles whose pixels [`crate::occlusion::mouth_outlier_share`] counts.
    mouth: MouthRegion,
    /// The landmark term on MediaPipe's 40 lip points ([`TrackerOptions::landmark_weight`]),
    /// when on, and the next frame's targets ([`Tracker::set_landmarks`]; full resolution).
    landmark_term: Option<LandmarkTerm>,
    landmark_targets: Option<LandmarkTargets>,
    /// The expressions that are not speech ([`TrackerOptions::expressions`]), when tracked:
    /// their fit, the subject's mesh without them, their current weights and the next frame's
    /// landmarks (all 468 or 478 points, full resolution).
    expressions: Option<Expressions>,
}

/// The tracker's state of the expressions that are not speech ([`crate::expressions`]).
#[derive(Debug)]
struct Expressions {
    fit: ExpressionFit,
    modes: Vec<fsp_core::model::ExpressionMode>,
    /// μ_new without expressions.
    base: Vec<[f32; 3]>,
    /// The weights the mesh is moved by and reported: the fit's less `reference`.
    weights: Vec<f64>,
    /// The last fit's own weights (where the next fit starts).
    raw: Vec<f64>,
    /// The fit's weights on the first tracked (not lost) frame with landmarks: the subject's mesh is the
    /// adaptation frame's face, so what the landmarks and the mesh disagree on there (a bias of
    /// the network on this face, an expression the adaptation frame showed) is the zero.
    reference: Option<Vec<f64>>,
    points: Option<Vec<[f64; 2]>>,
    /// [`ExpressionTracking::Auto`]: engaged by the face's own expressions.
    auto: bool,
    /// Whether the weights move the mesh ([`ExpressionTracking::Auto`] until engaged: false).
    engaged: bool,
    /// With [`ExpressionTracking::Auto`], not yet engaged: the frames in a row on which an
    /// expression has held at [`crate::expressions::AUTO_ENGAGE_WEIGHT`] or more.
    held: usize,
}

impl Expressions {
    /// Sets the weights and moves `mean` (the tracked mesh) by them.
    fn set(&mut self, weights: Vec<f64>, mean: &mut [[f32; 3]]) {
        self.weights = weights;
        crate::expressions::apply(&self.base, &self.modes, &self.weights, mean);
    }

    fn values(&self) -> [f64; N_EXPRESSIONS] {
        if !self.engaged {
            return [f64::NAN; N_EXPRESSIONS];
        }
        std::array::from_fn(|j| self.weights.get(j).copied().unwrap_or(f64::NAN))
    }
}

impl Tracker {
    /// A tracker for `subject` (adapted from `model` on `texture`) in a video seen by `camera`,
    /// starting from the subject's pose and `a_rest`.
    pub fn new(
        model: &SpeechModel,
        subject: &Subject,
        texture: &RgbImage,
        camera: Camera,
        backend: BackendChoice,
        options: TrackerOptions,
    ) -> Result<Tracker, TrackError> {
        options.validate()?;
        let tex = image::DynamicImage::ImageRgb8(texture.clone()).to_rgba8();
        let face = TexturedFace::new(model, subject, &tex);
        let backend = match backend {
            BackendChoice::Gpu(ctx) => Backend::gpu(*ctx, &face)?,
            BackendChoice::Cpu => Backend::cpu(),
        };
        let mut lo = DVector::from_element(N_PARAMS, f64::NEG_INFINITY);
        let mut hi = DVector::from_element(N_PARAMS, f64::INFINITY);
        for i in 6..N_PARAMS {
            lo[i] = -FSP_BOUND;
            hi[i] = FSP_BOUND;
        }
        let lm = LmConfig::default()
            .with_max_iterations(options.max_iterations.max(1))?
            .with_scales(DVector::from_row_slice(&PARAM_SCALES))?
            .with_gradient_tolerance(1e-7)?
            .with_step_tolerance(STEP_TOLERANCE)?
            .with_cost_tolerance(COST_TOLERANCE)?
            .with_bounds(Bounds::new(lo, hi)?);
        let mut fsp = [0.0; N_FSP];
        for (f, r) in fsp.iter_mut().zip(&model.rest) {
            *f = f64::from(*r);
        }
        let start = params_of(&subject.pose, &fsp);
        let normals0 = camera_normals(&face, &start);
        let lip_contact =
            (options.lip_contact > 0.0).then(|| LipContact::new(options.lip_contact, &model.lips));
        let landmark_term = (options.landmark_weight > 0.0)
            .then(|| {
                LandmarkTerm::new(
                    model,
                    "mediapipe468",
                    &MEDIAPIPE_LIPS,
                    options.landmark_weight,
                )
            })
            .flatten();
        let expressions = (options.expressions != ExpressionTracking::Off)
            .then(|| {
                let fit = ExpressionFit::new(model, &subject.mean)?;
                Some(Expressions {
                    auto: options.expressions == ExpressionTracking::Auto,
                    engaged: options.expressions == ExpressionTracking::On,
                    held: 0,
                    weights: vec![0.0; fit.len()],
                    raw: vec![0.0; fit.len()],
                    reference: None,
                    fit,
                    modes: model.expressions.clone(),
                    base: subject.mean.clone(),
                    points: None,
                })
            })
            .flatten();
        Ok(Tracker {
            expressions,
            landmark_term,
            landmark_targets: None,
            mouth: MouthRegion::new(model, subject),
            normals0,
            reference_normals: Vec::new(),
            lip_contact,
            face,
            camera,
            backend,
            config: vec![lm; options.levels],
            options,
            state: TrackState::at(start),
            rest: fsp,
            start,
        })
    }

    /// The textured mesh (μ_new, modes, padded texture).
    pub fn face(&self) -> &TexturedFace {
        &self.face
    }

    pub fn backend(&self) -> &Backend {
        &self.backend
    }

    pub fn options(&self) -> &TrackerOptions {
        &self.options
    }

    /// The camera of the frames [`Tracker::step`] takes.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Parameters the next frame starts from.
    pub fn params(&self) -> [f64; N_PARAMS] {
        self.state.current
    }

    /// What the next [`Tracker::step`] starts from ([`TrackState`]).
    pub fn state(&self) -> TrackState {
        self.state.clone()
    }

    /// Back to a [`Tracker::state`].
    pub fn set_state(&mut self, s: TrackState) {
        self.state = s;
    }

    /// Blend `references` from now on (empty: back to the single texture); uploads them to the
    /// GPU backend. All references must have the same texture size.
    pub fn set_references(&mut self, references: Vec<Reference>) -> Result<(), TrackError> {
        if references.len() > fsp_render::MAX_TEXTURES
            || references
                .iter()
                .any(|r| r.texture.dimensions() != references[0].texture.dimensions())
        {
            return Err(TrackError::Option(
                "references (at most 6, all of one texture size)",
            ));
        }
        let start_pose = pose_of(&self.start);
        self.reference_normals = references
            .iter()
            .map(|r| {
                camera_normals(
                    &self.face,
                    &params_of(&r.pose.unwrap_or(start_pose), &r.fsp),
                )
            })
            .collect();
        self.face.references = references;
        self.backend.set_face(&self.face)?;
        Ok(())
    }

    /// The blended pass of multi-texture tracking: blends `references` and goes back to the
    /// start of the clip (`initial`, else the state of [`Tracker::new`]), keeping the first
    /// pass's frames in the FSP prior's centre. Returns what a track records of the references.
    pub fn start_blended_pass(
        &mut self,
        references: Vec<Reference>,
        initial: Option<(Pose, [f64; N_FSP])>,
    ) -> Result<Vec<ReferenceInfo>, TrackError> {
        let infos = references.iter().map(Reference::info).collect();
        self.set_references(references)?;
        self.restart();
        if let Some((pose, fsp)) = initial {
            self.reinit(pose, fsp);
        }
        Ok(infos)
    }

    /// With [`ExpressionTracking::Auto`]: whether the expressions turned on during this pass (a
    /// face that shows one). A clip's frames before that were tracked without them; a caller
    /// that has the clip's frames stops the pass and tracks it again from its first frame with
    /// them on ([`Tracker::expressions_from_the_start`]), as `fsp track` does.
    pub fn expressions_turned_on(&self) -> bool {
        self.expressions
            .as_ref()
            .is_some_and(|x| x.auto && x.engaged)
    }

    /// Back to the state of [`Tracker::new`] (the FSP prior's centre emptied too), with the
    /// expressions on from the next frame, that frame their zero: after
    /// [`Tracker::expressions_turned_on`], to track the clip again from its start. Does
    /// nothing to a tracker without them.
    pub fn expressions_from_the_start(&mut self) {
        let Some(x) = &mut self.expressions else {
            return;
        };
        x.auto = false;
        x.engaged = true;
        x.reference = None;
        self.restart();
        self.state = TrackState::at(self.start);
    }

    /// Back to the state of [`Tracker::new`]: the start pose and FSP, no frame seen yet. The
    /// FSP prior's centre keeps the frames tracked before ([`TrackerOptions::prior_rest_frames`]).
    pub fn restart(&mut self) {
        self.state = TrackState {
            fsp_sum: self.state.fsp_sum,
            fsp_n: self.state.fsp_n,
            ..TrackState::at(self.start)
        };
        if let Some(x) = &mut self.expressions {
            x.raw = x
                .reference
                .clone()
                .unwrap_or_else(|| vec![0.0; x.fit.len()]);
            x.set(vec![0.0; x.fit.len()], &mut self.face.mean);
            if x.auto {
                x.engaged = false;
                x.held = 0;
            }
        }
    }

    /// The FSP prior's centre ([`TrackerOptions::prior_rest_frames`]).
    fn prior_centre(&self) -> [f64; N_FSP] {
        let w = self.options.prior_rest_frames;
        if w.is_infinite() || self.state.fsp_n == 0.0 {
            return self.rest;
        }
        std::array::from_fn(|k| (w * self.rest[k] + self.state.fsp_sum[k]) / (w + self.state.fsp_n))
    }

    /// Whether the tracker reads landmarks ([`TrackerOptions::landmark_weight`] > 0, or
    /// [`TrackerOptions::expressions`] on).
    pub fn wants_landmarks(&self) -> bool {
        self.landmark_term.is_some() || self.expressions.is_some()
    }

    /// The landmarks of the next frame [`Tracker::step`] is given: MediaPipe's 468 or 478 points
    /// (pixels of the full frame), from a landmark network; `None` (no face found) tracks that
    /// frame on the photometric error alone. Ignored unless [`Tracker::wants_landmarks`].
    pub fn set_landmarks(&mut self, points: Option<&[[f64; 2]]>) {
        if let Some(x) = &mut self.expressions {
            x.points = points.filter(|p| p.len() >= 468).map(<[_]>::to_vec);
        }
        if self.landmark_term.is_none() {
            return;
        }
        self.landmark_targets = points.filter(|p| p.len() >= 468).and_then(|p| {
            let [a, b] = MEDIAPIPE_OUTER_EYE_CORNERS.map(|k| p[k]);
            let scale = (a[0] - b[0]).hypot(a[1] - b[1]);
            let points: Vec<[f64; 2]> = MEDIAPIPE_LIPS.iter().map(|&k| p[k]).collect();
            let finite = points.iter().flatten().all(|v| v.is_finite());
            (scale > 0.0 && finite).then_some(LandmarkTargets { points, scale })
        });
    }

    /// Restart from `pose` and `fsp` (e.g. a landmark fit), which become the last good solution.
    pub fn reinit(&mut self, pose: Pose, fsp: [f64; N_FSP]) {
        self.state.current = params_of(&pose, &fsp);
        self.state.good = self.state.current;
        self.state.velocity = None;
        self.state.tracked_last = false;
    }

    /// Track one frame (the camera's size) from the previous solution (the pose predicted,
    /// [`TrackerOptions::pose_prediction`]).
    ///
    /// Called from outside rayon's pool, the whole step runs on one of its workers: the
    /// renderer's, the reduction's and the gain fit's parallel loops (several in each LM
    /// evaluation) then fork inside the pool instead of each being injected from this thread
    /// and waited for (a futex wake-up and wait each); `docs/design-notes.md` (tracking speed)
    /// has what that saves.
    pub fn step(&mut self, frame: &RgbImage) -> Result<FrameResult, TrackError> {
        if rayon::current_thread_index().is_none() {
            return rayon::scope(|_| self.step_in_pool(frame));
        }
        self.step_in_pool(frame)
    }

    fn step_in_pool(&mut self, frame: &RgbImage) -> Result<FrameResult, TrackError> {
        let expected = (self.camera.width, self.camera.height);
        if frame.dimensions() != expected {
            return Err(TrackError::FrameSize {
                got: frame.dimensions(),
                expected,
            });
        }
        let robust = RobustParams {
            sigma: self.options.robust_sigma,
        };
        let mut p = DVector::from_row_slice(&self.start_of_search());
        let mut iterations = 0;
        let mut converged = false;
        let mut cost = f64::NAN;
        let mut pixels = 0;
        let mut infeasible = false;
        let levels = self.options.levels;
        let centre = self.prior_centre();
        let sigma = f64::from(self.options.robust_sigma);
        let mut mouth_outliers = f64::NAN;
        let targets = self.landmark_targets.take();
        // Whether this frame's expression fit set the zero (undone below if the frame is lost).
        let mut zero_set_here = false;
        if let Some(x) = &mut self.expressions {
            if let Some(points) = x.points.take() {
                let p0: [f64; N_PARAMS] = std::array::from_fn(|i| p[i]);
                if let Some(est) = x.fit.fit(&self.camera, &p0, &x.raw, &points) {
                    zero_set_here = x.reference.is_none();
                    let zero = x.reference.get_or_insert_with(|| est.weights.clone());
                    let tau = crate::expressions::EXPRESSION_DEADZONE;
                    let weights = est.weights.iter().zip(zero.iter()).map(|(e, z)| {
                        let d = e - z;
                        if d.abs() >= tau {
                            d
                        } else {
                            0.0
                        }
                    });
                    let weights: Vec<f64> = weights.collect();
                    x.raw = est.weights;
                    if !x.engaged {
                        let shown = crate::expressions::auto_engages(&weights);
                        x.held = if shown { x.held + 1 } else { 0 };
                        x.engaged = x.held >= crate::expressions::AUTO_ENGAGE_FRAMES;
                    }
                    if x.engaged {
                        x.set(weights, &mut self.face.mean);
                    }
                }
            }
        }
        for level in 0..levels {
            let k = self.options.downscale.max(1) << (levels - 1 - level);
            let mut img = downsample(frame, k);
            let cam = scaled_camera(&self.camera, k);
            let last = level + 1 == levels;
            let level_targets = targets.as_ref().map(|t| t.scaled(f64::from(k)));
            let landmarks = self.landmark_term.as_ref().zip(level_targets.as_ref());
            if self.options.illumination {
                // The face at the current parameters (by the CPU renderer on either backend);
                // on the CPU backend that render also serves the LM's first evaluation.
                let positions = self.face.screen_positions(&cam, p.as_slice());
                let weights = self.face.blend_weights(&p.as_slice()[6..]);
                let out = positions
                    .as_ref()
                    .and_then(|pos| cpu_render(&self.face, pos, &weights, img.dimensions()).ok());
                if let (Some(positions), Some(out)) = (positions, out) {
                    // The texture's own normals: the adaptation frame's, or the references'
                    // blended with the textures' weights; both only with the shading terms.
                    let shading = self.options.shading.then(|| {
                        let adaptation = (!self.reference_normals.is_empty())
                            .then(|| blend_normals(&self.reference_normals, &weights));
                        (camera_normals(&self.face, p.as_slice()), adaptation)
                    });
                    let normals = shading.as_ref().map(|(current, blended)| Normals {
                        triangles: &self.face.triangles,
                        current,
                        adaptation: blended.as_deref().unwrap_or(&self.normals0),
                    });
                    if let Some(g) = fit_gain(&out, &img, sigma, normals) {
                        img = g.apply_inverse(&img);
                    }
                    if last {
                        mouth_outliers =
                            mouth_outlier_share(&out, &positions, &img, &self.mouth, sigma);
                    }
                    self.backend
                        .prime(positions, weights, img.dimensions(), out);
                }
            }
            if last && !self.options.illumination {
                let positions = self.face.screen_positions(&cam, p.as_slice());
                let weights = self.face.blend_weights(&p.as_slice()[6..]);
                if let Some(pos) = positions {
                    if let Ok(out) = cpu_render(&self.face, &pos, &weights, img.dimensions()) {
                        mouth_outliers = mouth_outlier_share(&out, &pos, &img, &self.mouth, sigma);
                    }
                }
            }
            self.backend.set_frame(&img)?;
            let mut problem = PhotometricProblem::new(
                &self.face,
                cam,
                &mut self.backend,
                self.options.jacobian,
                robust,
            )
            .with_prior(self.options.fsp_prior, centre)
            .with_lip_contact(self.lip_contact.as_ref())
            .with_landmarks(landmarks);
            let report = minimize(&mut problem, &p, &self.config[level])?;
            iterations += report.iterations;
            p = report.params.clone();
            if level + 1 == levels {
                converged = report.termination.converged();
                // The photometric error alone: the landmark term, the prior and the lips'
                // penalty do not say whether the face was found.
                cost = problem.stats.best_photometric;
                pixels = problem.stats.best_pixels;
                infeasible = problem.stats.best_cost.is_none();
            }
        }
        let ps: [f64; N_PARAMS] = std::array::from_fn(|i| p[i]);
        let held = self.landmark_term.is_some() && targets.is_some();
        let lost = infeasible || !cost.is_finite() || self.is_lost(&ps, pixels, cost, held);
        let low_confidence = !lost && mouth_outliers > self.options.max_mouth_outliers;
        if let Some(x) = self.expressions.as_mut().filter(|_| lost && zero_set_here) {
            // The expressions' zero is the first tracked frame's face, not a broken frame's
            // (a damaged first frame read as every expression at once).
            x.reference = None;
        }
        if lost {
            self.state.current = self.state.good;
            self.state.velocity = None;
            self.state.tracked_last = false;
        } else if low_confidence {
            // The head pose of this frame (the rest of the face still shows), the FSP of the
            // last frame whose mouth was seen; the prior's centre leaves this frame out.
            self.state.current[..6].copy_from_slice(&ps[..6]);
            self.state.current[6..].copy_from_slice(&self.state.good[6..]);
            self.state.velocity = None;
            self.state.tracked_last = false;
        } else {
            self.state.first_pixels.get_or_insert(pixels);
            // The pose's change (the first six parameters: rotation, translation).
            self.state.velocity = self
                .state
                .tracked_last
                .then(|| std::array::from_fn(|i| ps[i] - self.state.good[i]));
            self.state.tracked_last = true;
            self.state.current = ps;
            self.state.good = ps;
            for k in 0..N_FSP {
                self.state.fsp_sum[k] += ps[6 + k];
            }
            self.state.fsp_n += 1.0;
        }
        Ok(FrameResult {
            fsp: std::array::from_fn(|i| ps[6 + i]),
            pose: pose_of(&ps),
            cost,
            iterations,
            pixels,
            converged,
            lost,
            mouth_outliers,
            low_confidence,
            expressions: self
                .expressions
                .as_ref()
                .map_or([f64::NAN; N_EXPRESSIONS], Expressions::values),
        })
    }

    /// Where the next frame's search starts ([`TrackerOptions::pose_prediction`]).
    fn start_of_search(&self) -> [f64; N_PARAMS] {
        let mut p = self.state.current;
        if let Some(v) = self.state.velocity {
            for (pi, vi) in p.iter_mut().zip(v) {
                *pi += self.options.pose_prediction * vi;
            }
        }
        p
    }

    /// Whether `p` (its covered `pixels` and photometric `cost`) is a lost frame; `held`: the
    /// landmark term had targets on it.
    fn is_lost(&self, p: &[f64; N_PARAMS], pixels: u64, cost: f64, held: bool) -> bool {
        if let Some(first) = self.state.first_pixels {
            if (pixels as f64) < self.options.min_pixel_fraction * first as f64 {
                return true;
            }
        }
        // An FSP at its bound is a photometric fit that ran away; with the landmark term the
        // lips are held by the landmarks, and a bound reached is the model's own limit (a lip
        // shape beyond ±3σ of the viseme corpus), not a lost face.
        if !held && p[6..].iter().any(|a| a.abs() >= FSP_BOUND - 1e-6) {
            return true;
        }
        if cost > self.options.max_cost {
            return true;
        }
        let Some(pos) = self.face.screen_positions(&self.camera, p) else {
            return true;
        };
        let (w, h) = (self.camera.width as f32, self.camera.height as f32);
        let outside = pos
            .iter()
            .filter(|q| !(q[0] >= 0.0 && q[0] < w && q[1] >= 0.0 && q[1] < h))
            .count();
        outside as f64 > self.options.max_outside_fraction * pos.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`downsample`] against the plain definition, on odd sizes (remainders cropped).
    #[test]
    fn downsample_is_the_rounded_block_mean() {
        let img = RgbImage::from_fn(37, 23, |x, y| {
            image::Rgb([
                (x * 7 + y * 3) as u8,
                (x * y % 251) as u8,
                (200 - x - y) as u8,
            ])
        });
        for k in 1..=4u32 {
            let out = downsample(&img, k);
            assert_eq!(out.dimensions(), (37 / k, 23 / k));
            for (x, y, p) in out.enumerate_pixels() {
                for c in 0..3 {
                    let mut s = 0u32;
                    for dy in 0..k {
                        for dx in 0..k {
                            s += u32::from(img.get_pixel(x * k + dx, y * k + dy).0[c]);
                        }
                    }
                    let n = k * k;
                    assert_eq!(u32::from(p.0[c]), (s + n / 2) / n, "k {k}, ({x}, {y})");
                }
                assert_eq!(p.0[3], 255);
            }
        }
    }
}
