//! Subject files (`fsp adapt`'s output): a speaker's adapted shape, pose and texture.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use fsp_core::adapt::Subject;
use fsp_core::SpeechModel;
use image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::track_file::OutputError;

/// Format name written in subject files.
pub const SUBJECT_FORMAT: &str = "fsp-subject";
/// Version of the subject file format.
pub const SUBJECT_VERSION: u32 = 1;
/// `format` of the compact subject a track JSON carries ([`SubjectFile::to_embedded`]).
pub const EMBEDDED_FORMAT: &str = "fsp-subject-embedded";

/// A subject file that cannot be read, naming it and the fix.
#[derive(Debug, thiserror::Error)]
pub enum SubjectFileError {
    #[error("subject file {path}: {message}")]
    Subject { path: PathBuf, message: String },
    #[error(transparent)]
    Output(#[from] OutputError),
}

type Result<T> = std::result::Result<T, SubjectFileError>;

/// Where a subject came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubjectOrigin {
    /// The video or image it was adapted on.
    pub source: String,
    /// The frame of `source`.
    pub frame: usize,
    /// The landmarks file used.
    pub landmarks: String,
}

/// A subject with the texture it is rendered with: everything tracking needs besides the model.
#[derive(Debug, Clone, PartialEq)]
pub struct SubjectFile {
    pub subject: Subject,
    /// The frame the subject's uvs point into.
    pub texture: RgbImage,
    pub origin: SubjectOrigin,
}

#[derive(Serialize, Deserialize)]
struct RawSubjectFile {
    format: String,
    version: u32,
    fsp_version: String,
    origin: SubjectOrigin,
    /// The texture as a base64 PNG.
    texture_png: String,
    subject: Subject,
}

