//! Bad input for the real `fsp` binary (issue 11): missing, empty, truncated and foreign videos
//! and images, broken landmarks, model and subject files, outputs that cannot be written, frames
//! past the end, broken batch manifests, no Vulkan driver and no ffmpeg. Each case must exit 1
//! without a panic, name the bad input and the problem on stderr, and leave no output file.
//! Images in other pixel formats (grayscale, 16-bit, alpha, palette) are not bad input: `fsp
//! adapt` takes them, which is asserted too.
//!
//! The fixtures are made at test time in a temporary folder (ffmpeg from a GRID clip, or
//! written here).
mod common;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::{fixture, fsp};
use fsp_core::model::DEFAULT_MODEL_BYTES;

fn grid() -> PathBuf {
    common::grid("bbaf2n")
}

/// Per-frame landmarks of [`grid`] (75 frames).
fn landmarks() -> PathBuf {
    fixture("bbaf2n.mediapipe468.json")
}

/// One-image landmarks of frame 0 of [`grid`].
fn landmarks0() -> PathBuf {
    fixture("bbaf2n.frame0.mediapipe468.json")
}

fn ffmpeg(args: &[&str], inputs_outputs: &[&Path]) {
    // `args` holds `{}` where the next of `inputs_outputs` goes.
    let mut c = Command::new("ffmpeg");
    c.args(["-v", "error", "-nostdin", "-y"]);
    let mut paths = inputs_outputs.iter();
    for a in args {
        if *a == "{}" {
            c.arg(paths.next().expect("a path for each {}"));
        } else {
            c.arg(a);
        }
    }
    let o = c.output().expect("ffmpeg runs (apt-get install ffmpeg)");
    assert!(
        o.status.success(),
        "ffmpeg {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The fixtures, made once: a temporary folder shared by the tests.
fn fixtures() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let p = |n: &str| d.path().join(n);
        let g = grid();
        // H.264 mp4s of the clip: the index (moov atom) at the end, or at the front.
        let h264 = ["-c:v", "libx264", "-preset", "ultrafast", "-an"];
        let mut a = vec!["-i", "{}"];
        a.extend(h264);
        a.push("{}");
        ffmpeg(&a, &[&g, &p("whole.mp4")]);
        let mut a = vec!["-i", "{}"];
        a.extend(h264);
        a.extend(["-movflags", "+faststart", "{}"]);
        ffmpeg(&a, &[&g, &p("whole-faststart.mp4")]);
        let whole = std::fs::read(p("whole.mp4")).unwrap();
        std::fs::write(p("cut.mp4"), &whole[..whole.len() / 2]).unwrap();
        let fast = std::fs::read(p("whole-faststart.mp4")).unwrap();
        std::fs::write(p("cut-data.mp4"), &fast[..fast.len() * 35 / 100]).unwrap();
        // Audio only, in an mp4 container.
        ffmpeg(
            &["-i", "{}", "-vn", "-c:a", "aac", "-f", "mp4", "{}"],
            &[&g, &p("voice.mp4")],
        );
        // Frame 0 as PNG in several pixel formats.
        for fmt in [
            "rgb24", "gray", "gray16be", "rgb48be", "rgba", "ya8", "rgba64be", "pal8",
        ] {
            ffmpeg(
                &["-i", "{}", "-frames:v", "1", "-pix_fmt", fmt, "{}"],
                &[&g, &p(&format!("frame0-{fmt}.png"))],
            );
        }
        let png = std::fs::read(p("frame0-rgba.png")).unwrap();
        std::fs::write(p("cut.png"), &png[..png.len() / 3]).unwrap();
        std::fs::write(p("huge.png"), huge_png(60_000, 60_000)).unwrap();
        std::fs::write(p("empty.mp4"), b"").unwrap();
        std::fs::write(p("noise.mp4"), noise(64 * 1024)).unwrap();
        std::fs::write(p("notes.png"), "these are my notes, not an image\n").unwrap();
        std::fs::write(p("somefile.txt"), "a regular file\n").unwrap();
        d
    })
    .path()
}

