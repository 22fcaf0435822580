//! Reading ICT-FaceKit Light (USC ICT, MIT licence): the neutral head, the ARKit-style speech
//! expressions and the identity modes, all of one topology.
//!
//! ICT's files are in centimetres with y up and z towards the viewer. fsp converts them on load
//! to the model frame: millimetres, x towards the image right of a frontal view, y down, z away
//! from the camera — `(x, −y, −z) × 10`, a 180° rotation about x (no mirroring) — and moves the
//! origin to [`HEAD_ORIGIN_ICT_CM`].
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Vertex index ranges of ICT's geometries (from ICT-FaceKit's README), half-open.
pub mod regions {
    /// The full face area (skin of the face, ears, neck front).
    pub const FACE: std::ops::Range<usize> = 0..9409;
    /// The narrow face area: forehead, eyes area, nose, cheeks, lips, chin.
    pub const NARROW_FACE: std::ops::Range<usize> = 0..6706;
    /// Back of the head and neck.
    pub const HEAD_NECK: std::ops::Range<usize> = 9409..11248;
    /// The mouth socket: the inside of the mouth, attached to the inner lips.
    pub const MOUTH_SOCKET: std::ops::Range<usize> = 11248..13294;
    /// Gums and tongue.
    pub const GUMS_TONGUE: std::ops::Range<usize> = 14062..17039;
    /// All the teeth.
    pub const TEETH: std::ops::Range<usize> = 17039..21451;
    /// Everything drawn for a synthetic face: face, head, mouth socket, gums, teeth.
    pub const RENDERABLE_END: usize = 21451;
}

/// Number of vertices of ICT-FaceKit Light's topology.
pub const N_VERTICES: usize = 26719;
/// Origin of the model frame in ICT's coordinates (cm): ICT's own origin, inside the head about
/// 13 cm behind the nose tip, so head rotations of the pose turn the face about a point in the head.
pub const HEAD_ORIGIN_ICT_CM: [f64; 3] = [0.0, 0.0, 0.0];

/// The expressions fsp reads (the `_L`/`_R` pairs are both read): the speech-relevant ones the
/// corpus mixes, then those of the non-speech expression modes
/// ([`crate::model::EXPRESSION_RECIPES`]: brows, eyelids, cheeks).
pub const EXPRESSIONS: &[&str] = &[
    "jawOpen",
    "jawForward",
    "jawLeft",
    "jawRight",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthLeft",
    "mouthRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthPress_L",
    "mouthPress_R",
    "mouthSmile_L",
    "mouthSmile_R",
    "mouthStretch_L",
    "mouthStretch_R",
    "mouthUpperUp_L",
    "mouthUpperUp_R",
    "mouthLowerDown_L",
    "mouthLowerDown_R",
    "mouthFrown_L",
    "mouthFrown_R",
    "mouthDimple_L",
    "mouthDimple_R",
    "cheekPuff_L",
    "cheekPuff_R",
    "cheekSquint_L",
    "cheekSquint_R",
    "eyeBlink_L",
    "eyeBlink_R",
    "browInnerUp_L",
    "browInnerUp_R",
    "browOuterUp_L",
    "browOuterUp_R",
    "browDown_L",
    "browDown_R",
];

/// How many of [`EXPRESSIONS`] are the speech-relevant ones (the first).
pub const N_SPEECH_EXPRESSIONS: usize = 29;

/// Whether `name` is one of the speech-relevant expressions (the first
/// [`N_SPEECH_EXPRESSIONS`] of [`EXPRESSIONS`]).
pub fn is_speech_expression(name: &str) -> bool {
    EXPRESSIONS[..N_SPEECH_EXPRESSIONS].contains(&name)
}

/// Errors reading ICT-FaceKit data.
#[derive(Debug, thiserror::Error)]
pub enum IctError {
    #[error("cannot read {path}: {source} (is --ict the ICT-FaceKit Light folder, e.g. ../shared/data/ict-facekit?)")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a readable OBJ file: {message}")]
    Obj { path: PathBuf, message: String },
    #[error("{path} has {got} vertices, but ICT-FaceKit Light's topology has {expected}")]
    Topology {
        path: PathBuf,
        got: usize,
        expected: usize,
    },
    #[error("{path}: {message}")]
    Json { path: PathBuf, message: String },
}

/// ICT-FaceKit Light, converted to the model frame (mm).
#[derive(Debug, Clone)]
pub struct IctData {
    /// Neutral head, model frame, mm.
    pub neutral: Vec<[f64; 3]>,
    /// Triangles of the whole head (quads split along their first diagonal).
    pub triangles: Vec<[u32; 3]>,
    /// Per-triangle-corner texture coordinates of ICT's UV layout (v down, as in images).
    pub triangle_uvs: Vec<[[f32; 2]; 3]>,
    /// Expression displacements (expression − neutral), model frame, mm.
    pub expressions: BTreeMap<String, Vec<[f64; 3]>>,
    /// Identity mode displacements, model frame, mm.
    pub identities: Vec<Vec<[f64; 3]>>,
    /// Vertex of each of the 68 Multi-PIE landmarks (ICT's `idx_to_landmark_verts`).
    pub multipie68: Vec<u32>,
}

