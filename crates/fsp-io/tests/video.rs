//! Video decoding and encoding through ffmpeg (needs the `ffmpeg` package) on a GRID clip
//! from `../shared/data/grid-s1` (override the shared folder with `FSP_SHARED`).

use std::path::{Path, PathBuf};

use fsp_io::video::{
    box_mean, FrameRange, VideoError, VideoSource, VideoWriter, VideoWriterOptions, MAX_PIPE_SCALE,
};
use image::{Rgb, RgbImage};

fn shared() -> PathBuf {
    std::env::var_os("FSP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"))
}

fn grid_clip(name: &str) -> PathBuf {
    let path = shared().join("data/grid-s1/video").join(name);
    assert!(path.exists(), "GRID clip {} missing", path.display());
    path
}

#[test]
fn decodes_a_grid_clip() {
    let source = VideoSource::open(grid_clip("bbaf2n.mpg")).unwrap();
    let info = source.info();
    assert_eq!((info.width, info.height), (360, 288));
    assert_eq!(info.fps, 25.0);
    assert!((info.duration.unwrap() - 3.0).abs() < 0.05);
    assert_eq!(info.estimated_frames(), Some(75));
    let mut count = 0;
    let mut last_time = -1.0;
    for (i, frame) in source.frames(FrameRange::all()).unwrap().enumerate() {
        let frame = frame.unwrap();
        assert_eq!(frame.index, i);
        assert_eq!(frame.image.dimensions(), (360, 288));
        assert!(frame.time_s > last_time, "time goes back at frame {i}");
        assert!(
            (frame.time_s - i as f64 / 25.0).abs() < 1e-6,
            "frame {i} at {}",
            frame.time_s
        );
        last_time = frame.time_s;
        count += 1;
    }
    assert_eq!(count, 75);
}

fn collect(source: &VideoSource, range: FrameRange) -> Vec<fsp_io::video::Frame> {
    source
        .frames(range)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
}

#[test]
fn a_range_gives_the_same_frames_as_a_full_decode() {
    let source = VideoSource::open(grid_clip("bbaf2n.mpg")).unwrap();
    let all = collect(&source, FrameRange::all());
    // Short start (no seek), a late start (seeks, 3 s margin: frames ≥ 75 needed for a seek in a
    // 3 s clip, so this also covers the coarse-seek fallback), an open end.
    for range in [FrameRange::new(10, Some(15)), FrameRange::new(70, None)] {
        let part = collect(&source, range);
        let end = range.end.unwrap_or(75);
        assert_eq!(part.len(), end - range.start, "{range:?}");
        for f in &part {
            let reference = &all[f.index];
            assert_eq!(f.image, reference.image, "frame {}", f.index);
            assert_eq!(f.time_s, reference.time_s);
        }
        assert_eq!(part[0].index, range.start);
    }
    let e = source.frames(FrameRange::new(80, None)).unwrap().next();
    assert!(
        matches!(e, Some(Err(VideoError::RangePastEnd { .. }))),
        "{e:?}"
    );
    let e = source.frames(FrameRange::new(5, Some(5))).unwrap_err();
    assert!(e.to_string().contains("exclusive"), "{e}");
}

#[test]
fn seeking_in_a_longer_video_lands_on_the_right_frames() {
    // 8 s made by encoding: long enough that a start at frame 150 (6 s) seeks.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.mp4");
    let mut w = VideoWriter::create(&path, 64, 48, 25.0, &ultrafast()).unwrap();
    for i in 0..200u32 {
        w.write_frame(&pattern(64, 48, i)).unwrap();
    }
    w.finish().unwrap();
    let source = VideoSource::open(&path).unwrap();
    let all = collect(&source, FrameRange::all());
    assert_eq!(all.len(), 200);
    let part = collect(&source, FrameRange::new(150, Some(160)));
    assert_eq!(part.len(), 10);
    for (k, f) in part.iter().enumerate() {
        assert_eq!(f.index, 150 + k);
        assert_eq!(f.image, all[f.index].image, "frame {}", f.index);
        assert!((f.time_s - f.index as f64 / 25.0).abs() < 1e-6);
    }
}

#[test]
fn box_mean_rounds_each_blocks_mean_and_crops_the_remainder() {
    // 5×3 at k = 2: two 2×2 blocks (the fifth column and third row cropped).
    let values = [[0u8, 1, 2, 3, 200], [1, 2, 250, 251, 200], [9, 9, 9, 9, 9]];
    let img = RgbImage::from_fn(5, 3, |x, y| {
        let v = values[y as usize][x as usize];
        Rgb([v, 255 - v, 7])
    });
    let out = box_mean(&img, 2);
    assert_eq!(out.dimensions(), (2, 1));
    // (0 + 1 + 1 + 2) / 4 = 1; (2 + 3 + 250 + 251) / 4 = 126.5, rounded half up to 127.
    assert_eq!(out.get_pixel(0, 0).0, [1, 254, 7]);
    assert_eq!(out.get_pixel(1, 0).0, [127, 129, 7]);
    assert_eq!(box_mean(&img, 1), img);
}

