//! The synthetic head: ICT-FaceKit's whole renderable mesh (face, back of the head, mouth socket,
//! eye sockets, gums, tongue and teeth — far more than the tracking mesh), one identity, the
//! expression displacements the generator drives, and per-vertex texture coordinates into the
//! texture atlas (a face photo plus solid swatches for the inside of the mouth).
//!
//! The compact file format (`assets/synth-head.bin`, embedded as [`SynthHead::builtin`]) is
//! little-endian:
//!
//! ```text
//! "FSPHEAD\0"  u32 version  u64 payload length  u64 FNV-1a-64 of the payload
//! payload: i32 identity (−1 = none)  u32 vertices  u32 triangles  u32 expressions
//!          u32 atlas width  u32 atlas height
//!          neutral, identity delta: f32 quantum (mm) + vertices × 3 i16
//!          uv: vertices × 2 u16 (value / 65535)
//!          triangles: triangles × 3 u16
//!          each expression: u8 name length, name, f32 quantum, u32 count,
//!                           count × (u16 vertex, 3 i16)   (vertices that move)
//! ```
use std::sync::OnceLock;

use fsp_core::ict::{regions, IctData};
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use image::{Rgba, RgbaImage};

use super::SynthError;

/// The expressions (ICT names) the generator drives, in the order of [`SynthHead::expressions`].
/// `mouthClose` closes the lips against `jawOpen` (bilabials), the roll/shrug/upper-up set makes
/// labiodentals; smile, left/right and the one-sided pairs move the face outside the model's
/// four-mode subspace.
pub const EXPRESSIONS: [&str; 18] = [
    "jawOpen",
    "mouthClose",
    "mouthPucker",
    "mouthFunnel",
    "mouthRollLower",
    "mouthShrugLower",
    "mouthUpperUp_L",
    "mouthUpperUp_R",
    "mouthStretch_L",
    "mouthStretch_R",
    "mouthLowerDown_L",
    "mouthLowerDown_R",
    "mouthSmile_L",
    "mouthSmile_R",
    "mouthLeft",
    "mouthRight",
    "mouthPress_L",
    "mouthPress_R",
];

/// Weight of `mouthPress_L`/`_R` in the rest shape (crates/fsp-core/data/visemes.toml).
pub const REST_PRESS: f32 = 0.15;

/// The face photo of the default head (scikit-image's astronaut, NASA, public domain).
pub const ASTRONAUT_PNG: &[u8] = include_bytes!("../../../assets/astronaut.png");
/// MediaPipe FaceMesh landmarks of [`ASTRONAUT_PNG`].
pub const ASTRONAUT_LANDMARKS_JSON: &str = include_str!("../../../assets/astronaut.landmarks.json");
/// The default head (identity 0), made by [`write_builtin_head`].
pub const DEFAULT_HEAD_BYTES: &[u8] = include_bytes!("../../../assets/synth-head.bin");

const MAGIC: &[u8; 8] = b"FSPHEAD\0";
const VERSION: u32 = 1;
/// Height of the swatch strip under the photo in the atlas.
const STRIP: u32 = 32;

/// Solid colours of the parts of the head the photo does not show (linear RGB, [0, 1]).
pub const MOUTH_SOCKET_RGB: [f32; 3] = [0.38, 0.07, 0.08];
/// Gums and tongue.
pub const GUMS_RGB: [f32; 3] = [0.80, 0.42, 0.45];
/// Teeth.
pub const TEETH_RGB: [f32; 3] = [0.90, 0.87, 0.78];

/// What a vertex of the head is, by ICT's index ranges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Face, back of the head and the eye sockets: textured with the photo.
    Skin,
    MouthSocket,
    Gums,
    Teeth,
}

/// The part of ICT vertex `v`.
pub fn part_of(v: usize) -> Part {
    if regions::MOUTH_SOCKET.contains(&v) {
        Part::MouthSocket
    } else if regions::GUMS_TONGUE.contains(&v) {
        Part::Gums
    } else if regions::TEETH.contains(&v) {
        Part::Teeth
    } else {
        Part::Skin
    }
}

/// One expression's displacement (mm, model frame) per head vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct Expression {
    pub name: String,
    pub delta: Vec<[f32; 3]>,
}

