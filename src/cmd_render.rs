//! `fsp render` and `fsp animate`: videos for people (paper Fig. 7).
//!
//! `fsp render` shows, side by side for each tracked frame, the original frame, the textured
//! model (the subject's mesh at the frame's FSP and pose, textured from its adaptation frame),
//! the wire-frame of the mesh over the frame and the shaded (lit, untextured) model; the input's
//! audio is kept. `fsp animate` makes a still photo speak: the photo's subject, textured from
//! the photo, driven by a track's FSP and head motion.
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use fsp_app::pipeline::adapt_on_frame;
use fsp_core::camera::{Camera, Mat3, Pose};
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::track_file::{FrameRecord, TrackMeta};
use fsp_io::video::{FrameRange, VideoSource, VideoWriter, VideoWriterOptions};
use fsp_io::{check_writable, SubjectFile};
use fsp_render::cpu::Light;
use fsp_render::images::{self, WireStyle};
use fsp_track::photometric::TexturedFace;
use image::{Rgba, RgbaImage};

/// One panel of `fsp render`'s side-by-side video.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Panel {
    /// The video frame.
    Original,
    /// The textured model alone, on black (what the tracker compares with the frame).
    Textured,
    /// The mesh's visible edges drawn over the frame.
    Wire,
    /// The model lit and untextured, on grey.
    Shaded,
}

/// What each panel of `fsp render` shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Crop {
    /// A box around the face, the same for the whole clip (the union of the model's screen
    /// bounds over the tracked frames, enlarged by 25 % each side).
    Face,
    /// The whole frame.
    Full,
}

/// `fsp render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The track: a JSON from `fsp track --json` or `fsp batch` (it carries the subject), or a
    /// CSV with --subject.
    pub track: PathBuf,
    /// The video that was tracked.
    #[arg(long, value_name = "IN")]
    pub video: PathBuf,
    /// Output video (H.264 mp4, with the input's audio when it has some).
    #[arg(long, value_name = "MP4")]
    pub out: PathBuf,
    /// Panels from left to right, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "original,textured,wire,shaded"
    )]
    pub layout: Vec<Panel>,
    /// The subject the clip was tracked with (default: the one the track JSON carries).
    #[arg(long, value_name = "S.json")]
    pub subject: Option<PathBuf>,
    /// What each panel shows.
    #[arg(long, value_enum, default_value = "face")]
    pub crop: Crop,
    /// Anti-aliasing of the model panels: samples per pixel side (1 = none).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub supersample: u32,
    /// Magnify the panels N times (1 to 4; the frame is upscaled, the model drawn at the larger
    /// size). Default: enough for panels at least 360 px high, at most 4.
    #[arg(long, value_name = "N")]
    pub scale: Option<u32>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `fsp animate`.
#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// The track that drives the photo (CSV or JSON from `fsp track`).
    pub track: PathBuf,
    /// The photo to animate (PNG or JPEG, one face seen from the front, mouth closed).
    #[arg(long, value_name = "PHOTO")]
    pub image: PathBuf,
    /// Landmarks JSON of the photo (default: found by fsp).
    #[arg(long, value_name = "L.json")]
    pub landmarks: Option<PathBuf>,
    /// Output video (H.264 mp4).
    #[arg(long, value_name = "MP4")]
    pub out: PathBuf,
    /// Mux the audio of this file (e.g. the tracked video), from the track's first frame time.
    #[arg(long, value_name = "FILE")]
    pub audio: Option<PathBuf>,
    /// Frames per second of the output (default: the track JSON's, else from its time_s column).
    #[arg(long, value_name = "FPS")]
    pub fps: Option<f64>,
    /// Keep the photo's head still: drive the FSP only.
    #[arg(long)]
    pub no_head_motion: bool,
    /// Anti-aliasing: samples per pixel side (1 = none).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub supersample: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// A track file (see [`crate::cmd_export::read_track`]) with at least one tracked frame.
fn read_track(path: &Path) -> Result<(Option<TrackMeta>, Vec<FrameRecord>)> {
    let (meta, records) = crate::cmd_export::read_track(path)?;
    if records.iter().all(FrameRecord::is_lost) {
        bail!(
            "the track {} has no tracked frame ({} rows, all lost): nothing to draw",
            path.display(),
            records.len()
        );
    }
    Ok((meta, records))
}

fn check_supersample(n: u32) -> Result<()> {
    if !(1..=4).contains(&n) {
        bail!("--supersample must be 1 to 4, got {n}");
    }
    Ok(())
}

