//! The tracker's options, their defaults and the one check of their ranges
//! ([`TrackerOptions::validate`]), which the command line and Python both call.

use crate::multitex::Textures;
pub use crate::occlusion::DEFAULT_MAX_MOUTH_OUTLIERS;
use crate::photometric::JacobianMode;

/// LM stops on a level when no parameter moves by more than this fraction of its scale
/// ([`PARAM_SCALES`](crate::photometric::PARAM_SCALES): 0.002 rad, 0.2 mm, 0.02 σ, well under the accuracy wanted), or when an
/// accepted step lowers the cost by less than [`COST_TOLERANCE`] of it. The measurements behind
/// both tolerances are in `docs/design-notes.md`.
pub const STEP_TOLERANCE: f64 = 0.2;
/// See [`STEP_TOLERANCE`].
pub const COST_TOLERANCE: f64 = 1e-3;

/// [`TrackerOptions::pose_prediction`]'s default. LM stops on a level within its tolerances of
/// the optimum, on the side it came from, so a search that starts at the previous pose lags a
/// turning head, and the lag leaks into the FSP; starting at the constant-velocity prediction
/// removes most of it and leaves LM less to do. The FSP are not predicted: at 25 frames/s the
/// lips reverse within a few frames (`docs/design-notes.md`).
pub const DEFAULT_POSE_PREDICTION: f64 = 1.0;

/// [`TrackerOptions::prior_rest_frames`]'s default: a_rest counts as one second of video at
/// 25 frames/s. The prior shrinks the FSP toward its centre; a centre held at a_rest turns that
/// into an offset toward a_rest wherever a clip's FSP sit away from it, and the moving centre
/// lies nearer them (`docs/design-notes.md`).
pub const DEFAULT_PRIOR_REST_FRAMES: f64 = 25.0;

/// [`TrackerOptions::lip_contact`]'s default (cost per mm² of lip penetration): without it the
/// linear modes can move the lips through each other (the CSV's `lip_aperture_mm` < 0); the
/// measurements that chose it are in `docs/design-notes.md`.
pub const DEFAULT_LIP_CONTACT: f64 = 0.1;

/// The default weight of the landmark term (MediaPipe Face Landmarker's 40 lip points, found by
/// fsp-detect's `LandmarkerV2` on every frame, drawn on the model's;
/// [`LandmarkTerm`](crate::photometric::LandmarkTerm)); `docs/design-notes.md` has the
/// measurements that chose it.
pub const DEFAULT_LANDMARK_WEIGHT: f64 = 30.0;