/// The synthetic head. Vertex `v` is ICT vertex `v` (0..[`regions::RENDERABLE_END`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SynthHead {
    /// ICT identity mode applied (weight 1), or None for ICT's generic head.
    pub identity: Option<usize>,
    /// ICT's generic neutral, mm, model frame.
    pub neutral: Vec<[f32; 3]>,
    /// The identity's displacement from the generic neutral (zeros when `identity` is None).
    pub identity_delta: Vec<[f32; 3]>,
    /// Triangles whose corners all lie in 0..RENDERABLE_END.
    pub triangles: Vec<[u32; 3]>,
    /// The displacements of [`EXPRESSIONS`], in that order.
    pub expressions: Vec<Expression>,
    /// Per-vertex texture coordinates into [`atlas`] (\[0, 1\], origin top-left).
    pub uv: Vec<[f32; 2]>,
    /// Size (w, h) of the atlas the uvs were made for.
    pub atlas_size: (u32, u32),
}

/// The texture atlas: `photo` on top, a strip of solid swatches (mouth socket, gums, teeth) below.
pub fn atlas(photo: &RgbaImage) -> RgbaImage {
    let (w, h) = photo.dimensions();
    let mut out = RgbaImage::from_pixel(w, h + STRIP, Rgba([0, 0, 0, 255]));
    image::imageops::replace(&mut out, photo, 0, 0);
    for (k, c) in [MOUTH_SOCKET_RGB, GUMS_RGB, TEETH_RGB].iter().enumerate() {
        let px = Rgba([
            (c[0] * 255.0).round() as u8,
            (c[1] * 255.0).round() as u8,
            (c[2] * 255.0).round() as u8,
            255,
        ]);
        for y in h..h + STRIP {
            for x in (k as u32 * w / 3)..((k as u32 + 1) * w / 3) {
                out.put_pixel(x, y, px);
            }
        }
    }
    out
}

/// The uv of the centre of swatch `k` (0 socket, 1 gums, 2 teeth) of an atlas of `size`.
fn swatch_uv(k: u32, size: (u32, u32)) -> [f32; 2] {
    let h = size.1;
    [
        (k as f32 + 0.5) / 3.0,
        ((h - STRIP) as f32 + STRIP as f32 / 2.0) / h as f32,
    ]
}

/// The default photo (decoded [`ASTRONAUT_PNG`]) and its landmarks.
pub fn astronaut() -> (RgbaImage, Landmarks) {
    let photo = image::load_from_memory(ASTRONAUT_PNG)
        .expect("the embedded astronaut photo is a PNG (tested)")
        .to_rgba8();
    let lm = Landmarks::from_json_str(ASTRONAUT_LANDMARKS_JSON)
        .expect("the embedded astronaut landmarks are valid (tested)");
    (photo, lm)
}

/// The atlas of the built-in head (made once).
pub fn builtin_atlas() -> &'static RgbaImage {
    static A: OnceLock<RgbaImage> = OnceLock::new();
    A.get_or_init(|| atlas(&astronaut().0))
}

/// Writes the built-in head asset (identity 0, the astronaut photo) from the ICT-FaceKit folder:
/// `FSP_REGEN_SYNTH_HEAD=1 cargo test -p fsp-synth --test synth_head -- --ignored regenerate`.
pub fn write_builtin_head(
    ict_dir: &std::path::Path,
    out: &std::path::Path,
) -> Result<(), SynthError> {
    let ict = IctData::load(ict_dir).map_err(|e| SynthError::Head(e.to_string()))?;
    let (photo, lm) = astronaut();
    let head = SynthHead::from_ict(&ict, Some(0), SpeechModel::builtin(), &photo, &lm)?;
    fsp_io::write_atomic(out, &head.to_bytes())?;
    Ok(())
}

/// 2-D similarity (s, R, t) minimising Σ |s R p + t − q|² (Umeyama), as (a, b, tx, ty) with
/// q = [a −b; b a] p + t.
fn similarity_2d(p: &[[f64; 2]], q: &[[f64; 2]]) -> [f64; 4] {
    let n = p.len() as f64;
    let mp = [0, 1].map(|k| p.iter().map(|v| v[k]).sum::<f64>() / n);
    let mq = [0, 1].map(|k| q.iter().map(|v| v[k]).sum::<f64>() / n);
    let (mut sxx, mut sxy, mut pp) = (0.0, 0.0, 0.0);
    for (a, b) in p.iter().zip(q) {
        let (px, py) = (a[0] - mp[0], a[1] - mp[1]);
        let (qx, qy) = (b[0] - mq[0], b[1] - mq[1]);
        sxx += px * qx + py * qy;
        sxy += px * qy - py * qx;
        pp += px * px + py * py;
    }
    let (a, b) = (sxx / pp, sxy / pp);
    [
        a,
        b,
        mq[0] - (a * mp[0] - b * mp[1]),
        mq[1] - (b * mp[0] + a * mp[1]),
    ]
}