fn to_model(p: [f32; 3]) -> [f64; 3] {
    [
        (p[0] as f64 - HEAD_ORIGIN_ICT_CM[0]) * 10.0,
        -(p[1] as f64 - HEAD_ORIGIN_ICT_CM[1]) * 10.0,
        -(p[2] as f64 - HEAD_ORIGIN_ICT_CM[2]) * 10.0,
    ]
}

fn load_obj(path: &Path) -> Result<obj::ObjData, IctError> {
    let file = std::fs::File::open(path).map_err(|source| IctError::Io {
        path: path.to_owned(),
        source,
    })?;
    let data =
        obj::ObjData::load_buf(std::io::BufReader::new(file)).map_err(|e| IctError::Obj {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
    if data.position.len() != N_VERTICES {
        return Err(IctError::Topology {
            path: path.to_owned(),
            got: data.position.len(),
            expected: N_VERTICES,
        });
    }
    Ok(data)
}

/// Loads the positions of an OBJ of ICT's topology in the model frame.
pub fn load_positions(path: &Path) -> Result<Vec<[f64; 3]>, IctError> {
    Ok(load_obj(path)?.position.into_iter().map(to_model).collect())
}

impl IctData {
    /// Reads the neutral mesh, [`EXPRESSIONS`], `identity000…019.obj` (those present) and
    /// `vertex_indices.json` from `dir`.
    pub fn load(dir: &Path) -> Result<Self, IctError> {
        let neutral_path = dir.join("generic_neutral_mesh.obj");
        let data = load_obj(&neutral_path)?;
        let neutral: Vec<[f64; 3]> = data.position.iter().copied().map(to_model).collect();
        let mut triangles = Vec::new();
        let mut triangle_uvs = Vec::new();
        for object in &data.objects {
            for group in &object.groups {
                for poly in &group.polys {
                    let c = &poly.0;
                    for k in 1..c.len().saturating_sub(1) {
                        let corners = [&c[0], &c[k], &c[k + 1]];
                        triangles.push(corners.map(|t| t.0 as u32));
                        triangle_uvs.push(corners.map(|t| {
                            let uv = t.1.and_then(|i| data.texture.get(i)).copied();
                            let uv = uv.unwrap_or([0.0, 0.0]);
                            [uv[0], 1.0 - uv[1]]
                        }));
                    }
                }
            }
        }
        let mut expressions = BTreeMap::new();
        for name in EXPRESSIONS {
            let pos = load_positions(&dir.join(format!("{name}.obj")))?;
            let d = pos
                .iter()
                .zip(&neutral)
                .map(|(p, n)| [p[0] - n[0], p[1] - n[1], p[2] - n[2]])
                .collect();
            expressions.insert(name.to_string(), d);
        }
        let mut identities = Vec::new();
        for k in 0..100 {
            let path = dir.join(format!("identity{k:03}.obj"));
            if !path.exists() {
                break;
            }
            let pos = load_positions(&path)?;
            identities.push(
                pos.iter()
                    .zip(&neutral)
                    .map(|(p, n)| [p[0] - n[0], p[1] - n[1], p[2] - n[2]])
                    .collect(),
            );
        }
        let vi_path = dir.join("vertex_indices.json");
        let text = std::fs::read_to_string(&vi_path).map_err(|source| IctError::Io {
            path: vi_path.clone(),
            source,
        })?;
        let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| IctError::Json {
            path: vi_path.clone(),
            message: e.to_string(),
        })?;
        let multipie68: Vec<u32> = json["idx_to_landmark_verts"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_u64())
                    .map(|v| v as u32)
                    .collect()
            })
            .unwrap_or_default();
        if multipie68.len() != 68 {
            return Err(IctError::Json {
                path: vi_path,
                message: format!(
                    "idx_to_landmark_verts has {} entries, expected 68",
                    multipie68.len()
                ),
            });
        }
        Ok(Self {
            neutral,
            triangles,
            triangle_uvs,
            expressions,
            identities,
            multipie68,
        })
    }

    /// Displacement of an expression by name; `mouthStretch` (no side) sums `_L` and `_R`.
    pub fn expression(&self, name: &str) -> Option<Vec<[f64; 3]>> {
        if let Some(d) = self.expressions.get(name) {
            return Some(d.clone());
        }
        let l = self.expressions.get(&format!("{name}_L"))?;
        let r = self.expressions.get(&format!("{name}_R"))?;
        Some(
            l.iter()
                .zip(r)
                .map(|(a, b)| [a[0] + b[0], a[1] + b[1], a[2] + b[2]])
                .collect(),
        )
    }
}
