//! What the synthetic-sequence tests share: ICT-FaceKit's data and its identities as heads.
#![allow(dead_code)]
use std::path::PathBuf;
use std::sync::Arc;

use fsp_core::ict::IctData;
use fsp_core::SpeechModel;
use fsp_synth::{astronaut, SynthHead, SynthOptions};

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

/// The full synthetic sequence of ICT identity `identity` (60 frames, seed `identity + 1`, the
/// generator's defaults otherwise): what `synth_eval --identity N --seed N+1` tracks.
pub fn full_sequence(ict: &IctData, identity: usize) -> SynthOptions {
    SynthOptions {
        frames: 60,
        seed: identity as u64 + 1,
        head: Some(head(ict, identity)),
        ..SynthOptions::default()
    }
}
