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

use std::fmt::Write as _;

use fsp_core::camera::{Mat3, Pose};
use fsp_core::ict::IctData;
use fsp_core::SpeechModel;
use serde::{Deserialize, Serialize};
use serde_json::json;

use fsp_io::FrameRecord;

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
        out.push(Sample {
            frame: r.frame,
            time_s: r.time_s,
            fsp,
            pose,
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

// ---- glTF ---------------------------------------------------------------------------------

/// A model-frame point (mm; x right, y down, z away from the camera) in glTF's axes (m; y up,
/// z towards the camera).
pub fn to_gltf(p: [f64; 3]) -> [f64; 3] {
    [p[0] / 1000.0, -p[1] / 1000.0, -p[2] / 1000.0]
}

/// The head node's rotation as a glTF quaternion `[x, y, z, w]`: the rotation `C R C` of `pose`
/// in glTF's axes (see the module docs).
pub fn gltf_rotation(pose: &Pose) -> [f64; 4] {
    let r = pose.rotation_matrix();
    let c = [1.0, -1.0, -1.0];
    let mut m: Mat3 = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = c[i] * r[i][j] * c[j];
        }
    }
    quaternion(&m)
}

/// The head node's translation (m, glTF axes).
pub fn gltf_translation(pose: &Pose) -> [f64; 3] {
    to_gltf(pose.translation)
}

/// The unit quaternion `[x, y, z, w]` (w ≥ 0) of a rotation matrix (Shepperd's method).
pub fn quaternion(m: &Mat3) -> [f64; 4] {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            0.25 * s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
            (m[1][0] - m[0][1]) / s,
        ]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
    q.map(|v| sign * v / n)
}

/// The morph target names, in order: `<mode>_plus3sigma`, `<mode>_minus3sigma` per FSP.
pub fn target_names() -> Vec<String> {
    FSP_NAMES
        .iter()
        .flat_map(|n| [format!("{n}_plus3sigma"), format!("{n}_minus3sigma")])
        .collect()
}

/// The 8 morph weights of FSP `a` (σ units): `[w₊, w₋]` per mode, each in [0, 1].
pub fn morph_weights(a: &[f64; 4]) -> [f64; 8] {
    let mut w = [0.0; 8];
    for k in 0..4 {
        let v = (a[k] / EXTREME_SIGMA).clamp(-1.0, 1.0);
        if v > 0.0 {
            w[2 * k] = v;
        } else {
            w[2 * k + 1] = -v;
        }
    }
    w
}

/// What the glb's camera is: the video's pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlbCamera {
    /// Vertical field of view (radians).
    pub yfov: f64,
    /// Width / height.
    pub aspect: f64,
}

/// The glb's contents besides the frames.
#[derive(Debug, Clone)]
pub struct GlbScene<'a> {
    pub model: &'a SpeechModel,
    /// The mesh at a = 0: the model's μ or the subject's μ_new (mm, model frame).
    pub mean: &'a [[f32; 3]],
    /// The node's and mesh's name.
    pub name: String,
    pub camera: Option<GlbCamera>,
    /// Free-form notes stored in the asset's `extras` (the source track, the mesh).
    pub extras: serde_json::Value,
}

struct Bin {
    bytes: Vec<u8>,
    views: Vec<serde_json::Value>,
    accessors: Vec<serde_json::Value>,
}

impl Bin {
    fn view(&mut self, data: &[u8], target: Option<u32>) -> usize {
        self.bytes.resize(self.bytes.len().next_multiple_of(4), 0);
        let mut v = json!({"buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bytes.extend_from_slice(data);
        self.views.push(v);
        self.views.len() - 1
    }

    /// A float accessor of `count` elements of `kind` ("SCALAR", "VEC3", …), with min/max.
    fn floats(&mut self, data: &[f32], kind: &str, width: usize, target: Option<u32>) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let mut min = vec![f32::INFINITY; width];
        let mut max = vec![f32::NEG_INFINITY; width];
        for c in data.chunks(width) {
            for i in 0..width {
                min[i] = min[i].min(c[i]);
                max[i] = max[i].max(c[i]);
            }
        }
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5126, "count": data.len() / width,
            "type": kind, "min": min, "max": max,
        }));
        self.accessors.len() - 1
    }

    fn indices(&mut self, data: &[u32]) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(34963));
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5125, "count": data.len(), "type": "SCALAR",
        }));
        self.accessors.len() - 1
    }
}