/// Tracker settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerOptions {
    pub jacobian: JacobianMode,
    /// Pyramid levels (≥ 1); 2 = half and full resolution.
    pub levels: usize,
    /// LM iterations per level.
    pub max_iterations: usize,
    /// Geman–McClure σ (squared colour units).
    pub robust_sigma: f32,
    /// Loss: cost above this.
    pub max_cost: f64,
    /// Loss: covered pixels below this fraction of the first frame's.
    pub min_pixel_fraction: f64,
    /// Loss: more than this fraction of the vertices projected outside the image.
    pub max_outside_fraction: f64,
    /// Occlusion: a frame is flagged `low_confidence` when more than this share of the mouth's pixels
    /// are outliers of the robust error (0..=1; 1 never flags). See
    /// [`crate::occlusion`] and [`DEFAULT_MAX_MOUTH_OUTLIERS`].
    pub max_mouth_outliers: f64,
    /// Weight β of the FSP prior β Σ (a − c)² added to the cost (mean Geman–McClure ρ per pixel).
    pub fsp_prior: f64,
    /// The prior's centre c: `(w a_rest + Σ a_t) / (w + n)` over the n frames this tracker has
    /// tracked (lost ones left out; [`Tracker::restart`] keeps them, so the blended pass of
    /// multi-texture tracking starts with the first pass's frames), with `w` this value (> 0, in
    /// frames). The centre thus starts at a_rest and moves to the clip's mean FSP as frames come
    /// in: a hierarchical prior whose centre is itself estimated, with a_rest as its prior worth
    /// `w` frames. `f64::INFINITY` keeps the centre at a_rest. See
    /// [`DEFAULT_PRIOR_REST_FRAMES`].
    pub prior_rest_frames: f64,
    /// Weight κ of the lips' non-penetration penalty κ min(0, gap − margin)² (gap in mm, the
    /// inner-lip midline gap; [`LipContact`](crate::photometric::LipContact)); 0 leaves it out. See [`DEFAULT_LIP_CONTACT`].
    pub lip_contact: f64,
    /// Weight w of the landmark term (the lips of a landmark network on each frame, given by
    /// [`Tracker::set_landmarks`](crate::tracker::Tracker::set_landmarks);
    /// [`LandmarkTerm`](crate::photometric::LandmarkTerm)); 0 tracks on the photometric error
    /// alone, as the paper does. See [`DEFAULT_LANDMARK_WEIGHT`].
    pub landmark_weight: f64,
    /// Whether the expressions that are not speech (smile, frown, cheeks, eyelids, brows, the
    /// mouth pulled sideways: the model's expression modes, [`crate::expressions`]) are tracked
    /// from the landmarks of each frame, so that they move the mesh instead of the FSP and the pose. See
    /// [`ExpressionTracking`]; without landmarks (none given to
    /// [`Tracker::set_landmarks`](crate::tracker::Tracker::set_landmarks), or a model without
    /// expressions) they stay untracked.
    pub expressions: ExpressionTracking,
    /// Working resolution: the finest pyramid level is the frame box-filtered by this factor
    /// (1 = full resolution). Large videos track as fast as small ones at a small cost in
    /// precision; see [`auto_downscale`].
    pub downscale: u32,
    /// Compensate global lighting changes before each level ([`crate::illumination`]).
    pub illumination: bool,
    /// With `illumination`: also the shading change from the model's normals (a face that turns
    /// or deforms under a fixed light, a light that swings; [`crate::illumination`]).
    pub shading: bool,
    /// Where each frame's search starts: the head pose at the previous frame's solution plus
    /// this fraction (0..=1) of its change between the two frames before (constant-velocity
    /// prediction), the FSP at the previous solution; 0 starts from the previous solution, as
    /// the paper does. Used only when those two frames were both tracked. See
    /// [`DEFAULT_POSE_PREDICTION`].
    pub pose_prediction: f64,
    /// One texture, or blended reference textures ([`crate::multitex`]); the two-pass
    /// schedule of the latter is run by the application layer (`fsp_app`), the tracker
    /// itself blends what
    /// [`Tracker::set_references`] gives it.
    pub textures: Textures,
}

/// When the expressions that are not speech move the tracked mesh
/// ([`TrackerOptions::expressions`]).
///
/// On expressive video they bring the tracked lips nearer refined FaceMesh's (on every
/// LivePortrait clip and the LatentSync clip measured), but on GRID's neutral speech, where the
/// fit reads speech's own lip spreading and lip tuck as small smiles and frowns, they cost the
/// word tests up to 0.09 of AUC (`docs/design-notes.md`). `Auto` therefore turns them on only
/// for a face that shows an expression: one that is not speech's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExpressionTracking {
    /// The speech-only model; the expressions' columns stay empty.
    Off,
    /// Fitted on every frame, and the mesh moved by them from the first frame on which some
    /// expression has held at [`AUTO_ENGAGE_WEIGHT`](crate::expressions::AUTO_ENGAGE_WEIGHT)
    /// or more for [`AUTO_ENGAGE_FRAMES`](crate::expressions::AUTO_ENGAGE_FRAMES) frames in a
    /// row (frown and cheek_raise left out of that test: the fit reads speech's lip tuck and
    /// lip spreading as them) to the end of the track; before it the columns stay empty. A clip
    /// whose frames are all at hand (a video, frames given at once, through
    /// `fsp_app::pipeline::run_passes`) is then tracked again from its first frame with them
    /// on ([`Tracker::expressions_turned_on`](crate::tracker::Tracker::expressions_turned_on)),
    /// so that it is tracked either without them or with them throughout.
    #[default]
    Auto,
    /// Moved by them on every frame.
    On,
}

impl ExpressionTracking {
    /// `off`, `auto`, `on`: the command line's and Python's spelling.
    pub fn name(self) -> &'static str {
        match self {
            ExpressionTracking::Off => "off",
            ExpressionTracking::Auto => "auto",
            ExpressionTracking::On => "on",
        }
    }

    /// From `off`, `auto` or `on` (also `true`/`false`, `1`/`0`, `yes`/`no` for on and off).
    pub fn parse(s: &str) -> Result<ExpressionTracking, String> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(ExpressionTracking::Auto),
            "on" | "true" | "1" | "yes" => Ok(ExpressionTracking::On),
            "off" | "false" | "0" | "no" => Ok(ExpressionTracking::Off),
            _ => Err(format!("expected off, auto or on, got {s:?}")),
        }
    }
}

