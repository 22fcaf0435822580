//! A still photo driven by a track: the photo's subject (adapted on it, textured from it) at
//! each frame's FSP, its head turned and moved as the track's head ([`animated_pose`]), the
//! photo itself moved with the head by an affine map fitted to the skin that speech does not
//! move ([`fit_affine`]).

use std::path::PathBuf;

use fsp_core::camera::{Camera, Pose};
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::track_file::{FrameRecord, TrackMeta};
use fsp_io::video::{VideoSource, VideoWriter, VideoWriterOptions};
use fsp_render::images;
use fsp_track::photometric::TexturedFace;
use image::RgbaImage;
use nalgebra::{Matrix3, Matrix3x2, Vector3};

use super::{check_mp4, check_supersample, par_map, read_track, rgba, OverlayError, Result, BATCH};
use crate::linalg::{matrix, rows};
use crate::pipeline::{adapt_on_frame, Progress};

/// What [`animate`] makes, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct AnimateOptions {
    /// The track that drives the photo (CSV or JSON from `fsp track`).
    pub track: PathBuf,
    /// The photo (PNG or JPEG, one face seen from the front, mouth closed).
    pub image: PathBuf,
    /// Landmarks JSON of the photo (`None`: found by fsp).
    pub landmarks: Option<PathBuf>,
    /// The output video (H.264 mp4).
    pub out: PathBuf,
    /// Mux the audio of this file (e.g. the tracked video), from the track's first frame time.
    pub audio: Option<PathBuf>,
    /// Frames per second of the output (`None`: the track JSON's, else from its time_s column).
    pub fps: Option<f64>,
    /// Move the photo's head with the track's; `false` drives the FSP only.
    pub head_motion: bool,
    /// Anti-aliasing: samples per pixel side, 1 (none) to 4.
    pub supersample: u32,
}

impl AnimateOptions {
    /// The defaults: landmarks found by fsp, no audio, head motion, supersampled 2×2.
    pub fn new(
        track: impl Into<PathBuf>,
        image: impl Into<PathBuf>,
        out: impl Into<PathBuf>,
    ) -> AnimateOptions {
        AnimateOptions {
            track: track.into(),
            image: image.into(),
            landmarks: None,
            out: out.into(),
            audio: None,
            fps: None,
            head_motion: true,
            supersample: 2,
        }
    }
}

/// What [`animate`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Animated {
    pub frames: usize,
    pub fps: f64,
    pub width: u32,
    pub height: u32,
}

/// The photo's pose at a track frame: the track's head rotation since its first good frame
/// applied in the head's own frame (R_photo·R₀ᵀ·R_t), its translation since then scaled by the
/// ratio of the two faces' distances (so the face moves across the picture as much as in the
/// video).
pub fn animated_pose(photo: &Pose, first: &Pose, now: &Pose) -> Pose {
    let since = matrix(&first.rotation_matrix()).transpose() * matrix(&now.rotation_matrix());
    let r = matrix(&photo.rotation_matrix()) * since;
    let s = photo.translation[2] / first.translation[2];
    let t = std::array::from_fn(|k| {
        photo.translation[k] + s * (now.translation[k] - first.translation[k])
    });
    Pose::from_matrix(&rows(&r), t)
}

/// The 2-D affine map `q ≈ M·[p, 1]` fitted to point pairs (p, q) by least squares, as
/// rows `[[a, b, c], [d, e, f]]`; `None` when the points are degenerate.
pub fn fit_affine(pairs: impl Iterator<Item = ([f64; 2], [f64; 2])>) -> Option<[[f64; 3]; 2]> {
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Matrix3x2::<f64>::zeros();
    for (p, q) in pairs {
        let x = Vector3::new(p[0], p[1], 1.0);
        ata += x * x.transpose();
        for k in 0..2 {
            for r in 0..3 {
                atb[(r, k)] += x[r] * q[k];
            }
        }
    }
    let sol = ata.lu().solve(&atb)?;
    let m = [
        [sol[(0, 0)], sol[(1, 0)], sol[(2, 0)]],
        [sol[(0, 1)], sol[(1, 1)], sol[(2, 1)]],
    ];
    m.iter().flatten().all(|v| v.is_finite()).then_some(m)
}