fn f32s3(points: impl Iterator<Item = [f64; 3]>) -> Vec<f32> {
    points.flat_map(|p| p.map(|c| c as f32)).collect()
}

/// The glTF 2.0 binary of `samples` (see the module docs): one mesh with 8 morph targets, a
/// node animated with the morph weights and the head pose at each sample's time, a camera when
/// given. Deterministic.
pub fn glb(scene: &GlbScene, samples: &[Sample]) -> Vec<u8> {
    let model = scene.model;
    let mut bin = Bin {
        bytes: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let position = bin.floats(
        &f32s3(scene.mean.iter().map(|p| to_gltf(p.map(f64::from)))),
        "VEC3",
        3,
        Some(34962),
    );
    let mut targets = Vec::new();
    for k in 0..4 {
        for s in [EXTREME_SIGMA, -EXTREME_SIGMA] {
            let d = model.basis[k]
                .iter()
                .map(|d| to_gltf(d.map(|c| s * c as f64)));
            let acc = bin.floats(&f32s3(d), "VEC3", 3, Some(34962));
            targets.push(json!({ "POSITION": acc }));
        }
    }
    let flat: Vec<u32> = model.triangles.iter().flatten().copied().collect();
    let indices = bin.indices(&flat);
    let times: Vec<f32> = samples.iter().map(|s| s.time_s as f32).collect();
    let time_acc = bin.floats(&times, "SCALAR", 1, None);
    let weights: Vec<f32> = samples
        .iter()
        .flat_map(|s| morph_weights(&s.fsp).map(|w| w as f32))
        .collect();
    let weights_acc = bin.floats(&weights, "SCALAR", 1, None);
    // Consecutive quaternions on the same hemisphere, so that interpolation takes the short way.
    let mut rotations: Vec<f32> = Vec::with_capacity(samples.len() * 4);
    let mut prev: Option<[f64; 4]> = None;
    for s in samples {
        let mut q = gltf_rotation(&s.pose);
        if let Some(p) = prev {
            if p.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                q = q.map(|v| -v);
            }
        }
        prev = Some(q);
        rotations.extend(q.map(|v| v as f32));
    }
    let rotation_acc = bin.floats(&rotations, "VEC4", 4, None);
    let translations = f32s3(samples.iter().map(|s| gltf_translation(&s.pose)));
    let translation_acc = bin.floats(&translations, "VEC3", 3, None);
    let first = samples.first().copied();
    let (r0, t0, w0) = match first {
        Some(s) => (
            gltf_rotation(&s.pose),
            gltf_translation(&s.pose),
            morph_weights(&s.fsp),
        ),
        None => ([0.0, 0.0, 0.0, 1.0], [0.0; 3], [0.0; 8]),
    };

    let mut nodes = vec![json!({
        "name": scene.name,
        "mesh": 0,
        "rotation": r0,
        "translation": t0,
        "weights": w0,
    })];
    let mut cameras = Vec::new();
    if let Some(c) = scene.camera {
        cameras.push(json!({
            "name": "video camera",
            "type": "perspective",
            "perspective": {"yfov": c.yfov, "aspectRatio": c.aspect, "znear": 0.01, "zfar": 100.0},
        }));
        nodes.push(json!({"name": "video camera", "camera": 0}));
    }
    let scene_nodes: Vec<usize> = (0..nodes.len()).collect();
    let rest_weights = [0.0f64; 8];
    let mut doc = json!({
        "asset": {
            "version": "2.0",
            "generator": format!("fsp {} (fsp export gltf)", env!("CARGO_PKG_VERSION")),
            "extras": scene.extras,
        },
        "scene": 0,
        "scenes": [{"name": scene.name, "nodes": scene_nodes}],
        "nodes": nodes,
        "meshes": [{
            "name": scene.name,
            "primitives": [{
                "attributes": {"POSITION": position},
                "indices": indices,
                "material": 0,
                "mode": 4,
                "targets": targets,
            }],
            "weights": rest_weights,
            "extras": {"targetNames": target_names()},
        }],
        "materials": [{
            "name": "skin",
            "doubleSided": true,
            "pbrMetallicRoughness": {
                "baseColorFactor": [0.8, 0.62, 0.55, 1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.6,
            },
        }],
        "animations": [{
            "name": "fsp track",
            "samplers": [
                {"input": time_acc, "output": weights_acc, "interpolation": "LINEAR"},
                {"input": time_acc, "output": rotation_acc, "interpolation": "LINEAR"},
                {"input": time_acc, "output": translation_acc, "interpolation": "LINEAR"},
            ],
            "channels": [
                {"sampler": 0, "target": {"node": 0, "path": "weights"}},
                {"sampler": 1, "target": {"node": 0, "path": "rotation"}},
                {"sampler": 2, "target": {"node": 0, "path": "translation"}},
            ],
        }],
    });
    if !cameras.is_empty() {
        doc["cameras"] = json!(cameras);
    }
    bin.bytes.resize(bin.bytes.len().next_multiple_of(4), 0);
    doc["buffers"] = json!([{"byteLength": bin.bytes.len()}]);
    doc["bufferViews"] = json!(bin.views);
    doc["accessors"] = json!(bin.accessors);
    let mut text = serde_json::to_vec(&doc).expect("glTF JSON serialises");
    text.resize(text.len().next_multiple_of(4), b' ');
    let total = 12 + 8 + text.len() + 8 + bin.bytes.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin.bytes);
    out
}

