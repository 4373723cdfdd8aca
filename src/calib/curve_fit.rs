//! Fitting `curve` tables with the chain ([`super::curve`]): the calibrated
//! ranges, the choice of knot spacing and penalty by generalised
//! cross-validation, and the fitted tables with their covariance.
//!
//! GCV (Craven & Wahba): for each candidate (spacing h, prior σ_Δ of a second
//! difference) the chain is fitted (plain least squares, every point) with
//! the penalty rows, and scored by `V = n · RSS / (n − edf)²` over the n
//! whitened data rows, `edf = p − tr((JᵀJ + P)⁻¹ P)` the effective number of
//! parameters (P the penalty's normal matrix, the inverse the fit's own
//! covariance before scaling). All curved joints with an unset spacing or σ
//! share the candidate; the grid is [`super::curve::AUTO_SPACINGS_DEG`]
//! (prismatic joints: the same numbers in mm) × [`super::curve::AUTO_SIGMA_D2_ARCSEC`]
//! (prismatic: µm), the spacings limited to at least [`MIN_POSES_PER_COEFFICIENT`]
//! poses per coefficient. Within a spacing each σ_Δ starts from the previous one's fit.

use super::curve::{Curve, CurveFit, CurveSpec, FittedCurve, FittedCurves, GcvRow};
use super::params::Family;
use super::refine::{refine, Estimate, RefineOptions, Refined, Scope};
use super::{Dataset, Robot, TermKind, TermSet};
use crate::error::{Error, Result};
use crate::kin::JointKind;
use nalgebra::DMatrix;
use std::sync::Arc;

/// A curved joint resolved: (joint, knot spacing, prior σ of a second difference).
pub type Resolved = (usize, f64, f64);

/// The GCV grid's finest spacing keeps this many calibration poses per
/// coefficient of a curve: below it a span holds a pose or two and the
/// penalty alone would decide its coefficient.
pub const MIN_POSES_PER_COEFFICIENT: f64 = 3.0;

/// Per joint the calibrated range of its physical reading over the poses with readings.
pub fn ranges(ds: &Dataset, n: usize) -> Vec<(f64, f64)> {
    let mut r = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
    for q in ds.poses.iter().filter_map(|p| p.q.as_ref()) {
        for (j, v) in q.iter().enumerate().take(n) {
            r[j] = (r[j].0.min(*v), r[j].1.max(*v));
        }
    }
    r
}

/// The curves of `spec` resolved to (joint, spacing, σ_Δ), over the data's ranges.
pub fn curves(robot: &Robot, ds: &Dataset, resolved: &[Resolved], set: Option<&TermSet>) -> Result<Vec<Curve>> {
    let rg = ranges(ds, robot.joints.len());
    resolved
        .iter()
        .map(|&(j, h, s)| {
            let (lo, hi) = rg[j];
            if hi - lo <= super::curve::CURVE_RANGE_EPS || hi.is_nan() || lo.is_nan() {
                return Err(Error::Options(format!("--terms: joint {} does not move in these data, so it has no curve to fit", j + 1)));
            }
            let scale = set.is_some_and(|t| t.of(j).contains(&TermKind::Scale));
            Ok(Curve::new(j, lo, hi, h, robot.joints[j] == JointKind::Revolute, s, scale))
        })
        .collect()
}

/// `seed` with the curve fit of `curves` at zero coefficients (its base the
/// seed's joint values without curves).
pub fn with_curves(ds: &Dataset, seed: &Estimate, curves: Vec<Curve>) -> Estimate {
    let q: Vec<Option<&Vec<f64>>> = ds.poses.iter().map(|p| p.q.as_ref()).collect();
    let base = match &seed.terms {
        Some(t) => t.base.clone(),
        None => seed.thetas.clone(),
    };
    let fit = CurveFit::new(curves, &q, &base);
    let mut est = seed.clone();
    est.curve_coefficients = vec![0.0; fit.count()];
    est.curve = Some(Arc::new(fit));
    est.refresh_thetas();
    est
}

