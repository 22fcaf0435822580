//! `fsp synth` and `fsp demo`.
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Args;
use fsp_core::ict::IctData;
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_synth::{
    atlas, compare_with_truth, parse_truth_csv, write_synth_dir, SynthHead, SynthOptions,
    TruthErrors,
};

use crate::cmd_track::{track, BackendArg, TrackArgs};

/// `fsp synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder: video.mp4, truth.csv, landmarks0.json (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of frames.
    #[arg(long, value_name = "N", default_value_t = 60)]
    pub frames: usize,
    /// ICT-FaceKit identity (0..19). 0 with the default texture is built in; any other needs
    /// --ict.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub identity: usize,
    /// A face photo to texture the head with (needs --texture-landmarks and --ict); default:
    /// the built-in astronaut photo.
    #[arg(long, value_name = "PHOTO")]
    pub texture: Option<PathBuf>,
    /// Landmarks JSON of --texture (one image; MediaPipe 468/478 or Multi-PIE 68 points).
    #[arg(long, value_name = "L.json")]
    pub texture_landmarks: Option<PathBuf>,
    /// ICT-FaceKit Light folder, for --identity other than 0 or --texture.
    #[arg(long, value_name = "DIR")]
    pub ict: Option<PathBuf>,
    /// σ of the Gaussian pixel noise, in [0, 1] units.
    #[arg(long, value_name = "S", default_value_t = 2.0 / 255.0)]
    pub noise: f64,
    /// Random seed (trajectory, background, noise).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Frame width in pixels.
    #[arg(long, value_name = "PX", default_value_t = 360)]
    pub width: u32,
    /// Frame height in pixels.
    #[arg(long, value_name = "PX", default_value_t = 288)]
    pub height: u32,
    /// Frames per second.
    #[arg(long, default_value_t = 25.0)]
    pub fps: f64,
    /// Keep the light steady (default: its direction and intensity drift).
    #[arg(long)]
    pub no_lighting_change: bool,
    /// Also write every frame as DIR/frames/frame_0001.png ...
    #[arg(long)]
    pub png_frames: bool,
    /// No progress messages.
    #[arg(long, short)]
    pub quiet: bool,
}

impl SynthArgs {
    fn options(&self) -> Result<SynthOptions> {
        let mut o = SynthOptions {
            frames: self.frames,
            width: self.width,
            height: self.height,
            fps: self.fps,
            noise: self.noise,
            seed: self.seed,
            lighting_change: !self.no_lighting_change,
            ..SynthOptions::default()
        };
        if self.identity != 0 || self.texture.is_some() {
            let Some(ict_dir) = &self.ict else {
                bail!(
                    "--identity {} / --texture need the ICT-FaceKit Light folder: add --ict DIR (e.g. --ict ../shared/data/ict-facekit)",
                    self.identity
                );
            };
            let ict = IctData::load(ict_dir)
                .with_context(|| format!("reading ICT-FaceKit from {}", ict_dir.display()))?;
            if self.identity >= ict.identities.len() {
                bail!(
                    "--identity {} is out of range: ICT-FaceKit has identities 0..{}",
                    self.identity,
                    ict.identities.len() - 1
                );
            }
            let (photo, lm) = match (&self.texture, &self.texture_landmarks) {
                (Some(t), Some(l)) => {
                    let photo = image::open(t)
                        .with_context(|| format!("cannot read texture photo {}", t.display()))?
                        .to_rgba8();
                    let lm = Landmarks::load(l)
                        .with_context(|| format!("landmarks {}", l.display()))?;
                    let [lw, lh] = lm.image_size;
                    if (lw, lh) != photo.dimensions() {
                        bail!(
                            "{} is for a {lw}x{lh} image but {} is {:?}: make the landmarks from this photo",
                            l.display(),
                            t.display(),
                            photo.dimensions()
                        );
                    }
                    (photo, lm)
                }
                (Some(_), None) => bail!(
                    "--texture needs --texture-landmarks L.json (tools/mediapipe_landmarks.py PHOTO L.json makes it)"
                ),
                (None, _) => fsp_synth::astronaut(),
            };
            let head = SynthHead::from_ict(
                &ict,
                Some(self.identity),
                SpeechModel::builtin(),
                &photo,
                &lm,
            )?;
            o.atlas = Some(Arc::new(atlas(&photo)));
            o.head = Some(Arc::new(head));
        }
        o.validate()?;
        Ok(o)
    }
}

pub fn run_synth(a: SynthArgs) -> Result<()> {
    let opts = a.options()?;
    if !a.quiet {
        eprintln!(
            "rendering {} frames {}x{} (identity {}) into {} ...",
            opts.frames,
            opts.width,
            opts.height,
            a.identity,
            a.out.display()
        );
    }
    let t0 = std::time::Instant::now();
    write_synth_dir(&a.out, &opts, a.png_frames)
        .with_context(|| format!("writing the synthetic sequence to {}", a.out.display()))?;
    if !a.quiet {
        eprintln!(
            "wrote {}/video.mp4, truth.csv, landmarks0.json in {:.1} s",
            a.out.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// `fsp demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "fsp-demo")]
    pub out: PathBuf,
    /// Frames to synthesise and track.
    #[arg(long, value_name = "N", default_value_t = 50)]
    pub frames: usize,
    /// Renderer for tracking.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run_demo(a: DemoArgs) -> Result<()> {
    let synth = SynthArgs {
        out: a.out.clone(),
        frames: a.frames,
        identity: 0,
        texture: None,
        texture_landmarks: None,
        ict: None,
        noise: 2.0 / 255.0,
        seed: 1,
        width: 360,
        height: 288,
        fps: 25.0,
        no_lighting_change: false,
        png_frames: false,
        quiet: a.quiet,
    };
    println!(
        "fsp demo: a synthetic talking face (built-in model, ICT identity 0 with the public-domain astronaut photo) tracked by fsp"
    );
    run_synth(synth)?;
    let dir = &a.out;
    let args = TrackArgs {
        landmarks: Some(dir.join("landmarks0.json")),
        backend: a.backend,
        quiet: a.quiet,
        ..TrackArgs::defaults(
            dir.join("video.mp4"),
            dir.join("track.csv"),
            dir.join("track.json"),
        )
    };
    let out = track(&args)?;
    let truth = read_truth(&dir.join("truth.csv"))?;
    let e = compare_with_truth(&truth, &out.records);
    println!(
        "tracked {} frames in {:.1} s ({:.1} frames/s, renderer {}), {} lost",
        out.summary.frames,
        out.seconds,
        out.summary.frames as f64 / out.seconds.max(1e-9),
        out.backend,
        out.summary.lost
    );
    print_errors(&e);
    println!(
        "results: {}/track.csv (one row per frame), {}/track.json; truth: {}/truth.csv; video: {}/video.mp4",
        dir.display(),
        dir.display(),
        dir.display(),
        dir.display()
    );
    Ok(())
}

pub(crate) fn read_truth(path: &Path) -> Result<Vec<fsp_synth::SynthTruth>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    parse_truth_csv(&text).with_context(|| format!("parsing {}", path.display()))
}

pub(crate) fn print_errors(e: &TruthErrors) {
    println!("error against the truth over {} frames:", e.frames);
    println!("  {:<14} {:>10}", "parameter", "RMSE");
    let names = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"];
    for (n, v) in names.iter().zip(e.fsp_rmse) {
        println!("  {n:<14} {v:>9.3}σ");
    }
    for (n, v) in ["rot_x", "rot_y", "rot_z"].iter().zip(e.rotation_rmse_deg) {
        println!("  {n:<14} {v:>9.3}°");
    }
}