impl SynthHead {
    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.neutral.len()
    }

    /// The built-in head (identity 0, astronaut texture), parsed once from [`DEFAULT_HEAD_BYTES`].
    pub fn builtin() -> &'static SynthHead {
        static H: OnceLock<SynthHead> = OnceLock::new();
        H.get_or_init(|| {
            SynthHead::from_bytes(DEFAULT_HEAD_BYTES)
                .expect("the embedded synth head is valid (tested)")
        })
    }

    /// Index of an expression of [`EXPRESSIONS`].
    pub fn expression_index(name: &str) -> Option<usize> {
        EXPRESSIONS.iter().position(|e| *e == name)
    }

    /// The head from ICT-FaceKit: `identity` (an index into `ict.identities`, weight 1), the
    /// photo mapped on by a frontal projection, fitted by a 2-D similarity from the model's
    /// MediaPipe landmark points (on this head at rest) to the photo's landmarks.
    pub fn from_ict(
        ict: &IctData,
        identity: Option<usize>,
        model: &SpeechModel,
        photo: &RgbaImage,
        photo_landmarks: &Landmarks,
    ) -> Result<SynthHead, SynthError> {
        let n = regions::RENDERABLE_END;
        let f = |v: &[[f64; 3]]| -> Vec<[f32; 3]> {
            v[..n].iter().map(|p| p.map(|c| c as f32)).collect()
        };
        let neutral = f(&ict.neutral);
        let identity_delta = match identity {
            None => vec![[0.0; 3]; n],
            Some(k) => f(ict.identities.get(k).ok_or_else(|| {
                SynthError::Head(format!(
                    "identity {k} does not exist: ICT has {} identity modes",
                    ict.identities.len()
                ))
            })?),
        };
        let triangles: Vec<[u32; 3]> = ict
            .triangles
            .iter()
            .filter(|t| t.iter().all(|&v| (v as usize) < n))
            .copied()
            .collect();
        let mut expressions = Vec::new();
        for name in EXPRESSIONS {
            let d = ict
                .expression(name)
                .ok_or_else(|| SynthError::Head(format!("ICT data lacks expression {name}")))?;
            expressions.push(Expression {
                name: name.to_string(),
                delta: f(&d),
            });
        }
        let mut head = SynthHead {
            identity,
            neutral,
            identity_delta,
            triangles,
            expressions,
            uv: vec![[0.0; 2]; n],
            atlas_size: (photo.width(), photo.height() + STRIP),
        };
        head.map_photo(model, photo.dimensions(), photo_landmarks)?;
        Ok(head)
    }

    /// Sets the uvs: a frontal projection of the rest shape onto the photo (skin), swatches for
    /// the inside of the mouth.
    fn map_photo(
        &mut self,
        model: &SpeechModel,
        photo_size: (u32, u32),
        lm: &Landmarks,
    ) -> Result<(), SynthError> {
        let rest = self.rest_shape();
        let table = model
            .landmark_map(lm.scheme.name())
            .ok_or_else(|| SynthError::Head(format!("the model has no {} table", lm.scheme)))?;
        let points = lm
            .frame(0)
            .ok_or_else(|| SynthError::Head("the photo landmarks hold no face".into()))?;
        let (mut p, mut q) = (Vec::new(), Vec::new());
        for (sp, &photo_pt) in table.iter().zip(points) {
            let Some(x) = sp.and_then(|sp| surface_point_on_head(model, &rest, &sp)) else {
                continue;
            };
            p.push([x[0] as f64, x[1] as f64]);
            q.push(photo_pt);
        }
        if p.len() < 10 {
            return Err(SynthError::Head(format!(
                "only {} photo landmarks have a point on the mesh",
                p.len()
            )));
        }
        let [a, b, tx, ty] = similarity_2d(&p, &q);
        let (w, h) = (photo_size.0 as f64, (photo_size.1 + STRIP) as f64);
        for (v, uv) in self.uv.iter_mut().enumerate() {
            *uv = match part_of(v) {
                Part::Skin => {
                    let [x, y, _] = rest[v].map(|c| c as f64);
                    let (u, vv) = (a * x - b * y + tx, b * x + a * y + ty);
                    // Keep skin inside the photo rows (clamp-to-edge would reach the swatches).
                    let vv = vv.clamp(0.0, photo_size.1 as f64 - 1.0);
                    [(u / w) as f32, (vv / h) as f32]
                }
                Part::MouthSocket => swatch_uv(0, self.atlas_size),
                Part::Gums => swatch_uv(1, self.atlas_size),
                Part::Teeth => swatch_uv(2, self.atlas_size),
            };
        }
        Ok(())
    }

    /// The head's neutral: generic neutral + identity.
    pub fn neutral_shape(&self) -> Vec<[f32; 3]> {
        add_scaled(&self.neutral, &self.identity_delta, 1.0)
    }

    /// The rest shape: neutral + identity + mouthPress [`REST_PRESS`] (both sides).
    pub fn rest_shape(&self) -> Vec<[f32; 3]> {
        let mut w = [0.0f32; EXPRESSIONS.len()];
        w[16] = REST_PRESS;
        w[17] = REST_PRESS;
        self.shape(&w)
    }

    /// Neutral + identity + Σ_e w_e Δ_e with `weights` per [`EXPRESSIONS`].
    pub fn shape(&self, weights: &[f32]) -> Vec<[f32; 3]> {
        let mut x = self.neutral_shape();
        for (e, &w) in self.expressions.iter().zip(weights) {
            if w != 0.0 {
                for (p, d) in x.iter_mut().zip(&e.delta) {
                    for c in 0..3 {
                        p[c] += w * d[c];
                    }
                }
            }
        }
        x
    }

    /// The compact file bytes (see the module docs).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut p = Vec::new();
        p.extend(self.identity.map_or(-1i32, |k| k as i32).to_le_bytes());
        for v in [
            self.n_vertices(),
            self.triangles.len(),
            self.expressions.len(),
            self.atlas_size.0 as usize,
            self.atlas_size.1 as usize,
        ] {
            p.extend((v as u32).to_le_bytes());
        }
        for arr in [&self.neutral, &self.identity_delta] {
            let q = quantum(arr.iter());
            p.extend(q.to_le_bytes());
            for v in arr.iter() {
                for c in v {
                    p.extend(quantise(*c, q).to_le_bytes());
                }
            }
        }
        for uv in &self.uv {
            for c in uv {
                p.extend(((c.clamp(0.0, 1.0) * 65535.0).round() as u16).to_le_bytes());
            }
        }
        for t in &self.triangles {
            for &v in t {
                p.extend((v as u16).to_le_bytes());
            }
        }
        for e in &self.expressions {
            p.push(e.name.len() as u8);
            p.extend(e.name.as_bytes());
            let q = quantum(e.delta.iter());
            p.extend(q.to_le_bytes());
            let moving: Vec<usize> = (0..e.delta.len())
                .filter(|&v| e.delta[v].iter().any(|&c| quantise(c, q) != 0))
                .collect();
            p.extend((moving.len() as u32).to_le_bytes());
            for v in moving {
                p.extend((v as u16).to_le_bytes());
                for c in e.delta[v] {
                    p.extend(quantise(c, q).to_le_bytes());
                }
            }
        }
        let mut out = Vec::with_capacity(p.len() + 28);
        out.extend(MAGIC);
        out.extend(VERSION.to_le_bytes());
        out.extend((p.len() as u64).to_le_bytes());
        out.extend(fnv1a64(&p).to_le_bytes());
        out.extend(p);
        out
    }

    /// Parses [`SynthHead::to_bytes`]' format, checking the magic, version, length and checksum.
    pub fn from_bytes(bytes: &[u8]) -> Result<SynthHead, SynthError> {
        let bad = |m: &str| SynthError::Head(format!("not a synth head file: {m}"));
        if bytes.len() < 28 || &bytes[..8] != MAGIC {
            return Err(bad("bad magic (expected FSPHEAD)"));
        }
        let mut r = Reader {
            b: &bytes[8..28],
            at: 0,
        };
        let version = r.u32()?;
        if version != VERSION {
            return Err(bad(&format!(
                "version {version}, this build reads {VERSION}"
            )));
        }
        let len = r.u64()? as usize;
        let sum = r.u64()?;
        let payload = &bytes[28..];
        if payload.len() != len {
            return Err(bad(&format!(
                "payload is {} bytes, header says {len}",
                payload.len()
            )));
        }
        if fnv1a64(payload) != sum {
            return Err(bad("checksum mismatch (corrupt file)"));
        }
        let mut r = Reader { b: payload, at: 0 };
        let identity = usize::try_from(r.i32()?).ok();
        let n = r.u32()? as usize;
        let nt = r.u32()? as usize;
        let ne = r.u32()? as usize;
        let atlas_size = (r.u32()?, r.u32()?);
        let mut dense = || -> Result<Vec<[f32; 3]>, SynthError> {
            let q = r.f32()?;
            (0..n)
                .map(|_| Ok([r.i16()?, r.i16()?, r.i16()?].map(|c| c as f32 * q)))
                .collect()
        };
        let neutral = dense()?;
        let identity_delta = dense()?;
        let uv = (0..n)
            .map(|_| Ok([r.u16()?, r.u16()?].map(|c| c as f32 / 65535.0)))
            .collect::<Result<Vec<_>, SynthError>>()?;
        let triangles = (0..nt)
            .map(|_| Ok([r.u16()?, r.u16()?, r.u16()?].map(u32::from)))
            .collect::<Result<Vec<_>, SynthError>>()?;
        if triangles.iter().flatten().any(|&v| v as usize >= n) {
            return Err(bad("triangle index out of range"));
        }
        let mut expressions = Vec::with_capacity(ne);
        for _ in 0..ne {
            let l = r.u8()? as usize;
            let name = String::from_utf8(r.take(l)?.to_vec()).map_err(|_| bad("name not UTF-8"))?;
            let q = r.f32()?;
            let count = r.u32()? as usize;
            let mut delta = vec![[0.0f32; 3]; n];
            for _ in 0..count {
                let v = r.u16()? as usize;
                let d = [r.i16()?, r.i16()?, r.i16()?].map(|c| c as f32 * q);
                *delta.get_mut(v).ok_or_else(|| bad("vertex out of range"))? = d;
            }
            expressions.push(Expression { name, delta });
        }
        if r.at != payload.len() {
            return Err(bad("trailing bytes"));
        }
        let names: Vec<&str> = expressions.iter().map(|e| e.name.as_str()).collect();
        if names != EXPRESSIONS {
            return Err(bad(&format!(
                "expressions {names:?}, expected {EXPRESSIONS:?}"
            )));
        }
        Ok(SynthHead {
            identity,
            neutral,
            identity_delta,
            triangles,
            expressions,
            uv,
            atlas_size,
        })
    }
}