// ---- ARKit --------------------------------------------------------------------------------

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
/// halves of `cheekPuff` (one ARKit shape) → `CheekPuff`.
pub fn arkit_name(ict: &str) -> String {
    let (base, side) = match ict.strip_suffix("_L") {
        Some(b) => (b, "Left"),
        None => match ict.strip_suffix("_R") {
            Some(b) => (b, "Right"),
            None => (ict, ""),
        },
    };
    let side = if base == "cheekPuff" { "" } else { side };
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
pub const ARKIT_MAP_JSON: &str = include_str!("../../../assets/arkit-map.json");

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
                if arkit_name(ict_name) != *name {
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

/// The Live Link Face CSV of `samples`: `Timecode,BlendShapeCount,` the 52 [`ARKIT_NAMES`], the
/// 9 [`LIVE_LINK_POSE_COLUMNS`] (head from the track, eyes 0); one row per sample, lost frames
/// holding the last good values (see [`samples`]).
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
        for w in map.weights(&s.fsp) {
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

    #[test]
    fn morph_weights_are_exact_in_range_and_clamped_beyond() {
        let w = morph_weights(&[1.5, -3.0, 0.0, 4.5]);
        assert_eq!(w, [0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn gltf_node_trs_maps_model_points_to_converted_camera_points() {
        let pose = Pose {
            rotation: [0.3, -0.5, 0.2],
            translation: [12.0, -30.0, 550.0],
        };
        let q = gltf_rotation(&pose);
        let t = gltf_translation(&pose);
        for x in [[10.0, 20.0, -30.0], [-45.0, 5.0, 12.0], [0.0, 0.0, 0.0]] {
            let want = to_gltf(pose.transform(x));
            let got = add(rotate(q, to_gltf(x)), t);
            for c in 0..3 {
                assert!((got[c] - want[c]).abs() < 1e-12, "{got:?} vs {want:?}");
            }
        }
    }

    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        let [x, y, z, w] = q;
        let u = [x, y, z];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let t = cross(u, v).map(|c| 2.0 * c);
        let ut = cross(u, t);
        [0, 1, 2].map(|i| v[i] + w * t[i] + ut[i])
    }

    fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }

    #[test]
    fn quaternion_of_every_branch_is_the_matrix() {
        for r in [
            [0.1, 0.2, 0.3],
            [3.0, 0.1, 0.0],
            [0.0, 3.0, 0.2],
            [0.1, 0.0, 3.1],
        ] {
            let pose = Pose {
                rotation: r,
                translation: [0.0; 3],
            };
            let q = quaternion(&pose.rotation_matrix());
            let v = [0.3, -0.7, 1.1];
            let want = pose.transform(v);
            let got = rotate(q, v);
            for c in 0..3 {
                assert!((got[c] - want[c]).abs() < 1e-12);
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
