//! `fsp landmarks`: MediaPipe's 468 face landmarks found by fsp itself (fsp-detect).
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use fsp_core::landmarks::{Landmarks, Scheme};

use fsp_io::video::{FrameRange, VideoSource};

/// `fsp landmarks`.
#[derive(Debug, Args)]
pub struct LandmarksArgs {
    /// A video, a folder of numbered images, or one image.
    pub input: PathBuf,
    /// Frames: `all`, one frame `N`, or a range `N..M` (M exclusive).
    #[arg(long, default_value = "0")]
    pub frames: String,
    /// Which face when there are several: 0 = the largest, 1 = the next, ...
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub face: usize,
    /// Landmarks JSON to write (scheme mediapipe468).
    #[arg(long, value_name = "L.json")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

fn parse_frames(s: &str) -> Result<(FrameRange, bool)> {
    let bad = || {
        anyhow::anyhow!(
            "--frames {s:?}: give `all`, a frame number N, or a range N..M (M exclusive)"
        )
    };
    if s == "all" {
        return Ok((FrameRange::all(), false));
    }
    if let Some((a, b)) = s.split_once("..") {
        let a: usize = a.trim().parse().map_err(|_| bad())?;
        let b: usize = b.trim().parse().map_err(|_| bad())?;
        if b <= a {
            bail!("--frames {s}: the end must be greater than the start (end exclusive)");
        }
        return Ok((FrameRange::new(a, Some(b)), false));
    }
    let n: usize = s.trim().parse().map_err(|_| bad())?;
    Ok((FrameRange::new(n, Some(n + 1)), true))
}

pub fn run(a: LandmarksArgs) -> Result<()> {
    let (range, single) = parse_frames(&a.frames)?;
    fsp_io::check_writable(&a.out)?;
    let source = VideoSource::open(&a.input)?;
    let info = source.info().clone();
    let finder = fsp_app::faces::load_finder()?;
    let bar = crate::progress_bar(a.quiet || single, "finding landmarks");
    if let Some(n) = info.estimated_frames() {
        let end = range.end.map_or(n as usize, |e| e.min(n as usize));
        bar.set_length(end.saturating_sub(range.start) as u64);
    }
    let mut frames = Vec::new();
    let mut found = 0usize;
    // Like MediaPipe's FaceMesh on a video: detect, then follow the face with the region from
    // the previous frame's landmarks until the landmark network loses it.
    let mut follower = fsp_detect::FaceFollower::new(a.face);
    for frame in source.frames(range)? {
        let frame = frame?;
        let lm = follower
            .next(&finder, &frame.image)
            .with_context(|| format!("frame {}", frame.index))?;
        let p = lm
            .as_ref()
            .map(|l| l.xy())
            .filter(|p| fsp_app::faces::inside(&frame, p));
        if p.is_none() {
            follower.reset();
        }
        found += usize::from(p.is_some());
        frames.push((frame.index, p));
        bar.inc(1);
    }
    bar.finish_and_clear();
    if frames.is_empty() {
        bail!(
            "no frame was decoded from {} in {}",
            a.input.display(),
            a.frames
        );
    }
    if found == 0 {
        bail!(
            "no face found in {} (frames {}..={}{}): check the input shows a face, frontal enough and not too small",
            a.input.display(),
            frames[0].0,
            frames[frames.len() - 1].0,
            if a.face > 0 {
                format!(", face {}", a.face)
            } else {
                String::new()
            }
        );
    }
    let size = [info.width, info.height];
    let l = if single {
        let (_, p) = frames.pop().expect("one frame");
        Landmarks::image(Scheme::MediaPipe468, size, p.expect("found"))
    } else {
        Landmarks::video(Scheme::MediaPipe468, size, frames.clone())
    };
    l.save(&a.out)?;
    if !a.quiet {
        eprintln!(
            "found a face on {found} of {} frames; wrote {}",
            if single { 1 } else { frames.len() },
            a.out.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_frames;

    #[test]
    fn frames_argument() {
        assert_eq!(parse_frames("all").unwrap().0.end, None);
        let (r, single) = parse_frames("7").unwrap();
        assert!(single);
        assert_eq!((r.start, r.end), (7, Some(8)));
        let (r, single) = parse_frames("2..5").unwrap();
        assert!(!single);
        assert_eq!((r.start, r.end), (2, Some(5)));
        assert!(parse_frames("5..2").is_err());
        assert!(parse_frames("x").is_err());
    }
}
