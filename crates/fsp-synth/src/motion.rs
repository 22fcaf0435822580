//! The seeded, smooth random trajectory of a synthetic sequence: expression weights (speech-like:
//! jaw cycles, bilabial closures, labiodentals, rounding and spreading, plus a little smile,
//! asymmetry and sideways motion outside the model's subspace), head pose and lighting.
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use super::head::{EXPRESSIONS, REST_PRESS};

/// Smoothed value noise in [−1, 1]: random values at knots `interval` seconds apart, joined by
/// C¹ cubic (smoothstep) interpolation.
#[derive(Debug, Clone)]
pub struct SmoothNoise {
    knots: Vec<f64>,
    interval: f64,
    phase: f64,
}

impl SmoothNoise {
    /// Noise covering `[0, duration]` s.
    pub fn new(rng: &mut Pcg64, duration: f64, interval: f64) -> SmoothNoise {
        let n = (duration / interval).ceil() as usize + 3;
        SmoothNoise {
            knots: (0..n).map(|_| rng.random_range(-1.0..=1.0)).collect(),
            interval,
            phase: rng.random_range(0.0..1.0),
        }
    }

    /// The value at time `t` s (≥ 0).
    pub fn at(&self, t: f64) -> f64 {
        let x = (t.max(0.0) / self.interval + self.phase).min((self.knots.len() - 2) as f64);
        let i = x.floor() as usize;
        let f = x - i as f64;
        let s = f * f * (3.0 - 2.0 * f);
        self.knots[i] * (1.0 - s) + self.knots[i + 1] * s
    }
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A directional light of one frame: direction towards the light (camera frame, unit),
/// intensity multiplier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightState {
    pub direction: [f32; 3],
    pub intensity: f32,
}

/// Per-frame values of a whole sequence (small: no images).
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// Expression weights per frame, one per [`EXPRESSIONS`].
    pub weights: Vec<[f32; EXPRESSIONS.len()]>,
    /// Head rotation (rad) and translation offsets (mm) from the frontal pose, per frame.
    pub pose_offsets: Vec<([f64; 3], [f64; 3])>,
    pub lights: Vec<LightState>,
}

/// The expression weights of the rest shape.
pub fn rest_weights() -> [f32; EXPRESSIONS.len()] {
    let mut w = [0.0f32; EXPRESSIONS.len()];
    w[16] = REST_PRESS;
    w[17] = REST_PRESS;
    w
}

/// How the head moves: `scale` scales the pose motion (1 = a few cm of translation, the
/// rotations' amplitudes `amplitude_deg` about x, y and z: pitch, yaw, roll; the defaults 9°,
/// 13° and 6°), each rotation clamped to ±`limit_deg` (the defaults 15°).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadMotion {
    pub scale: f64,
    pub amplitude_deg: [f64; 3],
    pub limit_deg: [f64; 3],
}

/// Generates a trajectory of `frames` frames at `fps`. `motion` scales the expression motion,
/// `off_subspace` the smile and sideways motion, `head` the pose motion.
/// Frame 0 is the rest shape at the frontal pose; motion fades in over the first half second.
pub fn trajectory(
    seed: u64,
    frames: usize,
    fps: f64,
    motion: f64,
    head: HeadMotion,
    off_subspace: f64,
    lighting_change: bool,
) -> Trajectory {
    let mut rng = Pcg64::seed_from_u64(seed ^ 0x5157_4e54_4845_5349);
    let dur = frames as f64 / fps + 1.0;
    let mut noise = |interval: f64| SmoothNoise::new(&mut rng, dur, interval);
    let jaw = noise(0.16);
    let closure = noise(0.3);
    let labio = noise(0.4);
    let round = noise(0.45);
    let spread = noise(0.5);
    let smile_l = noise(0.9);
    let smile_r = noise(0.9);
    let side = noise(0.8);
    let rot = [noise(0.9), noise(0.8), noise(1.1)];
    let trans = [noise(1.2), noise(1.3), noise(1.5)];
    let light_dir = [noise(1.5), noise(1.7)];
    let light_int = noise(1.2);
    let rest = rest_weights();
    let mut out = Trajectory {
        weights: Vec::with_capacity(frames),
        pose_offsets: Vec::with_capacity(frames),
        lights: Vec::with_capacity(frames),
    };
    for k in 0..frames {
        let t = k as f64 / fps;
        let env = smoothstep(0.0, 0.5, t) * motion;
        // Closures and labiodentals exclude each other; both lower the jaw a little.
        let c = smoothstep(0.35, 0.75, closure.at(t));
        let f = smoothstep(0.45, 0.85, labio.at(t)) * (1.0 - c);
        let r = smoothstep(-0.1, 0.8, round.at(t));
        let s = smoothstep(0.0, 0.9, spread.at(t)) * (1.0 - r);
        let j = 0.34 * (0.5 + 0.5 * jaw.at(t)).powf(1.3) * (1.0 - 0.6 * c) * (1.0 - 0.5 * f);
        let sl = 0.12 * (0.5 + 0.5 * smile_l.at(t));
        let sr = 0.12 * (0.5 + 0.5 * smile_r.at(t));
        let sd = side.at(t);
        let mut w = [0.0f64; EXPRESSIONS.len()];
        w[0] = j;
        w[1] = 0.9 * j * c;
        w[2] = 0.7 * r;
        w[3] = 0.35 * r;
        w[4] = 0.5 * f;
        w[5] = 0.3 * f;
        w[6] = 0.3 * f;
        w[7] = 0.28 * f;
        w[8] = 0.35 * s;
        w[9] = 0.33 * s;
        w[10] = 0.5 * j * (1.0 - c);
        w[11] = 0.45 * j * (1.0 - c);
        w[12] = off_subspace * sl;
        w[13] = off_subspace * sr;
        w[14] = off_subspace * 0.08 * sd.max(0.0);
        w[15] = off_subspace * 0.08 * (-sd).max(0.0);
        let mut wf = rest;
        for e in 0..16 {
            wf[e] = (w[e] * env) as f32;
        }
        out.weights.push(wf);

        let henv = smoothstep(0.0, 1.0, t) * head.scale;
        let deg = std::f64::consts::PI / 180.0;
        let a = head.amplitude_deg;
        let r = [
            a[0] * rot[0].at(t),
            a[1] * rot[1].at(t),
            a[2] * rot[2].at(t),
        ];
        let r: [f64; 3] = std::array::from_fn(|i| {
            (r[i] * henv).clamp(-head.limit_deg[i], head.limit_deg[i]) * deg
        });
        let tr = [
            25.0 * trans[0].at(t),
            15.0 * trans[1].at(t),
            40.0 * trans[2].at(t),
        ]
        .map(|d| d * henv);
        out.pose_offsets.push((r, tr));

        let (az, el, int) = if lighting_change {
            (
                0.45 * light_dir[0].at(t),
                0.3 * light_dir[1].at(t),
                1.0 + 0.18 * light_int.at(t),
            )
        } else {
            (0.0, 0.0, 1.0)
        };
        // Base: from the upper left of the camera. Direction towards the light, camera frame.
        let (a0, e0) = (-0.35 + az, 0.4 + el);
        let d = [
            (a0.sin() * e0.cos()) as f32,
            (-e0.sin()) as f32,
            (-a0.cos() * e0.cos()) as f32,
        ];
        out.lights.push(LightState {
            direction: d,
            intensity: int as f32,
        });
    }
    out
}
