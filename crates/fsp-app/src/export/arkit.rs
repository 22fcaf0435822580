//! ARKit blendshape weights (see the module docs of [`crate::export`]): the FSP → ARKit map
//! fitted onto ICT-FaceKit's expressions, its bounded per-frame weights, and Live Link Face's CSV.

use std::fmt::Write as _;

use fsp_core::camera::Pose;
use fsp_core::ict::IctData;
use fsp_core::SpeechModel;
use serde::{Deserialize, Serialize};

use super::{ExportError, Sample, FSP_NAMES};

/// ARKit's 52 blendshapes, named and ordered as Live Link Face's CSV columns.
pub const ARKIT_NAMES: [&str; 52] = [
    "EyeBlinkLeft",
    "EyeLookDownLeft",
    "EyeLookInLeft",
    "EyeLookOutLeft",
    "EyeLookUpLeft",
    "EyeSquintLeft",
    "EyeWideLeft",
    "EyeBlinkRight",
    "EyeLookDownRight",
    "EyeLookInRight",
    "EyeLookOutRight",
    "EyeLookUpRight",
    "EyeSquintRight",
    "EyeWideRight",
    "JawForward",
    "JawRight",
    "JawLeft",
    "JawOpen",
    "MouthClose",
    "MouthFunnel",
    "MouthPucker",
    "MouthRight",
    "MouthLeft",
    "MouthSmileLeft",
    "MouthSmileRight",
    "MouthFrownLeft",
    "MouthFrownRight",
    "MouthDimpleLeft",
    "MouthDimpleRight",
    "MouthStretchLeft",
    "MouthStretchRight",
    "MouthRollLower",
    "MouthRollUpper",
    "MouthShrugLower",
    "MouthShrugUpper",
    "MouthPressLeft",
    "MouthPressRight",
    "MouthLowerDownLeft",
    "MouthLowerDownRight",
    "MouthUpperUpLeft",
    "MouthUpperUpRight",
    "BrowDownLeft",
    "BrowDownRight",
    "BrowInnerUp",
    "BrowOuterUpLeft",
    "BrowOuterUpRight",
    "CheekPuff",
    "CheekSquintLeft",
    "CheekSquintRight",
    "NoseSneerLeft",
    "NoseSneerRight",
    "TongueOut",
];

/// Live Link Face's columns after the 52 blendshapes: head and eye rotations.
pub const LIVE_LINK_POSE_COLUMNS: [&str; 9] = [
    "HeadYaw",
    "HeadPitch",
    "HeadRoll",
    "LeftEyeYaw",
    "LeftEyePitch",
    "LeftEyeRoll",
    "RightEyeYaw",
    "RightEyePitch",
    "RightEyeRoll",
];

/// The ARKit name of an ICT-FaceKit expression: `mouthSmile_L` → `MouthSmileLeft`; the two
/// halves of `cheekPuff` and of `browInnerUp` (one ARKit shape each) → `CheekPuff`,
/// `BrowInnerUp`.
pub fn arkit_name(ict: &str) -> String {
    let (base, side) = match ict.strip_suffix("_L") {
        Some(b) => (b, "Left"),
        None => match ict.strip_suffix("_R") {
            Some(b) => (b, "Right"),
            None => (ict, ""),
        },
    };
    let side = if base == "cheekPuff" || base == "browInnerUp" {
        ""
    } else {
        side
    };
    let mut c = base.chars();
    let first = c.next().map(|f| f.to_ascii_uppercase());
    first.into_iter().chain(c).collect::<String>() + side
}

/// One FSP mode's ARKit weights per σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeMap {
    pub name: String,
    /// d(weight)/d(a) for each of [`ARKIT_NAMES`].
    pub per_sigma: Vec<f64>,
    /// |residual| / |displacement| of the least-squares fit of the mode's 1σ displacement.
    pub fit_relative_residual: f64,
    /// Bᵀ d_k: the fitted expressions' (B's columns, [`ArkitMap::columns`]) inner products
    /// with the mode's 1σ displacement d_k, for the bounded fit ([`ArkitMap::weights`]).
    pub rhs: Vec<f64>,
}