/// Frames decoded at 1/k are the box mean of the whole frames to within one level: in
/// ffmpeg's pipe at k = 2, 3 (GRID's 360×288 in whole blocks) and 5 (72×57 blocks, the
/// remainder cropped), and averaged after decoding beyond [`MAX_PIPE_SCALE`] (k = 7, where
/// swscale's `area` was not the box); from the start and from a late start that seeks.
#[test]
fn frames_decoded_at_a_fraction_are_the_box_mean_of_the_whole_frames() {
    let source = VideoSource::open(grid_clip("bbaf2n.mpg")).unwrap();
    assert!(source.decodes_scaled(MAX_PIPE_SCALE) && !source.decodes_scaled(7));
    for k in [2u32, 3, 5, 7] {
        for range in [FrameRange::new(0, Some(6)), FrameRange::new(70, None)] {
            let whole = collect(&source, range);
            let scaled: Vec<_> = source
                .frames_scaled(range, k)
                .unwrap()
                .collect::<Result<Vec<_>, _>>()
                .unwrap();
            assert_eq!(scaled.len(), whole.len(), "k {k} {range:?}");
            for (a, b) in whole.iter().zip(&scaled) {
                assert_eq!((b.index, b.time_s), (a.index, a.time_s));
                assert_eq!(b.image.dimensions(), (360 / k, 288 / k));
                let reference = box_mean(&a.image, k);
                let diff: Vec<i32> = reference
                    .as_raw()
                    .iter()
                    .zip(b.image.as_raw())
                    .map(|(&p, &q)| (i32::from(p) - i32::from(q)).abs())
                    .collect();
                let max = diff.iter().max().copied().unwrap_or(0);
                let off = diff.iter().filter(|&&d| d > 0).count() as f64 / diff.len() as f64;
                assert!(
                    max <= 1 && off < 0.15,
                    "k {k} frame {}: max {max}, {:.2} % off",
                    a.index,
                    100.0 * off
                );
            }
        }
    }
}

fn ultrafast() -> VideoWriterOptions {
    VideoWriterOptions {
        preset: "ultrafast".into(),
        ..Default::default()
    }
}

/// A smooth moving pattern (compresses well, so the round-trip error is small).
fn pattern(w: u32, h: u32, t: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let r = ((x * 255) / w + t * 3) % 256;
        let g = (y * 255) / h;
        let b = (((x + y) * 128) / (w + h) + t) % 256;
        Rgb([r as u8, g as u8, b as u8])
    })
}

#[test]
fn encode_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clip.mp4");
    let mut w = VideoWriter::create(&path, 96, 64, 25.0, &Default::default()).unwrap();
    let frames: Vec<RgbImage> = (0..20).map(|t| pattern(96, 64, t)).collect();
    for f in &frames {
        w.write_frame(f).unwrap();
        assert!(!path.exists(), "the file appears only when finished");
    }
    assert_eq!(w.frames_written(), 20);
    w.finish().unwrap();
    let source = VideoSource::open(&path).unwrap();
    assert_eq!((source.info().width, source.info().height), (96, 64));
    assert_eq!(source.info().fps, 25.0);
    let back = collect(&source, FrameRange::all());
    assert_eq!(back.len(), 20);
    for (a, b) in frames.iter().zip(&back) {
        let err: f64 = a
            .as_raw()
            .iter()
            .zip(b.image.as_raw())
            .map(|(&p, &q)| (p as f64 - q as f64).abs())
            .sum::<f64>()
            / a.as_raw().len() as f64;
        assert!(err < 4.0, "mean abs error {err} at frame {}", b.index);
    }
    // Only the finished file is left: no temporary files.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn odd_sizes_are_padded_and_audio_is_muxed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("odd.mp4");
    let options = VideoWriterOptions {
        audio_from: Some(grid_clip("bbaf2n.mpg")),
        ..ultrafast()
    };
    let mut w = VideoWriter::create(&path, 33, 21, 25.0, &options).unwrap();
    for t in 0..10 {
        w.write_frame(&pattern(33, 21, t)).unwrap();
    }
    let e = w.write_frame(&pattern(32, 21, 0)).unwrap_err();
    assert!(matches!(e, VideoError::FrameSize { .. }), "{e}");
    w.finish().unwrap();
    let info = VideoSource::open(&path).unwrap().info().clone();
    assert_eq!((info.width, info.height), (34, 22));
    let out = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-show_entries",
            "stream=codec_type,codec_name",
        ])
        .args(["-of", "csv=p=0"])
        .arg(&path)
        .output()
        .unwrap();
    let streams = String::from_utf8(out.stdout).unwrap();
    assert!(streams.contains("h264,video"), "{streams}");
    assert!(streams.contains("aac,audio"), "{streams}");
}

