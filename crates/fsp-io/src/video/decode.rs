//! Decoding a video file: an ffmpeg child writing rgb24 frames to a pipe, with each frame's
//! presentation time parsed from the `showinfo` filter's log.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc;
use std::thread::JoinHandle;

use image::RgbImage;

use super::{spawn_error, Frame, FrameRange, Kind, Result, VideoError, VideoSource};

/// A range start later than this many seconds is reached by seeking (from this much earlier).
const SEEK_MARGIN_S: f64 = 3.0;
/// Decode errors logged at least this many frames before the last decoded frame, with every
/// listed frame decoded, are concealed damage (a warning), not truncation (an error).
const CONCEALED_MARGIN: usize = 8;

/// An ffmpeg child decoding to rgb24 on stdout, its `showinfo` frame times parsed from stderr.
#[derive(Debug)]
pub(super) struct FfmpegReader {
    child: Child,
    stdout: BufReader<ChildStdout>,
    /// One entry per decoded frame: its pts in seconds (None when the container has none).
    times: mpsc::Receiver<Option<f64>>,
    peeked: Option<Option<f64>>,
    /// ffmpeg's last error lines, and how many frames it had shown when it logged the last one.
    log: Option<JoinHandle<(Vec<String>, usize)>>,
    range: FrameRange,
    /// After a seek, frames are numbered from their time rather than by counting.
    index_from_time: bool,
    next_index: usize,
    yielded: usize,
    /// Frames come at 1/`scale` of the video's size ([`scaled_size`]).
    scale: u32,
}

/// The size of a `width`×`height` frame decoded at 1/`k`: the whole k×k blocks, as
/// `fsp_track::downsample` counts them.
pub fn scaled_size(width: u32, height: u32, k: u32) -> (u32, u32) {
    let k = k.max(1);
    (width / k, height / k)
}

/// The largest factor ffmpeg's pipe scales by ([`scale_filter`]); beyond it frames are
/// decoded whole and averaged in fsp.
pub const MAX_PIPE_SCALE: u32 = 6;

/// The filters that decode at 1/`k` (nothing for `k` = 1): to RGB first, the remainder of
/// whole k×k blocks cropped, then swscale's `area` averaging. On decoded video frames (GRID's
/// MPEG-1, LatentSync's 1080×1920 HEVC) that is each k×k block's rounded RGB mean, the box
/// filter of `fsp_track::downsample`, to within one level for k = 2…6 and 8; at k = 7 it was
/// up to 11 levels off on GRID, hence [`MAX_PIPE_SCALE`]. Scaling before the conversion to
/// RGB, a fifth cheaper, averages the subsampled chroma instead: up to 39 levels off at
/// GRID's colour edges, the lips'.
fn scale_filter(width: u32, height: u32, k: u32) -> String {
    if k <= 1 {
        return String::new();
    }
    let (w, h) = scaled_size(width, height, k);
    let crop = if (w * k, h * k) == (width, height) {
        String::new()
    } else {
        format!(",crop={}:{}:0:0", w * k, h * k)
    };
    format!(",format=rgb24{crop},scale={w}:{h}:flags=area")
}

impl FfmpegReader {
    pub(super) fn spawn(source: &VideoSource, range: FrameRange, scale: u32) -> Result<Self> {
        let seek_to = range.start as f64 / source.info.fps - SEEK_MARGIN_S;
        if seek_to > 0.0 {
            let mut reader = FfmpegReader::spawn_with(source, range, Some(seek_to), scale)?;
            // MPEG-PS seeks are coarse and can land after the target: then decode from the start.
            if reader.first_index_after_seek(source) <= Some(range.start) {
                return Ok(reader);
            }
        }
        FfmpegReader::spawn_with(source, range, None, scale)
    }