/// `img` moved by the affine map `m` (output pixel q shows the input at m⁻¹·q; bilinear,
/// edge pixels repeated outside).
fn warp_affine(img: &RgbaImage, m: &[[f64; 3]; 2]) -> RgbaImage {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    if det.abs() < 1e-9 {
        return img.clone();
    }
    let inv = [
        [m[1][1] / det, -m[0][1] / det],
        [-m[1][0] / det, m[0][0] / det],
    ];
    let (w, h) = img.dimensions();
    let mut out = RgbaImage::new(w, h);
    for (x, y, px) in out.enumerate_pixels_mut() {
        let (dx, dy) = (x as f64 + 0.5 - m[0][2], y as f64 + 0.5 - m[1][2]);
        let u = inv[0][0] * dx + inv[0][1] * dy - 0.5;
        let v = inv[1][0] * dx + inv[1][1] * dy - 0.5;
        let (u, v) = (u.clamp(0.0, w as f64 - 1.0), v.clamp(0.0, h as f64 - 1.0));
        let (x0, y0) = (u.floor() as u32, v.floor() as u32);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (u - x0 as f64, v - y0 as f64);
        let g = |xx, yy| img.get_pixel(xx, yy).0;
        let (a, b, c, d) = (g(x0, y0), g(x1, y0), g(x0, y1), g(x1, y1));
        for k in 0..4 {
            let top = a[k] as f64 * (1.0 - fx) + b[k] as f64 * fx;
            let bottom = c[k] as f64 * (1.0 - fx) + d[k] as f64 * fx;
            px.0[k] = (top * (1.0 - fy) + bottom * fy).round() as u8;
        }
    }
    out
}

/// Frames per second of a track: `fps`, the JSON's, else the median step of `time_s`.
fn track_fps(fps: Option<f64>, meta: Option<&TrackMeta>, records: &[FrameRecord]) -> Result<f64> {
    if let Some(f) = fps {
        if !(f.is_finite() && f > 0.0 && f <= 1000.0) {
            return Err(OverlayError::Fps(f));
        }
        return Ok(f);
    }
    if let Some(m) = meta {
        if m.fps.is_finite() && m.fps > 0.0 {
            return Ok(m.fps);
        }
    }
    let mut steps: Vec<f64> = records
        .windows(2)
        .map(|w| (w[1].time_s - w[0].time_s) / (w[1].frame as f64 - w[0].frame as f64))
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    steps.sort_by(f64::total_cmp);
    match steps.get(steps.len() / 2) {
        Some(&d) => Ok(1.0 / d),
        None => Err(OverlayError::NoFrameRate),
    }
}

/// The photo's subject: the model adapted on it, from `landmarks` or from those fsp finds.
fn photo_subject(
    model: &SpeechModel,
    source: &VideoSource,
    landmarks: Option<&PathBuf>,
) -> Result<fsp_io::SubjectFile> {
    let (landmarks, path) = match landmarks {
        Some(p) => {
            let l = Landmarks::load(p).map_err(|source| OverlayError::Landmarks {
                path: p.clone(),
                source,
            })?;
            (l, p.clone())
        }
        None => {
            let finder = crate::faces::load_finder()?;
            let (_, l) = crate::faces::first_face(&finder, source, 0, Some(1), 0)?;
            (l, PathBuf::from("(found by fsp's face landmarker)"))
        }
    };
    Ok(adapt_on_frame(model, source, &landmarks, &path, 0, None)?)
}