/// The FSP → ARKit map (see the module docs); built by `fsp model arkit-map`, embedded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArkitMap {
    pub format: String,
    pub model_id: String,
    pub source: String,
    pub method: String,
    /// [`ARKIT_NAMES`].
    pub names: Vec<String>,
    /// The weights of the model's mean shape (a = 0).
    pub mean: Vec<f64>,
    pub mean_fit_relative_residual: f64,
    /// One per FSP, in [`FSP_NAMES`] order.
    pub modes: Vec<ModeMap>,
    /// Indices into [`ARKIT_NAMES`] of the shapes ICT-FaceKit has (B's columns).
    pub columns: Vec<usize>,
    /// BᵀB, row-major, `columns.len()²` (mm²).
    pub gram: Vec<f64>,
    /// Bᵀ d₀, d₀ the model's mean minus ICT's neutral.
    pub mean_rhs: Vec<f64>,
}

/// Sweeps of projected coordinate descent at most per frame ([`ArkitMap::weights`]); the
/// stopping tolerance on the largest weight change of a sweep.
const BOUNDED_SWEEPS: usize = 20_000;
const BOUNDED_TOL: f64 = 1e-9;

/// The committed table (`fsp model arkit-map --ict ../shared/data/ict-facekit --out
/// assets/arkit-map.json`).
pub const ARKIT_MAP_JSON: &str = include_str!("../../../../assets/arkit-map.json");

/// What [`ArkitMap::method`] says.
pub const ARKIT_METHOD: &str = "least squares (unweighted, all tracking-mesh vertices) of the model's mean minus ICT's neutral and of each FSP mode's 1σ displacement onto ICT-FaceKit's 29 speech expression blendshapes (cheekPuff's halves as one); written weights w(a) = argmin over w in [0,1]^52 of |B w - (X(a) - neutral)|^2 (bounded least squares on the same vertices, from B'B and B'd stored here); mean + Σ a_k per_sigma_k is the unbounded fit";

impl ArkitMap {
    /// The embedded table, checked against `model`.
    pub fn builtin(model: &SpeechModel) -> Result<ArkitMap, ExportError> {
        let map: ArkitMap =
            serde_json::from_str(ARKIT_MAP_JSON).expect("the embedded ARKit map parses (tested)");
        if map.model_id != model.id {
            return Err(ExportError::StaleMap {
                map: map.model_id,
                model: model.id.clone(),
            });
        }
        Ok(map)
    }

    /// How far each of [`ARKIT_NAMES`]' shapes moves the face at weight 1: the root sum of
    /// squares of its displacement over the tracking mesh's vertices (mm; from the stored BᵀB's
    /// diagonal), 0 for the shapes ICT-FaceKit lacks. Weights of different shapes are in
    /// different units (`mouthClose` at 1 moves 3.6 times as much as `mouthRollLower` at 1);
    /// a weight times its shape's norm is that shape's share of the motion.
    pub fn shape_norms_mm(&self) -> Vec<f64> {
        let m = self.columns.len();
        let mut n = vec![0.0; ARKIT_NAMES.len()];
        for (i, &j) in self.columns.iter().enumerate() {
            n[j] = self.gram[i * m + i].max(0.0).sqrt();
        }
        n
    }

    /// The 52 weights of FSP `a`, unclamped (the exact linear map).
    pub fn linear_weights(&self, a: &[f64; 4]) -> Vec<f64> {
        let mut w = self.mean.clone();
        for (m, &ak) in self.modes.iter().zip(a) {
            for (wi, c) in w.iter_mut().zip(&m.per_sigma) {
                *wi += ak * c;
            }
        }
        w
    }

    /// The 52 weights of FSP `a`: the least-squares fit of the shape X(a) by the expressions
    /// with every weight in [0, 1] (ARKit's range). Where the exact fit
    /// ([`linear_weights`](Self::linear_weights)) lies in the box, this is it; elsewhere the
    /// other weights make up for the bound as well as they can (a clamped exact fit would not).
    /// Convex; solved by projected coordinate descent from the clamped exact fit.
    pub fn weights(&self, a: &[f64; 4]) -> Vec<f64> {
        self.bounded(a).0
    }

