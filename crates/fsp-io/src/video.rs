//! Video input and output through the `ffmpeg`/`ffprobe` programs (subprocesses, no FFI).
//!
//! [`VideoSource::open`] takes a video file, a folder of numbered images or one image;
//! [`VideoSource::frames`] streams [`Frame`]s (RGB, presentation time from the container), one at
//! a time, never holding the whole video. [`VideoWriter`] pipes RGB frames into ffmpeg to write
//! an H.264 mp4 atomically.

mod decode;
mod writer;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};

use image::RgbImage;

use decode::FfmpegReader;
pub use decode::{scaled_size, MAX_PIPE_SCALE};
pub use writer::{VideoWriter, VideoWriterOptions};

/// Frame rate given to a folder of images or a single image unless told otherwise.
pub const DEFAULT_IMAGE_FPS: f64 = 25.0;
const INSTALL: &str = "install it with `apt-get install ffmpeg`";

/// What went wrong reading or writing video, naming the input and the fix.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("{0} does not exist: check the path")]
    Missing(PathBuf),
    #[error("`{0}` was not found on PATH: {INSTALL}")]
    FfmpegMissing(&'static str),
    #[error("{path} is not a video ffprobe can read ({detail}): give a video file (mp4, mov, mkv, mpg, ...), a folder of numbered images or a png/jpg image")]
    NotAVideo { path: PathBuf, detail: String },
    #[error("{0} has no video stream (audio only?): give a file with video")]
    NoVideoStream(PathBuf),
    #[error("{0} is empty (0 bytes): copy or export the video again")]
    Empty(PathBuf),
    #[error("{path} is corrupt or truncated: {detail}; copy or export the video again")]
    Corrupt { path: PathBuf, detail: String },
    #[error("folder {0} holds no png/jpg images: put numbered frames (frame_0001.png, ...) in it")]
    EmptyFolder(PathBuf),
    #[error("{0} has no number in its name: name every image in the folder with its frame number (frame_0001.png)")]
    Unnumbered(PathBuf),
    #[error("{path} is {got:?} (w, h) but {first} is {expected:?}: every image in a folder must have the same size")]
    DimensionMismatch {
        path: PathBuf,
        first: PathBuf,
        expected: (u32, u32),
        got: (u32, u32),
    },
    #[error("cannot read image {path}: {}", image_problem(.source))]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
    #[error(
        "frame range {start}..{end} is empty: end is exclusive and must be greater than start"
    )]
    EmptyRange { start: usize, end: usize },
    #[error("frame range starts at frame {start}, past the end of {path}: choose a smaller start")]
    RangePastEnd { path: PathBuf, start: usize },
    #[error("{what} {path}: {source}")]
    Io {
        what: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "frame is {got:?} (w, h) but the video {path} is {expected:?}: write frames of one size"
    )]
    FrameSize {
        path: PathBuf,
        expected: (u32, u32),
        got: (u32, u32),
    },
    #[error("ffmpeg failed writing {path}: {detail}")]
    Encode { path: PathBuf, detail: String },
    #[error("frame {frame} is past the end of {path} ({n} frames): choose an earlier frame")]
    FramePastEnd {
        frame: usize,
        path: PathBuf,
        n: usize,
    },
}

type Result<T> = std::result::Result<T, VideoError>;

/// Size, rate and length of a video source.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    pub width: u32,
    pub height: u32,
    /// Frames per second (the stream's average rate, else its base rate).
    pub fps: f64,
    /// Number of frames when the container says (or for image sources).
    pub n_frames: Option<u64>,
    /// Duration in seconds when known.
    pub duration: Option<f64>,
}

impl VideoInfo {
    /// `n_frames`, else duration × fps rounded (MPEG-PS files list no frame count).
    pub fn estimated_frames(&self) -> Option<u64> {
        self.n_frames
            .or_else(|| self.duration.map(|d| (d * self.fps).round() as u64))
    }
}

/// One decoded frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// 0-based frame number in the source.
    pub index: usize,
    /// Presentation time (s) from the container, relative to the file's start; index / fps
    /// where the container gives none.
    pub time_s: f64,
    pub image: RgbImage,
}