fn check_mp4(path: &Path) -> Result<()> {
    let ok = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mp4"));
    if !ok {
        bail!(
            "--out {} must end in .mp4 (fsp writes H.264 mp4 videos)",
            path.display()
        );
    }
    check_writable(path)?;
    Ok(())
}

const LIGHT: Light = Light {
    direction: [-0.3, -0.4, -1.0],
    ambient: 0.25,
    diffuse: 0.8,
};
const SKIN: [f32; 3] = [0.85, 0.72, 0.62];

/// The shaded (lit, untextured) model at screen positions `screen` over `background`.
fn shaded(
    screen: &[[f32; 3]],
    camera: &Camera,
    triangles: &[[u32; 3]],
    background: &RgbaImage,
    supersample: u32,
) -> Result<RgbaImage> {
    let cam_pts =
        images::unproject_pinhole(screen, camera.fx as f32, camera.cx as f32, camera.cy as f32);
    let normals = images::vertex_normals(&cam_pts, triangles);
    Ok(images::shaded(
        screen,
        triangles,
        &normals,
        SKIN,
        LIGHT,
        background,
        supersample,
    )?)
}

/// The frame at `factor` brightness (a lost frame's model panels).
fn dimmed(frame: &RgbaImage, factor: f32) -> RgbaImage {
    let mut out = frame.clone();
    for p in out.pixels_mut() {
        for c in 0..3 {
            p.0[c] = (p.0[c] as f32 * factor).round() as u8;
        }
    }
    out
}

/// A crop box (x0, y0, w, h) around `screen`'s bounds over all `frames`, enlarged by 25 % each
/// side, clipped to the frame, even-sized.
fn face_box(
    boxes: impl Iterator<Item = [f32; 4]>,
    width: u32,
    height: u32,
) -> (u32, u32, u32, u32) {
    let mut b = [
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    ];
    for q in boxes {
        b = [
            b[0].min(q[0]),
            b[1].min(q[1]),
            b[2].max(q[2]),
            b[3].max(q[3]),
        ];
    }
    let (mw, mh) = ((b[2] - b[0]) * 0.25, (b[3] - b[1]) * 0.25);
    let x0 = (b[0] - mw).floor().clamp(0.0, width as f32 - 2.0) as u32;
    let y0 = (b[1] - mh).floor().clamp(0.0, height as f32 - 2.0) as u32;
    let x1 = ((b[2] + mw).ceil() as i64).clamp(x0 as i64 + 2, width as i64) as u32;
    let y1 = ((b[3] + mh).ceil() as i64).clamp(y0 as i64 + 2, height as i64) as u32;
    let (w, h) = ((x1 - x0) & !1, (y1 - y0) & !1);
    (x0, y0, w.max(2), h.max(2))
}