/// Deterministic pseudo-random bytes (xorshift), not starting with any container's magic.
fn noise(n: usize) -> Vec<u8> {
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut v: Vec<u8> = (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect();
    v[..4].copy_from_slice(b"\x13\x37\x00\x42");
    v
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A valid PNG header claiming a `w`×`h` RGB image, with a few bytes of pixel data.
fn huge_png(w: u32, h: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend(data);
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    }
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    // zlib: one stored block of 16 zero bytes, then its Adler-32 (of zeros: 16 << 16 | 1).
    let mut idat = vec![0x78, 0x01, 0x01, 16, 0, !16, 0xff];
    idat.extend([0u8; 16]);
    idat.extend(((16u32 << 16) | 1).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &idat);
    chunk(&mut out, b"IEND", &[]);
    out
}

/// A subject adapted on frame 0 of [`grid`] by `fsp adapt`, as JSON.
fn subject_json() -> &'static serde_json::Value {
    static S: OnceLock<serde_json::Value> = OnceLock::new();
    S.get_or_init(|| {
        let p = fixtures().join("subject-made-once.json");
        let o = fsp()
            .arg("adapt")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks0())
            .arg("--out")
            .arg(&p)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
    })
}

/// Runs `c`, which must fail on bad input: exit 1, no panic, every one of `needles` in stderr,
/// and nothing at `out`. Returns stderr.
#[track_caller]
fn fails(c: &mut Command, out: &Path, needles: &[&str]) -> String {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(
        o.status.code(),
        Some(1),
        "expected exit 1\nstdout: {}\nstderr: {err}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "a panic: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}: {err}");
    }
    assert!(!out.exists(), "{} must not be written", out.display());
    err
}

/// A fresh output folder for one case.
fn out_dir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// `fsp track VIDEO --landmarks (per-frame) --out OUT --backend cpu --quiet`.
fn track(video: &Path, out: &Path) -> Command {
    let mut c = fsp();
    c.arg("track")
        .arg(video)
        .arg("--landmarks")
        .arg(landmarks())
        .arg("--out")
        .arg(out)
        .args(["--backend", "cpu", "--quiet"]);
    c
}

// ---- videos ----

#[test]
fn missing_video() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let video = o.path().join("no-such-clip.mp4");
    fails(
        &mut track(&video, &csv),
        &csv,
        &["no-such-clip.mp4", "does not exist"],
    );
}

#[test]
fn empty_video_file() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    fails(
        &mut track(&fixtures().join("empty.mp4"), &csv),
        &csv,
        &["empty.mp4", "is empty (0 bytes)"],
    );
}

/// An mp4 cut in half loses its index (written last): ffprobe cannot open it. It used to be
/// reported as "not a video" like a text file; it is a cut video.
#[test]
fn truncated_mp4_without_its_index() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    fails(
        &mut track(&fixtures().join("cut.mp4"), &csv),
        &csv,
        &["cut.mp4", "corrupt or truncated", "MP4/MOV", "cut short"],
    );
}

/// An mp4 with its index at the front, cut at 35 %: it opens, and decoding stops early.
#[test]
fn truncated_mp4_with_its_index() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let json = o.path().join("t.json");
    fails(
        track(&fixtures().join("cut-data.mp4"), &csv)
            .arg("--json")
            .arg(&json),
        &csv,
        &["cut-data.mp4", "corrupt or truncated", "of 75 decoded"],
    );
    assert!(!json.exists());
}

#[test]
fn random_bytes_named_mp4() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    fails(
        &mut track(&fixtures().join("noise.mp4"), &csv),
        &csv,
        &["noise.mp4", "is not a video ffprobe can read"],
    );
}

#[test]
fn audio_only_file() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    fails(
        &mut track(&fixtures().join("voice.mp4"), &csv),
        &csv,
        &["voice.mp4", "has no video stream"],
    );
}

