//! Videos and images that cannot be read: missing, empty, cut, foreign, huge; image folders; the pixel formats that are not bad input.
use super::*;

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
        let out = fsp()
            .arg("adapt")
            .arg(fixtures().join(format!("frame0-{fmt}.png")))
            .arg("--landmarks")
            .arg(landmarks0())
            .arg("--out")
            .arg(&s)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{fmt}: {}",
            String::from_utf8_lossy(&out.stderr)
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
