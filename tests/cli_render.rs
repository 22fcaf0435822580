//! End-to-end: `fsp render` (side-by-side overlay videos) and `fsp animate` (a still photo
//! driven by a track), checked by decoding what they wrote with ffmpeg/ffprobe.
mod common;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::{fsp, grid, root, run_ok};
use fsp_io::track_file::{to_csv_string, FrameRecord};
use image::RgbImage;

/// Runs `c`, expects exit 1, and returns stderr.
fn run_err(c: &mut Command) -> String {
    common::run_err(c, 1)
}

/// GRID bbaf2n, frames 0..20, tracked once for all tests: (dir, csv, json).
fn tracked() -> &'static (tempfile::TempDir, PathBuf, PathBuf) {
    static T: OnceLock<(tempfile::TempDir, PathBuf, PathBuf)> = OnceLock::new();
    T.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let (csv, json) = (d.path().join("t.csv"), d.path().join("t.json"));
        run_ok(
            fsp()
                .arg("track")
                .arg(grid("bbaf2n"))
                .args(["--end", "20", "--quiet", "--out"])
                .arg(&csv)
                .arg("--json")
                .arg(&json),
        );
        (d, csv, json)
    })
}

/// (codec_type, width, height, frames, duration) of each stream.
fn streams(path: &Path) -> Vec<(String, u32, u32, u64, f64)> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-show_entries"])
        .args([
            "stream=codec_type,width,height,nb_read_frames,duration",
            "-of",
            "csv=p=0",
        ])
        .arg(path)
        .output()
        .expect("ffprobe runs (apt-get install ffmpeg)");
    assert!(out.status.success());
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |s: &str| s.parse::<f64>().unwrap_or(0.0);
            // csv=p=0 prints the entries in ffprobe's order: codec_type, width, height,
            // duration, nb_read_frames (audio streams have no width/height).
            if f[0] == "video" {
                (
                    f[0].to_string(),
                    num(f[1]) as u32,
                    num(f[2]) as u32,
                    num(f[4]) as u64,
                    num(f[3]),
                )
            } else {
                (f[0].to_string(), 0, 0, num(f[2]) as u64, num(f[1]))
            }
        })
        .collect()
}

/// Frame `n` of a video, decoded by ffmpeg.
fn frame(path: &Path, n: usize) -> RgbImage {
    let png = path.with_extension(format!("{n}.png"));
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-i"])
        .arg(path)
        .args(["-vf", &format!("select=eq(n\\,{n})"), "-vframes", "1"])
        .arg(&png)
        .status()
        .unwrap();
    assert!(status.success());
    image::open(&png).unwrap().into_rgb8()
}

fn panel(img: &RgbImage, k: u32, w: u32) -> RgbImage {
    image::imageops::crop_imm(img, k * w, 0, w, img.height()).to_image()
}