#[test]
fn landmarks_of_random_bytes_named_mp4() {
    let o = out_dir();
    let out = o.path().join("l.json");
    fails(
        fsp()
            .arg("landmarks")
            .arg(fixtures().join("noise.mp4"))
            .arg("--out")
            .arg(&out),
        &out,
        &["noise.mp4", "not a video"],
    );
}

#[test]
fn no_ffmpeg_on_path() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    fails(
        track(&grid(), &csv).env("PATH", o.path()),
        &csv,
        &["`ffprobe` was not found on PATH", "apt-get install ffmpeg"],
    );
}

// ---- images ----

#[test]
fn text_file_named_png() {
    let o = out_dir();
    let s = o.path().join("s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(fixtures().join("notes.png"))
            .arg("--landmarks")
            .arg(landmarks0())
            .arg("--out")
            .arg(&s),
        &s,
        &["notes.png", "Invalid PNG signature", "not a png/jpg image"],
    );
}

#[test]
fn truncated_png() {
    let o = out_dir();
    let s = o.path().join("s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(fixtures().join("cut.png"))
            .arg("--landmarks")
            .arg(landmarks0())
            .arg("--out")
            .arg(&s),
        &s,
        &["cut.png", "damaged, truncated"],
    );
}

/// A PNG whose header claims 60000×60000 pixels (10 GB of RGB): refused, not allocated.
#[test]
fn huge_png_frame() {
    let o = out_dir();
    let out = o.path().join("l.json");
    fails(
        fsp()
            .arg("landmarks")
            .arg(fixtures().join("huge.png"))
            .args(["--quiet", "--out"])
            .arg(&out),
        &out,
        &["huge.png", "too large to decode"],
    );
}

#[test]
fn image_folder_without_images() {
    let o = out_dir();
    let frames = o.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let csv = o.path().join("t.csv");
    fails(
        &mut track(&frames, &csv),
        &csv,
        &["frames", "holds no png/jpg images"],
    );
}

#[test]
fn image_folder_with_frames_of_two_sizes() {
    let o = out_dir();
    let frames = o.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    std::fs::copy(
        fixtures().join("frame0-rgb24.png"),
        frames.join("frame_0001.png"),
    )
    .unwrap();
    image::open(fixtures().join("frame0-rgb24.png"))
        .unwrap()
        .thumbnail(180, 144)
        .save(frames.join("frame_0002.png"))
        .unwrap();
    let csv = o.path().join("t.csv");
    let mut c = fsp();
    c.arg("track")
        .arg(&frames)
        .arg("--landmarks")
        .arg(landmarks0())
        .arg("--out")
        .arg(&csv)
        .args(["--backend", "cpu", "--quiet"]);
    fails(
        &mut c,
        &csv,
        &["frame_0002.png", "(180, 144)", "must have the same size"],
    );
}

/// Grayscale, 16-bit, alpha and palette PNGs are converted to 8-bit RGB: `fsp adapt` works on
/// each and gives the subject it gives on the 8-bit RGB frame.
#[test]
fn png_pixel_formats_adapt_like_rgb() {
    let o = out_dir();
    let rms = |fmt: &str| -> f64 {
        let s = o.path().join(format!("{fmt}.json"));
        common::run_ok(
            fsp()
                .arg("adapt")
                .arg(fixtures().join(format!("frame0-{fmt}.png")))
                .arg("--landmarks")
                .arg(landmarks0())
                .arg("--out")
                .arg(&s),
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&s).unwrap()).unwrap();
        assert_eq!(v["subject"]["camera"]["width"], 360, "{fmt}");
        v["subject"]["rms_px"].as_f64().unwrap()
    };
    let reference = rms("rgb24");
    for fmt in [
        "gray", "gray16be", "rgb48be", "rgba", "ya8", "rgba64be", "pal8",
    ] {
        // Adaptation uses the landmarks only; the frame becomes the texture.
        assert!((rms(fmt) - reference).abs() < 1e-9, "{fmt}");
    }
}

// ---- landmarks JSON ----

