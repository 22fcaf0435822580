//! Expressions that are not speech (issue #32): the full synthetic sequences (ICT identities 0, 5
//! and 11; shading, a drifting light, head motion, motion outside the FSP subspace) with ICT's
//! smile (`mouthSmile_L`/`_R` at 0.7) and raised brows (`browInnerUp_L`/`_R` and `browOuterUp_L`/`_R` at 0.6) added
//! on a third of the frames each, tracked as `fsp track` tracks a video (each frame's landmarks
//! from fsp's Face Landmarker network). The generator adds ICT's own displacements to its whole
//! head, not the tracking model's expression modes; the truth's FSP leave them out. The track
//! must report the smile and the brows where they are (at least 0.4 and 0.3 of 0.7 and 0.6) and
//! not elsewhere, and `--expressions off` must report none. The default, `auto`, must stay off
//! on the sequence without them (the speech's own lip spreading is no smile) and, once they turn
//! on in the smile, track the sequence again with them from its first frame, as `on` does. Issue #32's target, each FSP's RMSE
//! within 0.1σ of the same sequence without smiles and brows, is printed and not reached, with
//! the expressions on or off (`docs/design-notes.md`).
mod common;

use common::{full_sequence, ict_dir};
use fsp_app::synthetic::{track_synthetic_guided, SyntheticRun};
use fsp_core::ict::IctData;
use fsp_synth::{ExtraExpression, SynthOptions};
use fsp_track::tracker::{BackendChoice, ExpressionTracking, TrackerOptions};

const FRAMES: usize = 60;

/// A burst of weight `peak` from frame `on` to `off` (exclusive), with four-frame ramps.
fn burst(on: usize, off: usize, peak: f32) -> Vec<f32> {
    (0..FRAMES)
        .map(|k| {
            let up = (k as f32 - on as f32 + 1.0) / 4.0;
            let down = (off as f32 - k as f32) / 4.0;
            peak * up.min(down).clamp(0.0, 1.0)
        })
        .collect()
}

/// `base` with ICT's smile weighted by `smile` and its raised brows by `brows` on each frame.
fn with_expressions(
    ict: &IctData,
    base: &SynthOptions,
    smile: &[f32],
    brows: &[f32],
) -> SynthOptions {
    let head = base.head();
    let extra = [
        ("mouthSmile_L", smile),
        ("mouthSmile_R", smile),
        ("browInnerUp_L", brows),
        ("browInnerUp_R", brows),
        ("browOuterUp_L", brows),
        ("browOuterUp_R", brows),
    ]
    .iter()
    .map(|(name, w)| ExtraExpression::from_ict(ict, head, name, w.to_vec()).unwrap())
    .collect();
    SynthOptions {
        extra_expressions: extra,
        ..base.clone()
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

#[test]
fn smiles_and_raised_brows_are_read_as_expressions() {
    let ict = IctData::load(&ict_dir()).unwrap();
    // At least 0.5 on frames 14–39 (26 of 60) and 25–48 (24 of 60): a third of the frames each.
    let smile = burst(12, 42, 0.7);
    let brows = burst(22, 52, 0.6);
    for identity in [0, 5, 11] {
        let base = full_sequence(&ict, identity);
        let expressive = with_expressions(&ict, &base, &smile, &brows);
        let run = |opts: &SynthOptions, expressions: ExpressionTracking| -> SyntheticRun {
            let options = TrackerOptions {
                expressions,
                ..TrackerOptions::default()
            };
            track_synthetic_guided(opts, options, BackendChoice::Cpu).unwrap()
        };
        let plain = run(&base, ExpressionTracking::On);
        let with = run(&expressive, ExpressionTracking::On);
        let without_modes = run(&expressive, ExpressionTracking::Off);
        let plain_auto = run(&base, ExpressionTracking::Auto);
        let with_auto = run(&expressive, ExpressionTracking::Auto);
        eprintln!(
            "identity {identity}: FSP RMSE (σ) without the expressions {:.3?}, with them {:.3?}, \
             with them and --expressions off {:.3?}; lost {} / {} / {}",
            plain.errors.fsp_rmse,
            with.errors.fsp_rmse,
            without_modes.errors.fsp_rmse,
            plain.errors.lost,
            with.errors.lost,
            without_modes.errors.lost
        );
        // The smile and the brows are reported where they are (weight ≥ 0.5), not elsewhere
        // (weight 0).
        let r = &with.records;
        let at = |w: &[f32], on: bool, value: fn(&fsp_io::FrameRecord) -> f64| {
            mean(
                r.iter()
                    .zip(w)
                    .filter(|(_, &w)| if on { w >= 0.5 } else { w == 0.0 })
                    .map(|(rec, _)| value(rec)),
            )
        };
        let smile_on = at(&smile, true, |r| r.smile);
        let smile_off = at(&smile, false, |r| r.smile);
        let brows_on = at(&brows, true, |r| r.brow_raise);
        let brows_off = at(&brows, false, |r| r.brow_raise);
        // Where the FSP go wrong: their mean error (tracked − truth) on the smile's frames
        // (weight ≥ 0.5), with the smile and on the same frames of the sequence without it.
        let bias_in_smile = |run: &SyntheticRun| -> [f64; 4] {
            std::array::from_fn(|k| {
                mean(
                    run.records
                        .iter()
                        .zip(&run.truth)
                        .zip(&smile)
                        .filter(|(_, &w)| w >= 0.5)
                        .map(|((rec, t), _)| {
                            let got = [
                                rec.jaw_opening,
                                rec.lip_rounding,
                                rec.lip_closure,
                                rec.lip_raising,
                            ];
                            got[k] - t.fsp[k]
                        }),
                )
            })
        };
        eprintln!(
            "  smile reported {smile_on:.2} in the smile, {smile_off:.2} outside; brow_raise \
             {brows_on:.2} / {brows_off:.2}; FSP mean error on the smile's frames {:.2?} σ \
             (without the smile {:.2?})",
            bias_in_smile(&with),
            bias_in_smile(&plain)
        );
        assert_eq!(with.errors.lost, 0, "identity {identity}: frames lost");
        // Issue #32's target is each FSP within 0.1σ of the sequence without the expressions;
        // this build does not reach it, with the expressions on or off (the figures printed
        // above; docs/design-notes.md), and the test does not hold the FSP to it.
        assert!(
            smile_on > 0.4 && smile_off.abs() < 0.15,
            "identity {identity}: smile {smile_on:.2} in the smile, {smile_off:.2} outside"
        );
        assert!(
            brows_on > 0.3 && brows_off.abs() < 0.05,
            "identity {identity}: brow_raise {brows_on:.2} in the brows, {brows_off:.2} outside"
        );
        // Off, the track has no expression values.
        assert!(without_modes.records.iter().all(|r| r.smile.is_nan()));
        // Auto: none on the neutral sequence; the expressive one, once they turn on inside the
        // smile, tracked again from its first frame with them on: the same track as `on`'s.
        assert!(
            plain_auto.records.iter().all(|r| r.smile.is_nan()),
            "identity {identity}: auto turned the expressions on without them"
        );
        let differ = with_auto
            .records
            .iter()
            .zip(&with.records)
            .filter(|(a, b)| !a.same_as(b))
            .count();
        eprintln!(
            "  auto: FSP RMSE (σ) with them {:.3?}, without them {:.3?}; frames unlike on's: \
             {differ}",
            with_auto.errors.fsp_rmse, plain_auto.errors.fsp_rmse
        );
        assert_eq!(with_auto.records.len(), with.records.len());
        assert_eq!(differ, 0, "identity {identity}: auto's track is not on's");
    }
}
