//! A sweep too short for its noise (issue #11): the targets must move by
//! many noise σ's across a joint's sweep, or the fit finds an axis in the
//! noise, and the linearised σ at that axis is as small as if it were right
//! (a 0.01° sweep at σ 0.02 mm: axis 6 off by 1.4 rad with σ 46 µrad; a
//! target 10 nm from axis 6: an axis fitted to noise).

use super::data::{Dataset, Robot, Sweep};
use super::Calibration;
use crate::error::{quote, Error, Result};

/// The short-sweep rules' thresholds (reasons at [`crate::tol::MIN_CHORD_SIGMAS`], [`crate::tol::MAX_REJECTED_FRACTION`]).
pub use crate::tol::{MAX_REJECTED_FRACTION, MIN_CHORD_SIGMAS};

/// Refuses a fit that rejected more than [`MAX_REJECTED_FRACTION`] of some
/// sweep's points as outliers and is then not fully determined (a
/// non-finite condition number or a named unidentifiable combination). A
/// sweep measured from a moved home is also mostly rejected, but its axis
/// stays determined: that case keeps its own warning (or refusal with
/// `--refuse-moved-home`).
fn check_rejected(ds: &Dataset, cal: &Calibration) -> Result<()> {
    let undetermined = cal.identifiability.as_ref().is_some_and(|i| !i.condition_number.is_finite() || !i.unidentifiable.is_empty());
    if !undetermined {
        return Ok(());
    }
    let mut seen = vec![(0usize, 0usize); ds.poses.len()];
    for &(p, _, _, rejected) in &cal.residuals.points {
        if let Some(c) = seen.get_mut(p) {
            c.0 += usize::from(rejected);
            c.1 += 1;
        }
    }
    for sw in &ds.sweeps {
        let (r, n) = sw.poses.iter().fold((0, 0), |(r, n), &p| (r + seen[p].0, n + seen[p].1));
        if n > 0 && r as f64 > MAX_REJECTED_FRACTION * n as f64 {
            return Err(Error::Degenerate(format!(
                "sweep {} (joint {}): the fit rejected {r} of its {n} points as outliers and cannot determine every parameter; outliers are a minority, so the fit failed on this sweep (a gross error in it, such as one coordinate far off, can pull the fit away): check the sweep's points",
                quote(&sw.label),
                sw.joint
            )));
        }
    }
    Ok(())
}

/// RMS 1σ per coordinate (mm) of a sweep's points under the noise model (row
/// σ or tracker model); 0 without one.
fn model_sigma(robot: &Robot, ds: &Dataset, sw: &Sweep) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for &p in &sw.poses {
        for pt in ds.poses[p].points.iter().flatten() {
            let var = match (pt.sigma, robot.tracker) {
                (Some(s), _) => s * s,
                (None, Some(tr)) => tr.covariance(&pt.pos).trace() / 3.0,
                (None, None) => continue,
            };
            sum += var;
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Refuses a fit that rejected most of a sweep ([`MAX_REJECTED_FRACTION`]),
/// or in which some joint has sweeps but none moves the targets
/// [`MIN_CHORD_SIGMAS`] noise σ's (the larger of the noise model's and the
/// fit's own per-coordinate RMS residual). Free poses inform every joint, so
/// data with free poses are left to the covariance.
pub fn check(robot: &Robot, ds: &Dataset, cal: &Calibration) -> Result<()> {
    check_rejected(ds, cal)?;
    if ds.poses.iter().any(|p| p.joint == 0) {
        return Ok(());
    }
    let fit_sigma = cal.residuals.rms / 3f64.sqrt();
    for j in 1..=robot.joints.len() {
        let mut best: Option<(f64, &Sweep, f64, f64)> = None;
        for sw in ds.sweeps.iter().filter(|s| s.joint == j) {
            let chord = ds.sweep_spread(sw);
            let sigma = model_sigma(robot, ds, sw).max(fit_sigma);
            let ratio = if sigma > 0.0 { chord / sigma } else { f64::INFINITY };
            if best.is_none_or(|b| ratio > b.0) {
                best = Some((ratio, sw, chord, sigma));
            }
        }
        let Some((ratio, sw, chord, sigma)) = best else { continue };
        if ratio >= MIN_CHORD_SIGMAS {
            continue;
        }
        let turn = if ds.has_readings {
            let k = j - 1;
            let q: Vec<f64> = sw.poses.iter().filter_map(|&p| ds.poses[p].q.as_ref().and_then(|q| q.get(k).copied())).collect();
            let span = q.iter().copied().fold(f64::NEG_INFINITY, f64::max) - q.iter().copied().fold(f64::INFINITY, f64::min);
            match robot.joints[k] {
                crate::kin::JointKind::Revolute => format!(" (its readings turn it {:.4} deg)", span.to_degrees()),
                crate::kin::JointKind::Prismatic => format!(" (its readings move it {span:.4} mm)"),
            }
        } else {
            String::new()
        };
        return Err(Error::Degenerate(format!(
            "sweep {} (joint {j}): the targets move at most {chord:.4} mm, {ratio:.2} x the noise (1 sigma {sigma:.4} mm per coordinate, the noise model's or the fit's residuals, whichever is larger){turn}; the axis needs at least {MIN_CHORD_SIGMAS} x: a sweep too short for its noise, or targets on or near the axis; sweep farther or move the targets off the axis",
            quote(&sw.label)
        )));
    }
    Ok(())
}
