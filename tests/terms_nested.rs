//! Honest selection (issue #21 item 1): `--terms auto`'s nested
//! cross-validation estimate and its keep-the-geometry rule, over many
//! small simulated datasets, against the held-out error measured on
//! independent validation poses of the same simulated robot (the truth
//! the estimate promises; never the engine compared with itself).
mod common;
use axcal::calib::terms_auto::AutoOptions;
use axcal::calib::{identify, verify, Calibration, IdentifyOptions, Robot, TermKind, TermSet};
use axcal::io::result_file;
use axcal::sim::{simulate, Noise, SimOptions};
use common::terms::{six, truth_terms};
use rayon::prelude::*;

/// One trial: (auto's true held-out mean, geometric's, auto's nested estimate, auto kept the geometry).
fn trial(robot: &Robot, set: &TermSet, c: &[f64], seed: u64, poses: usize) -> (f64, f64, f64, bool) {
    let s = simulate(
        robot,
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: 0.01 },
            readings: true,
            free_poses: poses,
            targets: if set.is_empty() { 2 } else { 3 },
            // the true held-out error: many fresh poses of the same robot, measured with the same noise
            validation_poses: 300,
            terms: (!set.is_empty()).then(|| (set.clone(), c.to_vec())),
            ..Default::default()
        },
    );
    let held_out = |cal: &Calibration| {
        let file = result_file(cal, s.robot.length_unit, 0.5, false).unwrap();
        verify(&file.model_for(&s.robot).unwrap(), None, &s.validation).unwrap().after.mean
    };
    let auto = identify(&s.robot, &s.dataset, &IdentifyOptions { auto_terms: Some(AutoOptions::default()), ..Default::default() }).unwrap();
    let geo = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
    let t = auto.terms.as_ref().expect("auto records its selection");
    let nested = t.selection.as_ref().and_then(|s| s.nested.clone()).expect("nested CV ran");
    let kept = t.set.is_empty();
    assert_eq!(kept, nested.kept_geometric || t.selection.as_ref().unwrap().path.len() == 1, "seed {seed}");
    let estimate = if nested.kept_geometric { nested.geometric_mean } else { nested.auto_mean };
    (held_out(&auto), held_out(&geo), estimate, kept)
}

/// 100 datasets without true terms (6R arm with a mass table, 40 poses,
/// 2 targets, 0.01 mm) and 50 with terms (joint 2 harmonic1, joint 3
/// gravity, joint 5 direction: tests/terms_sim.rs' case, 100 poses, 3
/// targets, where the selection finds the true set in ≥ 90 %):
///
/// - without terms the geometric model is kept in ≥ 95 of 100. A rule that
///   keeps it with probability 0.98 per trial fails this with probability
///   P(Bin(100, 0.02) ≥ 6) ≈ 1.5 %, one at 0.90 passes with P(Bin(100, 0.1) ≤ 5) ≈ 6 %;
/// - auto's true held-out error exceeds the geometric model's by more than
///   2 % in at most 5 % of all trials;
/// - the nested-CV estimate is within ±15 % of the true held-out error on
///   average (the mean of estimate/true over each case). Its spread per
///   trial is that of a 40-pose sample: the mean over ≥ 50 trials has a
///   standard error of a few per cent, so ±15 % is a bias bound.
#[test]
fn nested_cv_is_honest_and_auto_never_loses_to_geometry() {
    let robot = six();
    let mut all = Vec::new();
    for (kinds, trials, base, poses) in
        [(vec![], 100u64, 31_000u64, 40), (vec![TermKind::Harmonic1, TermKind::Gravity, TermKind::Direction], 50, 32_000, 100)]
    {
        let (set, c) = truth_terms(&robot, &kinds);
        let res: Vec<(f64, f64, f64, bool)> = (0..trials).into_par_iter().map(|k| trial(&robot, &set, &c, base + k, poses)).collect();
        let kept = res.iter().filter(|r| r.3).count();
        let ratio = res.iter().map(|r| r.2 / r.0).sum::<f64>() / res.len() as f64;
        let worse = res.iter().filter(|r| r.0 > 1.02 * r.1).count();
        let mean = |f: fn(&(f64, f64, f64, bool)) -> f64| res.iter().map(f).sum::<f64>() / res.len() as f64;
        println!(
            "truth {}: geometric kept {kept}/{trials}; estimate/true {ratio:.3}; auto worse than geometric by > 2 % in {worse}; mean true auto {:.4} geometric {:.4} estimate {:.4} mm",
            set.describe(),
            mean(|r| r.0),
            mean(|r| r.1),
            mean(|r| r.2)
        );
        if set.is_empty() {
            assert!(kept >= 95, "no true terms: the geometric model kept in only {kept}/{trials}");
        } else {
            // the full-data selection finds them in ≥ 90 % (tests/terms_sim.rs): the nested check must not throw them away
            assert!(kept <= trials as usize / 10, "true terms the selection finds: geometric kept in {kept}/{trials}");
        }
        assert!(
            (0.85..=1.15).contains(&ratio),
            "truth {}: nested-CV estimate / true held-out error = {ratio:.3} on average",
            set.describe()
        );
        all.extend(res);
    }
    let worse = all.iter().filter(|r| r.0 > 1.02 * r.1).count();
    assert!(worse as f64 <= 0.05 * all.len() as f64, "auto worse than geometric by > 2 % in {worse}/{}", all.len());
}