/// The skin that speech does not move (under 0.5 mm at 1σ of every FSP): what the head's motion
/// is read from, for moving the photo.
fn rigid_vertices(model: &SpeechModel) -> Vec<usize> {
    (0..model.mean.len())
        .filter(|&i| model.kinds[i] == fsp_core::builder::VertexKind::Skin)
        .filter(|&i| {
            model.basis.iter().take(4).all(|b| {
                let d = b[i];
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() < 0.5
            })
        })
        .collect()
}

/// Each record's drawn record: a lost frame holds the last good one (the first good one before
/// any).
fn held_records(records: &[FrameRecord]) -> Vec<&FrameRecord> {
    let Some(mut last_good) = records.iter().find(|r| !r.is_lost()) else {
        return Vec::new();
    };
    records
        .iter()
        .map(|r| {
            if !r.is_lost() {
                last_good = r;
            }
            last_good
        })
        .collect()
}

/// Draws the photo at a track frame.
struct Animator<'a> {
    model: &'a SpeechModel,
    face: TexturedFace,
    camera: Camera,
    /// The photo's pose, and the track's first good pose.
    photo_pose: Pose,
    first_pose: Pose,
    head_motion: bool,
    supersample: u32,
    /// The photo (the subject's texture).
    background: RgbaImage,
    rigid: Vec<usize>,
    /// Where the photo shows each vertex (its uvs: the adapted rest shape projected).
    rest_px: Vec<[f64; 2]>,
}

impl Animator<'_> {
    fn draw(&self, held: &FrameRecord) -> Result<image::RgbImage> {
        let pose = if self.head_motion {
            animated_pose(&self.photo_pose, &self.first_pose, &held.pose())
        } else {
            self.photo_pose
        };
        let p = held.params();
        let mut v = [0.0; 10];
        v[..3].copy_from_slice(&pose.rotation);
        v[3..6].copy_from_slice(&pose.translation);
        v[6..].copy_from_slice(&p[6..]);
        let img = match self.face.screen_positions(&self.camera, &v) {
            Some(s) => {
                // The photo moves with the head (hair, ears, the eyes behind the mesh's eye
                // holes), the face's mesh is drawn over it.
                let moved = if self.head_motion {
                    let pairs = self
                        .rigid
                        .iter()
                        .map(|&i| (self.rest_px[i], [s[i][0] as f64, s[i][1] as f64]));
                    match fit_affine(pairs) {
                        Some(m) => warp_affine(&self.background, &m),
                        None => self.background.clone(),
                    }
                } else {
                    self.background.clone()
                };
                images::textured_cpu(
                    &s,
                    &self.model.triangles,
                    &[self.face.layer()],
                    &[1.0],
                    &moved,
                    self.supersample,
                )?
            }
            None => self.background.clone(),
        };
        Ok(image::DynamicImage::ImageRgba8(img).into_rgb8())
    }
}