#[test]
fn an_unfinished_writer_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mp4");
    {
        let mut w = VideoWriter::create(&path, 32, 32, 25.0, &ultrafast()).unwrap();
        w.write_frame(&pattern(32, 32, 0)).unwrap();
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    let e = VideoWriter::create("/no/such/dir/x.mp4", 32, 32, 25.0, &ultrafast()).unwrap_err();
    assert!(e.to_string().contains("/no/such/dir/x.mp4"), "{e}");
}

#[test]
fn image_folder_and_single_image() {
    let dir = tempfile::tempdir().unwrap();
    // Numbers sort numerically, not as text: 2 before 10.
    for (n, t) in [(10u32, 2u32), (2, 1), (1, 0)] {
        pattern(40, 30, t * 10)
            .save(dir.path().join(format!("img_{n}.png")))
            .unwrap();
    }
    std::fs::write(dir.path().join("notes.txt"), "ignored").unwrap();
    let source = VideoSource::open_with_fps(dir.path(), 10.0).unwrap();
    assert_eq!(source.info().n_frames, Some(3));
    let frames = collect(&source, FrameRange::all());
    assert_eq!(frames.len(), 3);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.index, i);
        assert_eq!(f.image, pattern(40, 30, i as u32 * 10));
        assert!((f.time_s - i as f64 / 10.0).abs() < 1e-12);
    }
    let part = collect(&source, FrameRange::new(1, Some(2)));
    assert_eq!(part.len(), 1);
    assert_eq!(part[0].index, 1);
    assert!(!source.decodes_scaled(2));
    let halves: Vec<_> = source
        .frames_scaled(FrameRange::all(), 2)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    for (whole, half) in frames.iter().zip(&halves) {
        assert_eq!(half.image, box_mean(&whole.image, 2));
    }

    let one = VideoSource::open(dir.path().join("img_2.png")).unwrap();
    let frames = collect(&one, FrameRange::all());
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].image, pattern(40, 30, 10));

    pattern(41, 30, 0)
        .save(dir.path().join("img_11.png"))
        .unwrap();
    let source = VideoSource::open(dir.path()).unwrap();
    let results: Vec<_> = source.frames(FrameRange::all()).unwrap().collect();
    assert_eq!(results.len(), 4);
    let e = results[3].as_ref().unwrap_err().to_string();
    assert!(
        e.contains("img_11.png") && e.contains("img_1.png") && e.contains("same size"),
        "{e}"
    );
}

#[test]
fn folder_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e = VideoSource::open(dir.path()).unwrap_err();
    assert!(matches!(e, VideoError::EmptyFolder(_)), "{e}");
    pattern(8, 8, 0).save(dir.path().join("face.png")).unwrap();
    let e = VideoSource::open(dir.path()).unwrap_err();
    assert!(
        e.to_string().contains("face.png") && e.to_string().contains("number"),
        "{e}"
    );
}

#[test]
fn a_missing_path_is_named() {
    let e = VideoSource::open("/no/such/video.mp4").unwrap_err();
    assert!(matches!(e, VideoError::Missing(_)));
    assert!(e.to_string().contains("/no/such/video.mp4"), "{e}");
}

#[test]
fn a_text_file_named_mp4_is_not_a_video() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.mp4");
    std::fs::write(&path, "these are my notes, not a video\n".repeat(20)).unwrap();
    let e = VideoSource::open(&path).unwrap_err();
    assert!(matches!(e, VideoError::NotAVideo { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("notes.mp4") && msg.contains("not a video"),
        "{msg}"
    );
}

#[test]
fn an_empty_file_is_reported_as_empty() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.mp4");
    std::fs::write(&path, b"").unwrap();
    let e = VideoSource::open(&path).unwrap_err();
    assert!(matches!(e, VideoError::Empty(_)), "{e}");
    assert!(e.to_string().contains("empty.mp4"));
}

#[test]
fn an_audio_only_file_has_no_video_stream() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("voice.wav");
    let status = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin", "-i"])
        .arg(grid_clip("bbaf2n.mpg"))
        .args(["-vn", "-t", "0.5"])
        .arg(&path)
        .status()
        .unwrap();
    assert!(status.success());
    let e = VideoSource::open(&path).unwrap_err();
    assert!(matches!(e, VideoError::NoVideoStream(_)), "{e}");
    assert!(e.to_string().contains("voice.wav"));
}

