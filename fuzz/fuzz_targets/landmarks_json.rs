//! The landmarks JSON reader: `Landmarks::from_json_str` (which validates), `validate`, and the
//! writer on what it accepts.
#![no_main]
use fsp_core::landmarks::Landmarks;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(l) = Landmarks::from_json_str(text) else {
        return;
    };
    // What it accepts is valid, and writes and reads back unchanged.
    l.validate()
        .expect("from_json_str returns validated landmarks");
    let written = l.to_json_string().expect("valid landmarks write");
    let back = Landmarks::from_json_str(&written).expect("written landmarks read back");
    assert_eq!(back, l);
    // The accessors the tracker uses.
    let _ = l.first_with_face();
    let n = l.point_count();
    for (f, p) in &l.frames {
        assert_eq!(l.frame(*f).map(<[_]>::len), p.as_ref().map(|_| n));
    }
    let _ = l.feature_point("chin");
});