impl std::fmt::Display for ExpressionTracking {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Default for TrackerOptions {
    fn default() -> Self {
        TrackerOptions {
            jacobian: JacobianMode::Analytic,
            levels: 2,
            max_iterations: 10,
            robust_sigma: 0.01,
            max_cost: 0.6,
            min_pixel_fraction: 0.3,
            max_outside_fraction: 0.2,
            max_mouth_outliers: DEFAULT_MAX_MOUTH_OUTLIERS,
            illumination: true,
            shading: true,
            downscale: 1,
            fsp_prior: 0.002,
            prior_rest_frames: DEFAULT_PRIOR_REST_FRAMES,
            lip_contact: DEFAULT_LIP_CONTACT,
            landmark_weight: DEFAULT_LANDMARK_WEIGHT,
            expressions: ExpressionTracking::Auto,
            pose_prediction: DEFAULT_POSE_PREDICTION,
            textures: Textures::Single,
        }
    }
}

/// An option out of its range: the option's name (as Python spells it, `snake_case`; the
/// command line writes it `--kebab-case`) and what it must be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{name} {requirement}")]
pub struct OptionError {
    /// `levels`, `iterations`, `downscale`, `fsp_prior`, `prior_rest_frames`, `lip_contact`,
    /// `pose_prediction`, `max_mouth_outliers` or `robust_sigma`.
    pub name: &'static str,
    /// "must be 1..=6, got 9".
    pub requirement: String,
}

impl OptionError {
    fn new(name: &'static str, requirement: String) -> OptionError {
        OptionError { name, requirement }
    }

    /// The message with the option as the command line spells it: `--levels must be …`.
    pub fn for_cli(&self) -> String {
        format!("--{} {}", self.name.replace('_', "-"), self.requirement)
    }
}

impl TrackerOptions {
    /// Checks every value's range: the one check the command line and Python both call.
    pub fn validate(&self) -> Result<(), OptionError> {
        if !(1..=6).contains(&self.levels) {
            let got = self.levels;
            return Err(OptionError::new(
                "levels",
                format!("must be 1..=6, got {got}"),
            ));
        }
        if self.max_iterations == 0 {
            return Err(OptionError::new(
                "iterations",
                "must be at least 1, got 0".into(),
            ));
        }
        if !(1..=16).contains(&self.downscale) {
            let got = self.downscale;
            return Err(OptionError::new(
                "downscale",
                format!("must be 1..=16, got {got}"),
            ));
        }
        if !(self.fsp_prior >= 0.0 && self.fsp_prior.is_finite()) {
            let got = self.fsp_prior;
            let req = format!("must be a finite number ≥ 0, got {got}");
            return Err(OptionError::new("fsp_prior", req));
        }
        if self.prior_rest_frames.is_nan() || self.prior_rest_frames <= 0.0 {
            let got = self.prior_rest_frames;
            let req = format!("must be a number > 0 (or infinity), got {got}");
            return Err(OptionError::new("prior_rest_frames", req));
        }
        if !(self.lip_contact >= 0.0 && self.lip_contact.is_finite()) {
            let got = self.lip_contact;
            let req = format!("must be a finite number ≥ 0, got {got}");
            return Err(OptionError::new("lip_contact", req));
        }
        if !(self.landmark_weight >= 0.0 && self.landmark_weight.is_finite()) {
            let got = self.landmark_weight;
            let req = format!("must be a finite number ≥ 0, got {got}");
            return Err(OptionError::new("landmark_weight", req));
        }
        if !(0.0..=1.0).contains(&self.pose_prediction) {
            let got = self.pose_prediction;
            let req = format!("must be a number from 0 to 1, got {got}");
            return Err(OptionError::new("pose_prediction", req));
        }
        if !(0.0..=1.0).contains(&self.max_mouth_outliers) {
            let got = self.max_mouth_outliers;
            let req = format!("must be a number from 0 to 1, got {got}");
            return Err(OptionError::new("max_mouth_outliers", req));
        }
        if !(self.robust_sigma > 0.0 && self.robust_sigma.is_finite()) {
            let got = self.robust_sigma;
            let req = format!("must be a finite number > 0, got {got}");
            return Err(OptionError::new("robust_sigma", req));
        }
        Ok(())
    }
}