/// The spec's spacing and σ where given, else the GCV choice (with its grid).
pub fn choose(
    robot: &Robot,
    ds: &Dataset,
    seed: &Estimate,
    spec: &CurveSpec,
    set: Option<&TermSet>,
    ropts: &RefineOptions,
) -> Result<(Vec<Resolved>, Vec<GcvRow>)> {
    let given = |h: Option<f64>, s: Option<f64>, gh: f64, gs: f64| (h.unwrap_or(gh), s.unwrap_or(gs));
    if !spec.needs_choice() {
        return Ok((spec.joints.iter().map(|&(j, h, s)| (j, h.unwrap_or(0.0), s.unwrap_or(f64::INFINITY))).collect(), vec![]));
    }
    let rg = ranges(ds, robot.joints.len());
    let poses = ds.poses.iter().filter(|p| p.q.is_some()).count() as f64;
    let unit = |j: usize, deg: f64, arcsec: f64| match robot.joints[j] {
        JointKind::Revolute => (deg.to_radians(), (arcsec / 3600.0).to_radians()),
        JointKind::Prismatic => (deg, arcsec * 1e-3),
    };
    let opts = RefineOptions { robust: false, max_rounds: 1, covariance: true, ..ropts.clone() };
    let mut rows = Vec::new();
    let mut best: Option<(f64, Vec<Resolved>)> = None;
    // a grid only over what is left to choose
    let spacing_given = spec.joints.iter().all(|x| x.1.is_some());
    let sigma_given = spec.joints.iter().all(|x| x.2.is_some());
    let spacings = &super::curve::AUTO_SPACINGS_DEG[..if spacing_given { 1 } else { super::curve::AUTO_SPACINGS_DEG.len() }];
    let sigmas = &super::curve::AUTO_SIGMA_D2_ARCSEC[..if sigma_given { 1 } else { super::curve::AUTO_SIGMA_D2_ARCSEC.len() }];
    for &hd in spacings {
        // too fine for the data on some joint asked to choose its spacing: finer ones are too
        let too_fine = spec.joints.iter().any(|&(j, h, _)| {
            let hh = h.unwrap_or(unit(j, hd, 0.0).0);
            let count = (rg[j].1 - rg[j].0) / hh + 3.0;
            h.is_none() && count * MIN_POSES_PER_COEFFICIENT > poses
        });
        if too_fine {
            break;
        }
        let mut warm: Option<Estimate> = None;
        // strongest penalty first: each fit then starts near the next
        for &sa in sigmas {
            let resolved: Vec<Resolved> = spec
                .joints
                .iter()
                .map(|&(j, h, s)| {
                    let (gh, gs) = unit(j, hd, sa);
                    let (h, s) = given(h, s, gh, gs);
                    (j, h, s)
                })
                .collect();
            let cs = curves(robot, ds, &resolved, set)?;
            let start = match warm.take() {
                Some(mut w) => {
                    let old = w.curve.as_ref().expect("a curve fit");
                    let fit = CurveFit { curves: cs, offset: old.offset.clone(), base: old.base.clone(), rows: old.rows.clone() };
                    w.curve = Some(Arc::new(fit));
                    w
                }
                None => with_curves(ds, seed, cs),
            };
            let r = refine(ds, robot, &start, Scope::Chain, &opts)?;
            let (gcv, edf) = gcv(ds, robot, &r);
            let sd = resolved.first().map_or(0.0, |x| x.2);
            let sp = resolved.first().map_or(0.0, |x| x.1);
            rows.push(GcvRow { spacing: sp, sigma_d2: sd, gcv, edf, chosen: false });
            if gcv.is_finite() && best.as_ref().is_none_or(|b| gcv < b.0) {
                best = Some((gcv, resolved.clone()));
            }
            warm = Some(r.estimate);
        }
    }
    let Some((g, chosen)) = best else {
        return Err(Error::Options(format!(
            "--terms: too few poses ({poses}) for the coarsest curve knots ({} deg): give a spacing",
            super::curve::AUTO_SPACINGS_DEG[0]
        )));
    };
    for r in rows.iter_mut() {
        r.chosen = r.gcv == g;
    }
    Ok((chosen, rows))
}