/// Frames `start..end` (start inclusive, end exclusive, None = to the end).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameRange {
    pub start: usize,
    pub end: Option<usize>,
}

impl FrameRange {
    pub fn all() -> FrameRange {
        FrameRange::default()
    }
    pub fn new(start: usize, end: Option<usize>) -> FrameRange {
        FrameRange { start, end }
    }
}

#[derive(Debug, Clone)]
enum Kind {
    /// A video file; `start_time` of the file and of its video stream (s), and whether the
    /// installed ffmpeg's `showinfo` filter takes `checksum=0` (libavfilter 8, FFmpeg 5, or
    /// later): the frame times are all the decoder reads of its log, and the checksums it
    /// otherwise computes of every frame cost ffmpeg a fifth of its decoding time on a
    /// 1080×1920 HEVC clip (2.30 against 2.85–2.91 s for latentsync's 250 frames).
    File {
        file_start: f64,
        stream_start: f64,
        showinfo_no_checksum: bool,
    },
    /// Numbered images sorted by their number.
    Images(Vec<PathBuf>),
}

/// A source of frames: a video file, a folder of numbered images or one image.
#[derive(Debug, Clone)]
pub struct VideoSource {
    path: PathBuf,
    info: VideoInfo,
    kind: Kind,
    /// The frame last given to [`VideoSource::remember`] (shared by clones).
    remembered: Arc<Mutex<Option<Frame>>>,
}

impl VideoSource {
    /// Decodes frame `index` (or takes it from [`VideoSource::remember`]).
    pub fn read_frame(&self, index: usize) -> Result<Frame> {
        if let Some(frame) = self.remembered(index) {
            return Ok(frame);
        }
        let mut frames = self.frames(FrameRange::new(index, Some(index + 1)))?;
        match frames.next() {
            Some(frame) => frame,
            None => Err(VideoError::FramePastEnd {
                frame: index,
                path: self.path().to_path_buf(),
                n: self.info().estimated_frames().unwrap_or(0) as usize,
            }),
        }
    }

    /// Keeps `frame` (one at a time), so that reading it again ([`VideoSource::remembered`],
    /// `read_frame`) needs no decoder: a face found on a frame and the adaptation on
    /// that frame then share one decode.
    pub fn remember(&self, frame: &Frame) {
        *self.remembered.lock().unwrap_or_else(|e| e.into_inner()) = Some(frame.clone());
    }

    /// The remembered frame, when it is frame `index`.
    pub fn remembered(&self, index: usize) -> Option<Frame> {
        let slot = self.remembered.lock().unwrap_or_else(|e| e.into_inner());
        slot.as_ref().filter(|f| f.index == index).cloned()
    }

    /// Opens a video file, a folder of numbered png/jpg images or one png/jpg image (images at
    /// [`DEFAULT_IMAGE_FPS`]).
    pub fn open(path: impl AsRef<Path>) -> Result<VideoSource> {
        VideoSource::open_with_fps(path, DEFAULT_IMAGE_FPS)
    }

    /// As [`open`](Self::open), with the frame rate to give image sources.
    pub fn open_with_fps(path: impl AsRef<Path>, image_fps: f64) -> Result<VideoSource> {
        let path = path.as_ref().to_path_buf();
        let meta = std::fs::metadata(&path).map_err(|_| VideoError::Missing(path.clone()))?;
        if meta.is_dir() {
            let files = numbered_images(&path)?;
            return VideoSource::images(path, files, image_fps);
        }
        if is_image(&path) {
            return VideoSource::images(path.clone(), vec![path], image_fps);
        }
        if meta.len() == 0 {
            return Err(VideoError::Empty(path));
        }
        probe(path)
    }

    fn images(path: PathBuf, files: Vec<PathBuf>, fps: f64) -> Result<VideoSource> {
        let (width, height) =
            image::image_dimensions(&files[0]).map_err(|source| VideoError::Image {
                path: files[0].clone(),
                source,
            })?;
        let n = files.len();
        let info = VideoInfo {
            width,
            height,
            fps,
            n_frames: Some(n as u64),
            duration: Some(n as f64 / fps),
        };
        let kind = Kind::Images(files);
        Ok(VideoSource {
            path,
            info,
            kind,
            remembered: Arc::default(),
        })
    }

