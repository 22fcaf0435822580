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

#[path = "cli_bad_input/input_files.rs"]
mod input_files;
#[path = "cli_bad_input/media.rs"]
mod media;
#[path = "cli_bad_input/outputs.rs"]
mod outputs;
