//! The whole job, from a video and landmarks (or a saved subject) to per-frame records: what the
//! `fsp` command line and the Python package call.
//!
//! 1. [`adapt_on_frame`]: adapt the model on one frame from its landmarks (paper §3.2), or load a
//!    [`SubjectFile`] saved earlier — optionally re-posed and re-textured on the new clip from
//!    its own landmarks ([`repose_on_frame`]), so that every clip of one speaker shares one
//!    μ_new.
//! 2. [`track_source`]: stream the frames through the [`Tracker`], re-initialising from the
//!    landmarks (when the file has them for later frames) after a lost frame, and return one
//!    [`FrameRecord`] per frame.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use fsp_core::adapt::{adapt, adapt_named, AdaptError, Subject};
use fsp_core::camera::{Camera, Pose};
use fsp_core::landmarks::{Landmarks, LandmarksError, Scheme};
use fsp_core::SpeechModel;
use fsp_render::{GpuContext, RenderError};
use image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::landmark_fit::{fit_landmarks, FitError, LandmarkFit, LandmarkFitOptions};
use crate::output::{write_atomic, FrameRecord, OutputError};
use crate::tracker::{BackendChoice, TrackError, Tracker, TrackerOptions};
use crate::video::{Frame, FrameRange, VideoError, VideoSource};

/// Format name written in subject files.
pub const SUBJECT_FORMAT: &str = "fsp-subject";
/// Version of the subject file format.
pub const SUBJECT_VERSION: u32 = 1;
/// `format` of the compact subject a track JSON carries ([`SubjectFile::to_embedded`]).
pub const EMBEDDED_FORMAT: &str = "fsp-subject-embedded";