    pub fn info(&self) -> &VideoInfo {
        &self.info
    }

    /// Whether [`frames_scaled`](Self::frames_scaled) at 1/`k` scales in the decoder (a video
    /// file, 2 ≤ k ≤ [`MAX_PIPE_SCALE`]) rather than after decoding whole frames.
    pub fn decodes_scaled(&self, k: u32) -> bool {
        matches!(self.kind, Kind::File { .. }) && (2..=MAX_PIPE_SCALE).contains(&k)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Streams the frames of `range`. A late start in a video file is reached by seeking.
    pub fn frames(&self, range: FrameRange) -> Result<FrameReader> {
        self.frames_scaled(range, 1)
    }

    /// As [`frames`](Self::frames), each frame at 1/`k` of the video's size
    /// ([`scaled_size`]): every k×k block's rounded mean, the box filter the tracker's
    /// working resolution is made with. ffmpeg scales a video file in its pipe (a ninth of the
    /// bytes of a 1080×1920 frame at k = 3; see [`decodes_scaled`](Self::decodes_scaled));
    /// otherwise frames are decoded whole and averaged ([`box_mean`]).
    pub fn frames_scaled(&self, range: FrameRange, k: u32) -> Result<FrameReader> {
        let k = k.max(1);
        let in_pipe = if self.decodes_scaled(k) { k } else { 1 };
        if let Some(end) = range.end {
            if end <= range.start {
                return Err(VideoError::EmptyRange {
                    start: range.start,
                    end,
                });
            }
        }
        let inner = match &self.kind {
            Kind::Images(files) => {
                if range.start >= files.len() {
                    return Err(VideoError::RangePastEnd {
                        path: self.path.clone(),
                        start: range.start,
                    });
                }
                let end = range.end.unwrap_or(usize::MAX).min(files.len());
                Inner::Images {
                    files: files[..end].to_vec(),
                    next: range.start,
                }
            }
            Kind::File { .. } => Inner::Ffmpeg(FfmpegReader::spawn(self, range, in_pipe)?),
        };
        Ok(FrameReader {
            source: self.clone(),
            inner,
            scale: k / in_pipe,
        })
    }
}

fn is_image(path: &Path) -> bool {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    matches!(ext.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")
}

/// The last run of digits in the file stem: `frame_0012.png` → 12.
fn file_number(path: &Path) -> Option<u64> {
    let stem = path.file_stem()?.to_str()?;
    let end = stem.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = stem[..end]
        .rfind(|c: char| !c.is_ascii_digit())
        .map_or(0, |i| i + 1);
    stem[start..end].parse().ok()
}

fn numbered_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let io = |source| VideoError::Io {
        what: "cannot list the image folder",
        path: dir.to_path_buf(),
        source,
    };
    let mut numbered = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.is_file() && is_image(&path) {
            let n = file_number(&path).ok_or_else(|| VideoError::Unnumbered(path.clone()))?;
            numbered.push((n, path));
        }
    }
    if numbered.is_empty() {
        return Err(VideoError::EmptyFolder(dir.to_path_buf()));
    }
    numbered.sort();
    Ok(numbered.into_iter().map(|(_, p)| p).collect())
}

fn spawn_error(program: &'static str, e: std::io::Error, path: &Path) -> VideoError {
    if e.kind() == std::io::ErrorKind::NotFound {
        VideoError::FfmpegMissing(program)
    } else {
        VideoError::Io {
            what: "cannot run ffmpeg for",
            path: path.to_path_buf(),
            source: e,
        }
    }
}

fn parse_rate(s: Option<&str>) -> Option<f64> {
    let (n, d) = s?.split_once('/')?;
    let (n, d): (f64, f64) = (n.parse().ok()?, d.parse().ok()?);
    (n > 0.0 && d > 0.0).then(|| n / d)
}