/// The GCV score and effective parameter count of a refined fit with curves.
fn gcv(ds: &Dataset, robot: &Robot, r: &Refined) -> (f64, f64) {
    let (rss, n) = super::refine::data_rss(ds, robot, &r.estimate);
    let cov = &r.covariance;
    let c = &cov.matrix / cov.sigma2;
    let mut tr = 0.0;
    if let Some(fit) = &r.estimate.curve {
        for (curve, off) in fit.curves.iter().zip(&fit.offset) {
            if !(curve.sigma_d2.is_finite() && curve.sigma_d2 > 0.0) {
                continue;
            }
            for row in curve.penalty_rows() {
                let at: Vec<(usize, f64)> = row
                    .iter()
                    .filter_map(|(k, a)| {
                        let id = r.blocks.get(Family::Curve, off + k)?;
                        Some((cov.offset(id)?.0, a / curve.sigma_d2))
                    })
                    .collect();
                for (i, wi) in &at {
                    for (k, wk) in &at {
                        tr += wi * wk * c[(*i, *k)];
                    }
                }
            }
        }
    }
    let edf = c.nrows() as f64 - tr;
    let nf = n as f64;
    (nf * rss / (nf - edf).powi(2), edf)
}

/// The fitted tables of a refined fit: coefficients and their covariance
/// (the fit's, scaled as every σ of the result; held rows zero).
pub fn fitted(r: &Refined, choice: Vec<GcvRow>) -> FittedCurves {
    let Some(fit) = &r.estimate.curve else { return FittedCurves::default() };
    let cov = &r.covariance;
    let tables = fit
        .curves
        .iter()
        .zip(&fit.offset)
        .map(|(curve, off)| {
            let n = curve.count();
            let coefficients = r.estimate.curve_coefficients[*off..off + n].to_vec();
            let at: Vec<Option<usize>> =
                (0..n).map(|k| r.blocks.get(Family::Curve, off + k).and_then(|id| cov.offset(id)).map(|x| x.0)).collect();
            let covariance = (cov.matrix.nrows() > 0).then(|| {
                DMatrix::from_fn(n, n, |a, b| match (at[a], at[b]) {
                    (Some(i), Some(k)) => cov.matrix[(i, k)],
                    _ => 0.0,
                })
            });
            FittedCurve { curve: curve.clone(), coefficients, covariance }
        })
        .collect();
    let covariance = curve_covariance(r);
    FittedCurves { tables, choice, covariance }
}

/// The curve coordinates' correlation with every coordinate of the
/// covariance (those before the tables, as the result's identifiability
/// lists them, then the tables'), and their 1σ; None without a covariance.
fn curve_covariance(r: &Refined) -> Option<super::curve::CurveCovariance> {
    let c = &r.covariance.matrix;
    let m = c.nrows().min(r.coordinates.len());
    if m == 0 {
        return None;
    }
    // (the same split as the identifiability: the tables come last)
    let leading = r.coordinates[..m].iter().take_while(|x| !x.family().own_table()).count();
    let at: Vec<usize> = (leading..m).filter(|&i| r.coordinates[i].family() == Family::Curve).collect();
    let cols: Vec<usize> = (0..leading).chain(at.iter().copied()).collect();
    let sd = |i: usize| c[(i, i)].max(0.0).sqrt();
    let correlation = at
        .iter()
        .map(|&i| {
            cols.iter()
                .map(|&k| {
                    let d = sd(i) * sd(k);
                    if i == k {
                        1.0
                    } else if d > 0.0 {
                        (c[(i, k)] / d).clamp(-1.0, 1.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    Some(super::curve::CurveCovariance {
        names: at.iter().map(|&i| r.coordinates[i].clone()).collect(),
        std: at.iter().map(|&i| sd(i)).collect(),
        leading,
        correlation,
    })
}

/// Resolves `spec` (GCV where asked) and returns `seed` with the chosen curves.
pub fn seed_curves(
    robot: &Robot,
    ds: &Dataset,
    seed: &Estimate,
    spec: &CurveSpec,
    set: Option<&TermSet>,
    ropts: &RefineOptions,
) -> Result<(Estimate, Vec<GcvRow>)> {
    let (resolved, rows) = choose(robot, ds, seed, spec, set, ropts)?;
    let cs = curves(robot, ds, &resolved, set)?;
    Ok((with_curves(ds, seed, cs), rows))
}
