//! Without ffmpeg on PATH, opening or writing a video says how to install it. (Its own test
//! binary: it changes PATH for the whole process.)

use fsp_io::video::{VideoError, VideoSource, VideoWriter};

#[test]
fn missing_ffmpeg_says_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("clip.mp4");
    std::fs::write(&video, b"not empty").unwrap();
    std::env::set_var("PATH", dir.path());
    let e = VideoSource::open(&video).unwrap_err();
    assert!(matches!(e, VideoError::FfmpegMissing("ffprobe")), "{e}");
    assert!(e.to_string().contains("apt-get install ffmpeg"), "{e}");
    let out = dir.path().join("out.mp4");
    let e = VideoWriter::create(&out, 16, 16, 25.0, &Default::default()).unwrap_err();
    assert!(matches!(e, VideoError::FfmpegMissing("ffmpeg")), "{e}");
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