fn probe(path: PathBuf) -> Result<VideoSource> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-show_library_versions", "-select_streams", "v:0"])
        .arg("-show_entries")
        .arg("stream=width,height,r_frame_rate,avg_frame_rate,nb_frames,duration,start_time:format=duration,start_time")
        .args(["-of", "json"])
        .arg(&path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| spawn_error("ffprobe", e, &path))?;
    let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
    if !out.status.success() {
        let detail = last_line(&stderr);
        if let Some(kind) = container_signature(&path) {
            // An mp4 cut short loses its index (the moov atom is written last).
            let detail = format!(
                "it starts as {kind} but ffprobe cannot read it ({detail}), as happens when a \
                 download or copy was cut short"
            );
            return Err(VideoError::Corrupt { path, detail });
        }
        return Err(VideoError::NotAVideo { path, detail });
    }
    let json: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| VideoError::NotAVideo {
            path: path.clone(),
            detail: format!("unreadable ffprobe output: {e}"),
        })?;
    let Some(stream) = json["streams"].get(0) else {
        return Err(VideoError::NoVideoStream(path));
    };
    let num = |v: &serde_json::Value| v.as_str().and_then(|s| s.parse::<f64>().ok());
    let (width, height) = (stream["width"].as_u64(), stream["height"].as_u64());
    let (Some(width), Some(height)) = (width, height) else {
        let detail = "ffprobe reports no frame size".to_string();
        return Err(VideoError::Corrupt { path, detail });
    };
    let fps = parse_rate(stream["avg_frame_rate"].as_str())
        .or_else(|| parse_rate(stream["r_frame_rate"].as_str()))
        .unwrap_or(DEFAULT_IMAGE_FPS);
    let info = VideoInfo {
        width: width as u32,
        height: height as u32,
        fps,
        n_frames: stream["nb_frames"].as_str().and_then(|s| s.parse().ok()),
        duration: num(&stream["duration"]).or_else(|| num(&json["format"]["duration"])),
    };
    let file_start = num(&json["format"]["start_time"]).unwrap_or(0.0);
    let stream_start = num(&stream["start_time"]).unwrap_or(file_start);
    let kind = Kind::File {
        file_start,
        stream_start,
        showinfo_no_checksum: showinfo_takes_checksum_option(&json),
    };
    Ok(VideoSource {
        path,
        info,
        kind,
        remembered: Arc::default(),
    })
}

/// Whether ffprobe's `-show_library_versions` output names libavfilter 8 or later (FFmpeg 5+),
/// whose `showinfo` takes `checksum=0`; false when it names none.
fn showinfo_takes_checksum_option(probe: &serde_json::Value) -> bool {
    probe["library_versions"].as_array().is_some_and(|libs| {
        libs.iter()
            .find(|l| l["name"] == "libavfilter")
            .and_then(|l| l["major"].as_u64())
            .is_some_and(|major| major >= 8)
    })
}

/// What is wrong with an image that does not decode, and the fix.
fn image_problem(e: &image::ImageError) -> String {
    use image::ImageError as E;
    match e {
        E::Limits(_) => {
            format!("{e}: it is too large to decode (more than 512 MiB of pixels); scale it down")
        }
        E::Unsupported(_) => format!("{e}: convert it to an 8-bit png or a jpg"),
        E::Decoding(_) | E::IoError(_) => {
            format!("{e}: the file is damaged, truncated or not a png/jpg image; export it again")
        }
        _ => e.to_string(),
    }
}

/// The container a file's first bytes announce (MP4/MOV, Matroska/WebM, AVI, MPEG-PS), if any:
/// such a file that ffprobe cannot read is damaged or cut, not something else.
fn container_signature(path: &Path) -> Option<&'static str> {
    use std::io::Read;
    let mut head = Vec::with_capacity(12);
    std::fs::File::open(path)
        .ok()?
        .take(12)
        .read_to_end(&mut head)
        .ok()?;
    let h = head.as_slice();
    if h.len() >= 8 && &h[4..8] == b"ftyp" {
        Some("an MP4/MOV file")
    } else if h.starts_with(&[0x1a, 0x45, 0xdf, 0xa3]) {
        Some("a Matroska/WebM file")
    } else if h.len() >= 12 && h.starts_with(b"RIFF") && &h[8..12] == b"AVI " {
        Some("an AVI file")
    } else if h.starts_with(&[0, 0, 1, 0xba]) {
        Some("an MPEG program stream")
    } else {
        None
    }
}

