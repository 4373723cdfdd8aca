//! Estimates at the simulated truth, shared by the cost functions' tests.

use super::Estimate;
use crate::calib::terms_auto::term_fit;
use crate::calib::{Robot, TermSet};
use crate::sim::{simulate, Noise, SimOptions, Simulation};
use std::sync::Arc;

/// The simulated truth as an estimate (no terms).
pub fn truth(s: &Simulation) -> Estimate {
    Estimate {
        lines: s.truth.chain.joints.iter().map(|j| j.line).collect(),
        targets: s.truth.targets.clone(),
        thetas: s.truth.thetas.clone(),
        ..Default::default()
    }
}

/// `free_poses` free poses with readings of `robot` (σ 0.02 mm) and an
/// estimate at the truth with the term set `terms` fitted (normalised),
/// its coefficients at small distinct values: labelled "NAME terms TERMS".
/// A set with `commanded` terms gets 20″ reading noise (so commanded
/// values that differ from the readings).
pub fn terms_case(robot: Robot, terms: &str, seed: u64, free_poses: usize) -> (String, Simulation, Estimate) {
    let set = TermSet::parse(terms, &robot.joints).unwrap();
    let reading_noise = if terms.contains("commanded") { (20.0f64 / 3600.0).to_radians() } else { 0.0 };
    let opts =
        SimOptions { seed, readings: true, free_poses, noise: Noise::Isotropic { sigma: 0.02 }, reading_noise, ..Default::default() };
    let s = simulate(&robot, &opts);
    let fit = Arc::new(term_fit(&s.robot, &s.dataset, &set, &s.truth.thetas).normalised());
    let coefficients: Vec<f64> = (0..set.coefficient_count()).map(|i| 1e-4 * (1.0 + i as f64)).collect();
    let thetas = (0..s.dataset.poses.len()).map(|p| fit.theta(p, &coefficients)).collect();
    let est = Estimate { thetas, terms: Some(fit), coefficients, ..truth(&s) };
    (format!("{} terms {terms}", robot.name), s, est)
}

/// `free_poses` free poses with readings of `robot` (σ 0.02 mm) and an
/// estimate at the truth with a drift of `intervals` knot intervals per
/// segment split at `breaks` (pose indices), its coefficients at small
/// distinct values (tenths of a millimetre, tens of µrad), and the term
/// set `terms` (or none), rotating about the tracker's origin: labelled "NAME drift …".
pub fn drift_case(
    robot: Robot,
    terms: &str,
    seed: u64,
    free_poses: usize,
    intervals: usize,
    breaks: &[f64],
) -> (String, Simulation, Estimate) {
    let (label, s, est) = readings_case(robot, terms, seed, free_poses);
    // rotation about the tracker (3 m off): every rotation column is of the
    // points' size, none below the differences' rounding (the column checker)
    let d =
        crate::calib::drift::DriftOptions { intervals: Some(intervals), breaks: breaks.to_vec(), centre: Some(crate::geom::Vec3::zeros()) };
    let mut est = crate::calib::drift::with_drift(&est, &s.dataset, &d, intervals);
    for (i, b) in est.drift_coefficients.iter_mut().enumerate().skip(1) {
        for (c, v) in b.iter_mut().enumerate() {
            *v = 0.01 * (1.0 + (i * 6 + c) as f64 % 7.0) * if c % 2 == 0 { 1.0 } else { -1.0 };
        }
    }
    (format!("{label} drift {intervals} intervals, breaks {breaks:?}"), s, est)
}

/// Free poses with readings (isotropic 0.02 noise) at the truth, with the
/// term set `terms` (through [`terms_case`]) when it is not empty.
fn readings_case(robot: Robot, terms: &str, seed: u64, free_poses: usize) -> (String, Simulation, Estimate) {
    if terms.is_empty() {
        let opts = SimOptions { seed, readings: true, free_poses, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() };
        let s = simulate(&robot, &opts);
        let est = truth(&s);
        (robot.name.clone(), s, est)
    } else {
        terms_case(robot, terms, seed, free_poses)
    }
}

/// [`terms_case`] with `curve` tables on joints `joints` (0-based, knots
/// every `spacing` rad, no penalty rows: one residual per point), the
/// coefficients at small distinct values (held ones zero), and the term
/// set `terms` too when not empty.
pub fn curve_case(
    robot: Robot,
    terms: &str,
    joints: &[usize],
    spacing: f64,
    seed: u64,
    free_poses: usize,
) -> (String, Simulation, Estimate) {
    let (label, s, est) = readings_case(robot, terms, seed, free_poses);
    let ranges = crate::calib::curve_fit::ranges(&s.dataset, s.robot.joints.len());
    let curves = joints
        .iter()
        .map(|&j| crate::calib::curve::Curve::new(j, ranges[j].0, ranges[j].1, spacing, true, f64::INFINITY, terms.contains("scale")))
        .collect();
    let mut est = crate::calib::curve_fit::with_curves(&s.dataset, &est, curves);
    let fit = est.curve.clone().unwrap();
    est.curve_coefficients = (0..fit.count()).map(|i| if fit.held(i) { 0.0 } else { 2e-4 * (1.0 + 0.1 * i as f64) }).collect();
    est.refresh_thetas();
    (format!("{label} curves on {joints:?}"), s, est)
}