/// `fsp track GRID --landmarks FILE` where FILE holds `text`; the error must name FILE.
fn bad_landmarks(file: &str, text: &str, needles: &[&str]) {
    let o = out_dir();
    let l = o.path().join(file);
    std::fs::write(&l, text).unwrap();
    let csv = o.path().join("t.csv");
    let mut c = fsp();
    c.arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(&l)
        .arg("--out")
        .arg(&csv)
        .args(["--backend", "cpu", "--quiet"]);
    let mut all = vec![file];
    all.extend(needles);
    fails(&mut c, &csv, &all);
}

/// The frame-0 landmarks as JSON with its points changed by `edit`; `SENTINEL` coordinates are
/// then replaced by `literal` in the text.
fn edited_landmarks(edit: impl FnOnce(&mut Vec<[f64; 2]>), literal: &str) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(landmarks0()).unwrap()).unwrap();
    let mut points: Vec<[f64; 2]> = serde_json::from_value(v["points"].clone()).unwrap();
    edit(&mut points);
    v["points"] = serde_json::to_value(points).unwrap();
    v.to_string().replace("12345.5", literal)
}

const SENTINEL: f64 = 12345.5;

#[test]
fn landmarks_malformed_json() {
    bad_landmarks(
        "cut.json",
        r#"{"scheme": "mediapipe468", "image_size": [360, 288], "points": [[1, 2],"#,
        &["malformed landmarks JSON", "line 1"],
    );
}

#[test]
fn landmarks_of_an_unknown_scheme() {
    let text = std::fs::read_to_string(landmarks0())
        .unwrap()
        .replace("mediapipe468", "dlib5");
    bad_landmarks(
        "dlib.json",
        &text,
        &["unknown landmark scheme \"dlib5\"", "mediapipe468"],
    );
}

#[test]
fn landmarks_of_the_wrong_point_count() {
    let text = edited_landmarks(|p| p.truncate(100), "");
    bad_landmarks(
        "short.json",
        &text,
        &["scheme mediapipe468 expects 468 points, got 100"],
    );
}

/// Python's json.dump writes NaN, which is not JSON: the message now says so.
#[test]
fn landmarks_with_nan() {
    let text = edited_landmarks(|p| p[10][0] = SENTINEL, "NaN");
    bad_landmarks(
        "nan.json",
        &text,
        &["malformed landmarks JSON", "a coordinate is NaN"],
    );
}

#[test]
fn landmarks_with_a_null_coordinate() {
    let text = edited_landmarks(|p| p[3][1] = SENTINEL, "null");
    bad_landmarks(
        "null.json",
        &text,
        &[
            "invalid type: null",
            "\"points\": null for a frame without a face",
        ],
    );
}

#[test]
fn landmarks_outside_the_image() {
    let text = edited_landmarks(|p| p[5] = [900.0, 100.0], "");
    bad_landmarks(
        "outside.json",
        &text,
        &["point 5 = (900, 100)", "outside the 360x288 image"],
    );
}

/// Coordinates normalised to [0, 1] used to pass (every point is inside the image) and track a
/// one-pixel face to a meaningless result with exit 0.
#[test]
fn landmarks_normalised_to_the_unit_square() {
    let text = edited_landmarks(
        |p| {
            for q in p.iter_mut() {
                *q = [q[0] / 360.0, q[1] / 288.0];
            }
        },
        "",
    );
    bad_landmarks(
        "normalised.json",
        &text,
        &["look normalised", "multiply x by the width"],
    );
}

#[test]
fn landmarks_file_missing() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let mut c = fsp();
    c.arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(o.path().join("no-such-landmarks.json"))
        .arg("--out")
        .arg(&csv);
    fails(&mut c, &csv, &["no-such-landmarks.json", "does not exist"]);
}

// ---- model files ----