/// What went wrong, naming the input and the fix.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error(transparent)]
    Landmarks(#[from] LandmarksError),
    #[error("adaptation failed: {0}")]
    Adapt(#[from] AdaptError),
    #[error("landmark fit failed: {0}")]
    Fit(#[from] FitError),
    #[error(transparent)]
    Track(#[from] TrackError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("the landmarks are for a {lw}x{lh} image but {what} is {w}x{h}: make the landmarks from this video")]
    LandmarkSize {
        what: String,
        lw: u32,
        lh: u32,
        w: u32,
        h: u32,
    },
    #[error(
        "the landmarks file has no entry for frame {0}: choose a frame it covers (frames {1})"
    )]
    NoLandmarkFrame(usize, String),
    #[error("the landmarks file marks frame {0} as having no face: choose another frame with --adapt-frame/--frame")]
    NoFace(usize),
    #[error("frame {frame} is past the end of {path} ({n} frames): choose an earlier frame")]
    FramePastEnd {
        frame: usize,
        path: PathBuf,
        n: usize,
    },
    #[error("subject file {path}: {message}")]
    Subject { path: PathBuf, message: String },
    #[error("the subject was adapted on a {sw}x{sh} video but {path} is {w}x{h}: adapt a subject on this video (fsp adapt), or give --landmarks too so it is re-posed on this clip")]
    SubjectSize {
        path: PathBuf,
        sw: u32,
        sh: u32,
        w: u32,
        h: u32,
    },
    #[error("multi-texture tracking: {0}")]
    Textures(String),
    #[error("synthetic sequence: {0}")]
    Synth(String),
    #[error("no frame in the range was decoded: check --start/--end against the video's length")]
    NoFrames,
}

type Result<T> = std::result::Result<T, PipelineError>;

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
    /// --json` and `fsp batch`), with its texture the face crop and the uvs pointing into it;
    /// the error is a message without the path.
    pub fn from_track_meta(
        meta: &crate::output::TrackMeta,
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
        let texture = reader().decode().map_err(|e| e.to_string())?.into_rgb8();
        let o: [u32; 2] = v
            .get("texture_origin")
            .cloned()
            .and_then(|o| serde_json::from_value(o).ok())
            .ok_or("no texture_origin")?;
        let (cw, ch) = (subject.camera.width as f32, subject.camera.height as f32);
        subject.mean = mean.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        // The uvs were of the whole frame; now of the crop.
        subject.uv = uv
            .chunks_exact(2)
            .map(|c| {
                [
                    (c[0] * cw - o[0] as f32) / w as f32,
                    (c[1] * ch - o[1] as f32) / h as f32,
                ]
            })
            .collect();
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
        let bad = |message: String| PipelineError::Subject {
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

/// The camera of a `width`×`height` video: focal `focal` px, or [`Camera::default_for`].
pub fn camera_for(width: u32, height: u32, focal: Option<f64>) -> Camera {
    match focal {
        Some(f) => Camera::with_focal(width, height, f),
        None => Camera::default_for(width, height),
    }
}

/// Decodes frame `index` of `source` (or takes it from [`VideoSource::remember`]).
pub fn read_frame(source: &VideoSource, index: usize) -> Result<Frame> {
    if let Some(frame) = source.remembered(index) {
        return Ok(frame);
    }
    let mut frames = source.frames(FrameRange::new(index, Some(index + 1)))?;
    match frames.next() {
        Some(frame) => Ok(frame?),
        None => Err(PipelineError::FramePastEnd {
            frame: index,
            path: source.path().to_path_buf(),
            n: source.info().estimated_frames().unwrap_or(0) as usize,
        }),
    }
}

/// Checks that `landmarks` were made on an image of `size`.
pub fn check_landmark_size(landmarks: &Landmarks, size: (u32, u32), what: &str) -> Result<()> {
    let [lw, lh] = landmarks.image_size;
    if (lw, lh) != size {
        return Err(PipelineError::LandmarkSize {
            what: what.into(),
            lw,
            lh,
            w: size.0,
            h: size.1,
        });
    }
    Ok(())
}

/// The points of `frame` (a one-image file gives its points for any frame).
pub fn landmarks_at(landmarks: &Landmarks, frame: usize) -> Result<&[[f64; 2]]> {
    if landmarks.single_image {
        return landmarks.frames[0]
            .1
            .as_deref()
            .ok_or(PipelineError::NoFace(frame));
    }
    match landmarks.frames.binary_search_by_key(&frame, |(f, _)| *f) {
        Ok(k) => landmarks.frames[k]
            .1
            .as_deref()
            .ok_or(PipelineError::NoFace(frame)),
        Err(_) => {
            let range = match (landmarks.frames.first(), landmarks.frames.last()) {
                (Some(a), Some(b)) => format!("{}..={}", a.0, b.0),
                _ => "none".into(),
            };
            Err(PipelineError::NoLandmarkFrame(frame, range))
        }
    }
}

/// Adapts `model` to `points` of `landmarks`' scheme.
pub fn adapt_points(
    model: &SpeechModel,
    landmarks: &Landmarks,
    points: &[[f64; 2]],
    camera: &Camera,
) -> Result<Subject> {
    Ok(match (landmarks.scheme, &landmarks.names) {
        (Scheme::Named, Some(names)) => adapt_named(model, names, points, camera)?,
        (scheme, _) => adapt(model, scheme.name(), points, camera)?,
    })
}

/// Fits FSP and pose of `subject` (or the model's mean) to `points` of `landmarks`.
pub fn fit_points(
    model: &SpeechModel,
    mean: Option<&[[f32; 3]]>,
    landmarks: &Landmarks,
    points: &[[f64; 2]],
    camera: &Camera,
    initial_pose: Option<Pose>,
) -> Result<LandmarkFit> {
    let options = LandmarkFitOptions {
        initial_pose,
        ..LandmarkFitOptions::default()
    };
    let fit = match (landmarks.scheme, &landmarks.names) {
        (Scheme::Named, Some(names)) => {
            let full = named_to_mediapipe478(names, points);
            fit_landmarks(model, mean, camera, "mediapipe478", &full, &options)?
        }
        (scheme, _) => fit_landmarks(model, mean, camera, scheme.name(), points, &options)?,
    };
    Ok(fit)
}

/// Named points spread into MediaPipe's 478-point order (NaN where no point is given).
fn named_to_mediapipe478(names: &[String], points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = vec![[f64::NAN; 2]; 478];
    for (name, q) in names.iter().zip(points) {
        if let Some(k) = fsp_core::landmarks::feature_index(name) {
            out[fsp_core::landmarks::MEDIAPIPE468_INDEX[k]] = *q;
        }
    }
    out
}

/// What adapting or re-posing on one frame starts from: the frame's landmark points, its image,
/// the camera, and where they came from.
struct FrameInput<'a> {
    points: &'a [[f64; 2]],
    image: RgbImage,
    camera: Camera,
    origin: SubjectOrigin,
}

fn frame_input<'a>(
    source: &VideoSource,
    landmarks: &'a Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<FrameInput<'a>> {
    let info = source.info();
    let name = source.path().display().to_string();
    check_landmark_size(landmarks, (info.width, info.height), &name)?;
    Ok(FrameInput {
        points: landmarks_at(landmarks, frame)?,
        image: read_frame(source, frame)?.image,
        camera: camera_for(info.width, info.height, focal),
        origin: SubjectOrigin {
            source: name,
            frame,
            landmarks: landmarks_path.display().to_string(),
        },
    })
}

/// Adapts a subject on frame `frame` of `source` from `landmarks`.
pub fn adapt_on_frame(
    model: &SpeechModel,
    source: &VideoSource,
    landmarks: &Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<SubjectFile> {
    let input = frame_input(source, landmarks, landmarks_path, frame, focal)?;
    let subject = adapt_points(model, landmarks, input.points, &input.camera)?;
    Ok(SubjectFile {
        subject,
        texture: input.image,
        origin: input.origin,
    })
}

/// Re-poses a saved subject on frame `frame` of another clip of the same speaker: its μ_new is
/// kept; pose and FSP are fitted to the clip's landmarks, and the texture is taken from that
/// frame (uvs: the fitted shape projected into it). Returns the subject and the fit.
pub fn repose_on_frame(
    model: &SpeechModel,
    saved: &SubjectFile,
    source: &VideoSource,
    landmarks: &Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<(SubjectFile, LandmarkFit)> {
    let FrameInput {
        points,
        image,
        camera,
        origin,
    } = frame_input(source, landmarks, landmarks_path, frame, focal)?;
    let fit = fit_points(
        model,
        Some(&saved.subject.mean),
        landmarks,
        points,
        &camera,
        None,
    )?;
    let shape = model.shape_with_mean_f64(&saved.subject.mean, &fit.fsp);
    let uv = shape
        .iter()
        .map(|x| {
            let q = fit.pose.project(&camera, *x);
            [
                (q[0] / f64::from(camera.width)) as f32,
                (q[1] / f64::from(camera.height)) as f32,
            ]
        })
        .collect();
    let mut subject = saved.subject.clone();
    subject.uv = uv;
    subject.pose = fit.pose;
    subject.camera = camera;
    subject.rms_px = fit.rms_px;
    Ok((
        SubjectFile {
            subject,
            texture: image,
            origin,
        },
        fit,
    ))
}

/// Which renderer tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendKind {
    /// A hardware GPU when wgpu finds one, else the CPU renderer (faster than a software
    /// Vulkan driver such as lavapipe).
    #[default]
    Auto,
    /// wgpu on whatever adapter it finds (lavapipe included); an error when none.
    Gpu,
    /// The CPU reference renderer.
    Cpu,
}

/// Makes the backend `kind` asks for; the string describes it.
pub fn make_backend(kind: BackendKind) -> Result<(BackendChoice, String)> {
    match kind {
        BackendKind::Cpu => Ok((BackendChoice::Cpu, "cpu".into())),
        BackendKind::Gpu => {
            let ctx = GpuContext::new()?;
            let d = format!("gpu: {}", ctx.describe());
            Ok((BackendChoice::Gpu(Box::new(ctx)), d))
        }
        BackendKind::Auto => match GpuContext::new() {
            Ok(ctx) if ctx.info.device_type != fsp_render::wgpu::DeviceType::Cpu => {
                let d = format!("gpu: {}", ctx.describe());
                Ok((BackendChoice::Gpu(Box::new(ctx)), d))
            }
            Ok(ctx) => Ok((
                BackendChoice::Cpu,
                format!("cpu (the only GPU adapter is software: {})", ctx.info.name),
            )),
            Err(e) => {
                // One line per process (a batch makes many trackers).
                static WARNED: std::sync::Once = std::sync::Once::new();
                WARNED.call_once(|| {
                    eprintln!(
                        "warning: tracking with the CPU renderer: {e} (--backend cpu chooses it \
                         without this warning)"
                    )
                });
                Ok((BackendChoice::Cpu, "cpu (no GPU adapter)".into()))
            }
        },
    }
}

/// Progress of [`track_source`]: frames done and the expected total.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub done: usize,
    pub total: Option<usize>,
}

/// What [`track_source`] did besides the records.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackSummary {
    pub frames: usize,
    pub lost: usize,
    /// Frames re-initialised from landmarks after a loss.
    pub reinitialised: usize,
    /// Multi-texture tracking: the references blended; empty with one texture.
    pub references: Vec<crate::photometric::ReferenceInfo>,
    /// Multi-texture tracking: frames lost in the first, single-texture pass.
    pub first_pass_lost: Option<usize>,
}

/// Finds landmarks on a frame after a lost one: returns one-image landmarks of that frame, or
/// None (no face, or none known for it).
pub type Relocator<'a> = dyn FnMut(&Frame) -> Option<Landmarks> + 'a;

/// A [`Relocator`] that reads per-frame landmarks from a file (one-image files give nothing:
/// their points belong to one frame only).
pub fn landmarks_file_relocator(l: &Landmarks) -> impl FnMut(&Frame) -> Option<Landmarks> + '_ {
    move |frame: &Frame| {
        if l.single_image {
            return None;
        }
        let points = l.frame(frame.index)?.to_vec();
        let mut one = Landmarks::image(l.scheme, l.image_size, points);
        one.names = l.names.clone();
        Some(one)
    }
}

