//! What the synthetic-sequence tests share: ICT-FaceKit's data and its identities as heads.
#![allow(dead_code)]
use std::path::PathBuf;
use std::sync::Arc;

use fsp_core::ict::IctData;
use fsp_core::SpeechModel;
use fsp_track::synth::{astronaut, SynthHead};

/// `../shared/data/ict-facekit`, or a panic naming what is missing.
pub fn ict_dir() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit");
    assert!(
        p.exists(),
        "{} is missing: the tests need ../shared/data next to the clone",
        p.display()
    );
    p
}

/// ICT identity `identity` textured with the astronaut photo.
pub fn head(ict: &IctData, identity: usize) -> Arc<SynthHead> {
    let (photo, lm) = astronaut();
    Arc::new(SynthHead::from_ict(ict, Some(identity), SpeechModel::builtin(), &photo, &lm).unwrap())
}
