//! Encoding: RGB frames piped into ffmpeg (libx264, yuv420p, mp4), written atomically.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::thread::JoinHandle;

use image::RgbImage;

use super::decode::read_log;
use super::{spawn_error, Result, VideoError};

/// Settings of [`VideoWriter`].
#[derive(Debug, Clone, PartialEq)]
pub struct VideoWriterOptions {
    /// libx264 constant rate factor (0 lossless … 51; 18 is visually lossless).
    pub crf: u8,
    /// libx264 preset (`ultrafast` … `veryslow`).
    pub preset: String,
    /// Mux the first audio stream of this file (if it has one), cut to the video's length.
    pub audio_from: Option<PathBuf>,
    /// Where in `audio_from` the audio starts (s): the time of the first frame written.
    pub audio_offset_s: f64,
}

impl Default for VideoWriterOptions {
    fn default() -> Self {
        VideoWriterOptions {
            crf: 18,
            preset: "medium".to_string(),
            audio_from: None,
            audio_offset_s: 0.0,
        }
    }
}

/// Writes RGB frames to an H.264 (libx264, yuv420p) mp4 through an ffmpeg pipe. The file
/// appears under its name only on [`finish`](Self::finish); dropped unfinished, nothing is left.
/// Odd sizes are padded by one pixel to the even size yuv420p needs.
#[derive(Debug)]
pub struct VideoWriter {
    path: PathBuf,
    tmp: Option<tempfile::TempPath>,
    child: Child,
    stdin: Option<ChildStdin>,
    log: Option<JoinHandle<Vec<String>>>,
    size: (u32, u32),
    frames: usize,
}

impl VideoWriter {
    pub fn create(
        path: impl AsRef<Path>,
        width: u32,
        height: u32,
        fps: f64,
        options: &VideoWriterOptions,
    ) -> Result<VideoWriter> {
        let path = path.as_ref().to_path_buf();
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let tmp = tempfile::Builder::new()
            .prefix(".fsp-video-")
            .suffix(".mp4")
            .tempfile_in(dir)
            .map_err(|source| VideoError::Io {
                what: "cannot create the video file (is the folder there and writable?)",
                path: path.clone(),
                source,
            })?
            .into_temp_path();
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-hide_banner", "-nostdin", "-loglevel", "level+error", "-y"]);
        cmd.args(["-f", "rawvideo", "-pix_fmt", "rgb24"]);
        cmd.args(["-s", &format!("{width}x{height}"), "-r", &format!("{fps}")]);
        cmd.args(["-i", "pipe:0"]);
        if let Some(audio) = &options.audio_from {
            if !audio.exists() {
                return Err(VideoError::Missing(audio.clone()));
            }
            if options.audio_offset_s > 0.0 {
                cmd.args(["-ss", &format!("{:.6}", options.audio_offset_s)]);
            }
            cmd.arg("-i").arg(audio);
            cmd.args([
                "-map",
                "0:v:0",
                "-map",
                "1:a:0?",
                "-c:a",
                "aac",
                "-shortest",
            ]);
        }
        cmd.args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264"]);
        cmd.args(["-preset", &options.preset, "-crf", &options.crf.to_string()]);
        cmd.args([
            "-pix_fmt",
            "yuv420p",
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
        ]);
        cmd.arg(&*tmp);
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| spawn_error("ffmpeg", e, &path))?;
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().expect("piped");
        let log = std::thread::spawn(move || read_log(stderr, mpsc::channel().0));
        Ok(VideoWriter {
            path,
            tmp: Some(tmp),
            child,
            stdin,
            log: Some(log),
            size: (width, height),
            frames: 0,
        })
    }

    /// Appends one frame (of the size given to `create`).
    pub fn write_frame(&mut self, image: &RgbImage) -> Result<()> {
        if image.dimensions() != self.size {
            return Err(VideoError::FrameSize {
                path: self.path.clone(),
                expected: self.size,
                got: image.dimensions(),
            });
        }
        let stdin = self.stdin.as_mut().expect("open until finish");
        if let Err(e) = stdin.write_all(image.as_raw()) {
            return Err(self.encode_error(e.to_string()));
        }
        self.frames += 1;
        Ok(())
    }

    /// Number of frames written so far.
    pub fn frames_written(&self) -> usize {
        self.frames
    }

    /// Closes the pipe, waits for ffmpeg and moves the file into place.
    pub fn finish(mut self) -> Result<PathBuf> {
        drop(self.stdin.take());
        let status = self.child.wait();
        if !status.is_ok_and(|s| s.success()) {
            return Err(self.encode_error("ffmpeg exited with an error".to_string()));
        }
        let tmp = self.tmp.take().expect("present until finish");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o644));
        }
        tmp.persist(&self.path).map_err(|e| VideoError::Io {
            what: "cannot move the finished video into place at",
            path: self.path.clone(),
            source: e.error,
        })?;
        Ok(self.path.clone())
    }

    fn encode_error(&mut self, detail: String) -> VideoError {
        drop(self.stdin.take());
        let _ = self.child.kill();
        let _ = self.child.wait();
        let log = self.log.take().map(|h| h.join().unwrap_or_default());
        let log = log.unwrap_or_default().join(" | ");
        VideoError::Encode {
            path: self.path.clone(),
            detail: format!("{detail}: {log}"),
        }
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        drop(self.stdin.take());
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        // `tmp`, if still held, removes the unfinished file as it drops.
    }
}