/// Tracks frames `range` of `source` with `subject`; after a lost frame, asks `relocate` for
/// landmarks of each following frame and re-initialises from a landmark fit when it gives some.
pub fn track_source(
    model: &SpeechModel,
    source: &VideoSource,
    subject: &SubjectFile,
    initial: Option<(Pose, [f64; 4])>,
    range: FrameRange,
    options: TrackerOptions,
    backend: BackendChoice,
    mut relocate: Option<&mut Relocator<'_>>,
    mut progress: impl FnMut(Progress),
) -> Result<(Vec<FrameRecord>, TrackSummary)> {
    let info = source.info();
    let cam = subject.subject.camera;
    if (cam.width, cam.height) != (info.width, info.height) {
        return Err(PipelineError::SubjectSize {
            path: source.path().to_path_buf(),
            sw: cam.width,
            sh: cam.height,
            w: info.width,
            h: info.height,
        });
    }
    let mut tracker = Tracker::new(
        model,
        &subject.subject,
        &subject.texture,
        cam,
        backend,
        options,
    )?;
    let multi = tracker.options().textures.is_multi();
    let passes = if multi { 2 } else { 1 };
    let total = info.estimated_frames().map(|n| {
        let end = range.end.map_or(n as usize, |e| e.min(n as usize));
        passes * end.saturating_sub(range.start)
    });
    progress(Progress { done: 0, total });
    let mut first_pass_lost = None;
    let mut references = Vec::new();
    let mut done = 0;
    if let Some((pose, fsp)) = initial {
        tracker.reinit(pose, fsp);
    }
    if multi {
        let (first, s) = track_pass(
            model,
            source,
            subject,
            range,
            &mut tracker,
            relocate.as_deref_mut(),
            &mut |n| {
                progress(Progress {
                    done: done + n,
                    total,
                })
            },
        )?;
        done += s.frames;
        first_pass_lost = Some(s.lost);
        let textures = tracker.options().textures.clone();
        let refs = crate::multitex::build_references(
            model,
            &subject.subject,
            &subject.texture,
            subject.origin.frame,
            &first,
            &textures,
            |i| {
                read_frame(source, i)
                    .map(|f| f.image)
                    .map_err(|e| e.to_string())
            },
        )
        .map_err(PipelineError::Textures)?;
        references = tracker.start_blended_pass(refs, initial)?;
    }
    let (records, mut summary) = track_pass(
        model,
        source,
        subject,
        range,
        &mut tracker,
        relocate,
        &mut |n| {
            progress(Progress {
                done: done + n,
                total,
            })
        },
    )?;
    summary.references = references;
    summary.first_pass_lost = first_pass_lost;
    Ok((records, summary))
}

