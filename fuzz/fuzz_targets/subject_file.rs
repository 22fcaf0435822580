//! The subject file reader `fsp_io::SubjectFile::from_json_str` (what
//! `SubjectFile::load` parses with), against a 3-vertex model so that small inputs reach the
//! texture decoding, and the writer on what it accepts.
#![no_main]
use std::sync::OnceLock;

use fsp_core::SpeechModel;
use fsp_io::SubjectFile;
use libfuzzer_sys::fuzz_target;

/// The model the seeds (fuzz/README.md) are made for: id `fuzz000000000000`, 3 vertices.
fn model() -> &'static SpeechModel {
    static M: OnceLock<SpeechModel> = OnceLock::new();
    M.get_or_init(|| {
        let mut m = SpeechModel::builtin().clone();
        m.id = "fuzz000000000000".into();
        m.mean.truncate(3);
        m
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(s) = SubjectFile::from_json_str(text, model()) else {
        return;
    };
    assert_eq!(s.subject.mean.len(), 3);
    assert_eq!(
        s.texture.dimensions(),
        (s.subject.camera.width, s.subject.camera.height)
    );
    let written = s.to_json_string();
    let back = SubjectFile::from_json_str(&written, model()).expect("written subject reads back");
    assert_eq!(back, s);
});