    /// [`weights`](Self::weights) and the sweeps it took.
    pub fn bounded(&self, a: &[f64; 4]) -> (Vec<f64>, usize) {
        let m = self.columns.len();
        let lin = self.linear_weights(a);
        let mut c = self.mean_rhs.clone();
        for (mode, &ak) in self.modes.iter().zip(a) {
            for (ci, r) in c.iter_mut().zip(&mode.rhs) {
                *ci += ak * r;
            }
        }
        let mut x: Vec<f64> = self
            .columns
            .iter()
            .map(|&j| lin[j].clamp(0.0, 1.0))
            .collect();
        let g = |i: usize, j: usize| self.gram[i * m + j];
        let mut sweeps = 0;
        while sweeps < BOUNDED_SWEEPS {
            sweeps += 1;
            let mut change = 0.0f64;
            for i in 0..m {
                let grad: f64 = (0..m).map(|j| g(i, j) * x[j]).sum::<f64>() - c[i];
                let xi = (x[i] - grad / g(i, i)).clamp(0.0, 1.0);
                change = change.max((xi - x[i]).abs());
                x[i] = xi;
            }
            if change < BOUNDED_TOL {
                break;
            }
        }
        let mut w = vec![0.0; ARKIT_NAMES.len()];
        for (&j, xi) in self.columns.iter().zip(x) {
            w[j] = xi;
        }
        (w, sweeps)
    }

