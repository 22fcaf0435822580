//! `fsp render` and `fsp animate`: videos for people (paper Fig. 7). The arguments become
//! [`fsp_app::overlay::RenderOptions`] and [`fsp_app::overlay::AnimateOptions`];
//! `fsp_app::overlay` draws and encodes the videos.
use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use fsp_app::overlay::{self, AnimateOptions, RenderEvent, RenderOptions};
use fsp_app::pipeline::Progress;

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

impl From<Panel> for overlay::Panel {
    fn from(p: Panel) -> overlay::Panel {
        match p {
            Panel::Original => overlay::Panel::Original,
            Panel::Textured => overlay::Panel::Textured,
            Panel::Wire => overlay::Panel::Wire,
            Panel::Shaded => overlay::Panel::Shaded,
        }
    }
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

impl From<Crop> for overlay::Crop {
    fn from(c: Crop) -> overlay::Crop {
        match c {
            Crop::Face => overlay::Crop::Face,
            Crop::Full => overlay::Crop::Full,
        }
    }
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

impl From<&RenderArgs> for RenderOptions {
    fn from(a: &RenderArgs) -> RenderOptions {
        RenderOptions {
            track: a.track.clone(),
            video: a.video.clone(),
            out: a.out.clone(),
            layout: a.layout.iter().map(|&p| p.into()).collect(),
            subject: a.subject.clone(),
            crop: a.crop.into(),
            supersample: a.supersample,
            scale: a.scale,
        }
    }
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

impl From<&AnimateArgs> for AnimateOptions {
    fn from(a: &AnimateArgs) -> AnimateOptions {
        AnimateOptions {
            track: a.track.clone(),
            image: a.image.clone(),
            landmarks: a.landmarks.clone(),
            out: a.out.clone(),
            audio: a.audio.clone(),
            fps: a.fps,
            head_motion: !a.no_head_motion,
            supersample: a.supersample,
        }
    }
}

/// A progress bar made on the first report of progress, its length the total.
struct Bar {
    quiet: bool,
    what: &'static str,
    bar: Option<indicatif::ProgressBar>,
}

impl Bar {
    fn new(quiet: bool, what: &'static str) -> Bar {
        Bar {
            quiet,
            what,
            bar: None,
        }
    }

    fn report(&mut self, p: Progress) {
        let (quiet, what) = (self.quiet, self.what);
        let bar = self.bar.get_or_insert_with(|| {
            let bar = crate::progress_bar(quiet, what);
            bar.set_length(p.total.unwrap_or(0) as u64);
            bar
        });
        bar.set_position(p.done as u64);
    }

    fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}

pub fn run_render(a: RenderArgs) -> Result<()> {
    let mut bar = Bar::new(a.quiet, "rendering");
    let rendered = overlay::render(&RenderOptions::from(&a), |e| match e {
        RenderEvent::References(n) if !a.quiet => {
            eprintln!("blending the track's {n} reference textures")
        }
        RenderEvent::References(_) => {}
        RenderEvent::Progress(p) => bar.report(p),
    });
    bar.finish();
    let r = rendered?;
    eprintln!(
        "wrote {} ({} frames, {}x{}, panels: {})",
        a.out.display(),
        r.frames,
        r.width,
        r.height,
        a.layout
            .iter()
            .map(|&p| overlay::Panel::from(p).name())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

pub fn run_animate(a: AnimateArgs) -> Result<()> {
    let mut bar = Bar::new(a.quiet, "animating");
    let animated = overlay::animate(&AnimateOptions::from(&a), |p| bar.report(p));
    bar.finish();
    let r = animated?;
    eprintln!(
        "wrote {} ({} frames at {:.3} fps, {}x{})",
        a.out.display(),
        r.frames,
        r.fps,
        r.width,
        r.height
    );
    Ok(())
}