/// `fsp model figure --model FILE --out fig.png` where FILE holds `bytes`.
fn bad_model(file: &str, bytes: &[u8], needles: &[&str]) {
    let o = out_dir();
    let m = o.path().join(file);
    std::fs::write(&m, bytes).unwrap();
    let png = o.path().join("fig.png");
    let mut all = vec![file];
    all.extend(needles);
    fails(
        fsp()
            .args(["model", "figure", "--model"])
            .arg(&m)
            .arg("--out")
            .arg(&png),
        &png,
        &all,
    );
    // `fsp model info` reads it the same way.
    let e = common::run_err(fsp().args(["model", "info", "--model"]).arg(&m), 1);
    assert!(e.contains(file), "{e}");
}

#[test]
fn model_file_truncated() {
    bad_model(
        "cut.bin",
        &DEFAULT_MODEL_BYTES[..DEFAULT_MODEL_BYTES.len() / 2],
        &["model file is truncated", "fsp model build"],
    );
}

#[test]
fn model_file_of_another_version() {
    let mut b = DEFAULT_MODEL_BYTES.to_vec();
    b[8..12].copy_from_slice(&3u32.to_le_bytes());
    bad_model(
        "v3.bin",
        &b,
        &[
            "model file version 3",
            "reads versions 1 to 2",
            "fsp model build",
        ],
    );
}

/// A short file that is not a model used to be reported as a truncated model.
#[test]
fn model_file_that_is_not_a_model() {
    bad_model("notes.bin", b"hi\n", &["not an fsp model file"]);
}

// ---- subject files ----

/// `fsp track GRID --subject FILE` where FILE holds `text`.
fn bad_subject(file: &str, text: &str, needles: &[&str]) {
    let o = out_dir();
    let s = o.path().join(file);
    std::fs::write(&s, text).unwrap();
    let csv = o.path().join("t.csv");
    let mut all = vec![file];
    all.extend(needles);
    fails(
        fsp()
            .arg("track")
            .arg(grid())
            .arg("--subject")
            .arg(&s)
            .arg("--out")
            .arg(&csv)
            .args(["--backend", "cpu", "--quiet"]),
        &csv,
        &all,
    );
}

#[test]
fn subject_file_truncated() {
    let text = subject_json().to_string();
    bad_subject(
        "cut-subject.json",
        &text[..text.len() / 2],
        &["is not an fsp subject file", "fsp adapt"],
    );
}

#[test]
fn subject_file_of_another_model() {
    let mut v = subject_json().clone();
    v["subject"]["model_id"] = "0123456789abcdef".into();
    bad_subject(
        "other-model.json",
        &v.to_string(),
        &["was made with model 0123456789abcdef", "fsp adapt"],
    );
}

#[test]
fn subject_file_of_another_version() {
    let mut v = subject_json().clone();
    v["version"] = 2.into();
    bad_subject(
        "v2-subject.json",
        &v.to_string(),
        &["version 2", "fsp adapt"],
    );
}

// ---- outputs ----

#[test]
fn out_in_a_folder_that_does_not_exist() {
    let o = out_dir();
    let csv = o.path().join("no-such-folder/t.csv");
    fails(
        &mut track(&grid(), &csv),
        &csv,
        &["no-such-folder", "does not exist"],
    );
}

/// Tests may run as root, where a read-only folder does not stop writes: a path under a regular
/// file cannot be written by anyone.
#[test]
fn out_under_a_regular_file() {
    let csv = fixtures().join("somefile.txt/out.csv");
    fails(
        &mut track(&grid(), &csv),
        &csv,
        &["somefile.txt/out.csv", "is a file, not a folder"],
    );
}

#[test]
fn json_under_a_regular_file() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let json = fixtures().join("somefile.txt/out.json");
    fails(
        track(&grid(), &csv).arg("--json").arg(&json),
        &json,
        &["somefile.txt/out.json", "is a file, not a folder"],
    );
    assert!(!csv.exists(), "no CSV without its JSON");
}

#[test]
fn adapt_out_under_a_regular_file() {
    let s = fixtures().join("somefile.txt/s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks0())
            .arg("--out")
            .arg(&s),
        &s,
        &["somefile.txt/s.json", "is a file, not a folder"],
    );
}

