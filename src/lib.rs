//! The `fsp` command line. `main` only calls [`run`]; everything else lives in the library
//! crates (the application layer `fsp-app` and those below it) so that Python and Rust users
//! get the same.
use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd_batch;
mod cmd_export;
mod cmd_landmarks;
mod cmd_model;
mod cmd_plot;
mod cmd_render;
mod cmd_synth;
mod cmd_track;

/// Facial Speech Parameters: jaw opening, lip rounding, lip closure and lip raising, measured
/// from video (Reveret & Essa, 2001).
#[derive(Debug, Parser)]
#[command(name = "fsp", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Track a video: one row of FSP, head pose and lip measures per frame (CSV, JSON).
    Track(cmd_track::TrackArgs),
    /// Track many videos (a CSV manifest or a folder), N at a time, with a summary; resumes.
    Batch(cmd_batch::BatchArgs),
    /// Find the face and MediaPipe's 468 landmarks on frames of a video or an image.
    Landmarks(cmd_landmarks::LandmarksArgs),
    /// Adapt the model to a speaker on one image or video frame and save the subject, to reuse
    /// across clips of that speaker (their FSP are then comparable).
    Adapt(cmd_track::AdaptArgs),
    /// FSP and head pose of one still image from its landmarks (paper §3.2).
    Fit(cmd_track::FitArgs),
    /// Render a synthetic talking-face video with known FSP and pose (the accuracy yardstick).
    Synth(cmd_synth::SynthArgs),
    /// Synthesise a short talking-face video, track it and compare with the truth.
    Demo(cmd_synth::DemoArgs),
    /// Inspect or rebuild the speech model.
    #[command(subcommand)]
    Model(cmd_model::ModelCommand),
    /// Plot FSP tracks over time (paper Fig. 5), several speakers aligned on words (Fig. 6).
    Plot(cmd_plot::PlotArgs),
    /// Render a tracked video side by side with the model (paper Fig. 7), audio kept.
    Render(cmd_render::RenderArgs),
    /// Animate a still photo with a track's FSP and head motion (paper Fig. 7, bottom).
    Animate(cmd_render::AnimateArgs),
    /// Export a track for animation tools: glTF 2.0 binary, or ARKit blendshape CSV.
    #[command(subcommand)]
    Export(cmd_export::ExportCommand),
}

/// Runs the CLI with the given arguments (the first is the program name) and returns the exit
/// code: 0 success, 1 failure, 2 usage error.
pub fn run<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let code = e.exit_code();
            let _ = e.print();
            return ExitCode::from(code.clamp(0, 255) as u8);
        }
    };
    let result = match cli.command {
        Command::Model(c) => cmd_model::run(c),
        Command::Track(a) => cmd_track::run_track(a),
        Command::Adapt(a) => cmd_track::run_adapt(a),
        Command::Landmarks(a) => cmd_landmarks::run(a),
        Command::Batch(a) => cmd_batch::run(a),
        Command::Fit(a) => cmd_track::run_fit(a),
        Command::Synth(a) => cmd_synth::run_synth(a),
        Command::Demo(a) => cmd_synth::run_demo(a),
        Command::Plot(a) => cmd_plot::run(a),
        Command::Render(a) => cmd_render::run_render(a),
        Command::Animate(a) => cmd_render::run_animate(a),
        Command::Export(c) => cmd_export::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::from(1)
        }
    }
}

/// `e` and its causes joined by ": " (as `{e:#}`), leaving out a cause whose text the message
/// already holds: most of fsp's errors print their source and also return it from `source()`,
/// and `{e:#}` then repeats it.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if text.contains(&s) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&s);
    }
    text
}

/// A progress bar on stderr (frames, fps, ETA); hidden when `quiet` or stderr is no terminal.
pub(crate) fn progress_bar(quiet: bool, what: &str) -> indicatif::ProgressBar {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr())
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} frames  {per_sec}  ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_message(what.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    bar
}

#[cfg(test)]
mod tests {
    #[test]
    fn error_text_prints_each_cause_once() {
        /// Prints its source and returns it from `source()`, as thiserror's `{source}` does.
        #[derive(Debug)]
        struct Write(std::io::Error);
        impl std::fmt::Display for Write {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "cannot write x.csv: {}", self.0)
            }
        }
        impl std::error::Error for Write {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such folder");
        let e = anyhow::Error::new(Write(io)).context("saving the results");
        assert_eq!(
            super::error_text(&e),
            "saving the results: cannot write x.csv: no such folder"
        );
    }

    #[test]
    fn clap_definition_is_valid() {
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }
}