#[test]
fn a_truncated_file_is_reported_as_corrupt() {
    let dir = tempfile::tempdir().unwrap();
    // An mp4 cut in half loses its index (moov at the end without faststart, or its data).
    let full = dir.path().join("full.mp4");
    let mut w = VideoWriter::create(&full, 64, 48, 25.0, &ultrafast()).unwrap();
    for t in 0..50 {
        w.write_frame(&pattern(64, 48, t)).unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let result = VideoSource::open(&cut).and_then(|s| {
        s.frames(FrameRange::all())?
            .collect::<Result<Vec<_>, _>>()
            .map(|v| v.len())
    });
    let e = result.expect_err("half an mp4 must not decode cleanly");
    let msg = e.to_string();
    assert!(msg.contains("cut.mp4"), "{msg}");
    assert!(
        msg.contains("corrupt") || msg.contains("not a video"),
        "{msg}"
    );

    // An MPEG-PS clip cut after its first kilobytes: nothing decodable.
    let grid = std::fs::read(grid_clip("bbaf2n.mpg")).unwrap();
    let cut = dir.path().join("cut.mpg");
    std::fs::write(&cut, &grid[..2048]).unwrap();
    let result = VideoSource::open(&cut).and_then(|s| {
        s.frames(FrameRange::all())?
            .collect::<Result<Vec<_>, _>>()
            .map(|v| v.len())
    });
    let msg = result
        .expect_err("2 KiB of an mpg must not decode")
        .to_string();
    assert!(msg.contains("cut.mpg"), "{msg}");

    // Cut at 60 %: MPEG-PS lists the shorter length and every listed frame decodes, but the
    // decoder fails on the last one; that is truncation, not concealed damage.
    let cut = dir.path().join("cut60.mpg");
    std::fs::write(&cut, &grid[..grid.len() * 6 / 10]).unwrap();
    let result = VideoSource::open(&cut).and_then(|s| {
        s.frames(FrameRange::all())?
            .collect::<Result<Vec<_>, _>>()
            .map(|v| v.len())
    });
    let msg = result
        .expect_err("60 % of an mpg must not pass as a whole clip")
        .to_string();
    assert!(
        msg.contains("cut60.mpg") && msg.contains("decode errors"),
        "{msg}"
    );
}

#[test]
fn damage_concealed_inside_a_complete_clip_is_not_an_error() {
    // GRID's sgib8n.mpg has a damaged macroblock row in frame 45 of 75; ffmpeg conceals it.
    let source = VideoSource::open(grid_clip("sgib8n.mpg")).unwrap();
    let frames = source
        .frames(FrameRange::all())
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .expect("all frames of sgib8n decode");
    assert_eq!(frames.len(), 75);
    assert_eq!(frames[74].index, 74);
}

/// A remembered frame is what `VideoSource::read_frame` returns for its index (no second decode), and only
/// for its index; clones of the source share it.
#[test]
fn a_remembered_frame_is_read_back_without_decoding() {
    let source = VideoSource::open(grid_clip("bbaf2n.mpg")).unwrap();
    let decoded = source.read_frame(3).unwrap();
    assert_eq!(decoded.index, 3);
    // A frame that the decoder could not give, so that reading it back proves the shortcut.
    let mut marked = decoded.clone();
    marked.image.put_pixel(0, 0, Rgb([1, 2, 3]));
    source.clone().remember(&marked);
    let again = source.read_frame(3).unwrap();
    assert_eq!(again.image.get_pixel(0, 0), &Rgb([1, 2, 3]));
    let other = source.read_frame(4).unwrap();
    assert_eq!(other.index, 4);
    assert_ne!(other.image.get_pixel(0, 0), &Rgb([1, 2, 3]));
    assert_eq!(source.remembered(4).map(|f| f.index), None);
}

/// A `.mov` whose time base (24 ticks a second) is coarser than its 25 fps: every frame decodes
/// whole, but ffmpeg's rawvideo muxer logs "non monotonically increasing dts to muxer" at error
/// level. That is not decode damage: all frames come, in order, without an error.
#[test]
fn a_mov_with_a_coarse_time_base_decodes_without_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("coarse.mov");
    let out = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin", "-i"])
        .arg(grid_clip("bbaf2n.mpg"))
        .args(["-an", "-c:v", "libx264", "-preset", "ultrafast", "-bf", "3"])
        .args(["-video_track_timescale", "24"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let source = VideoSource::open(&path).unwrap();
    let frames = source
        .frames(FrameRange::all())
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .expect("every frame of the coarse-time-base .mov decodes");
    assert_eq!(frames.len(), 75);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.index, i);
    }
}