#[test]
fn render_shows_four_panels_that_agree_with_the_frame_and_keeps_the_audio() {
    let (d, _, json) = tracked();
    let out = d.path().join("overlay.mp4");
    run_ok(
        fsp()
            .arg("render")
            .arg(json)
            .arg("--video")
            .arg(grid("bbaf2n"))
            .arg("--out")
            .arg(&out)
            .arg("--quiet"),
    );
    let s = streams(&out);
    let video = s.iter().find(|s| s.0 == "video").expect("a video stream");
    let audio = s
        .iter()
        .find(|s| s.0 == "audio")
        .expect("the input's audio");
    assert_eq!(video.3, 20, "one output frame per tracked frame");
    assert!((video.4 - 0.8).abs() < 0.05, "video duration {}", video.4);
    assert!((audio.4 - 0.8).abs() < 0.1, "audio duration {}", audio.4);
    assert_eq!(video.1 % 4, 0, "four panels of equal width");
    let w = video.1 / 4;
    // The face crop (a box around the face, taller than wide, unlike the 360x288 frame),
    // magnified to at least 360 px high.
    assert!(w < video.2 && video.2 >= 360, "panels of {}x{}", w, video.2);

    let img = frame(&out, 10);
    let (orig, tex, wire, shaded) = (
        panel(&img, 0, w),
        panel(&img, 1, w),
        panel(&img, 2, w),
        panel(&img, 3, w),
    );
    // Where the textured model is drawn (not the black background), it looks like the frame:
    // a wrong pose or shape would put the texture's features elsewhere.
    let (mut covered, mut err, mut err_shifted) = (0usize, 0.0f64, 0.0f64);
    for (x, y, p) in tex.enumerate_pixels() {
        if p.0.iter().all(|&c| c < 40) || x < 8 || x + 8 >= w {
            continue;
        }
        covered += 1;
        let diff = |q: &image::Rgb<u8>| {
            (0..3)
                .map(|c| (p.0[c] as f64 - q.0[c] as f64).abs())
                .sum::<f64>()
                / 3.0
        };
        err += diff(orig.get_pixel(x, y));
        err_shifted += diff(orig.get_pixel(x - 8, y));
    }
    let n = covered as f64;
    assert!(
        covered as f64 > 0.3 * (w * video.2) as f64,
        "textured model covers {covered} px"
    );
    let (mae, mae_shifted) = (err / n, err_shifted / n);
    assert!(
        mae < 8.0 && mae < 0.5 * mae_shifted,
        "textured panel against the frame: {mae:.1} grey levels (8 px off: {mae_shifted:.1})"
    );
    // The wire-frame changes some pixels of the frame, not most.
    let changed = orig
        .pixels()
        .zip(wire.pixels())
        .filter(|(a, b)| (0..3).any(|c| (a.0[c] as i32 - b.0[c] as i32).abs() > 40))
        .count() as f64;
    let total = (w * video.2) as f64;
    assert!(
        changed > 0.05 * total && changed < 0.7 * total,
        "wire-frame changed {changed} of {total} px"
    );
    // The shaded model: lit skin over grey, brighter towards the light, no texture.
    let centre = shaded.get_pixel(w / 2, video.2 / 2).0;
    assert!(
        centre[0] > centre[2] + 10,
        "skin-coloured centre, got {centre:?}"
    );
}

#[test]
fn render_layout_and_full_frame_crop() {
    let (d, _, json) = tracked();
    let out = d.path().join("two.mp4");
    run_ok(
        fsp()
            .arg("render")
            .arg(json)
            .arg("--video")
            .arg(grid("bbaf2n"))
            .args([
                "--layout",
                "original,wire",
                "--crop",
                "full",
                "--scale",
                "1",
            ])
            .arg("--quiet")
            .arg("--out")
            .arg(&out),
    );
    let s = streams(&out);
    let video = s.iter().find(|s| s.0 == "video").unwrap();
    assert_eq!(
        (video.1, video.2, video.3),
        (720, 288, 20),
        "full frames at scale 1"
    );
}

#[test]
fn render_refuses_bad_input_without_writing() {
    let (d, csv, json) = tracked();
    let out = d.path().join("bad.mp4");
    let render = |track: &Path, video: &Path, extra: &[&str], out: &Path| {
        let mut c = fsp();
        c.arg("render")
            .arg(track)
            .arg("--video")
            .arg(video)
            .arg("--out")
            .arg(out)
            .args(extra);
        run_err(&mut c)
    };
    let e = render(csv, &grid("bbaf2n"), &[], &out);
    assert!(
        e.contains("does not carry the subject") && e.contains("--subject"),
        "{e}"
    );
    let e = render(json, &grid("bbaf2n"), &["--supersample", "9"], &out);
    assert!(e.contains("--supersample"), "{e}");
    let e = render(json, &grid("bbaf2n"), &[], &d.path().join("x.avi"));
    assert!(e.contains(".mp4"), "{e}");
    let e = render(
        json,
        &grid("bbaf2n"),
        &[],
        &d.path().join("no/such/dir/o.mp4"),
    );
    assert!(e.contains("no/such/dir"), "{e}");
    let e = render(&d.path().join("missing.json"), &grid("bbaf2n"), &[], &out);
    assert!(
        e.contains("missing.json") && e.contains("does not exist"),
        "{e}"
    );
    // A video of another size than the one tracked.
    let e = render(json, &root().join("assets/astronaut.png"), &[], &out);
    assert!(e.contains("give the video that was tracked"), "{e}");
    // A track JSON whose subject was stripped.
    let text = std::fs::read_to_string(json).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["meta"]["subject"]
        .as_object_mut()
        .unwrap()
        .remove("embedded");
    let stripped = d.path().join("stripped.json");
    std::fs::write(&stripped, v.to_string()).unwrap();
    let e = render(&stripped, &grid("bbaf2n"), &[], &out);
    assert!(
        e.contains("holds no subject") && e.contains("--subject"),
        "{e}"
    );
    // A damaged one.
    v["meta"]["subject"]["embedded"] = serde_json::json!({"format": "fsp-subject-embedded"});
    std::fs::write(&stripped, v.to_string()).unwrap();
    let e = render(&stripped, &grid("bbaf2n"), &[], &out);
    assert!(e.contains("damaged subject"), "{e}");
    assert!(!out.exists(), "no output after a failure");
}

