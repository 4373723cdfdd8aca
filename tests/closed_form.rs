//! The seed paper's closed form (ERRATA-corrected) on simulated data.

mod common;
use axcal::calib::{closed_form_sweep, identify, IdentifyOptions, Method};
use axcal::geom::angle_between;
use axcal::sim::{presets, simulate, Noise, SimOptions};
use common::*;

/// Zero noise: every axis (direction and line) to 1e-9 relative to the
/// robot's scale (3 m), targets and joint values too; 1-3 targets, with and
/// without readings, 6R industrial, UR-like (three parallel axes), SCARA (RRPR).
#[test]
fn exact_recovery_at_zero_noise() {
    let scale = 3000.0;
    for name in presets::NAMES {
        for readings in [false, true] {
            for targets in 1..=3 {
                let robot = presets::by_name(name).unwrap();
                let s = simulate(&robot, &SimOptions { readings, targets, seed: 11, ..Default::default() });
                let cal = identify(&s.robot, &s.dataset, &cf()).unwrap();
                assert_exact(&s, &cal, &format!("{name} readings={readings} targets={targets}"));
                assert!(cal.residuals.rms < 1e-9 * scale);
            }
        }
    }
}

/// σ = 0.02 mm: the closed-form direction error of each sweep stays within a
/// bound from σ and the pair's geometry. First order, eq. 17: with chords
/// d, d' perturbed by δd (two noisy points: 2σ² per component across the
/// other chord, two components), δn ≈ (d'×δd + δd'×d)/‖d'×d‖, so
/// RMS ‖δn‖ ≈ 2σ·√(1/‖d‖² + 1/‖d'‖²)/sin β. A 2-D Gaussian exceeds 4× its
/// RMS with probability e^(−16) ≈ 1e-7, so 4× is the bound.
#[test]
fn closed_form_direction_error_follows_the_sin_beta_gain() {
    let sigma = 0.02;
    let mut ratios = Vec::new();
    for seed in 0..20 {
        let robot = presets::industrial6();
        let s = simulate(&robot, &SimOptions { seed, noise: Noise::Isotropic { sigma }, ..Default::default() });
        for si in 0..s.dataset.sweeps.len() {
            let fit = closed_form_sweep(&s.dataset, &s.robot, si).unwrap();
            let ([c0, c1], sin_b) = fit.conditioning.expect("two targets");
            let predicted = 2.0 * sigma * (1.0 / (c0 * c0) + 1.0 / (c1 * c1)).sqrt() / sin_b;
            let truth = s.truth.chain.joints[s.dataset.sweeps[si].joint - 1].line.dir;
            let err = angle_between(&truth, &fit.line.dir);
            ratios.push(err / predicted);
            assert!(err < 4.0 * predicted, "seed {seed} sweep {si}: {err:e} rad vs predicted RMS {predicted:e} (sin β {sin_b:.3})");
        }
    }
    // The prediction must also not be vacuous: the RMS ratio is of order 1.
    let rms = (ratios.iter().map(|r| r * r).sum::<f64>() / ratios.len() as f64).sqrt();
    println!("closed-form direction error / predicted RMS: {rms:.3} over {} sweeps", ratios.len());
    assert!(rms > 0.3 && rms < 1.5, "RMS ratio {rms}");
}

/// A sweep that does not move is refused with a named error, not a NaN.
#[test]
fn degenerate_sweeps_are_named() {
    let robot = presets::industrial6();
    let mut s = simulate(&robot, &SimOptions::default());
    let sw = s.dataset.sweeps[2].clone();
    let first = s.dataset.poses[sw.poses[0]].points.clone();
    for &p in &sw.poses {
        s.dataset.poses[p].points = first.clone();
    }
    let e = identify(&s.robot, &s.dataset, &cf()).unwrap_err();
    // placed at the sweep's line in the dataset's file
    assert!(matches!(e, axcal::Error::Input { line: Some(l), .. } if l == sw.line), "{e}");
    assert!(e.to_string().contains("did the joint move") && e.to_string().contains("joint 3"), "{e}");
}

/// Coincident targets (both SMRs at one place) leave one usable target: the
/// three-point circle still identifies the axis exactly.
#[test]
fn coincident_targets_fall_back_to_one_target() {
    let robot = presets::industrial6();
    let mut s = simulate(&robot, &SimOptions::default());
    for p in s.dataset.poses.iter_mut() {
        p.points[1] = p.points[0];
    }
    let cal = identify(&s.robot, &s.dataset, &cf()).unwrap();
    for (d, p) in axis_errors(&s.truth.chain, &cal.chain, &centroid(&s.truth.targets)) {
        assert!(d < 1e-9 && p < 3e-6, "{d} {p}");
    }
}

/// Steps of more than 170° between every pair: the sense is undefined.
#[test]
fn rotation_near_180_is_refused() {
    let robot = presets::industrial6();
    let s = simulate(&robot, &SimOptions { poses_per_sweep: 3, range_deg: 357.0, ..Default::default() });
    let e = identify(&s.robot, &s.dataset, &cf()).unwrap_err();
    assert!(matches!(e, axcal::Error::Input { line: Some(_), .. }), "{e}");
    assert!(e.to_string().contains("too close to 180 deg"), "{e}");
}

fn cf() -> IdentifyOptions {
    IdentifyOptions { method: Method::ClosedForm, ..Default::default() }
}
