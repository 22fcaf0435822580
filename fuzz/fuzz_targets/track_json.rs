//! The result JSON reader `fsp_io::track_file::parse_json` (what `read_json` reads with), and a
//! write and read back of what it accepts.
#![no_main]
use fsp_io::track_file::parse_json;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok((meta, frames)) = parse_json(text) else {
        return;
    };
    let written = serde_json::json!({"meta": meta, "frames": frames}).to_string();
    let (meta2, frames2) = parse_json(&written).expect("written JSON reads back");
    assert_eq!(meta2, meta);
    assert_eq!(frames2.len(), frames.len());
    for (a, b) in frames2.iter().zip(&frames) {
        assert!(a.same_as(b), "{a:?} != {b:?}");
    }
});
