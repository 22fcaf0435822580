//! The model file format: round trip, content id, refusal of other versions and broken files.
use fsp_core::format::{self, FormatError, FORMAT_VERSION};
use fsp_core::model::DEFAULT_MODEL_BYTES;
use fsp_core::SpeechModel;

#[test]
fn builtin_model_round_trips_byte_for_byte() {
    let m = SpeechModel::builtin();
    assert_eq!(m.n_modes(), 6);
    assert_eq!(
        m.mode_names()[..4],
        ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"]
    );
    assert_eq!(m.id.len(), 16);
    assert_eq!(format::to_bytes(m), DEFAULT_MODEL_BYTES);
    assert_eq!(format::content_id(m), m.id);
}

#[test]
fn other_version_is_refused() {
    let mut b = DEFAULT_MODEL_BYTES.to_vec();
    b[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let e = format::read(&b).unwrap_err();
    assert!(matches!(e, FormatError::Version { .. }), "{e}");
    assert!(e.to_string().contains("fsp model build"), "{e}");
}

#[test]
fn truncated_file_is_refused() {
    for len in [0, 10, 19, 1000, DEFAULT_MODEL_BYTES.len() - 1] {
        let e = format::read(&DEFAULT_MODEL_BYTES[..len]).unwrap_err();
        assert!(matches!(e, FormatError::Truncated { .. }), "len {len}: {e}");
        assert!(e.to_string().contains("truncated"), "{e}");
    }
}

#[test]
fn corrupt_or_foreign_file_is_refused() {
    let mut b = DEFAULT_MODEL_BYTES.to_vec();
    let mid = b.len() / 2;
    b[mid] ^= 0x55;
    assert!(matches!(
        format::read(&b).unwrap_err(),
        FormatError::Checksum
    ));
    let e = format::read(b"P6\n360 288\n255\n......................").unwrap_err();
    assert!(matches!(e, FormatError::Magic), "{e}");
}

#[test]
fn save_and_load_through_a_file() {
    let dir = std::env::temp_dir().join(format!("fsp-model-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("m.bin");
    SpeechModel::builtin().save(&p).unwrap();
    let m = SpeechModel::load(&p).unwrap();
    assert_eq!(&m, SpeechModel::builtin());
    let e = SpeechModel::load(&dir.join("missing.bin")).unwrap_err();
    assert!(e.to_string().contains("missing.bin"), "{e}");
    let e = SpeechModel::builtin()
        .save(&dir.join("no/such/dir/m.bin"))
        .unwrap_err();
    assert!(e.to_string().contains("cannot write"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn rest_configuration_closes_the_lips() {
    let m = SpeechModel::builtin();
    let rest: Vec<[f64; 3]> = m.rest_shape().iter().map(|p| p.map(|c| c as f64)).collect();
    let gap = m.lips.midline_gap(&rest);
    assert!((0.0..=0.5).contains(&gap), "rest midline gap {gap} mm");
    // And the jaw opened by 2σ opens them by several mm: the measure is not constant.
    let mut a = m.rest.clone();
    a[0] += 2.0;
    let open: Vec<[f64; 3]> = m.shape(&a).iter().map(|p| p.map(|c| c as f64)).collect();
    assert!(m.lips.midline_gap(&open) > 5.0);
}

#[test]
fn every_landmark_table_points_at_real_triangles() {
    let m = SpeechModel::builtin();
    let mp = m.landmark_map("mediapipe478").unwrap();
    assert_eq!(mp.len(), 478);
    assert_eq!(mp.iter().filter(|p| p.is_some()).count(), 468);
    assert_eq!(m.landmark_map("multipie68").unwrap().len(), 68);
    for (_, t) in &m.landmarks {
        for p in t.iter().flatten() {
            assert!((p.triangle as usize) < m.triangles.len());
            let s: f32 = p.bary.iter().sum();
            assert!((s - 1.0).abs() < 1e-4 && p.bary.iter().all(|&b| b >= -1e-5));
        }
    }
}

#[test]
fn no_skin_triangle_crosses_the_mouth_opening() {
    // With the jaw wide open, a skin triangle joining the upper and the lower lip would be
    // stretched across the opening; the lip surfaces' triangles must stay short.
    let m = SpeechModel::builtin();
    let mut a = m.rest.clone();
    a[0] = 3.0;
    let open = m.shape(&a);
    let mut longest = 0.0f32;
    for (t, k) in m
        .triangles
        .iter()
        .map(|t| (t, t.map(|v| m.kinds[v as usize])))
    {
        if k.iter().any(|k| *k != fsp_core::model::VertexKind::Skin) {
            continue;
        }
        for i in 0..3 {
            let (p, q) = (open[t[i] as usize], open[t[(i + 1) % 3] as usize]);
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            longest = longest.max(d);
        }
    }
    let gap = m
        .lips
        .midline_gap(&open.iter().map(|p| p.map(|c| c as f64)).collect::<Vec<_>>());
    assert!(gap > 10.0, "the jaw should open the lips: gap {gap}");
    assert!(
        (longest as f64) < gap,
        "a skin edge of {longest} mm spans a {gap} mm opening"
    );
}

#[test]
fn the_builtin_model_is_the_committed_asset() {
    // The embedded model is the file in assets/, read through the public loader.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/fsp-model.bin");
    let loaded = SpeechModel::load(&path).unwrap();
    assert_eq!(&loaded, SpeechModel::builtin());
}

/// `bytes` as the payload of a well-formed file: magic, version, length and the right checksum.
fn envelope(payload: &[u8]) -> Vec<u8> {
    use sha2::Digest;
    let mut b = format::MAGIC.to_vec();
    b.extend(FORMAT_VERSION.to_le_bytes());
    b.extend((payload.len() as u64).to_le_bytes());
    b.extend(payload);
    b.extend(sha2::Sha256::digest(payload));
    b
}

/// The built-in model's payload with its header JSON changed by `edit`.
fn edited_payload(edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let payload = &DEFAULT_MODEL_BYTES[20..DEFAULT_MODEL_BYTES.len() - 32];
    let hl = u32::from_le_bytes(payload[..4].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&payload[4..4 + hl]).unwrap();
    edit(&mut header);
    let json = serde_json::to_vec(&header).unwrap();
    let mut p = (json.len() as u32).to_le_bytes().to_vec();
    p.extend(json);
    p.extend(&payload[4 + hl..]);
    p
}

#[test]
fn a_short_file_that_is_not_a_model_is_foreign_not_truncated() {
    for b in [&b"hi\n"[..], b"P6", b"FSPMOD\0"] {
        let e = format::read(b).unwrap_err();
        assert!(matches!(e, FormatError::Magic), "{b:?}: {e}");
    }
    assert!(matches!(
        format::read(b"FSPMO").unwrap_err(),
        FormatError::Truncated { .. }
    ));
}

#[test]
fn the_built_in_payload_in_a_fresh_envelope_reads() {
    // The header JSON is written anew, so the content id differs; nothing else does.
    let p = edited_payload(|_| {});
    let mut m = format::read(&envelope(&p)).unwrap();
    m.id = SpeechModel::builtin().id.clone();
    assert!(&m == SpeechModel::builtin(), "the model changed");
}

#[test]
fn sizes_that_overflow_are_refused() {
    // n_vertices × 3 × 4 bytes overflows: an error, not a panic or a wrapped size.
    for nv in [u64::MAX / 3 + 1, u64::MAX / 12 + 1, u64::MAX] {
        let p = edited_payload(|h| h["n_vertices"] = nv.into());
        let e = format::read(&envelope(&p)).unwrap_err();
        assert!(matches!(e, FormatError::Header(_)), "{nv}: {e}");
    }
    let p = edited_payload(|h| h["n_triangles"] = (u64::MAX / 4).into());
    assert!(matches!(
        format::read(&envelope(&p)).unwrap_err(),
        FormatError::Header(_)
    ));
    // A header length past the payload.
    let mut p = edited_payload(|_| {});
    p[..4].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        format::read(&envelope(&p)).unwrap_err(),
        FormatError::Header(_)
    ));
}

#[test]
fn landmark_and_lip_indices_out_of_range_are_refused() {
    let n_triangles = SpeechModel::builtin().triangles.len();
    let p = edited_payload(|h| h["landmarks"][0][1][0]["triangle"] = n_triangles.into());
    let e = format::read(&envelope(&p)).unwrap_err();
    assert!(e.to_string().contains("landmark table"), "{e}");
    let nv = SpeechModel::builtin().n_vertices();
    let p = edited_payload(|h| h["lips"]["corners"][1] = nv.into());
    let e = format::read(&envelope(&p)).unwrap_err();
    assert!(e.to_string().contains("lip geometry"), "{e}");
}

#[test]
fn non_finite_vertices_are_refused() {
    let mut p = edited_payload(|_| {});
    let hl = u32::from_le_bytes(p[..4].try_into().unwrap()) as usize;
    // The first mean coordinate.
    p[4 + hl..8 + hl].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = format::read(&envelope(&p)).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
}

/// The built-in model holds the eight expressions that are not speech; a file of format 1 (a
/// model without them) still reads, with the same speech modes and no expressions.
#[test]
fn format_1_files_read_without_expressions() {
    let m = SpeechModel::builtin();
    let names: Vec<&str> = m.expressions.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, fsp_core::model::EXPRESSION_NAMES);
    assert!(m
        .expressions
        .iter()
        .all(|e| e.basis.len() == m.n_vertices() && e.basis.iter().flatten().any(|&c| c != 0.0)));
    let mut speech_only = m.clone();
    speech_only.expressions.clear();
    let mut b = format::to_bytes(&speech_only);
    b[8..12].copy_from_slice(&1u32.to_le_bytes());
    let back = format::read(&b).unwrap();
    assert!(back.expressions.is_empty());
    assert_eq!(back.basis, m.basis);
    assert_eq!(back.mean, m.mean);
}