/// One pass of [`track_source`] over `range`; `progress` gets the frames done.
fn track_pass(
    model: &SpeechModel,
    source: &VideoSource,
    subject: &SubjectFile,
    range: FrameRange,
    tracker: &mut Tracker,
    mut relocate: Option<&mut Relocator<'_>>,
    progress: &mut dyn FnMut(usize),
) -> Result<(Vec<FrameRecord>, TrackSummary)> {
    let cam = subject.subject.camera;
    let mut records = Vec::new();
    let mut summary = TrackSummary::default();
    let mut previous_lost = false;
    for frame in source.frames(range)? {
        let frame = frame?;
        if previous_lost {
            if let Some(find) = relocate.as_mut() {
                if let Some(l) = find(&frame) {
                    let start = crate::photometric::pose_of(&tracker.params());
                    let fit = landmarks_at(&l, frame.index).and_then(|points| {
                        fit_points(
                            model,
                            Some(&subject.subject.mean),
                            &l,
                            points,
                            &cam,
                            Some(start),
                        )
                    });
                    if let Ok(fit) = fit {
                        tracker.reinit(fit.pose, fit.fsp);
                        summary.reinitialised += 1;
                    }
                }
            }
        }
        let result = tracker.step(&frame.image)?;
        previous_lost = result.lost;
        summary.lost += usize::from(result.lost);
        summary.frames += 1;
        records.push(result.to_record(model, &subject.subject.mean, frame.index, frame.time_s));
        progress(summary.frames);
    }
    if records.is_empty() {
        return Err(PipelineError::NoFrames);
    }
    Ok((records, summary))
}