/// A model surface point (on the model's triangles) evaluated on a head shape through the
/// model's `source_index` (model vertex → ICT vertex = head vertex).
pub fn surface_point_on_head(
    model: &SpeechModel,
    head_shape: &[[f32; 3]],
    sp: &fsp_core::SurfacePoint,
) -> Option<[f32; 3]> {
    let t = model.triangles.get(sp.triangle as usize)?;
    let mut out = [0.0f32; 3];
    for (i, &mv) in t.iter().enumerate() {
        let hv = *model.source_index.get(mv as usize)? as usize;
        let p = head_shape.get(hv)?;
        for c in 0..3 {
            out[c] += sp.bary[i] * p[c];
        }
    }
    Some(out)
}

fn add_scaled(a: &[[f32; 3]], b: &[[f32; 3]], s: f32) -> Vec<[f32; 3]> {
    a.iter()
        .zip(b)
        .map(|(p, d)| [p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]])
        .collect()
}

/// Quantum (mm per step) of an i16 array covering the largest magnitude.
fn quantum<'a>(v: impl Iterator<Item = &'a [f32; 3]>) -> f32 {
    let m = v.flatten().fold(0.0f32, |m, c| m.max(c.abs()));
    (m / 32000.0).max(1e-6)
}

fn quantise(c: f32, q: f32) -> i16 {
    (c / q).round().clamp(-32767.0, 32767.0) as i16
}

fn fnv1a64(b: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &x in b {
        h ^= x as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], SynthError> {
        let s = self
            .b
            .get(self.at..self.at + n)
            .ok_or_else(|| SynthError::Head("not a synth head file: truncated".into()))?;
        self.at += n;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> Result<[u8; N], SynthError> {
        Ok(self.take(N)?.try_into().expect("N bytes"))
    }
    fn u8(&mut self) -> Result<u8, SynthError> {
        Ok(self.arr::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16, SynthError> {
        Ok(u16::from_le_bytes(self.arr()?))
    }
    fn i16(&mut self) -> Result<i16, SynthError> {
        Ok(i16::from_le_bytes(self.arr()?))
    }
    fn u32(&mut self) -> Result<u32, SynthError> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    fn i32(&mut self) -> Result<i32, SynthError> {
        Ok(i32::from_le_bytes(self.arr()?))
    }
    fn u64(&mut self) -> Result<u64, SynthError> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    fn f32(&mut self) -> Result<f32, SynthError> {
        Ok(f32::from_le_bytes(self.arr()?))
    }
}
