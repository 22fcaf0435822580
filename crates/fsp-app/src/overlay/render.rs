//! The side-by-side video of a tracked clip: its inputs (the track, the subject, the video, a
//! multi-texture track's references), the crop and magnification ([`View`]), the panels of one
//! frame ([`Panels`]) and the encoding loop.

use std::collections::HashMap;
use std::path::PathBuf;

use fsp_core::camera::Camera;
use fsp_core::SpeechModel;
use fsp_io::track_file::{FrameRecord, TrackMeta};
use fsp_io::video::{Frame, FrameRange, VideoInfo, VideoSource, VideoWriter, VideoWriterOptions};
use fsp_io::SubjectFile;
use fsp_render::cpu::Light;
use fsp_render::images::{self, WireStyle};
use fsp_track::photometric::{ReferenceInfo, TexturedFace};
use image::{Rgba, RgbaImage};

use super::{check_mp4, check_supersample, par_map, read_track, rgba, OverlayError, Result, BATCH};
use crate::pipeline::Progress;

/// One panel of the side-by-side video.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

impl Panel {
    /// Every panel, in the default order.
    pub const ALL: [Panel; 4] = [Panel::Original, Panel::Textured, Panel::Wire, Panel::Shaded];

    /// The panel's name: `original`, `textured`, `wire` or `shaded`.
    pub fn name(self) -> &'static str {
        match self {
            Panel::Original => "original",
            Panel::Textured => "textured",
            Panel::Wire => "wire",
            Panel::Shaded => "shaded",
        }
    }

    /// The panel named `name` (see [`Panel::name`]).
    pub fn from_name(name: &str) -> Option<Panel> {
        Panel::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// What each panel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crop {
    /// A box around the face, the same for the whole clip (the union of the model's screen
    /// bounds over the tracked frames, enlarged by 25 % each side).
    Face,
    /// The whole frame.
    Full,
}

/// What [`render`] draws, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// The track: a JSON from `fsp track --json` or `fsp batch` (it carries the subject), or a
    /// CSV with [`RenderOptions::subject`].
    pub track: PathBuf,
    /// The video that was tracked.
    pub video: PathBuf,
    /// The output video (H.264 mp4, with the input's audio when it has some).
    pub out: PathBuf,
    /// Panels from left to right.
    pub layout: Vec<Panel>,
    /// The subject the clip was tracked with (`None`: the one the track JSON carries).
    pub subject: Option<PathBuf>,
    pub crop: Crop,
    /// Anti-aliasing of the model panels: samples per pixel side, 1 (none) to 4.
    pub supersample: u32,
    /// Magnification of the panels, 1 to 4 (`None`: enough for panels at least 360 px high).
    pub scale: Option<u32>,
}

impl RenderOptions {
    /// The defaults: all four panels of the face's box, supersampled 2×2.
    pub fn new(
        track: impl Into<PathBuf>,
        video: impl Into<PathBuf>,
        out: impl Into<PathBuf>,
    ) -> RenderOptions {
        RenderOptions {
            track: track.into(),
            video: video.into(),
            out: out.into(),
            layout: Panel::ALL.to_vec(),
            subject: None,
            crop: Crop::Face,
            supersample: 2,
            scale: None,
        }
    }
}

/// What [`render`] reports while it works.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RenderEvent {
    /// The textured panel blends this many reference textures of a multi-texture track.
    References(usize),
    /// Frames written so far, of the total.
    Progress(Progress),
}

/// What [`render`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub frames: usize,
    pub width: u32,
    pub height: u32,
}

const LIGHT: Light = Light {
    direction: [-0.3, -0.4, -1.0],
    ambient: 0.25,
    diffuse: 0.8,
};
const SKIN: [f32; 3] = [0.85, 0.72, 0.62];

/// Renders the side-by-side video `o` describes; `on` hears of the references blended and of
/// the frames written.
pub fn render(o: &RenderOptions, mut on: impl FnMut(RenderEvent)) -> Result<Rendered> {
    check_supersample(o.supersample)?;
    if o.layout.is_empty() {
        return Err(OverlayError::EmptyLayout);
    }
    check_mp4(&o.out)?;
    let model = SpeechModel::builtin();
    let (meta, records) = read_track(&o.track)?;
    let subject = subject(o, meta.as_ref(), model)?;
    let source = VideoSource::open(&o.video)?;
    let info = source.info().clone();
    let camera = subject.subject.camera;
    if (camera.width, camera.height) != (info.width, info.height) {
        return Err(OverlayError::VideoSize {
            subject: (camera.width, camera.height),
            video: o.video.clone(),
            size: (info.width, info.height),
        });
    }
    let face = textured_face(o, model, &subject, meta.as_ref(), &source, &mut on)?;
    let view = View::new(o, model, &face, &camera, &records, &info)?;
    let panels = Panels::new(o, model, &face, &records, &view);
    encode(o, &source, &info, &panels, &mut on)
}