/// Checks that a file can be created at `path` (its folder exists and is writable) before long
/// work starts; leaves nothing behind.
pub fn check_writable(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let err = |source: std::io::Error| {
        PipelineError::Output(OutputError::Write {
            path: path.to_path_buf(),
            source,
        })
    };
    if path.is_dir() {
        return Err(err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "it is a folder, not a file",
        )));
    }
    if !dir.is_dir() {
        // Name the part of the path that is wrong rather than the probe file's name.
        let existing = dir
            .ancestors()
            .find(|a| !a.as_os_str().is_empty() && a.exists());
        let message = match existing {
            Some(a) if !a.is_dir() => format!("{} is a file, not a folder", a.display()),
            _ => format!("the folder {} does not exist", dir.display()),
        };
        return Err(err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            message,
        )));
    }
    tempfile::NamedTempFile::new_in(dir).map_err(|e| {
        // tempfile appends the random name of its probe file; leave it out.
        let text = e.to_string();
        let text = text.split(" at path ").next().unwrap_or(&text).to_string();
        err(std::io::Error::new(e.kind(), text))
    })?;
    Ok(())
}

/// The landmarks of `scheme` projected from the subject's shape `mean + Φ₄ fsp` at `pose`
/// (NaN where the model has no counterpart): the fitted model seen as a landmark detector.
pub fn project_landmarks(
    model: &SpeechModel,
    mean: &[[f32; 3]],
    fsp: &[f64; 4],
    pose: &Pose,
    camera: &Camera,
    scheme: &str,
) -> Option<Vec<[f64; 2]>> {
    let map = model.scheme_points(scheme)?;
    let shape: Vec<[f32; 3]> = model
        .shape_with_mean_f64(mean, fsp)
        .iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    Some(
        map.iter()
            .map(|sp| match sp {
                Some(sp) => pose.project(camera, model.surface_point(&shape, sp).map(f64::from)),
                None => [f64::NAN; 2],
            })
            .collect(),
    )
}

/// MediaPipe FaceMesh's lip contour points (outer, then inner), indices into its 468.
pub const MEDIAPIPE_LIPS: [usize; 40] = [
    61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291, 409, 270, 269, 267, 0, 37, 39, 40, 185, 78,
    95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191,
];
/// MediaPipe FaceMesh's outer eye corners (right eye of the subject, left eye).
pub const MEDIAPIPE_OUTER_EYE_CORNERS: [usize; 2] = [33, 263];

/// Per frame of `records`: the largest distance between the projected lip points and `reference`'s
/// (MediaPipe 468/478 landmarks of the same frames), divided by the reference's outer-eye-corner
/// distance; with `outer_only`, the outer contour alone (the first 20 of [`MEDIAPIPE_LIPS`]).
/// `None` for a lost frame or one without reference landmarks.
pub fn lip_errors(
    model: &SpeechModel,
    mean: &[[f32; 3]],
    camera: &Camera,
    records: &[FrameRecord],
    reference: &Landmarks,
    outer_only: bool,
) -> Vec<(usize, Option<f64>)> {
    let lips = if outer_only {
        &MEDIAPIPE_LIPS[..20]
    } else {
        &MEDIAPIPE_LIPS[..]
    };
    records
        .iter()
        .map(|r| {
            if r.is_lost() {
                return (r.frame, None);
            }
            let Some(refp) = reference.frame(r.frame) else {
                return (r.frame, None);
            };
            let Some(p) =
                project_landmarks(model, mean, &r.fsp(), &r.pose(), camera, "mediapipe468")
            else {
                return (r.frame, None);
            };
            let [a, b] = MEDIAPIPE_OUTER_EYE_CORNERS.map(|k| refp[k]);
            let eye = (a[0] - b[0]).hypot(a[1] - b[1]);
            let worst = lips
                .iter()
                .map(|&k| (p[k][0] - refp[k][0]).hypot(p[k][1] - refp[k][1]))
                .fold(0.0, f64::max);
            (r.frame, Some(worst / eye))
        })
        .collect()
}
