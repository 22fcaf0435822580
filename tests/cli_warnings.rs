//! Clean input gets no warning; real decode damage does (the real `fsp` binary).
mod common;
use common::{fsp, grid, run_ok};

fn track_stderr(video: &std::path::Path, dir: &std::path::Path) -> String {
    let out = run_ok(
        fsp()
            .arg("track")
            .arg(video)
            .arg("--out")
            .arg(dir.join("t.csv")),
    );
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// A `.mov` with a time base of 24 at 25 fps makes ffmpeg's muxer log "non monotonically
/// increasing dts" at error level although the decode is clean: no warning for it. GRID's
/// `sgib8n.mpg` has a damaged macroblock row that ffmpeg conceals: that one warns.
#[test]
fn only_real_decode_damage_warns() {
    let dir = tempfile::tempdir().unwrap();
    let mov = dir.path().join("coarse.mov");
    let o = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin", "-i"])
        .arg(grid("bbaf2n"))
        .args(["-an", "-c:v", "libx264", "-preset", "ultrafast", "-bf", "3"])
        .args(["-video_track_timescale", "24"])
        .arg(&mov)
        .output()
        .expect("ffmpeg runs (apt-get install ffmpeg)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let clean = track_stderr(&mov, dir.path());
    assert!(!clean.contains("warning"), "a clean .mov warned: {clean}");
    let rows = std::fs::read_to_string(dir.path().join("t.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 76, "75 frames and a header");

    let damaged = track_stderr(&grid("sgib8n"), dir.path());
    assert!(
        damaged.contains("warning") && damaged.contains("decode errors"),
        "sgib8n.mpg's concealed damage must warn: {damaged}"
    );
}