    fn spawn_with(
        source: &VideoSource,
        range: FrameRange,
        seek: Option<f64>,
        scale: u32,
    ) -> Result<Self> {
        let Kind::File {
            stream_start,
            showinfo_no_checksum,
            ..
        } = source.kind
        else {
            unreachable!("ffmpeg reads video files")
        };
        let showinfo = if showinfo_no_checksum {
            "showinfo=checksum=0"
        } else {
            "showinfo"
        };
        let mut cmd = Command::new("ffmpeg");
        cmd.args([
            "-hide_banner",
            "-nostdin",
            "-nostats",
            "-loglevel",
            "level+info",
            "-copyts",
        ]);
        let filter = match seek {
            Some(t) => {
                cmd.args(["-ss", &format!("{t:.6}")]);
                let t0 = stream_start + (range.start as f64 - 0.5) / source.info.fps;
                format!("select=gte(t\\,{t0:.6}),{showinfo}")
            }
            None if range.start > 0 => format!("select=gte(n\\,{}),{showinfo}", range.start),
            None => showinfo.to_string(),
        };
        let filter = filter + &scale_filter(source.info.width, source.info.height, scale);
        cmd.arg("-i").arg(&source.path);
        cmd.args(["-map", "0:v:0", "-an", "-sn", "-dn", "-vf", &filter]);
        cmd.args(["-fps_mode", "passthrough"]);
        if let Some(end) = range.end {
            cmd.args(["-frames:v", &(end - range.start).to_string()]);
        }
        cmd.args(["-f", "rawvideo", "-pix_fmt", "rgb24", "pipe:1"]);
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| spawn_error("ffmpeg", e, &source.path))?;
        let stdout = BufReader::with_capacity(1 << 20, child.stdout.take().expect("piped"));
        let stderr = child.stderr.take().expect("piped");
        let (tx, times) = mpsc::channel();
        let log = std::thread::spawn(move || read_log_counted(stderr, tx));
        Ok(FfmpegReader {
            child,
            stdout,
            times,
            peeked: None,
            log: Some(log),
            range,
            index_from_time: seek.is_some(),
            next_index: range.start,
            yielded: 0,
            scale: scale.max(1),
        })
    }

    /// The index of the first frame after a seek (None when no frame came).
    fn first_index_after_seek(&mut self, source: &VideoSource) -> Option<usize> {
        let t = self.times.recv().ok()?;
        self.peeked = Some(t);
        t.map(|t| frame_index(source, t))
    }

    fn next_time(&mut self) -> Option<f64> {
        match self.peeked.take() {
            Some(t) => t,
            None => self
                .times
                .recv_timeout(std::time::Duration::from_secs(10))
                .ok()
                .flatten(),
        }
    }

    pub(super) fn next_frame(&mut self, source: &VideoSource) -> Option<Result<Frame>> {
        let (w, h) = scaled_size(source.info.width, source.info.height, self.scale);
        let Kind::File { file_start, .. } = source.kind else {
            unreachable!("ffmpeg reads video files")
        };
        loop {
            let mut buf = vec![0u8; w as usize * h as usize * 3];
            match read_full(&mut self.stdout, &mut buf) {
                Ok(0) => return self.finish(source),
                Ok(n) if n < buf.len() => {
                    let detail = format!(
                        "the decoder's output stopped inside frame {}",
                        self.next_index
                    );
                    return Some(Err(self.failure(source, detail)));
                }
                Ok(_) => {}
                Err(e) => return Some(Err(self.failure(source, e.to_string()))),
            }
            let t = self.next_time();
            let index = match (self.index_from_time, t) {
                (true, Some(t)) => frame_index(source, t),
                _ => self.next_index,
            };
            self.next_index = index + 1;
            if index < self.range.start {
                continue;
            }
            if self.range.end.is_some_and(|end| index >= end) {
                return None;
            }
            self.yielded += 1;
            let time_s = t.map_or(index as f64 / source.info.fps, |t| t - file_start);
            let image = RgbImage::from_raw(w, h, buf).expect("buffer holds one frame");
            return Some(Ok(Frame {
                index,
                time_s,
                image,
            }));
        }
    }

    /// Waits for ffmpeg at the end of its output: an error if it failed, gave no frame, or
    /// reported decode errors and gave fewer frames than the container lists (a damaged or
    /// truncated file; the frames before were yielded). Decode errors with every listed frame
    /// decoded are a warning on stderr: ffmpeg concealed the damaged blocks.
    fn finish(&mut self, source: &VideoSource) -> Option<Result<Frame>> {
        let status = self.child.wait();
        let log = self.log.take().map(|h| h.join().unwrap_or_default());
        let (log, last_error_at) = log.unwrap_or_default();
        let corrupt = |detail: String| {
            Some(Err(VideoError::Corrupt {
                path: source.path.clone(),
                detail,
            }))
        };
        if !status.is_ok_and(|s| s.success()) {
            return corrupt(format!("ffmpeg failed: {}", log.join(" | ")));
        }
        if self.yielded == 0 {
            if self.range.start > 0 && log.is_empty() {
                return Some(Err(VideoError::RangePastEnd {
                    path: source.path.clone(),
                    start: self.range.start,
                }));
            }
            return corrupt(format!("no frame could be decoded ({})", log.join(" | ")));
        }
        if !log.is_empty() {
            let expected = match self.range.end {
                Some(end) => Some(end.saturating_sub(self.range.start)),
                None => source
                    .info
                    .estimated_frames()
                    .map(|n| (n as usize).saturating_sub(self.range.start)),
            };
            // The decoder runs a few frames ahead of the log's frame count.
            let before_the_end = last_error_at + CONCEALED_MARGIN <= self.yielded;
            if before_the_end && expected.is_some_and(|n| n > 0 && self.yielded >= n) {
                // Damaged blocks inside complete frames, away from the end: ffmpeg conceals
                // them, and refusing the clip would be stricter than its user wants. A cut
                // file (an MPEG-PS one lists the shorter length) fails at its end: an error.
                eprintln!(
                    "warning: {}: ffmpeg reported decode errors but decoded all {} frames \
                     (damaged blocks concealed): {}",
                    source.path.display(),
                    self.yielded,
                    log.join(" | ")
                );
                return None;
            }
            let listed = source
                .info
                .n_frames
                .map_or(String::new(), |n| format!(" of {n}"));
            let detail = format!(
                "ffmpeg reported decode errors; {} frames{listed} decoded ({})",
                self.yielded,
                log.join(" | ")
            );
            return corrupt(detail);
        }
        None
    }

    fn failure(&mut self, source: &VideoSource, detail: String) -> VideoError {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let log = self.log.take().map(|h| h.join().unwrap_or_default());
        let log = log.unwrap_or_default().0.join(" | ");
        VideoError::Corrupt {
            path: source.path.clone(),
            detail: format!("{detail} ({log})"),
        }
    }
}