fn last_line(s: &str) -> String {
    s.lines().last().unwrap_or("no message").trim().to_string()
}

/// Streams frames; see [`VideoSource::frames`]. Yields `Err` once and then ends when the input
/// turns out corrupt or truncated (after the frames that did decode) or an image cannot be read.
#[derive(Debug)]
pub struct FrameReader {
    source: VideoSource,
    inner: Inner,
    /// The factor frames are averaged by after decoding ([`box_mean`]; 1 when ffmpeg scaled
    /// them or none was asked).
    scale: u32,
}

#[derive(Debug)]
enum Inner {
    Ffmpeg(FfmpegReader),
    Images { files: Vec<PathBuf>, next: usize },
    Done,
}

impl Iterator for FrameReader {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Result<Frame>> {
        let item = match &mut self.inner {
            Inner::Done => return None,
            Inner::Ffmpeg(reader) => reader.next_frame(&self.source),
            Inner::Images { files, next } => {
                if *next >= files.len() {
                    None
                } else {
                    *next += 1;
                    Some(read_image(&self.source, &files[*next - 1], *next - 1))
                }
            }
        };
        let item = item.map(|frame| {
            frame.map(|mut f| {
                if self.scale > 1 {
                    f.image = box_mean(&f.image, self.scale);
                }
                f
            })
        });
        if !matches!(item, Some(Ok(_))) {
            self.inner = Inner::Done;
        }
        item
    }
}

fn read_image(source: &VideoSource, path: &Path, index: usize) -> Result<Frame> {
    let image = image::open(path)
        .map_err(|e| VideoError::Image {
            path: path.to_path_buf(),
            source: e,
        })?
        .into_rgb8();
    let expected = (source.info.width, source.info.height);
    if image.dimensions() != expected {
        let Kind::Images(files) = &source.kind else {
            unreachable!("image frames come from image sources")
        };
        return Err(VideoError::DimensionMismatch {
            path: path.to_path_buf(),
            first: files[0].clone(),
            expected,
            got: image.dimensions(),
        });
    }
    let time_s = index as f64 / source.info.fps;
    Ok(Frame {
        index,
        time_s,
        image,
    })
}

/// Each `k`×`k` block's rounded mean (the remainder of whole blocks cropped): a frame at
/// 1/`k` of its size, as ffmpeg's pipe gives it in [`VideoSource::frames_scaled`]; `k` = 1
/// copies.
pub fn box_mean(img: &RgbImage, k: u32) -> RgbImage {
    let k = k.max(1);
    if k == 1 {
        return img.clone();
    }
    let (w, h) = scaled_size(img.width(), img.height(), k);
    let n = k * k;
    RgbImage::from_fn(w, h, |x, y| {
        let mut s = [0u32; 3];
        for dy in 0..k {
            for dx in 0..k {
                let p = img.get_pixel(x * k + dx, y * k + dy).0;
                for c in 0..3 {
                    s[c] += u32::from(p[c]);
                }
            }
        }
        image::Rgb(s.map(|v| ((v + n / 2) / n) as u8))
    })
}

#[cfg(test)]
mod tests {
    use super::showinfo_takes_checksum_option;
    use serde_json::json;

    #[test]
    fn showinfo_checksum_option_needs_libavfilter_8() {
        let libs = |major: u64| {
            json!({"library_versions": [
                {"name": "libavutil", "major": 57},
                {"name": "libavfilter", "major": major},
            ]})
        };
        assert!(showinfo_takes_checksum_option(&libs(8)));
        assert!(showinfo_takes_checksum_option(&libs(10)));
        assert!(!showinfo_takes_checksum_option(&libs(7)));
        assert!(!showinfo_takes_checksum_option(&json!({"streams": []})));
        assert!(!showinfo_takes_checksum_option(
            &json!({"library_versions": [{"name": "libavutil", "major": 60}]})
        ));
    }
}
