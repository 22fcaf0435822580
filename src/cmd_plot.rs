//! `fsp plot`: the four FSP of tracks over time (paper Figs. 5 and 6). The arguments become an
//! [`fsp_app::figures::PlotOptions`]; `fsp_app::figures` draws and writes the figure.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use fsp_app::figures::{self, PlotOptions};

/// `fsp plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Result CSV(s) of `fsp track`/`fsp batch`. Several: drawn together, one colour each,
    /// time-aligned on words when each has an --align.
    #[arg(required = true, value_name = "TRACK.csv")]
    pub tracks: Vec<PathBuf>,
    /// A word or phone alignment: a GRID `.align` file (`START END WORD`, 1/25000 s) or a Praat
    /// TextGrid. One per track, in the same order as the tracks, or none.
    #[arg(long, value_name = "FILE")]
    pub align: Vec<PathBuf>,
    /// The TextGrid interval tier to draw and align on (default: the first interval tier).
    #[arg(long, value_name = "NAME")]
    pub tier: Option<String>,
    /// Output image: `.png` or `.svg`.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Match the words of several tracks by position only (the same number of words, labels may
    /// differ): takes of the same sentence structure with other words, e.g. GRID sentences.
    #[arg(long)]
    pub any_words: bool,
    /// Title above the panels (default: the track's file name, or what the tracks are aligned on).
    #[arg(long)]
    pub title: Option<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(400..=8000))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 900, value_parser = clap::value_parser!(u32).range(300..=8000))]
    pub height: u32,
}

impl From<PlotArgs> for PlotOptions {
    fn from(a: PlotArgs) -> PlotOptions {
        PlotOptions {
            tracks: a.tracks,
            alignments: a.align,
            tier: a.tier,
            out: a.out,
            any_words: a.any_words,
            title: a.title,
            width: a.width,
            height: a.height,
        }
    }
}

pub fn run(a: PlotArgs) -> Result<()> {
    let options = PlotOptions::from(a);
    figures::plot(&options, |w| eprintln!("warning: {w}"))?;
    eprintln!("wrote {}", options.out.display());
    Ok(())
}
