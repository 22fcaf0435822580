//! The model file format (`.bin`), version [`FORMAT_VERSION`] (version 1, without the
//! expressions, is read too).
//!
//! ```text
//! "FSPMODEL"            8 bytes, magic
//! version               u32 little-endian
//! payload length        u64 little-endian
//! payload:
//!   header length       u32
//!   header              UTF-8 JSON: n_vertices, n_triangles, modes (name, sigma,
//!                       variance_explained), rest, landmarks, lips, report,
//!                       expressions (names; version 2)
//!   mean                n_vertices × 3 f32 (mm)
//!   basis               n_modes × n_vertices × 3 f32 (mm per σ)
//!   triangles           n_triangles × 3 u32
//!   kinds               n_vertices u8 (0 skin, 1 mouth interior, 2 teeth)
//!   source_index        n_vertices u32 (ICT-FaceKit vertex index)
//!   expressions         n_expressions × n_vertices × 3 f32 (mm at weight 1; version 2)
//! SHA-256 of payload    32 bytes
//! ```
//! The model id is the first 16 hex digits of the payload's SHA-256. All numbers are written in
//! a fixed order, so building twice gives the same bytes.
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::lipgap::LipGeometry;
use crate::model::{
    BuildReport, ExpressionMode, Mode, SpeechModel, SurfacePoint, VertexKind, DEFAULT_MODEL_BYTES,
};

/// Magic bytes at the start of a model file.
pub const MAGIC: &[u8; 8] = b"FSPMODEL";
/// The version this fsp reads and writes.
pub const FORMAT_VERSION: u32 = 2;
/// The oldest version this fsp reads (a model without expressions).
pub const OLDEST_VERSION: u32 = 1;

/// Errors reading or writing a model file.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("cannot read model file {0}: {1}")]
    Io(String, std::io::Error),
    #[error("cannot write model file {0}: {1} (is the folder writable?)")]
    Write(String, std::io::Error),
    #[error("not an fsp model file (bad magic bytes); build one with `fsp model build`")]
    Magic,
    #[error("model file version {found}, but this fsp reads versions 1 to {expected}: rebuild it with `fsp model build` from this fsp")]
    Version { found: u32, expected: u32 },
    #[error("model file is truncated ({got} bytes, expected {expected}); rebuild it with `fsp model build`")]
    Truncated { got: usize, expected: usize },
    #[error("model file checksum does not match its contents (corrupt file); rebuild it with `fsp model build`")]
    Checksum,
    #[error("model file header is invalid: {0}")]
    Header(String),
}

#[derive(Serialize, Deserialize)]
struct Header {
    n_vertices: usize,
    n_triangles: usize,
    modes: Vec<Mode>,
    rest: Vec<f32>,
    landmarks: Vec<(String, Vec<Option<SurfacePoint>>)>,
    lips: LipGeometry,
    report: BuildReport,
    #[serde(default)]
    expressions: Vec<String>,
}

/// Serialises a model (its `id` field is ignored: the id is computed from the content).
pub fn to_bytes(m: &SpeechModel) -> Vec<u8> {
    let header = Header {
        n_vertices: m.mean.len(),
        n_triangles: m.triangles.len(),
        modes: m.modes.clone(),
        rest: m.rest.clone(),
        landmarks: m.landmarks.clone(),
        lips: m.lips.clone(),
        report: m.report.clone(),
        expressions: m.expressions.iter().map(|e| e.name.clone()).collect(),
    };
    let json = serde_json::to_vec(&header).expect("header serialises");
    let mut p = Vec::new();
    p.extend_from_slice(&(json.len() as u32).to_le_bytes());
    p.extend_from_slice(&json);
    for v in m.mean.iter().chain(m.basis.iter().flatten()) {
        for c in v {
            p.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &m.triangles {
        for i in t {
            p.extend_from_slice(&i.to_le_bytes());
        }
    }
    p.extend(m.kinds.iter().map(|k| match k {
        VertexKind::Skin => 0u8,
        VertexKind::MouthInterior => 1,
        VertexKind::Teeth => 2,
    }));
    for i in &m.source_index {
        p.extend_from_slice(&i.to_le_bytes());
    }
    for c in m.expressions.iter().flat_map(|e| e.basis.iter().flatten()) {
        p.extend_from_slice(&c.to_le_bytes());
    }
    let mut out = Vec::with_capacity(p.len() + 52);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(p.len() as u64).to_le_bytes());
    out.extend_from_slice(&p);
    out.extend_from_slice(&Sha256::digest(&p));
    out
}

impl Default for SpeechModel {
    fn default() -> Self {
        Self::builtin().clone()
    }
}

/// The model's file side: the built-in model (parsed from the embedded file), loading and saving.
impl SpeechModel {
    /// The built-in reference model (embedded in the library; parsed once).
    pub fn builtin() -> &'static SpeechModel {
        static M: OnceLock<SpeechModel> = OnceLock::new();
        M.get_or_init(|| {
            read(DEFAULT_MODEL_BYTES).expect("the embedded default model is valid (tested)")
        })
    }

    /// Reads a model file.
    pub fn load(path: &std::path::Path) -> Result<Self, FormatError> {
        let bytes =
            std::fs::read(path).map_err(|e| FormatError::Io(path.display().to_string(), e))?;
        read(&bytes)
    }

    /// Writes the model file (atomically: a temporary file renamed into place).
    pub fn save(&self, path: &std::path::Path) -> Result<(), FormatError> {
        write_file(self, path)
    }
}

/// The content id of a payload: the first 8 bytes of its SHA-256, in hex.
fn id_of(payload: &[u8]) -> String {
    hex_id(&Sha256::digest(payload)[..8])
}

