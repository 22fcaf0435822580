//! The Praat TextGrid reader `fsp_io::align::parse_textgrid_bytes` (what `fsp plot --align`
//! reads TextGrids with: UTF-8, UTF-16, Latin-1; long and short formats): what it accepts is in
//! time order, and its tiers written back as a short TextGrid read back unchanged.
#![no_main]
use fsp_io::align::{parse_textgrid, parse_textgrid_bytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(tiers) = parse_textgrid_bytes(data) else {
        return;
    };
    let q = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    let mut w = format!(
        "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n1\n<exists>\n{}\n",
        tiers.len()
    );
    for t in &tiers {
        let mut prev_end = f64::NEG_INFINITY;
        w.push_str(&format!(
            "\"IntervalTier\"\n{}\n0\n1\n{}\n",
            q(&t.name),
            t.intervals.len()
        ));
        for iv in &t.intervals {
            assert!(iv.start_s.is_finite() && iv.end_s.is_finite() && iv.start_s <= iv.end_s);
            assert!(iv.start_s >= prev_end - 1e-6, "{tiers:?}");
            prev_end = iv.end_s;
            w.push_str(&format!(
                "{:?}\n{:?}\n{}\n",
                iv.start_s,
                iv.end_s,
                q(&iv.label)
            ));
        }
    }
    let back = parse_textgrid(&w).expect("written TextGrid reads back");
    assert_eq!(back, tiers);
});