impl SubjectFile {
    /// The JSON text (the texture embedded as a base64 PNG).
    pub fn to_json_string(&self) -> String {
        let mut png = Vec::new();
        image::DynamicImage::ImageRgb8(self.texture.clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("PNG encoding to memory");
        let raw = RawSubjectFile {
            format: SUBJECT_FORMAT.into(),
            version: SUBJECT_VERSION,
            fsp_version: env!("CARGO_PKG_VERSION").into(),
            origin: self.origin.clone(),
            texture_png: base64::engine::general_purpose::STANDARD.encode(png),
            subject: self.subject.clone(),
        };
        serde_json::to_string(&raw).expect("subject serialises")
    }

    /// The subject in the compact form a track JSON carries as `meta.subject.embedded` (see
    /// [`SubjectFile::from_track_meta`]): the mean shape and uvs as base64 little-endian f32,
    /// and the texture cut to the face (the uvs' bounds and 8 px) as a JPEG (quality 90), a few
    /// hundred kB instead of a subject file's few MB. Enough to draw the subject (`fsp render`,
    /// `fsp export gltf --mesh subject`); for tracking other clips save it with `fsp adapt`.
    pub fn to_embedded(&self) -> serde_json::Value {
        let b64 = |v: &[f32]| {
            let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            base64::engine::general_purpose::STANDARD.encode(bytes)
        };
        let (w, h) = self.texture.dimensions();
        let mut b = [
            f32::INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NEG_INFINITY,
        ];
        for uv in &self.subject.uv {
            let (x, y) = (uv[0] * w as f32, uv[1] * h as f32);
            b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
        }
        let x0 = (b[0] - 8.0).floor().clamp(0.0, w as f32 - 1.0) as u32;
        let y0 = (b[1] - 8.0).floor().clamp(0.0, h as f32 - 1.0) as u32;
        let x1 = ((b[2] + 8.0).ceil() as i64).clamp(x0 as i64 + 1, w as i64) as u32;
        let y1 = ((b[3] + 8.0).ceil() as i64).clamp(y0 as i64 + 1, h as i64) as u32;
        let crop = image::imageops::crop_imm(&self.texture, x0, y0, x1 - x0, y1 - y0).to_image();
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode_image(&crop)
            .expect("JPEG encoding to memory");
        let mut subject = serde_json::to_value(&self.subject).expect("subject serialises");
        let obj = subject.as_object_mut().expect("an object");
        obj.remove("mean");
        obj.remove("uv");
        serde_json::json!({
            "format": EMBEDDED_FORMAT,
            "version": SUBJECT_VERSION,
            "origin": self.origin,
            "subject": subject,
            "mean_f32le": b64(self.subject.mean.as_flattened()),
            "uv_f32le": b64(self.subject.uv.as_flattened()),
            "texture_jpeg": base64::engine::general_purpose::STANDARD.encode(jpeg),
            "texture_origin": [x0, y0],
        })
    }

    /// The subject a track JSON carries in `meta.subject.embedded` (written by `fsp track
    /// --json` and `fsp batch`): its texture the frame's face crop, in a frame of the camera's
    /// size that is black elsewhere, so that it saves as a subject file; the error is a message
    /// without the path.
    pub fn from_track_meta(
        meta: &crate::track_file::TrackMeta,
        model: &SpeechModel,
    ) -> std::result::Result<SubjectFile, String> {
        let v = meta.subject.get("embedded").ok_or_else(|| {
            "holds no subject (it was not written by `fsp track --json` or `fsp batch` of this version): pass the subject with --subject S.json (from `fsp adapt`), or track the video again".to_string()
        })?;
        Self::from_embedded(v, model).map_err(|e| {
            format!("has a damaged subject ({e}): track the video again, or pass --subject S.json")
        })
    }

    fn from_embedded(
        v: &serde_json::Value,
        model: &SpeechModel,
    ) -> std::result::Result<SubjectFile, String> {
        if v.get("format").and_then(|f| f.as_str()) != Some(EMBEDDED_FORMAT)
            || v.get("version").and_then(|f| f.as_u64()) != Some(SUBJECT_VERSION as u64)
        {
            return Err(format!("not {EMBEDDED_FORMAT:?} version {SUBJECT_VERSION}"));
        }
        let text = |k: &str| {
            v.get(k)
                .and_then(|s| s.as_str())
                .ok_or_else(|| format!("no {k}"))
        };
        let floats = |k: &str| -> std::result::Result<Vec<f32>, String> {
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(text(k)?)
                .map_err(|e| format!("{k}: {e}"))?;
            if bytes.len() % 4 != 0 {
                return Err(format!(
                    "{k}: {} bytes is not a whole number of f32",
                    bytes.len()
                ));
            }
            Ok(bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        };
        let (mean, uv) = (floats("mean_f32le")?, floats("uv_f32le")?);
        let n = model.mean.len();
        if mean.len() != 3 * n || uv.len() != 2 * n {
            return Err(format!(
                "{} mean values and {} uv values for a model of {n} vertices",
                mean.len(),
                uv.len()
            ));
        }
        let mut subject = v.get("subject").cloned().ok_or("no subject")?;
        let obj = subject.as_object_mut().ok_or("subject is not an object")?;
        obj.insert("mean".into(), serde_json::json!([]));
        obj.insert("uv".into(), serde_json::json!([]));
        let mut subject: Subject = serde_json::from_value(subject).map_err(|e| e.to_string())?;
        if subject.model_id != model.id {
            return Err(format!(
                "made with model {}, this fsp uses model {}",
                subject.model_id, model.id
            ));
        }
        let origin: SubjectOrigin = v
            .get("origin")
            .cloned()
            .ok_or("no origin")
            .and_then(|o| serde_json::from_value(o).map_err(|_| "a bad origin"))?;
        let jpeg = base64::engine::general_purpose::STANDARD
            .decode(text("texture_jpeg")?)
            .map_err(|e| format!("texture: {e}"))?;
        let reader = || {
            image::ImageReader::with_format(std::io::Cursor::new(&jpeg), image::ImageFormat::Jpeg)
        };
        let (w, h) = reader().into_dimensions().map_err(|e| e.to_string())?;
        if w == 0 || h == 0 || w > subject.camera.width || h > subject.camera.height {
            return Err(format!(
                "a {w}x{h} texture for a {}x{} camera",
                subject.camera.width, subject.camera.height
            ));
        }
        let crop = reader().decode().map_err(|e| e.to_string())?.into_rgb8();
        let o: [u32; 2] = v
            .get("texture_origin")
            .cloned()
            .and_then(|o| serde_json::from_value(o).ok())
            .ok_or("no texture_origin")?;
        if o[0] + w > subject.camera.width || o[1] + h > subject.camera.height {
            return Err(format!(
                "a {w}x{h} texture at ({}, {}) outside its {}x{} camera",
                o[0], o[1], subject.camera.width, subject.camera.height
            ));
        }
        // The face crop back in a frame of the camera's size (black elsewhere), so that the uvs
        // stay the whole frame's and the subject saves as a file `fsp adapt` would write.
        let mut texture = RgbImage::new(subject.camera.width, subject.camera.height);
        image::imageops::replace(&mut texture, &crop, i64::from(o[0]), i64::from(o[1]));
        subject.mean = mean.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        subject.uv = uv.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        let finite = subject.mean.iter().flatten().all(|x| x.is_finite())
            && subject.uv.iter().flatten().all(|x| x.is_finite());
        if !finite {
            return Err("non-finite numbers".into());
        }
        Ok(SubjectFile {
            subject,
            texture,
            origin,
        })
    }

    /// Writes the file atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let mut text = self.to_json_string();
        text.push('\n');
        write_atomic(path.as_ref(), text.as_bytes())?;
        Ok(())
    }

    /// Reads a subject file and checks it belongs to `model`.
    pub fn load(path: impl AsRef<Path>, model: &SpeechModel) -> Result<SubjectFile> {
        let path = path.as_ref();
        let bad = |message: String| SubjectFileError::Subject {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                bad("does not exist: check the path, or make one with `fsp adapt`".into())
            } else {
                bad(format!("cannot be read: {e}"))
            }
        })?;
        Self::from_json_str(&text, model).map_err(bad)
    }

    /// Parses [`SubjectFile::to_json_string`]'s text; the error is a message without the path.
    pub fn from_json_str(
        text: &str,
        model: &SpeechModel,
    ) -> std::result::Result<SubjectFile, String> {
        let raw: RawSubjectFile = serde_json::from_str(text)
            .map_err(|e| format!("is not an fsp subject file ({e}); make one with `fsp adapt`"))?;
        if raw.format != SUBJECT_FORMAT || raw.version != SUBJECT_VERSION {
            return Err(format!(
                "is format {:?} version {}, this fsp reads {SUBJECT_FORMAT:?} version {SUBJECT_VERSION}: adapt the subject again with `fsp adapt`",
                raw.format, raw.version
            ));
        }
        let s = &raw.subject;
        if s.model_id != model.id {
            return Err(format!(
                "was made with model {}, this fsp uses model {}: adapt the subject again with `fsp adapt`",
                s.model_id, model.id
            ));
        }
        let n = model.mean.len();
        if s.mean.len() != n || s.uv.len() != n {
            return Err(format!(
                "has {} vertices ({} uvs), the model has {n}: the file is damaged; adapt again",
                s.mean.len(),
                s.uv.len()
            ));
        }
        let finite = s.mean.iter().flatten().all(|v| v.is_finite())
            && s.uv.iter().flatten().all(|v| v.is_finite())
            && s.pose.rotation.iter().all(|v| v.is_finite())
            && s.pose.translation.iter().all(|v| v.is_finite());
        if !finite {
            return Err("holds non-finite numbers: the file is damaged; adapt again".into());
        }
        let png = base64::engine::general_purpose::STANDARD
            .decode(raw.texture_png.trim())
            .map_err(|e| format!("has a damaged texture ({e}); adapt again"))?;
        let damaged = |e: image::ImageError| format!("has a damaged texture ({e}); adapt again");
        let reader =
            || image::ImageReader::with_format(std::io::Cursor::new(&png), image::ImageFormat::Png);
        // The size first, from the PNG header: a damaged file must not make fsp decode (and
        // allocate) a texture of any size it claims.
        let size = reader().into_dimensions().map_err(damaged)?;
        if size != (s.camera.width, s.camera.height) {
            return Err(format!(
                "has a {size:?} texture for a {}x{} camera: the file is damaged; adapt again",
                s.camera.width, s.camera.height
            ));
        }
        let texture = reader().decode().map_err(damaged)?.into_rgb8();
        Ok(SubjectFile {
            subject: raw.subject,
            texture,
            origin: raw.origin,
        })
    }
}