/// A track of `n` frames at 25 fps with `jaw(t)` and a still frontal head.
fn synthetic_track(dir: &Path, n: usize, jaw: impl Fn(usize) -> f64) -> PathBuf {
    let records: Vec<FrameRecord> = (0..n)
        .map(|i| {
            let mut r = FrameRecord::lost(i, i as f64 / 25.0);
            r.jaw_opening = jaw(i);
            r.lip_rounding = 0.0;
            r.lip_closure = 0.0;
            r.lip_raising = 0.0;
            r.rot_x_deg = 0.0;
            r.rot_y_deg = 0.0;
            r.rot_z_deg = 0.0;
            r.tx = 0.0;
            r.ty = 0.0;
            r.tz = 600.0;
            r.cost = 0.01;
            r.converged = true;
            r
        })
        .collect();
    let p = dir.join("synthetic.csv");
    std::fs::write(&p, to_csv_string(&records)).unwrap();
    p
}

/// Mean absolute grey-level difference of two images inside the box (x0, y0, w, h).
fn box_diff(a: &RgbImage, b: &RgbImage, (x0, y0, w, h): (u32, u32, u32, u32)) -> f64 {
    let mut s = 0.0;
    for y in y0..y0 + h {
        for x in x0..x0 + w {
            let (p, q) = (a.get_pixel(x, y), b.get_pixel(x, y));
            s += (0..3)
                .map(|c| (p.0[c] as f64 - q.0[c] as f64).abs())
                .sum::<f64>()
                / 3.0;
        }
    }
    s / (w * h) as f64
}

#[test]
fn animate_opens_the_photo_s_mouth_when_the_track_opens_the_jaw() {
    let d = tempfile::tempdir().unwrap();
    // Jaw closed, opening to +2.5σ at frame 10, closed again.
    let track = synthetic_track(d.path(), 21, |i| {
        2.5 * (1.0 - (i as f64 - 10.0).abs() / 10.0)
    });
    let out = d.path().join("anim.mp4");
    run_ok(
        fsp()
            .arg("animate")
            .arg(&track)
            .arg("--image")
            .arg(root().join("assets/astronaut.png"))
            .arg("--landmarks")
            .arg(root().join("assets/astronaut.landmarks.json"))
            .arg("--audio")
            .arg(grid("bbaf2n"))
            .args(["--quiet", "--out"])
            .arg(&out),
    );
    let s = streams(&out);
    let video = s.iter().find(|s| s.0 == "video").unwrap();
    let photo = image::open(root().join("assets/astronaut.png")).unwrap();
    assert_eq!(
        (video.1, video.2, video.3),
        (photo.width() & !1, photo.height() & !1, 21)
    );
    assert!(s.iter().any(|s| s.0 == "audio"), "--audio muxed");
    // The mouth region: from the photo's landmarks (MediaPipe 13 upper and 14 lower inner lip).
    let l: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("assets/astronaut.landmarks.json")).unwrap(),
    )
    .unwrap();
    let pts = l["points"]
        .as_array()
        .or(l["landmarks"].as_array())
        .unwrap();
    let p = |i: usize| {
        let q = &pts[i];
        [q[0].as_f64().unwrap(), q[1].as_f64().unwrap()]
    };
    let (left, right) = (p(61), p(291));
    let mouth_w = (right[0] - left[0]).abs();
    let cx = (left[0] + right[0]) / 2.0;
    let cy = (p(13)[1] + p(14)[1]) / 2.0;
    let bx = (
        (cx - 0.6 * mouth_w) as u32,
        (cy - 0.3 * mouth_w) as u32,
        (1.2 * mouth_w) as u32,
        (0.9 * mouth_w) as u32,
    );
    let (f0, f10, f20) = (frame(&out, 0), frame(&out, 10), frame(&out, 20));
    let (open, closed) = (box_diff(&f0, &f10, bx), box_diff(&f0, &f20, bx));
    assert!(
        open > 8.0 && open > 4.0 * closed,
        "mouth region: frame 10 (jaw +2.5σ) differs from frame 0 by {open:.1}, frame 20 (closed) by {closed:.1}"
    );
}

