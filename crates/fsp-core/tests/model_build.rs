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