fn bounds(screen: &[[f32; 3]]) -> [f32; 4] {
    screen.iter().fold(
        [
            f32::INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

fn rgba(img: &image::RgbImage) -> RgbaImage {
    image::DynamicImage::ImageRgb8(img.clone()).into_rgba8()
}

pub fn run_render(a: RenderArgs) -> Result<()> {
    check_supersample(a.supersample)?;
    if a.layout.is_empty() {
        bail!("--layout needs at least one panel: original, textured, wire, shaded");
    }
    check_mp4(&a.out)?;
    let model = SpeechModel::builtin();
    let (meta, records) = read_track(&a.track)?;
    let subject = match (&a.subject, &meta) {
        (Some(p), _) => SubjectFile::load(p, model)?,
        (None, Some(m)) => SubjectFile::from_track_meta(m, model)
            .map_err(|e| anyhow::anyhow!("the track {} {e}", a.track.display()))?,
        (None, None) => bail!(
            "{} is a CSV, which does not carry the subject: give the track's JSON (`fsp track --json`), or the subject with --subject S.json",
            a.track.display()
        ),
    };
    let source = VideoSource::open(&a.video)?;
    let info = source.info().clone();
    let camera = subject.subject.camera;
    if (camera.width, camera.height) != (info.width, info.height) {
        bail!(
            "the subject was adapted on a {}x{} image but {} is {}x{}: give the video that was tracked",
            camera.width,
            camera.height,
            a.video.display(),
            info.width,
            info.height
        );
    }
    let mut face = TexturedFace::new(model, &subject.subject, &rgba(&subject.texture));
    // A multi-texture track (`fsp track --textures`): the textured panel blends its references.
    let infos: Vec<fsp_track::photometric::ReferenceInfo> = meta
        .as_ref()
        .and_then(|m| m.options.get("references"))
        .filter(|v| !v.is_null())
        .map(|v| serde_json::from_value(v.clone()))
        .transpose()
        .map_err(|e| {
            anyhow::anyhow!(
                "the track {}: meta.options.references is damaged ({e}): track the clip again",
                a.track.display()
            )
        })?
        .unwrap_or_default();
    if !infos.is_empty() {
        face.references = fsp_track::multitex::rebuild_references(
            model,
            &subject.subject,
            &subject.texture,
            &infos,
            |i| {
                source
                    .read_frame(i)
                    .map(|f| f.image)
                    .map_err(|e| e.to_string())
            },
        )
        .map_err(|e| {
            anyhow::anyhow!("the track {}'s reference textures: {e}", a.track.display())
        })?;
        if !a.quiet {
            eprintln!("blending the track's {} reference textures", infos.len());
        }
    }
    let fsp_of: HashMap<usize, [f64; 4]> = records.iter().map(|r| (r.frame, r.fsp())).collect();
    let screens: HashMap<usize, Vec<[f32; 3]>> = records
        .iter()
        .filter(|r| !r.is_lost())
        .filter_map(|r| Some((r.frame, face.screen_positions(&camera, &r.params())?)))
        .collect();
    if screens.is_empty() {
        bail!(
            "no frame of {} puts the face in front of the camera: is it a track of this subject?",
            a.track.display()
        );
    }
    let first = records.iter().map(|r| r.frame).min().unwrap_or(0);
    let last = records.iter().map(|r| r.frame).max().unwrap_or(0);
    let (x0, y0, w, h) = match a.crop {
        Crop::Face => face_box(screens.values().map(|s| bounds(s)), info.width, info.height),
        Crop::Full => (0, 0, info.width, info.height),
    };
    let scale = match a.scale {
        Some(k) if (1..=4).contains(&k) => k,
        Some(k) => bail!("--scale must be 1 to 4, got {k}"),
        None => 360u32.div_ceil(h).clamp(1, 4),
    };
    // Screen positions in the magnified crop.
    let screens: HashMap<usize, Vec<[f32; 3]>> = screens
        .into_iter()
        .map(|(f, s)| {
            let k = scale as f32;
            let moved = s
                .iter()
                .map(|p| [(p[0] - x0 as f32) * k, (p[1] - y0 as f32) * k, p[2]])
                .collect();
            (f, moved)
        })
        .collect();
    let camera = Camera {
        fx: camera.fx * scale as f64,
        fy: camera.fy * scale as f64,
        cx: (camera.cx - x0 as f64) * scale as f64,
        cy: (camera.cy - y0 as f64) * scale as f64,
        width: w * scale,
        height: h * scale,
    };
    let (w, h) = (w * scale, h * scale);
    let n = a.layout.len() as u32;
    let options = VideoWriterOptions {
        audio_from: Some(a.video.clone()),
        audio_offset_s: first as f64 / info.fps,
        ..VideoWriterOptions::default()
    };
    let mut writer = VideoWriter::create(&a.out, w * n, h, info.fps, &options)?;
    let bar = crate::progress_bar(a.quiet, "rendering");
    bar.set_length((last + 1 - first) as u64);
    let black = RgbaImage::from_pixel(w, h, Rgba([16, 16, 16, 255]));
    let grey = RgbaImage::from_pixel(w, h, Rgba([200, 200, 200, 255]));
    let wire = WireStyle {
        alpha: 0.45,
        ..WireStyle::default()
    };
    let mut drawn = 0usize;
    let draw = |frame: &fsp_io::video::Frame| -> Result<image::RgbImage> {
        let crop = image::imageops::crop_imm(&frame.image, x0, y0, w / scale, h / scale);
        let img = rgba(&crop.to_image());
        let img = if scale > 1 {
            image::imageops::resize(&img, w, h, image::imageops::FilterType::CatmullRom)
        } else {
            img
        };
        let screen = screens.get(&frame.index);
        let mut canvas = image::RgbImage::new(w * n, h);
        for (k, panel) in a.layout.iter().enumerate() {
            let full = match (panel, screen) {
                (Panel::Original, _) => img.clone(),
                (Panel::Textured, Some(s)) => images::textured_cpu(
                    s,
                    &model.triangles,
                    &face.layers(),
                    &face.blend_weights(&fsp_of[&frame.index]),
                    &black,
                    a.supersample,
                )?,
                (Panel::Wire, Some(s)) => images::wireframe(&img, s, &model.triangles, &wire)?,
                (Panel::Shaded, Some(s)) => {
                    shaded(s, &camera, &model.triangles, &grey, a.supersample)?
                }
                // A lost frame (or one outside the track): the frame dimmed, no model.
                (_, None) => dimmed(&img, 0.35),
            };
            let part = image::DynamicImage::ImageRgba8(full).into_rgb8();
            image::imageops::replace(&mut canvas, &part, (k as u32 * w) as i64, 0);
        }
        Ok(canvas)
    };
    let mut frames = source.frames(FrameRange::new(first, Some(last + 1)))?;
    loop {
        // A batch of frames drawn on all cores, written in order.
        let batch: Vec<_> = frames.by_ref().take(BATCH).collect::<Result<_, _>>()?;
        if batch.is_empty() {
            break;
        }
        for canvas in par_map(&batch, &draw)? {
            writer.write_frame(&canvas)?;
            drawn += 1;
            bar.set_position(drawn as u64);
        }
    }
    bar.finish_and_clear();
    if drawn != last + 1 - first {
        bail!(
            "{} ended after {drawn} of the track's {} frames: give the video that was tracked",
            a.video.display(),
            last + 1 - first
        );
    }
    writer.finish()?;
    eprintln!(
        "wrote {} ({drawn} frames, {}x{}, panels: {})",
        a.out.display(),
        w * n,
        h,
        a.layout
            .iter()
            .map(|p| format!("{p:?}").to_lowercase())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// Frames drawn at a time by [`par_map`].
const BATCH: usize = 16;

/// `f` over `items` on all cores (scoped threads, contiguous shares), results in order; the
/// first error wins.
fn par_map<T: Sync, R: Send>(items: &[T], f: &(dyn Fn(&T) -> Result<R> + Sync)) -> Result<Vec<R>> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(items.len())
        .max(1);
    let share = items.len().div_ceil(threads);
    let parts: Vec<Result<Vec<R>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .chunks(share)
            .map(|chunk| scope.spawn(move || chunk.iter().map(f).collect::<Result<Vec<R>>>()))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a drawing thread panicked")))
            })
            .collect()
    });
    let mut out = Vec::with_capacity(items.len());
    for p in parts {
        out.extend(p?);
    }
    Ok(out)
}

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn transpose(a: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

/// The photo's pose at a track frame: the track's head rotation since its first good frame
/// applied in the head's own frame (R_photo·R₀ᵀ·R_t), its translation since then scaled by the
/// ratio of the two faces' distances (so the face moves across the picture as much as in the
/// video).
pub fn animated_pose(photo: &Pose, first: &Pose, now: &Pose) -> Pose {
    let r = mat_mul(
        &photo.rotation_matrix(),
        &mat_mul(&transpose(&first.rotation_matrix()), &now.rotation_matrix()),
    );
    let s = photo.translation[2] / first.translation[2];
    let t = std::array::from_fn(|k| {
        photo.translation[k] + s * (now.translation[k] - first.translation[k])
    });
    Pose::from_matrix(&r, t)
}

/// The 2-D affine map `q ≈ M·[p, 1]` fitted to point pairs (p, q) by least squares, as
/// rows `[[a, b, c], [d, e, f]]`; `None` when the points are degenerate.
pub fn fit_affine(pairs: impl Iterator<Item = ([f64; 2], [f64; 2])>) -> Option<[[f64; 3]; 2]> {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Matrix3x2::<f64>::zeros();
    for (p, q) in pairs {
        let x = nalgebra::Vector3::new(p[0], p[1], 1.0);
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

/// Frames per second of a track: `--fps`, the JSON's, else the median step of `time_s`.
fn track_fps(fps: Option<f64>, meta: Option<&TrackMeta>, records: &[FrameRecord]) -> Result<f64> {
    if let Some(f) = fps {
        if !(f.is_finite() && f > 0.0 && f <= 1000.0) {
            bail!("--fps must be a positive number up to 1000, got {f}");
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
        None => bail!("cannot tell the track's frame rate from its time_s column: give --fps"),
    }
}

pub fn run_animate(a: AnimateArgs) -> Result<()> {
    check_supersample(a.supersample)?;
    check_mp4(&a.out)?;
    let model = SpeechModel::builtin();
    let (meta, records) = read_track(&a.track)?;
    let fps = track_fps(a.fps, meta.as_ref(), &records)?;
    let source = VideoSource::open(&a.image)?;
    let (landmarks, lpath) = match &a.landmarks {
        Some(p) => (
            Landmarks::load(p).with_context(|| format!("landmarks {}", p.display()))?,
            p.clone(),
        ),
        None => {
            let finder = fsp_app::faces::load_finder()?;
            let (_, l) = fsp_app::faces::first_face(&finder, &source, 0, Some(1), 0)?;
            (l, PathBuf::from("(found by fsp's face landmarker)"))
        }
    };
    let photo = adapt_on_frame(model, &source, &landmarks, &lpath, 0, None)?;
    let camera = photo.subject.camera;
    let background = rgba(&photo.texture);
    let face = TexturedFace::new(model, &photo.subject, &background);
    let good: Vec<&FrameRecord> = records.iter().filter(|r| !r.is_lost()).collect();
    // The skin that speech does not move (under 0.5 mm at 1σ of every FSP): what the head's
    // motion is read from, for moving the photo.
    let rigid: Vec<usize> = (0..model.mean.len())
        .filter(|&i| model.kinds[i] == fsp_core::builder::VertexKind::Skin)
        .filter(|&i| {
            model.basis.iter().take(4).all(|b| {
                let d = b[i];
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() < 0.5
            })
        })
        .collect();
    // Where the photo shows each vertex (its uvs: the adapted rest shape projected).
    let rest_px: Vec<[f64; 2]> = photo
        .subject
        .uv
        .iter()
        .map(|t| {
            [
                t[0] as f64 * camera.width as f64,
                t[1] as f64 * camera.height as f64,
            ]
        })
        .collect();
    let first_pose = good[0].pose();
    let mut writer = VideoWriter::create(
        &a.out,
        camera.width,
        camera.height,
        fps,
        &VideoWriterOptions {
            audio_from: a.audio.clone(),
            audio_offset_s: records[0].time_s.max(0.0),
            ..VideoWriterOptions::default()
        },
    )?;
    let bar = crate::progress_bar(a.quiet, "animating");
    bar.set_length(records.len() as u64);
    // A lost frame holds the last good one (the first good one before any).
    let mut last_good = good[0];
    let held: Vec<&FrameRecord> = records
        .iter()
        .map(|r| {
            if !r.is_lost() {
                last_good = r;
            }
            last_good
        })
        .collect();
    let draw = |held: &&FrameRecord| -> Result<image::RgbImage> {
        let pose = if a.no_head_motion {
            photo.subject.pose
        } else {
            animated_pose(&photo.subject.pose, &first_pose, &held.pose())
        };
        let p = held.params();
        let mut v = [0.0; 10];
        v[..3].copy_from_slice(&pose.rotation);
        v[3..6].copy_from_slice(&pose.translation);
        v[6..].copy_from_slice(&p[6..]);
        let img = match face.screen_positions(&camera, &v) {
            Some(s) => {
                // The photo moves with the head (hair, ears, the eyes behind the mesh's eye
                // holes), the face's mesh is drawn over it.
                let moved = if a.no_head_motion {
                    background.clone()
                } else {
                    let pairs = rigid
                        .iter()
                        .map(|&i| (rest_px[i], [s[i][0] as f64, s[i][1] as f64]));
                    match fit_affine(pairs) {
                        Some(m) => warp_affine(&background, &m),
                        None => background.clone(),
                    }
                };
                images::textured_cpu(
                    &s,
                    &model.triangles,
                    &[face.layer()],
                    &[1.0],
                    &moved,
                    a.supersample,
                )?
            }
            None => background.clone(),
        };
        Ok(image::DynamicImage::ImageRgba8(img).into_rgb8())
    };
    let mut done = 0;
    for batch in held.chunks(BATCH) {
        for img in par_map(batch, &draw)? {
            writer.write_frame(&img)?;
            done += 1;
            bar.set_position(done as u64);
        }
    }
    bar.finish_and_clear();
    writer.finish()?;
    eprintln!(
        "wrote {} ({} frames at {fps:.3} fps, {}x{})",
        a.out.display(),
        records.len(),
        camera.width,
        camera.height
    );
    Ok(())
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
        let (r0, r1) = (photo.rotation_matrix(), p.rotation_matrix());
        // Relative rotation R0ᵀ·R1 is 0.1 rad about y.
        let rel = mat_mul(&transpose(&r0), &r1);
        assert!((rel[0][2] - 0.1f64.sin()).abs() < 1e-9, "{rel:?}");
        assert!((rel[1][1] - 1.0).abs() < 1e-9);
    }
}