/// Animates the photo `o` describes with its track; `progress` hears of the frames written.
pub fn animate(o: &AnimateOptions, mut progress: impl FnMut(Progress)) -> Result<Animated> {
    check_supersample(o.supersample)?;
    check_mp4(&o.out)?;
    let model = SpeechModel::builtin();
    let (meta, records) = read_track(&o.track)?;
    let fps = track_fps(o.fps, meta.as_ref(), &records)?;
    let source = VideoSource::open(&o.image)?;
    let photo = photo_subject(model, &source, o.landmarks.as_ref())?;
    let camera = photo.subject.camera;
    let background = rgba(&photo.texture);
    let held = held_records(&records);
    let animator = Animator {
        model,
        face: TexturedFace::new(model, &photo.subject, &background),
        camera,
        photo_pose: photo.subject.pose,
        first_pose: held[0].pose(),
        head_motion: o.head_motion,
        supersample: o.supersample,
        rigid: rigid_vertices(model),
        rest_px: photo
            .subject
            .uv
            .iter()
            .map(|t| {
                [
                    t[0] as f64 * camera.width as f64,
                    t[1] as f64 * camera.height as f64,
                ]
            })
            .collect(),
        background,
    };
    let options = VideoWriterOptions {
        audio_from: o.audio.clone(),
        audio_offset_s: records[0].time_s.max(0.0),
        ..VideoWriterOptions::default()
    };
    let mut writer = VideoWriter::create(&o.out, camera.width, camera.height, fps, &options)?;
    let total = Some(records.len());
    progress(Progress { done: 0, total });
    let draw = |r: &&FrameRecord| animator.draw(r);
    let mut done = 0;
    for batch in held.chunks(BATCH) {
        for img in par_map(batch, &draw)? {
            writer.write_frame(&img)?;
            done += 1;
            progress(Progress { done, total });
        }
    }
    writer.finish()?;
    Ok(Animated {
        frames: records.len(),
        fps,
        width: camera.width,
        height: camera.height,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_affine_recovers_a_known_map_and_refuses_collinear_points() {
        let m = [[1.1, -0.2, 5.0], [0.15, 0.95, -3.0]];
        let pts = [[0.0, 0.0], [10.0, 0.0], [0.0, 7.0], [4.0, 9.0], [-3.0, 2.0]];
        let apply = |p: [f64; 2]| {
            [
                m[0][0] * p[0] + m[0][1] * p[1] + m[0][2],
                m[1][0] * p[0] + m[1][1] * p[1] + m[1][2],
            ]
        };
        let got = fit_affine(pts.iter().map(|&p| (p, apply(p)))).unwrap();
        for r in 0..2 {
            for c in 0..3 {
                assert!((got[r][c] - m[r][c]).abs() < 1e-9, "{got:?}");
            }
        }
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]];
        assert!(fit_affine(line.iter().map(|&p| (p, p))).is_none());
    }

    #[test]
    fn animated_pose_is_the_photo_pose_on_the_first_frame_and_follows_a_turn() {
        let photo = Pose {
            rotation: [0.1, -0.05, 0.02],
            translation: [3.0, -4.0, 550.0],
        };
        let first = Pose {
            rotation: [0.0, 0.2, 0.0],
            translation: [10.0, 0.0, 700.0],
        };
        let same = animated_pose(&photo, &first, &first);
        for k in 0..3 {
            assert!((same.rotation[k] - photo.rotation[k]).abs() < 1e-9);
            assert!((same.translation[k] - photo.translation[k]).abs() < 1e-9);
        }
        // The track's head turns 0.1 rad more about its own y axis and moves 70 mm right:
        // the photo's head turns as much and moves 55 mm (its face is nearer).
        let now = Pose {
            rotation: [0.0, 0.3, 0.0],
            translation: [80.0, 0.0, 700.0],
        };
        let p = animated_pose(&photo, &first, &now);
        assert!((p.translation[0] - (3.0 + 70.0 * 550.0 / 700.0)).abs() < 1e-9);
        // Relative rotation R0ᵀ·R1 is 0.1 rad about y.
        let rel = matrix(&photo.rotation_matrix()).transpose() * matrix(&p.rotation_matrix());
        assert!((rel[(0, 2)] - 0.1f64.sin()).abs() < 1e-9, "{rel:?}");
        assert!((rel[(1, 1)] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn lost_frames_hold_the_last_good_record() {
        let mut good = FrameRecord::lost(1, 0.04);
        good.jaw_opening = 1.0;
        let mut later = FrameRecord::lost(3, 0.12);
        later.jaw_opening = 2.0;
        let records = [
            FrameRecord::lost(0, 0.0),
            good.clone(),
            FrameRecord::lost(2, 0.08),
            later.clone(),
        ];
        let frames: Vec<usize> = held_records(&records).iter().map(|r| r.frame).collect();
        assert_eq!(frames, [1, 1, 1, 3]);
        assert!(held_records(&[FrameRecord::lost(0, 0.0)]).is_empty());
    }
}
