//! The batch manifest reader `fsp_io::manifest::parse_manifest` (what `fsp batch` and
//! `fsp.ray.track_paths` read a CSV manifest with): it must never panic, and every row it
//! accepts has a non-empty video cell and a line number inside the text.
#![no_main]
use fsp_io::manifest::parse_manifest;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(rows) = parse_manifest(text) else {
        return;
    };
    let n_lines = text.lines().count();
    assert!(!rows.is_empty());
    for r in &rows {
        assert!(!r.video.is_empty());
        assert!(r.line >= 2 && r.line <= n_lines, "line {} of {n_lines}", r.line);
        assert!(r.landmarks.as_ref().is_none_or(|s| !s.is_empty()));
    }
});
