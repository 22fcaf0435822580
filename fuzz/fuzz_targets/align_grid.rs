//! The GRID `.align` reader `fsp_io::align::parse_grid_align` (what `fsp plot --align` reads
//! GRID word alignments with): what it accepts is in time order and writes and reads back.
#![no_main]
use fsp_io::align::parse_grid_align;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(intervals) = parse_grid_align(text) else {
        return;
    };
    let mut written = String::new();
    let mut prev_end = f64::NEG_INFINITY;
    for iv in &intervals {
        assert!(iv.start_s.is_finite() && iv.end_s.is_finite() && iv.start_s <= iv.end_s);
        assert!(iv.start_s >= prev_end - 1e-6, "{intervals:?}");
        assert!(!iv.label.is_empty() && !iv.label.contains(char::is_whitespace));
        prev_end = iv.end_s;
        let units = |s: f64| (s * 25000.0).round() as u64;
        written.push_str(&format!(
            "{} {} {}\n",
            units(iv.start_s),
            units(iv.end_s),
            iv.label
        ));
    }
    let back = parse_grid_align(&written).expect("written alignment reads back");
    assert_eq!(back, intervals);
});