fn hex_id(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}
impl Cursor<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], FormatError> {
        let end = self.at.saturating_add(n);
        if end > self.b.len() {
            return Err(FormatError::Header(
                "arrays shorter than the header says".into(),
            ));
        }
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn f32s(&mut self, n: usize) -> Result<Vec<f32>, FormatError> {
        Ok(self
            .take(n.saturating_mul(4))?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    fn u32s(&mut self, n: usize) -> Result<Vec<u32>, FormatError> {
        Ok(self
            .take(n.saturating_mul(4))?
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

fn triples<T: Copy>(v: Vec<T>) -> Vec<[T; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// Checks that the header's landmark tables and lip geometry point at triangles and vertices
/// the model has (using the model indexes with them).
fn check_indices(h: &Header, nv: usize, nt: usize) -> Result<(), FormatError> {
    let bad = |what: &str| FormatError::Header(format!("{what} index out of range"));
    for (scheme, table) in &h.landmarks {
        if table.iter().flatten().any(|p| p.triangle as usize >= nt) {
            return Err(bad(&format!("landmark table {scheme:?}: triangle")));
        }
    }
    let l = &h.lips;
    let vertices = l
        .upper_triangles
        .iter()
        .chain(&l.lower_triangles)
        .flatten()
        .chain(&l.corners)
        .chain(&l.midline)
        .chain(&l.lower_incisors);
    if vertices.into_iter().any(|&v| v as usize >= nv) {
        return Err(bad("lip geometry vertex"));
    }
    Ok(())
}

/// Parses a model file's bytes, checking magic, version, length and checksum.
pub fn read(bytes: &[u8]) -> Result<SpeechModel, FormatError> {
    if bytes.len() < 20 {
        // Too short for the header: a cut model file if what there is begins like one.
        let n = bytes.len().min(MAGIC.len());
        if !bytes.is_empty() && bytes[..n] != MAGIC[..n] {
            return Err(FormatError::Magic);
        }
        return Err(FormatError::Truncated {
            got: bytes.len(),
            expected: 20,
        });
    }
    if &bytes[..8] != MAGIC {
        return Err(FormatError::Magic);
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if !(OLDEST_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(FormatError::Version {
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
    let expected = 20usize.saturating_add(len).saturating_add(32);
    if bytes.len() != expected {
        return Err(FormatError::Truncated {
            got: bytes.len(),
            expected,
        });
    }
    let payload = &bytes[20..20 + len];
    let digest = &bytes[20 + len..];
    if Sha256::digest(payload).as_slice() != digest {
        return Err(FormatError::Checksum);
    }
    let mut c = Cursor { b: payload, at: 0 };
    let hl = u32::from_le_bytes(c.take(4)?.try_into().unwrap()) as usize;
    let h: Header =
        serde_json::from_slice(c.take(hl)?).map_err(|e| FormatError::Header(e.to_string()))?;
    let nv = h.n_vertices;
    let too_big = || FormatError::Header("n_vertices or n_triangles too large".into());
    let nv3 = nv.checked_mul(3).ok_or_else(too_big)?;
    let nt3 = h.n_triangles.checked_mul(3).ok_or_else(too_big)?;
    let mean = triples(c.f32s(nv3)?);
    let mut basis = Vec::new();
    for _ in 0..h.modes.len() {
        basis.push(triples(c.f32s(nv3)?));
    }
    if mean
        .iter()
        .chain(basis.iter().flatten())
        .flatten()
        .any(|v| !v.is_finite())
    {
        return Err(FormatError::Header(
            "the mean or the basis holds non-finite numbers".into(),
        ));
    }
    let triangles = triples(c.u32s(nt3)?);
    if triangles.iter().flatten().any(|&i| i as usize >= nv) {
        return Err(FormatError::Header("triangle index out of range".into()));
    }
    check_indices(&h, nv, triangles.len())?;
    let kinds = c
        .take(nv)?
        .iter()
        .map(|k| match k {
            1 => VertexKind::MouthInterior,
            2 => VertexKind::Teeth,
            _ => VertexKind::Skin,
        })
        .collect();
    let source_index = c.u32s(nv)?;
    let names = if version >= 2 {
        h.expressions
    } else {
        Vec::new()
    };
    let mut expressions = Vec::with_capacity(names.len());
    for name in names {
        let basis = triples(c.f32s(nv3)?);
        if basis.iter().flatten().any(|v| !v.is_finite()) {
            return Err(FormatError::Header(format!(
                "expression {name:?} holds non-finite numbers"
            )));
        }
        expressions.push(ExpressionMode { name, basis });
    }
    Ok(SpeechModel {
        // The payload's digest, just checked: its first 8 bytes are `id_of(payload)`, without
        // hashing the payload a second time.
        id: hex_id(&digest[..8]),
        modes: h.modes,
        mean,
        basis,
        rest: h.rest,
        triangles,
        landmarks: h.landmarks,
        kinds,
        source_index,
        lips: h.lips,
        report: h.report,
        expressions,
    })
}

/// Writes a model file atomically (temporary file in the same folder, then rename).
pub fn write_file(m: &SpeechModel, path: &std::path::Path) -> Result<(), FormatError> {
    let bytes = to_bytes(m);
    crate::atomic::write_atomic(path, &bytes)
        .map_err(|e| FormatError::Write(path.display().to_string(), e))
}

/// The id a model would get when written.
pub fn content_id(m: &SpeechModel) -> String {
    let b = to_bytes(m);
    id_of(&b[20..b.len() - 32])
}
