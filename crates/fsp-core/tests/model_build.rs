//! The reference model built from ICT-FaceKit Light meets the targets.
use std::path::PathBuf;
use std::sync::OnceLock;

use fsp_core::builder::{build, Built, MODE_NAMES};
use fsp_core::corpus::{is_bilabial, is_labiodental, is_rounded_vowel};
use fsp_core::ict::IctData;

pub fn ict_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit")
}

fn built() -> &'static Built {
    static B: OnceLock<Built> = OnceLock::new();
    B.get_or_init(|| {
        let ict =
            IctData::load(&ict_dir()).expect("ICT-FaceKit data in ../shared/data/ict-facekit");
        build(&ict).expect("build")
    })
}

#[test]
fn variance_targets() {
    let b = built();
    for (k, name) in MODE_NAMES.iter().enumerate() {
        println!(
            "{name:14} sigma {:7.3}  variance {:.4}",
            b.sigma[k], b.variance_explained[k]
        );
    }
    println!(
        "cumulative 4: {:.4}  all: {:.4}",
        b.report.cumulative_variance_4, b.report.cumulative_variance_all
    );
    assert_eq!(b.report.corpus_size, 34);
    assert!(
        b.report.cumulative_variance_4 >= 0.95,
        "{}",
        b.report.cumulative_variance_4
    );
    assert!(
        b.report.cumulative_variance_all >= 0.99,
        "{}",
        b.report.cumulative_variance_all
    );
    assert!(
        b.report.jaw_weight_correlation >= 0.95,
        "{}",
        b.report.jaw_weight_correlation
    );
}

#[test]
fn visemes_reconstructed() {
    let b = built();
    let mut failures = Vec::new();
    for v in &b.report.visemes {
        println!(
            "{:5} err4 {:5.2} err6 {:5.2} gap {:6.2} gap4 {:6.2} gap6 {:6.2} min6 {:6.2} code {:?}",
            v.name,
            v.max_error_4_mm,
            v.max_error_all_mm,
            v.gap_mm,
            v.gap_4_mm,
            v.gap_all_mm,
            v.min_gap_all_mm,
            v.code
                .iter()
                .map(|x| (x * 100.0).round() / 100.0)
                .collect::<Vec<_>>()
        );
        if v.max_error_4_mm > 4.0 {
            failures.push(format!(
                "{}: 4-mode error {:.2} mm > 4",
                v.name, v.max_error_4_mm
            ));
        }
        if v.max_error_all_mm > 2.0 {
            failures.push(format!(
                "{}: 6-mode error {:.2} mm > 2",
                v.name, v.max_error_all_mm
            ));
        }
        if v.min_gap_all_mm < -0.5 {
            failures.push(format!(
                "{}: lips interpenetrate by {:.2} mm",
                v.name, -v.min_gap_all_mm
            ));
        }
        if is_bilabial(&v.name) && !(0.0..=0.5).contains(&v.gap_all_mm) {
            failures.push(format!(
                "{}: bilabial midline gap {:.2} mm not in [0, 0.5]",
                v.name, v.gap_all_mm
            ));
        }
    }
    println!("rest gap {:.3}", b.report.rest_gap_mm);
    assert!(
        (0.0..=0.5).contains(&b.report.rest_gap_mm),
        "rest gap {}",
        b.report.rest_gap_mm
    );
    assert!(failures.is_empty(), "{failures:#?}");
}

fn top(b: &Built, mode: usize, n: usize) -> Vec<String> {
    let mut v: Vec<(f64, String)> = b
        .report
        .visemes
        .iter()
        .map(|v| (v.code[mode], v.name.clone()))
        .collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    v.into_iter().take(n).map(|x| x.1).collect()
}

#[test]
fn modes_mean_what_their_names_say() {
    let b = built();
    let jaw = top(b, 0, 1);
    let round = top(b, 1, 4);
    let close = top(b, 2, 4);
    let raise = top(b, 3, 4);
    println!("jaw {jaw:?} rounding {round:?} closure {close:?} raising {raise:?}");
    assert_eq!(jaw, vec!["a".to_string()]);
    assert!(round.iter().all(|n| is_rounded_vowel(n)), "{round:?}");
    assert!(close.iter().all(|n| is_bilabial(n)), "{close:?}");
    assert!(raise.iter().all(|n| is_labiodental(n)), "{raise:?}");
}

#[test]
fn building_twice_gives_identical_bytes_equal_to_the_committed_asset() {
    let ict = IctData::load(&ict_dir()).unwrap();
    let canonical = fsp_core::mediapipe::load_canonical(
        &ict_dir().join("../mediapipe/canonical_face_model.obj"),
    )
    .unwrap();
    let make = || {
        let b = build(&ict).unwrap();
        let neutral: Vec<[f64; 3]> = b
            .source_index
            .iter()
            .map(|&i| ict.neutral[i as usize])
            .collect();
        let t = fsp_core::mediapipe::register(
            &canonical,
            &neutral,
            &b.triangles,
            &b.kinds,
            &b.multipie68,
        )
        .unwrap();
        let mut m = b.into_model(Some(t));
        assert_eq!(fsp_core::mediapipe::refine_inner_lips(&mut m), 18);
        fsp_core::format::to_bytes(&m)
    };
    let (a, b) = (make(), make());
    assert!(a == b, "two builds differ");
    assert!(
        a == fsp_core::model::DEFAULT_MODEL_BYTES,
        "assets/fsp-model.bin is stale: regenerate with `fsp model build --ict ../shared/data/ict-facekit --out assets/fsp-model.bin`"
    );
}

#[test]
fn mediapipe_registration_lands_named_features_near_their_multipie_vertices() {
    // The named features shared by both schemes must register within a few mm of each other.
    let m = fsp_core::SpeechModel::builtin();
    let rest = m.rest_shape();
    let mp = m.landmark_map("mediapipe478").unwrap();
    let mpie = m.landmark_map("multipie68").unwrap();
    for (k, name) in fsp_core::landmarks::FEATURE_NAMES.iter().enumerate() {
        let a = m.surface_point(
            &rest,
            &mp[fsp_core::landmarks::MEDIAPIPE468_INDEX[k]].unwrap(),
        );
        let b = m.surface_point(
            &rest,
            &mpie[fsp_core::landmarks::MULTIPIE68_INDEX[k]].unwrap(),
        );
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!(d < 3.0, "{name}: {d:.2} mm apart in the image plane");
    }
}
