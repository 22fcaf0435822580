//! The model file reader `fsp_core::format::read` (what `SpeechModel::load` parses a file with).
//! Each input is read twice: as a whole file (magic, version, length, checksum checks), and as
//! the payload of a well-formed envelope with the right checksum, so that the header and array
//! parsing behind the checksum is reached.
#![no_main]
use fsp_core::format::{self, FORMAT_VERSION, MAGIC};
use libfuzzer_sys::fuzz_target;
use sha2::{Digest, Sha256};

fn check(bytes: &[u8]) {
    let Ok(m) = format::read(bytes) else {
        return;
    };
    // The indices it accepted are in range: evaluate every landmark's surface point.
    let shape = m.shape(&m.rest);
    assert_eq!(shape.len(), m.n_vertices());
    for (_, table) in &m.landmarks {
        for p in table.iter().flatten() {
            let _ = m.surface_point(&shape, p);
        }
    }
    // What it read writes and reads back.
    let written = format::to_bytes(&m);
    let back = format::read(&written).expect("a model it read writes readable bytes");
    assert_eq!(format::to_bytes(&back), written);
}

fuzz_target!(|data: &[u8]| {
    check(data);
    let mut file = Vec::with_capacity(data.len() + 52);
    file.extend_from_slice(MAGIC);
    file.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    file.extend_from_slice(&(data.len() as u64).to_le_bytes());
    file.extend_from_slice(data);
    file.extend_from_slice(&Sha256::digest(data));
    check(&file);
});