/// The subject: `o.subject`, else the one the track JSON carries.
fn subject(
    o: &RenderOptions,
    meta: Option<&TrackMeta>,
    model: &SpeechModel,
) -> Result<SubjectFile> {
    match (&o.subject, meta) {
        (Some(p), _) => Ok(SubjectFile::load(p, model)?),
        (None, Some(m)) => {
            SubjectFile::from_track_meta(m, model).map_err(|message| OverlayError::TrackSubject {
                track: o.track.clone(),
                message,
            })
        }
        (None, None) => Err(OverlayError::NoSubject {
            track: o.track.clone(),
        }),
    }
}

/// The subject's textured face; with a multi-texture track (`fsp track --textures`), its
/// references made again from the video.
fn textured_face(
    o: &RenderOptions,
    model: &SpeechModel,
    subject: &SubjectFile,
    meta: Option<&TrackMeta>,
    source: &VideoSource,
    on: &mut impl FnMut(RenderEvent),
) -> Result<TexturedFace> {
    let mut face = TexturedFace::new(model, &subject.subject, &rgba(&subject.texture));
    let infos: Vec<ReferenceInfo> = meta
        .and_then(|m| m.options.get("references"))
        .filter(|v| !v.is_null())
        .map(|v| serde_json::from_value(v.clone()))
        .transpose()
        .map_err(|e| OverlayError::DamagedReferences {
            track: o.track.clone(),
            message: e.to_string(),
        })?
        .unwrap_or_default();
    if !infos.is_empty() {
        let frame = |i| {
            source
                .read_frame(i)
                .map(|f| f.image)
                .map_err(|e| e.to_string())
        };
        face.references = fsp_track::multitex::rebuild_references(
            model,
            &subject.subject,
            &subject.texture,
            &infos,
            frame,
        )
        .map_err(|message| OverlayError::References {
            track: o.track.clone(),
            message,
        })?;
        on(RenderEvent::References(infos.len()));
    }
    Ok(face)
}

/// Where the panels look: the crop box, the magnification, the camera of the magnified crop and
/// the model's screen positions there on each drawable frame.
#[derive(Debug)]
struct View {
    /// The crop's corner in the frame.
    x0: u32,
    y0: u32,
    /// One panel's size (magnified).
    w: u32,
    h: u32,
    scale: u32,
    camera: Camera,
    screens: HashMap<usize, Vec<[f32; 3]>>,
    /// The track's frame range, `first..=last`.
    first: usize,
    last: usize,
}

impl View {
    fn new(
        o: &RenderOptions,
        model: &SpeechModel,
        face: &TexturedFace,
        camera: &Camera,
        records: &[FrameRecord],
        info: &VideoInfo,
    ) -> Result<View> {
        // Each frame's mesh with its expressions, when the track has them.
        let screens: HashMap<usize, Vec<[f32; 3]>> = records
            .iter()
            .filter(|r| !r.is_lost())
            .filter_map(|r| {
                let mesh = crate::pipeline::expressed_mean(model, &face.mean, r);
                Some((
                    r.frame,
                    face.screen_positions_on(&mesh, camera, &r.params())?,
                ))
            })
            .collect();
        if screens.is_empty() {
            return Err(OverlayError::NotInFront {
                track: o.track.clone(),
            });
        }
        let first = records.iter().map(|r| r.frame).min().unwrap_or(0);
        let last = records.iter().map(|r| r.frame).max().unwrap_or(0);
        let (x0, y0, w, h) = match o.crop {
            Crop::Face => face_box(screens.values().map(|s| bounds(s)), info.width, info.height),
            Crop::Full => (0, 0, info.width, info.height),
        };
        let scale = match o.scale {
            Some(k) if (1..=4).contains(&k) => k,
            Some(k) => return Err(OverlayError::Scale(k)),
            None => 360u32.div_ceil(h).clamp(1, 4),
        };
        let k = scale as f32;
        let screens = screens
            .into_iter()
            .map(|(f, s)| {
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
        Ok(View {
            x0,
            y0,
            w: w * scale,
            h: h * scale,
            scale,
            camera,
            screens,
            first,
            last,
        })
    }

    /// The frames the video has: the track's range.
    fn frames(&self) -> usize {
        self.last + 1 - self.first
    }
}

/// A crop box (x0, y0, w, h) around the union of `boxes` (screen bounds, see [`bounds`]),
/// enlarged by 25 % each side, clipped to the frame, even-sized.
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

/// The screen bounds `[x0, y0, x1, y1]` of points.
fn bounds(screen: &[[f32; 3]]) -> [f32; 4] {
    let init = [
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    ];
    screen.iter().fold(init, |b, p| {
        [
            b[0].min(p[0]),
            b[1].min(p[1]),
            b[2].max(p[0]),
            b[3].max(p[1]),
        ]
    })
}

/// Draws the panels of one frame, side by side.
struct Panels<'a> {
    layout: &'a [Panel],
    supersample: u32,
    model: &'a SpeechModel,
    face: &'a TexturedFace,
    fsp_of: HashMap<usize, [f64; 4]>,
    view: &'a View,
    black: RgbaImage,
    grey: RgbaImage,
    wire: WireStyle,
}

impl<'a> Panels<'a> {
    fn new(
        o: &'a RenderOptions,
        model: &'a SpeechModel,
        face: &'a TexturedFace,
        records: &[FrameRecord],
        view: &'a View,
    ) -> Panels<'a> {
        Panels {
            layout: &o.layout,
            supersample: o.supersample,
            model,
            face,
            fsp_of: records.iter().map(|r| (r.frame, r.fsp())).collect(),
            view,
            black: RgbaImage::from_pixel(view.w, view.h, Rgba([16, 16, 16, 255])),
            grey: RgbaImage::from_pixel(view.w, view.h, Rgba([200, 200, 200, 255])),
            wire: WireStyle {
                alpha: 0.45,
                ..WireStyle::default()
            },
        }
    }