impl Drop for FfmpegReader {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn frame_index(source: &VideoSource, t: f64) -> usize {
    let Kind::File { stream_start, .. } = source.kind else {
        return 0;
    };
    ((t - stream_start) * source.info.fps).round().max(0.0) as usize
}

/// Reads until `buf` is full or the stream ends; returns the bytes read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Parses ffmpeg's log (`-loglevel level+...`): sends each `showinfo` frame's pts_time (None
/// when it has none) and returns the last error messages.
pub(super) fn read_log(stderr: impl Read, times: mpsc::Sender<Option<f64>>) -> Vec<String> {
    read_log_counted(stderr, times).0
}

/// Whether an ffmpeg log line is about writing the raw frames to the pipe rather than about
/// decoding: the rawvideo muxer logs "non monotonically increasing dts to muxer" at error level
/// when a container's timestamps are coarser than its frame rate (a .mov with a time base of 24
/// at 25 fps), although every frame decoded whole.
fn about_output(line: &str) -> bool {
    line.contains(" to muxer")
}

/// [`read_log`], also returning how many frames `showinfo` had logged at the last error.
fn read_log_counted(stderr: impl Read, times: mpsc::Sender<Option<f64>>) -> (Vec<String>, usize) {
    let mut errors: Vec<String> = Vec::new();
    let (mut shown, mut last_error_at) = (0, 0);
    let mut reader = BufReader::new(stderr);
    let mut line = Vec::new();
    while reader.read_until(b'\n', &mut line).unwrap_or(0) > 0 {
        let text = String::from_utf8_lossy(&line).trim().to_string();
        line.clear();
        if text.contains("Parsed_showinfo") {
            if let (true, Some(at)) = (text.contains(" n:"), text.find("pts_time:")) {
                let value = text[at + 9..].split_whitespace().next().unwrap_or("");
                let _ = times.send(value.parse::<f64>().ok());
                shown += 1;
            }
        } else if (text.contains("[error] ") || text.contains("[fatal] ")) && !about_output(&text) {
            errors.push(text.replace("[error] ", "").replace("[fatal] ", ""));
            last_error_at = shown;
            if errors.len() > 4 {
                errors.remove(0);
            }
        }
    }
    (errors, last_error_at)
}
