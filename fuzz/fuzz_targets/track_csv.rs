//! The result CSV reader `fsp_io::track_file::parse_csv` (what `read_csv` and `fsp batch`'s resume
//! read earlier results with), and the writer on what it accepts.
#![no_main]
use fsp_io::track_file::{parse_csv, to_csv_string};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(records) = parse_csv(text) else {
        return;
    };
    let written = to_csv_string(&records);
    let back = parse_csv(&written).expect("written CSV reads back");
    assert_eq!(back.len(), records.len());
    for (a, b) in back.iter().zip(&records) {
        assert!(a.same_as(b), "{a:?} != {b:?}");
    }
});