    /// The canvas's width: all panels.
    fn width(&self) -> u32 {
        self.view.w * self.layout.len() as u32
    }

    /// The frame's crop, magnified.
    fn crop(&self, frame: &Frame) -> RgbaImage {
        let v = self.view;
        let crop =
            image::imageops::crop_imm(&frame.image, v.x0, v.y0, v.w / v.scale, v.h / v.scale);
        let img = rgba(&crop.to_image());
        if v.scale > 1 {
            image::imageops::resize(&img, v.w, v.h, image::imageops::FilterType::CatmullRom)
        } else {
            img
        }
    }

    fn draw(&self, frame: &Frame) -> Result<image::RgbImage> {
        let (w, h) = (self.view.w, self.view.h);
        let img = self.crop(frame);
        let screen = self.view.screens.get(&frame.index);
        let triangles = &self.model.triangles;
        let mut canvas = image::RgbImage::new(self.width(), h);
        for (k, panel) in self.layout.iter().enumerate() {
            let full = match (panel, screen) {
                (Panel::Original, _) => img.clone(),
                (Panel::Textured, Some(s)) => images::textured_cpu(
                    s,
                    triangles,
                    &self.face.layers(),
                    &self.face.blend_weights(&self.fsp_of[&frame.index]),
                    &self.black,
                    self.supersample,
                )?,
                (Panel::Wire, Some(s)) => images::wireframe(&img, s, triangles, &self.wire)?,
                (Panel::Shaded, Some(s)) => self.shaded(s)?,
                // A lost frame (or one outside the track): the frame dimmed, no model.
                (_, None) => dimmed(&img, 0.35),
            };
            let part = image::DynamicImage::ImageRgba8(full).into_rgb8();
            image::imageops::replace(&mut canvas, &part, (k as u32 * w) as i64, 0);
        }
        Ok(canvas)
    }

    /// The shaded (lit, untextured) model at screen positions `screen` over grey.
    fn shaded(&self, screen: &[[f32; 3]]) -> Result<RgbaImage> {
        let c = &self.view.camera;
        let cam_pts = images::unproject_pinhole(screen, c.fx as f32, c.cx as f32, c.cy as f32);
        let triangles = &self.model.triangles;
        let normals = images::vertex_normals(&cam_pts, triangles);
        Ok(images::shaded(
            screen,
            triangles,
            &normals,
            SKIN,
            LIGHT,
            &self.grey,
            self.supersample,
        )?)
    }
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

/// Draws the track's frames of `source` and writes them, with the video's audio, to `o.out`.
fn encode(
    o: &RenderOptions,
    source: &VideoSource,
    info: &VideoInfo,
    panels: &Panels,
    on: &mut impl FnMut(RenderEvent),
) -> Result<Rendered> {
    let view = panels.view;
    let options = VideoWriterOptions {
        audio_from: Some(o.video.clone()),
        audio_offset_s: view.first as f64 / info.fps,
        ..VideoWriterOptions::default()
    };
    let mut writer = VideoWriter::create(&o.out, panels.width(), view.h, info.fps, &options)?;
    let total = view.frames();
    on(RenderEvent::Progress(Progress {
        done: 0,
        total: Some(total),
    }));
    let draw = |frame: &Frame| panels.draw(frame);
    let mut frames = source.frames(FrameRange::new(view.first, Some(view.last + 1)))?;
    let mut drawn = 0usize;
    loop {
        // A batch of frames drawn on all cores, written in order.
        let batch: Vec<_> = frames
            .by_ref()
            .take(BATCH)
            .collect::<std::result::Result<_, _>>()?;
        if batch.is_empty() {
            break;
        }
        for canvas in par_map(&batch, &draw)? {
            writer.write_frame(&canvas)?;
            drawn += 1;
            on(RenderEvent::Progress(Progress {
                done: drawn,
                total: Some(total),
            }));
        }
    }
    if drawn != total {
        return Err(OverlayError::ShortVideo {
            video: o.video.clone(),
            drawn,
            frames: total,
        });
    }
    writer.finish()?;
    Ok(Rendered {
        frames: drawn,
        width: panels.width(),
        height: view.h,
    })
}