    /// Fits the map (see the module docs and [`ARKIT_METHOD`]) for `model` from ICT-FaceKit
    /// (the data `model` was built from). Deterministic.
    pub fn fit(model: &SpeechModel, ict: &IctData) -> Result<ArkitMap, String> {
        let src = &model.source_index;
        if src.iter().any(|&i| i as usize >= ict.neutral.len()) {
            return Err("the model's vertices are not ICT-FaceKit's: is --ict the ICT-FaceKit Light folder the model was built from?".into());
        }
        // Columns: one per ARKit name ICT has (cheekPuff's halves summed into one).
        let mut cols: Vec<(usize, Vec<f64>)> = Vec::new();
        for (j, name) in ARKIT_NAMES.iter().enumerate() {
            let mut col: Option<Vec<f64>> = None;
            for (ict_name, d) in &ict.expressions {
                if !fsp_core::ict::is_speech_expression(ict_name) || arkit_name(ict_name) != *name {
                    continue;
                }
                let c = col.get_or_insert_with(|| vec![0.0; 3 * src.len()]);
                for (v, &i) in src.iter().enumerate() {
                    for k in 0..3 {
                        c[3 * v + k] += d[i as usize][k];
                    }
                }
            }
            if let Some(c) = col {
                cols.push((j, c));
            }
        }
        let m = cols.len();
        let g = nalgebra::DMatrix::from_fn(m, m, |a, b| dot(&cols[a].1, &cols[b].1));
        let g_entries: Vec<f64> = (0..m * m).map(|k| g[(k / m, k % m)]).collect();
        let chol = nalgebra::Cholesky::new(g).ok_or_else(|| {
            "ICT's expressions are linearly dependent on the model's vertices".to_string()
        })?;
        let solve = |target: &[f64]| -> (Vec<f64>, f64, Vec<f64>) {
            let rhs = nalgebra::DVector::from_fn(m, |a, _| dot(&cols[a].1, target));
            let x = chol.solve(&rhs);
            let mut w = vec![0.0; ARKIT_NAMES.len()];
            let mut resid = target.to_vec();
            for (a, (j, c)) in cols.iter().enumerate() {
                w[*j] = x[a];
                for (r, ci) in resid.iter_mut().zip(c) {
                    *r -= x[a] * ci;
                }
            }
            let rel = (dot(&resid, &resid) / dot(target, target).max(1e-300)).sqrt();
            (w, rel, rhs.iter().copied().collect())
        };
        let mean_d: Vec<f64> = model
            .mean
            .iter()
            .zip(src)
            .flat_map(|(p, &i)| {
                let n = ict.neutral[i as usize];
                [0, 1, 2].map(|k| p[k] as f64 - n[k])
            })
            .collect();
        let (mean, mean_res, mean_rhs) = solve(&mean_d);
        let modes = FSP_NAMES
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let d: Vec<f64> = model.basis[k]
                    .iter()
                    .flat_map(|p| p.map(f64::from))
                    .collect();
                let (per_sigma, res, rhs) = solve(&d);
                ModeMap {
                    name: name.to_string(),
                    per_sigma,
                    fit_relative_residual: res,
                    rhs,
                }
            })
            .collect();
        let round = |v: f64| (v * 1e9).round() / 1e9;
        let mut map = ArkitMap {
            format: "fsp-arkit-map".into(),
            model_id: model.id.clone(),
            source: "ICT-FaceKit Light (USC Institute for Creative Technologies, MIT licence): neutral mesh and speech expressions".into(),
            method: ARKIT_METHOD.into(),
            names: ARKIT_NAMES.iter().map(|s| s.to_string()).collect(),
            mean,
            mean_fit_relative_residual: mean_res,
            modes,
            columns: cols.iter().map(|(j, _)| *j).collect(),
            gram: g_entries,
            mean_rhs,
        };
        // Nine decimals: the same text on every machine, far below any weight that matters.
        map.mean = map.mean.iter().map(|&v| round(v)).collect();
        map.mean_fit_relative_residual = round(map.mean_fit_relative_residual);
        map.gram = map.gram.iter().map(|&v| round(v)).collect();
        map.mean_rhs = map.mean_rhs.iter().map(|&v| round(v)).collect();
        for m in &mut map.modes {
            m.rhs = m.rhs.iter().map(|&v| round(v)).collect();
            m.per_sigma = m.per_sigma.iter().map(|&v| round(v)).collect();
            m.fit_relative_residual = round(m.fit_relative_residual);
        }
        Ok(map)
    }

    /// The table's JSON text (pretty, newline-terminated).
    pub fn to_json_string(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("map serialises");
        s.push('\n');
        s
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Live Link Face's timecode `HH:MM:SS:FF.mmm` of time `t` (s) at `fps`: FF the frame within
/// the second, `.mmm` the fraction of a frame.
pub fn timecode(t: f64, fps: f64) -> String {
    let t = t.max(0.0) + 1e-9;
    let secs = t.floor();
    let f = (t - secs) * fps;
    let ff = f.floor();
    let sub = ((f - ff) * 1000.0).floor().min(999.0);
    let s = secs as u64;
    format!(
        "{:02}:{:02}:{:02}:{:02}.{:03}",
        s / 3600,
        (s / 60) % 60,
        s % 60,
        ff as u64,
        sub as u64
    )
}

/// Head rotation in ARKit's axes (y up, z towards the camera, right-handed), radians:
/// `[yaw, pitch, roll]` = `[−ry, rx, −rz]` of fsp's `R = Rz·Ry·Rx` (x right, y down, z away),
/// since `C·Rz(rz)·Ry(ry)·Rx(rx)·C = Rz(−rz)·Ry(−ry)·Rx(rx)`.
pub fn head_yaw_pitch_roll(pose: &Pose) -> [f64; 3] {
    let r = pose.rotation;
    [-r[1], r[0], -r[2]]
}

/// The ARKit blendshapes each expression that is not speech drives
/// ([`fsp_core::model::EXPRESSION_RECIPES`], whose ICT parts these are), each with what a
/// weight `e` adds to it: `p·e` where `e ≥ 0`, `n·e` where `e < 0` (`(name, p, n)`). The model's
/// expressions are those ICT blendshapes, so a weight carries over as it is; `smile_left`'s
/// halves (`(s + a/2)` of mouthSmile_L and `(s − a/2)` of mouthSmile_R, with `smile` s) are
/// exact, and `mouth_left` drives MouthLeft where positive and MouthRight where negative (ICT's
/// mouthRight is close to the mirror of its mouthLeft).
pub const EXPRESSION_BLENDSHAPES: [&[(&str, f64, f64)]; fsp_core::model::N_EXPRESSIONS] = [
    &[("MouthSmileLeft", 1.0, 1.0), ("MouthSmileRight", 1.0, 1.0)],
    &[("MouthFrownLeft", 1.0, 1.0), ("MouthFrownRight", 1.0, 1.0)],
    &[
        ("CheekSquintLeft", 1.0, 1.0),
        ("CheekSquintRight", 1.0, 1.0),
    ],
    &[("EyeBlinkLeft", 1.0, 1.0), ("EyeBlinkRight", 1.0, 1.0)],
    &[
        ("BrowInnerUp", 1.0, 1.0),
        ("BrowOuterUpLeft", 1.0, 1.0),
        ("BrowOuterUpRight", 1.0, 1.0),
    ],
    &[("BrowDownLeft", 1.0, 1.0), ("BrowDownRight", 1.0, 1.0)],
    &[("MouthLeft", 1.0, 0.0), ("MouthRight", 0.0, -1.0)],
    &[
        ("MouthSmileLeft", 0.5, 0.5),
        ("MouthSmileRight", -0.5, -0.5),
    ],
];

/// `weights` (the FSP's, [`ArkitMap::weights`]) with the expressions that are not speech added
/// to their blendshapes ([`EXPRESSION_BLENDSHAPES`]), each kept within [0, 1].
pub fn with_expressions(
    mut weights: Vec<f64>,
    expressions: &[f64; fsp_core::model::N_EXPRESSIONS],
) -> Vec<f64> {
    let mut add = vec![0.0; weights.len()];
    for (shapes, &e) in EXPRESSION_BLENDSHAPES.iter().zip(expressions) {
        for &(n, p, q) in *shapes {
            if let Some(i) = ARKIT_NAMES.iter().position(|a| *a == n) {
                add[i] += if e >= 0.0 { p * e } else { q * e };
            }
        }
    }
    for (w, a) in weights.iter_mut().zip(add) {
        if a != 0.0 {
            *w = (*w + a).clamp(0.0, 1.0);
        }
    }
    weights
}

/// The Live Link Face CSV of `samples`: `Timecode,BlendShapeCount,` the 52 [`ARKIT_NAMES`], the
/// 9 [`LIVE_LINK_POSE_COLUMNS`] (head from the track, eyes 0); one row per sample, lost frames
/// holding the last good values (see [`samples`](super::samples)).
pub fn arkit_csv(map: &ArkitMap, samples: &[Sample], fps: f64) -> String {
    let mut out = String::from("Timecode,BlendShapeCount");
    for n in ARKIT_NAMES.iter().chain(&LIVE_LINK_POSE_COLUMNS) {
        out.push(',');
        out.push_str(n);
    }
    out.push('\n');
    let count = ARKIT_NAMES.len() + LIVE_LINK_POSE_COLUMNS.len();
    for s in samples {
        let _ = write!(out, "{},{count}", timecode(s.time_s, fps));
        for w in with_expressions(map.weights(&s.fsp), &s.expressions) {
            let _ = write!(out, ",{w:.6}");
        }
        let head = head_yaw_pitch_roll(&s.pose);
        for v in head.iter().chain(&[0.0; 6]) {
            let _ = write!(out, ",{:.6}", v + 0.0);
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smile of 0.6 adds 0.6 to both MouthSmile weights, raised brows to the three brow-up
    /// ones; a negative expression takes away and no weight leaves [0, 1]; `smile_left` moves
    /// the two smiles apart by halves, `mouth_left` drives MouthRight where negative.
    #[test]
    fn expressions_drive_their_blendshapes() {
        let at = |w: &[f64], n: &str| w[ARKIT_NAMES.iter().position(|a| *a == n).unwrap()];
        let base = vec![0.2; ARKIT_NAMES.len()];
        let w = with_expressions(base.clone(), &[0.6, 0.0, 0.0, 1.5, 0.3, -0.5, 0.0, 0.0]);
        assert!((at(&w, "MouthSmileLeft") - 0.8).abs() < 1e-12);
        assert!((at(&w, "MouthSmileRight") - 0.8).abs() < 1e-12);
        assert_eq!(at(&w, "EyeBlinkLeft"), 1.0);
        assert!((at(&w, "BrowInnerUp") - 0.5).abs() < 1e-12);
        assert_eq!(at(&w, "BrowDownLeft"), 0.0);
        assert_eq!(at(&w, "JawOpen"), 0.2);
        let w = with_expressions(base.clone(), &[0.4, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5, 0.4]);
        assert!((at(&w, "MouthSmileLeft") - 0.8).abs() < 1e-12);
        assert!((at(&w, "MouthSmileRight") - 0.4).abs() < 1e-12);
        assert!((at(&w, "MouthRight") - 0.7).abs() < 1e-12);
        assert_eq!(at(&w, "MouthLeft"), 0.2);
        for shapes in EXPRESSION_BLENDSHAPES {
            for (n, _, _) in shapes {
                assert!(ARKIT_NAMES.contains(n), "{n}");
            }
        }
    }

    #[test]
    fn timecodes_count_frames_within_the_second() {
        assert_eq!(timecode(0.0, 25.0), "00:00:00:00.000");
        assert_eq!(timecode(0.04, 25.0), "00:00:00:01.000");
        assert_eq!(timecode(3725.5, 30.0), "01:02:05:15.000");
        assert_eq!(timecode(0.05, 25.0), "00:00:00:01.250");
    }

    #[test]
    fn shape_norms_come_from_the_gram_diagonal() {
        let map = ArkitMap::builtin(SpeechModel::builtin()).unwrap();
        let n = map.shape_norms_mm();
        let at = |name: &str| n[ARKIT_NAMES.iter().position(|a| *a == name).unwrap()];
        let ratio = at("MouthClose") / at("MouthRollLower");
        assert!((3.55..3.65).contains(&ratio), "{ratio}");
        assert!(at("JawOpen") > at("MouthClose"));
        assert_eq!(at("EyeBlinkLeft"), 0.0);
        assert_eq!(n.iter().filter(|&&v| v > 0.0).count(), map.columns.len());
    }

    #[test]
    fn arkit_names_follow_live_link_face() {
        assert_eq!(arkit_name("mouthSmile_L"), "MouthSmileLeft");
        assert_eq!(arkit_name("jawOpen"), "JawOpen");
        assert_eq!(arkit_name("cheekPuff_R"), "CheekPuff");
        assert_eq!(arkit_name("browInnerUp_L"), "BrowInnerUp");
        for e in fsp_core::ict::EXPRESSIONS {
            assert!(ARKIT_NAMES.contains(&arkit_name(e).as_str()), "{e}");
        }
    }

    #[test]
    fn the_embedded_map_is_for_the_builtin_model_and_fits_exactly() {
        let model = SpeechModel::builtin();
        let map = ArkitMap::builtin(model).unwrap();
        assert_eq!(map.names, ARKIT_NAMES);
        assert_eq!(map.modes.len(), 4);
        assert!(map.mean_fit_relative_residual < 1e-3);
        for m in &map.modes {
            assert_eq!(m.per_sigma.len(), 52);
            assert!(m.fit_relative_residual < 1e-3, "{}", m.name);
        }
    }

    /// ‖B w − d(a)‖² − ‖d(a)‖² = wᵀGw − 2 wᵀc(a), from the map's stored G and c.
    fn fit_cost(map: &ArkitMap, w: &[f64], a: &[f64; 4]) -> f64 {
        let m = map.columns.len();
        let x: Vec<f64> = map.columns.iter().map(|&j| w[j]).collect();
        let mut c = map.mean_rhs.clone();
        for (mode, &ak) in map.modes.iter().zip(a) {
            for (ci, r) in c.iter_mut().zip(&mode.rhs) {
                *ci += ak * r;
            }
        }
        let mut cost = 0.0;
        for i in 0..m {
            for j in 0..m {
                cost += x[i] * map.gram[i * m + j] * x[j];
            }
            cost -= 2.0 * x[i] * c[i];
        }
        cost
    }

    /// The bounded fit: in [0, 1], never worse than the clamped linear map, equal to the linear
    /// map where that is inside the box, and the linear map is the unbounded optimum.
    #[test]
    fn bounded_weights_fit_at_least_as_well_as_clamping() {
        let map = ArkitMap::builtin(SpeechModel::builtin()).unwrap();
        let mut gains = Vec::new();
        let mut worst_sweeps = 0;
        for k in 0..81 {
            let a = [
                ((k % 3) as f64 - 1.0) * 2.0,
                ((k / 3 % 3) as f64 - 1.0) * 2.0,
                ((k / 9 % 3) as f64 - 1.0) * 2.0,
                ((k / 27 % 3) as f64 - 1.0) * 2.0,
            ];
            let (w, sweeps) = map.bounded(&a);
            worst_sweeps = worst_sweeps.max(sweeps);
            assert!(sweeps < BOUNDED_SWEEPS, "{a:?}: did not converge");
            assert!(w.iter().all(|x| (0.0..=1.0).contains(x)));
            let lin = map.linear_weights(&a);
            let clamped: Vec<f64> = lin.iter().map(|x| x.clamp(0.0, 1.0)).collect();
            let (cb, cc, cl) = (
                fit_cost(&map, &w, &a),
                fit_cost(&map, &clamped, &a),
                fit_cost(&map, &lin, &a),
            );
            assert!(cl <= cb + 1e-6 * cl.abs(), "{a:?}: {cl} > {cb}");
            assert!(
                cb <= cc + 1e-9 * cc.abs(),
                "{a:?}: bounded {cb} > clamped {cc}"
            );
            if lin.iter().all(|x| (0.0..=1.0).contains(x)) {
                for (x, y) in w.iter().zip(&lin) {
                    assert!((x - y).abs() < 1e-4, "{a:?}");
                }
            }
            // Share of the clamping's excess error that the bounded fit removes.
            if cc - cl > 1e-9 * cl.abs() {
                gains.push((cc - cb) / (cc - cl));
            }
        }
        gains.sort_by(f64::total_cmp);
        eprintln!(
            "bounded fit removes {:.0} % (median) of clamping's excess error over {} FSP corners; \
             sweeps at most {worst_sweeps}",
            100.0 * gains[gains.len() / 2],
            gains.len()
        );
        assert!(gains[gains.len() / 2] > 0.0);
    }
}