#[test]
fn animate_refuses_bad_input_without_writing() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("anim.mp4");
    let lost = d.path().join("lost.csv");
    std::fs::write(
        &lost,
        to_csv_string(&[FrameRecord::lost(0, 0.0), FrameRecord::lost(1, 0.04)]),
    )
    .unwrap();
    let animate = |track: &Path, extra: &[&str]| {
        let mut c = fsp();
        c.arg("animate")
            .arg(track)
            .arg("--image")
            .arg(root().join("assets/astronaut.png"))
            .arg("--landmarks")
            .arg(root().join("assets/astronaut.landmarks.json"))
            .arg("--out")
            .arg(&out)
            .args(extra);
        run_err(&mut c)
    };
    let e = animate(&lost, &[]);
    assert!(e.contains("no tracked frame"), "{e}");
    let good = synthetic_track(d.path(), 3, |_| 0.0);
    let e = animate(&good, &["--fps", "0"]);
    assert!(e.contains("--fps"), "{e}");
    let e = animate(&good, &["--audio", "/no/such/audio.wav"]);
    assert!(e.contains("/no/such/audio.wav"), "{e}");
    let bad = d.path().join("bad.csv");
    std::fs::write(&bad, "frame,time_s\n0,0\n").unwrap();
    let e = animate(&bad, &[]);
    assert!(e.contains("bad.csv"), "{e}");
    assert!(!out.exists(), "no output after a failure");
}

/// A multi-texture track (`fsp track --textures auto`): the textured panel blends the
/// track's references, made again from the video, and still agrees with the frame; damaged
/// references are refused by name.
#[test]
fn render_blends_a_multi_texture_track_s_references() {
    let d = tempfile::tempdir().unwrap();
    let json = d.path().join("m.json");
    run_ok(
        fsp()
            .arg("track")
            .arg(grid("bbaf2n"))
            .args(["--end", "20", "--quiet", "--textures", "auto", "--out"])
            .arg(d.path().join("m.csv"))
            .arg("--json")
            .arg(&json),
    );
    let out = d.path().join("m.mp4");
    let o = run_ok(
        fsp()
            .arg("render")
            .arg(&json)
            .arg("--video")
            .arg(grid("bbaf2n"))
            .args(["--layout", "original,textured", "--out"])
            .arg(&out),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("blending the track's"), "{err}");
    let s = streams(&out);
    let video = s.iter().find(|s| s.0 == "video").unwrap();
    let w = video.1 / 2;
    let img = frame(&out, 10);
    let (orig, tex) = (panel(&img, 0, w), panel(&img, 1, w));
    let (mut n, mut e, mut es) = (0.0, 0.0, 0.0);
    for (x, y, p) in tex.enumerate_pixels() {
        if p.0.iter().all(|&c| c < 40) || x < 8 || x + 8 >= w {
            continue;
        }
        let diff = |q: &image::Rgb<u8>| {
            (0..3)
                .map(|c| (p.0[c] as f64 - q.0[c] as f64).abs())
                .sum::<f64>()
                / 3.0
        };
        n += 1.0;
        e += diff(orig.get_pixel(x, y));
        es += diff(orig.get_pixel(x - 8, y));
    }
    assert!(n > 0.3 * (w * video.2) as f64, "covered {n}");
    let (mae, shifted) = (e / n, es / n);
    assert!(
        mae < 8.0 && mae < 0.5 * shifted,
        "blended panel against the frame: {mae:.1} (8 px off: {shifted:.1})"
    );
    // A damaged reference list: exit 1, named, nothing written.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    v["meta"]["options"]["references"][1]["viseme"] = "zz".into();
    let bad = d.path().join("bad.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let out2 = d.path().join("bad.mp4");
    let err = run_err(
        fsp()
            .arg("render")
            .arg(&bad)
            .arg("--video")
            .arg(grid("bbaf2n"))
            .arg("--out")
            .arg(&out2),
    );
    assert!(
        err.contains("reference textures") && err.contains("zz"),
        "{err}"
    );
    assert!(!out2.exists());
}
