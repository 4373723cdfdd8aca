//! The nested cross-validation's expected held-out error on data with
//! gross points (issue #21's promise: the printed figure within ±20 % of
//! the error measured on poses it never saw, per point, as a scorer
//! recomputes it from verify's output: every point of the held-out poses).
//!
//! A real run holds points no model predicts (a beam break, an SMR read
//! in the wrong nest): the calibration's robust fit rejects them, but the
//! held-out poses of the same run carry them at the same rate, and verify
//! scores every point. The outer folds scored their held-out poses
//! without the full fit's outliers, so the estimate left out exactly what
//! the measured error holds: on the FANUC-type stand-in of
//! docs/benchmarks.md (36 poses, 3 SMRs, 2 % gross points,
//! leave-one-pose-out) it printed 0.75-0.81 of the error measured.
//!
//! Here: the 6R arm (no true terms, so every trial's model is the
//! geometric one or close to it), 100 poses × 3 targets, 0.05 mm noise
//! and 1.5 % gross points of 0.5-5 mm in a random direction (`simulate
//! --outliers`'s law) in the calibration; the true held-out error is
//! measured on 300 fresh poses given gross points at the same rate by the
//! same law (the simulator keeps its validation poses clean), every point
//! scored. The gross points carry about a third of that mean (0.015 ×
//! 2.75 mm against ≈ 0.085 mm of noise), so an estimate that leaves them
//! out is ≈ 0.67 of the truth.
//!
//! Bound: Σ estimate / Σ true over the trials within ±15 %. Its spread:
//! per trial the estimate holds ≈ 4.5 gross points and the truth ≈ 13.5,
//! each a Poisson count of sizes U(0.5, 5) (E s² / (E s)² = 1.22) carrying
//! a third of the mean, so the ratio's standard deviation per trial is
//! about ⅓ · √(1.22 (1/4.5 + 1/13.5)) ≈ 0.20 (measured over these trials:
//! 0.23), and over 24 trials 0.047: ±15 % is 3.2 standard deviations (a
//! false failure ≈ 0.15 %), and the ≈ 0.67 of an estimate without them
//! (main before this test: 0.683) lies 7 below the bound.
use axcal::calib::terms_auto::AutoOptions;
use axcal::calib::{identify, verify, IdentifyOptions};
use axcal::formats::result_file;
use axcal::geom::Vec3;
use axcal::sim::{presets, simulate, Noise, SimOptions};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

/// Gross points added to the fresh poses: the rate and sizes of the calibration's (mm).
const RATE: f64 = 0.015;
const SIZE: (f64, f64) = (0.5, 5.0);

/// One trial: (the nested CV's expected held-out error of the model returned, the true one).
fn trial(seed: u64) -> (f64, f64) {
    let robot = presets::industrial6();
    let mut s = simulate(
        &robot,
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: 0.05 },
            readings: true,
            free_poses: 100,
            targets: 3,
            validation_poses: 300,
            outlier_fraction: RATE,
            outlier_mm: SIZE,
            ..Default::default()
        },
    );
    // the held-out poses of the same run: gross points at the same rate, by the same law
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6F75_746C);
    for p in s.validation.poses.iter_mut() {
        for pt in p.points.iter_mut().flatten() {
            if rng.random::<f64>() < RATE {
                let dir = loop {
                    let v = Vec3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
                    if v.norm() > 1e-3 && v.norm() <= 0.5 {
                        break v.normalize();
                    }
                };
                pt.pos += dir * (SIZE.0 + (SIZE.1 - SIZE.0) * rng.random::<f64>());
            }
        }
    }
    let opts = IdentifyOptions { auto_terms: Some(AutoOptions { curves: false, ..AutoOptions::default() }), ..Default::default() };
    let cal = identify(&s.robot, &s.dataset, &opts).unwrap();
    let nested = cal.terms.as_ref().and_then(|t| t.selection.as_ref()).and_then(|s| s.nested.clone()).expect("nested CV ran");
    let file = result_file(&cal, s.robot.length_unit, 0.5, false).unwrap();
    // every fresh point scored, as verify's mean (a scorer's)
    let truth = verify(&file.model_for(&s.robot).unwrap(), None, &s.validation).unwrap().after.mean;
    (nested.expected().0, truth)
}

#[test]
fn nested_estimate_scores_the_gross_points_a_held_out_pose_carries() {
    let res: Vec<(f64, f64)> = (0..24u64).into_par_iter().map(|k| trial(81_000 + k)).collect();
    for (k, (e, t)) in res.iter().enumerate() {
        println!("seed {}: expected {e:.4} mm, true held-out {t:.4} mm ({:.3})", 81_000 + k, e / t);
    }
    let ratio = res.iter().map(|r| r.0).sum::<f64>() / res.iter().map(|r| r.1).sum::<f64>();
    println!("Σ expected / Σ true held-out error over {} trials: {ratio:.3}", res.len());
    assert!((0.85..=1.15).contains(&ratio), "the nested CV's expected error / the true held-out error = {ratio:.3}");
}