#[test]
fn out_is_an_existing_folder() {
    let o = out_dir();
    let results = o.path().join("results");
    std::fs::create_dir(&results).unwrap();
    let o2 = fsp()
        .arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(landmarks())
        .arg("--out")
        .arg(&results)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o2.stderr);
    assert_eq!(o2.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("results") && err.contains("is a folder"),
        "{err}"
    );
    assert!(results.is_dir());
    assert_eq!(std::fs::read_dir(&results).unwrap().count(), 0);
}

// ---- frames past the end ----

#[test]
fn adapt_frame_past_the_end() {
    let o = out_dir();
    let s = o.path().join("s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks0())
            .args(["--frame", "500", "--out"])
            .arg(&s),
        &s,
        &["bbaf2n.mpg", "frame 500", "past the end"],
    );
}

#[test]
fn fit_frame_past_the_end() {
    let o = out_dir();
    let j = o.path().join("fit.json");
    fails(
        fsp()
            .arg("fit")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks0())
            .args(["--frame", "500", "--json"])
            .arg(&j),
        &j,
        &["bbaf2n.mpg", "frame 500", "past the end"],
    );
}

#[test]
fn track_start_past_the_end() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let mut c = fsp();
    c.arg("track")
        .arg(grid())
        .arg("--landmarks")
        .arg(landmarks0())
        .args(["--start", "500", "--backend", "cpu", "--quiet", "--out"])
        .arg(&csv);
    fails(&mut c, &csv, &["bbaf2n.mpg", "frame 500", "past the end"]);
}

#[test]
fn per_frame_landmarks_without_the_frame() {
    let o = out_dir();
    let s = o.path().join("s.json");
    fails(
        fsp()
            .arg("adapt")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks())
            .args(["--frame", "80", "--out"])
            .arg(&s),
        &s,
        &["no entry for frame 80", "frames 0..=74"],
    );
}

// ---- batch manifests ----

#[test]
fn batch_of_an_empty_folder() {
    let o = out_dir();
    let videos = o.path().join("empty-folder");
    std::fs::create_dir(&videos).unwrap();
    let out = o.path().join("results");
    fails(
        fsp().arg("batch").arg(&videos).arg("--out").arg(&out),
        &out,
        &["empty-folder", "holds no videos"],
    );
}

#[test]
fn batch_manifest_without_a_video_column() {
    let o = out_dir();
    let m = o.path().join("manifest.csv");
    std::fs::write(&m, "clip,landmarks\nbbaf2n.mpg,l.json\n").unwrap();
    let out = o.path().join("results");
    fails(
        fsp().arg("batch").arg(&m).arg("--out").arg(&out),
        &out,
        &["manifest.csv", "no `video` column", "clip,landmarks"],
    );
}

#[test]
fn batch_manifest_empty() {
    let o = out_dir();
    let m = o.path().join("nothing.csv");
    std::fs::write(&m, "").unwrap();
    let out = o.path().join("results");
    fails(
        fsp().arg("batch").arg(&m).arg("--out").arg(&out),
        &out,
        &["nothing.csv", "is empty"],
    );
}

// ---- no GPU driver ----

/// `--backend gpu` on this machine finds lavapipe (a CPU Vulkan driver) and works; with the
/// Vulkan loader pointed at no driver it must fail clearly, naming the package to install.
#[test]
fn gpu_backend_without_a_vulkan_driver() {
    let o = out_dir();
    let csv = o.path().join("t.csv");
    let none = o.path().join("no-driver.json");
    fails(
        fsp()
            .arg("track")
            .arg(grid())
            .arg("--landmarks")
            .arg(landmarks())
            .args(["--end", "3", "--backend", "gpu", "--quiet", "--out"])
            .arg(&csv)
            .env("VK_ICD_FILENAMES", &none)
            .env("VK_DRIVER_FILES", &none),
        &csv,
        &["no GPU adapter", "mesa-vulkan-drivers"],
    );
}
