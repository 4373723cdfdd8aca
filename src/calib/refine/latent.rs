//! The latent joint angles' blocks and prior rows in the chain fit
//! ([`crate::calib::latent`]): one eliminated block of offsets δ per pose,
//! and per pose a reading row block `δ_k / σ_q,k` and (with commands) a
//! command row block `(δ_k − (c − q)_k) / σ_c,k`.

use super::outliers::all_norms;
use super::{build_with, read_back, Built, Estimate, Gauge, Priors, RefineOptions, Scope, Weights};
use crate::calib::latent::{JointSigma, LatentComponents, LatentFit, LATENT_BOUNDARY};
use crate::calib::params::Context;
use crate::calib::variance::{
    self, Component, ComponentEstimate, VarianceComponents, VcSpec, VC_MAX_CORRELATION, VC_MAX_ITERATIONS, VC_MIN_FACTOR,
};
use crate::error::Result;
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::nlls::{self, GroupRows, GroupStats, Loss, Manifold, ParamId, Prior, Problem, Summary, Whitening};
use nalgebra::DMatrix;

/// The rounds stop when every σ² factor is within this of 1: σ moves by
/// under 5e-5 of itself, far below its own uncertainty (≥ 1 % with
/// thousands of rows); Fisher scoring takes 4-10 rounds to it.
pub const LATENT_FACTOR_TOL: f64 = 1e-4;
/// ... or within this fraction of the factor's own 1σ (√(N⁻¹)_kk): a step
/// of a hundredth of what the data can tell moves no estimate, weight or
/// prediction by anything a user could see (with thousands of poses the
/// 1e-4 alone took 30 refits of the whole problem).
pub const LATENT_STEP_OF_STD: f64 = 1e-2;
/// ... but never more than this (a σ² factor's step of 1 %, σ's of 0.5 %):
/// a poorly determined σ's own 1σ can be 50, which would pass a 45 % step
/// as settled (review of fad511a).
pub const LATENT_STEP_MAX: f64 = 1e-2;
/// A σ² falling while its own 1σ (√(N⁻¹)_kk in factor units) exceeds this
/// many times itself is not told from zero by the data (zero within 1σ):
/// at its boundary (Fisher scoring would creep toward zero for dozens of
/// rounds). fad511a set it to 0.5 (zero within 2σ) to stop a zero command
/// σ's creep 2-4 rounds sooner; review: that also holds a real σ about 2σ
/// from zero at 1e-3 of its start, so verify would carry almost none of its
/// noise (a small σ on a wrong value). Back at 1, the value session 10's
/// Monte Carlo was run with.
pub const LATENT_ZERO_SIGMAS: f64 = 1.0;

/// Pose `pi`'s offsets' block (eliminated) at the estimate's values.
pub(super) fn add_block(problem: &mut Problem, est: &Estimate, pi: usize) -> ParamId {
    let l = est.latent.as_ref().expect("a latent model");
    let v = &est.latent_values[pi];
    let id = problem.add_parameter_block(v, Manifold::Euclidean(l.joints.len()));
    problem.set_eliminated(id, true);
    id
}

/// The prior rows of every pose's block `ids` (pose, block): per pose the
/// reading rows, then the command rows (residual blocks in this order).
pub(super) fn add_priors(problem: &mut Problem, l: &LatentFit, ids: &[(usize, ParamId)]) {
    let n = l.joints.len();
    for &(pi, id) in ids {
        let reading = Prior::new(n, l.reading_rows()).expect("positive finite reading σs");
        problem.add_residual_block(Box::new(reading), &[id], Loss::Trivial, Whitening::None);
        if let Some(rows) = l.command_rows(pi) {
            let command = Prior::new(n, rows).expect("positive finite command σs and gaps");
            problem.add_residual_block(Box::new(command), &[id], Loss::Trivial, Whitening::None);
        }
    }
}

/// What the latent rounds leave: the last problem (solved at the final
/// σs, for the covariance), the points' weights, the measurement
/// components (as `--variance-components` reports them), the joints' σs,
/// the solves.
pub(super) struct Estimated {
    pub built: Built,
    pub weights: Weights,
    pub measurement: Option<VarianceComponents>,
    pub joints: LatentComponents,
    pub summaries: Vec<Summary>,
    /// The point residual blocks (the first ones of `built`; [`measurement_sigma`]).
    pub points: usize,
}

/// One σ of the rounds: a measurement component or a joint's reading or command σ.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Sigma {
    Measurement(Component),
    Reading(usize),
    Command(usize),
}

/// The latent joints' σs by LS-VCE beside the measurement's (module doc of
/// [`crate::calib::latent`]): re-weight, refit, step, until every factor
/// is within [`VC_FACTOR_TOL`] of 1. A σ whose factor takes it below
/// [`LATENT_BOUNDARY`] of its start is at the boundary (the data say it is
/// zero: the angle follows that source): held there, named in a warning.
/// When the remaining ones cannot be told apart (the information singular
/// or correlated beyond [`VC_MAX_CORRELATION`]), they stay at their last
/// values, without a σ of their own, named.
pub(super) fn estimate(
    cx: &Context,
    est: &mut Estimate,
    outliers: &[(usize, usize)],
    gauge: &Gauge,
    pr: &mut Priors,
    spec: Option<&VcSpec>,
    opts: &RefineOptions,
) -> Result<Estimated> {
    let (ds, robot) = (cx.ds, cx.robot);
    let l0 = est.latent.clone().expect("a latent model");
    let nl = l0.joints.len();
    let commands = l0.sigma_c.is_some();
    // the measurement components: as asked, else the tracker's range and angle, else isotropic where a point has no row σ
    let meas: Vec<Component> = match spec {
        Some(s) => s.components.clone(),
        None if robot.tracker.is_some() => vec![Component::Range, Component::Angle],
        None if ds.poses.iter().flat_map(|p| p.points.iter().flatten()).any(|p| p.sigma.is_none()) => vec![Component::Isotropic],
        None => vec![],
    };
    let (norms, _) = all_norms(cx, &Weights::new(ds, robot, Scope::Chain), est);
    let kept: Vec<f64> = norms.iter().filter(|n| outliers.binary_search(&(n.0, n.1)).is_err()).map(|n| n.3).collect();
    let rms = (kept.iter().map(|e| e * e).sum::<f64>() / (3 * kept.len().max(1)) as f64).sqrt().max(crate::limits::MIN_SIGMA_MM);
    let mut names: Vec<Sigma> = meas.iter().map(|c| Sigma::Measurement(*c)).collect();
    names.extend((0..nl).map(Sigma::Reading));
    if commands {
        names.extend((0..nl).map(Sigma::Command));
    }
    let start: Vec<f64> = names
        .iter()
        .map(|c| match c {
            Sigma::Measurement(Component::Range) => robot.tracker.map_or(rms, |t| t.sigma_range),
            Sigma::Measurement(Component::Angle) => robot.tracker.map_or(1e-6, |t| t.sigma_angle),
            Sigma::Measurement(_) => rms,
            Sigma::Reading(k) => l0.sigma_q[*k],
            Sigma::Command(k) => l0.sigma_c.as_ref().expect("commands")[*k],
        })
        .collect();
    let mut sigma = start.clone();
    let mut active: Vec<bool> = vec![true; names.len()];
    // residual blocks in build order: the points, then per pose with a point its reading (and command) rows
    let weighed = meas.iter().any(|c| matches!(c, Component::Range | Component::Isotropic));
    let mut points: Vec<Option<Vec3>> = Vec::new();
    let mut poses = 0;
    for &pi in cx.poses() {
        let mut any = false;
        for (t, pt) in ds.poses[pi].points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            if outliers.binary_search(&(pi, t)).is_err() {
                points.push((weighed && pt.sigma.is_none()).then_some(pt.pos));
                any = true;
            }
        }
        poses += usize::from(any);
    }
    let per_pose = if commands { 2 } else { 1 };
    let tracker = robot.tracker.map_or(Vec3::zeros(), |t| t.position);
    let find = |s: Sigma| names.iter().position(|x| *x == s);
    let (range, angle, iso) = (
        find(Sigma::Measurement(Component::Range)),
        find(Sigma::Measurement(Component::Angle)),
        find(Sigma::Measurement(Component::Isotropic)),
    );
    let mut summaries = Vec::new();
    let mut warnings = Vec::new();
    let mut iteration = 0;
    pr.scale = 1.0;
    loop {
        iteration += 1;
        let ra = range.zip(angle).map(|(r, a)| (sigma[r], sigma[a]));
        let wt = Weights::with_model(ds, robot, Scope::Chain, ra, iso.map(|k| sigma[k]));
        let mut l = (*l0).clone();
        for (i, n) in names.iter().enumerate() {
            match n {
                Sigma::Reading(k) => l.sigma_q[*k] = sigma[i],
                Sigma::Command(k) => l.sigma_c.as_mut().expect("commands")[*k] = sigma[i],
                Sigma::Measurement(_) => {}
            }
        }
        est.latent = Some(std::sync::Arc::new(l));
        let mut b = build_with(cx, &wt, est, outliers, Loss::Trivial, gauge, pr);
        summaries.push(b.solve(&nlls::Options { linearise_at_solution: true, ..opts.solver.clone() })?);
        read_back(&b, cx, est);
        // the active σs' groups, in their order
        let idx: Vec<Option<usize>> = {
            let mut k = 0;
            active
                .iter()
                .map(|&a| {
                    k += usize::from(a);
                    a.then(|| k - 1)
                })
                .collect()
        };
        let count = idx.iter().flatten().count();
        if count == 0 {
            warnings.push("--joint-angles latent: every σ is at its boundary (the data are fitted exactly): none is estimated".into());
            return Ok(finish(b, wt, &names, &sigma, &active, None, iteration, false, warnings, summaries, &l0, points.len()));
        }
        let groups = |i: usize, m: usize, out: &mut Vec<GroupRows>| {
            if i < points.len() {
                let Some(p) = points[i] else { return };
                if let (Some(r), Some(a)) = (range.and_then(|r| idx[r]), angle.and_then(|a| idx[a])) {
                    let d = p - tracker;
                    let e = if d.norm() > 0.0 { d / d.norm() } else { Vec3::x() };
                    let radial: Vec<f64> = (0..9).map(|k| e[k / 3] * e[k % 3]).collect();
                    out.push((r, radial.clone()));
                    out.push((a, (0..9).map(|k| f64::from(u8::from(k / 3 == k % 3)) - radial[k]).collect()));
                } else if let Some(s) = iso.and_then(|s| idx[s]) {
                    out.push((s, (0..m * m).map(|k| f64::from(u8::from(k / m == k % m))).collect()));
                }
            } else if i < points.len() + per_pose * poses {
                let command = (i - points.len()) % per_pose == 1;
                for k in 0..m {
                    let who = if command { Sigma::Command(k) } else { Sigma::Reading(k) };
                    if let Some(g) = find(who).and_then(|g| idx[g]) {
                        let mut d = vec![0.0; m * m];
                        d[k * m + k] = 1.0;
                        out.push((g, d));
                    }
                }
            }
        };
        let stats = nlls::group_stats(&b.problem, b.solved.as_ref(), count, groups)?;
        let f = variance::step(&stats)?;
        // (the factors' covariance N⁻¹: a σ² whose own 1σ is LATENT_ZERO_SIGMAS times it or more cannot be told from zero)
        let inv = stats.fisher.clone().cholesky().map(|c| c.inverse());
        let settled = |k: usize, f: f64| {
            let own = inv.as_ref().map_or(0.0, |v| v[(k, k)].max(0.0).sqrt());
            (f - 1.0).abs() < LATENT_FACTOR_TOL.max((LATENT_STEP_OF_STD * own).min(LATENT_STEP_MAX))
        };
        let converged = f.iter().enumerate().all(|(k, f)| settled(k, *f));
        let mut moved = false;
        for (i, n) in names.iter().enumerate() {
            let Some(k) = idx[i] else { continue };
            let next = sigma[i] * f[k].max(VC_MIN_FACTOR).sqrt();
            let unresolved = f[k] < 1.0 && inv.as_ref().is_some_and(|v| v[(k, k)].max(0.0).sqrt() > LATENT_ZERO_SIGMAS);
            if next < start[i] * LATENT_BOUNDARY || unresolved {
                sigma[i] = start[i] * LATENT_BOUNDARY;
                active[i] = false;
                moved = true;
                let what = match n {
                    Sigma::Reading(k) => format!("reading's σ of joint {} (the angle follows the reading)", l0.joints[*k] + 1),
                    Sigma::Command(k) => format!("command's σ of joint {} (the angle follows the command)", l0.joints[*k] + 1),
                    Sigma::Measurement(c) => format!("measurement's {} σ (the points are fitted exactly)", c.name()),
                };
                // the held value in the unit a user reads (internal rad as arcsec, internal lengths in mm)
                let held = match n {
                    Sigma::Reading(k) | Sigma::Command(k) if robot.joints[l0.joints[*k]] == JointKind::Revolute => {
                        format!("{:.3e}″", sigma[i].to_degrees() * 3600.0)
                    }
                    Sigma::Measurement(Component::Angle) => format!("{:.3e} rad", sigma[i]),
                    _ => format!("{:.3e} mm", sigma[i]),
                };
                warnings.push(format!(
                    "--joint-angles latent: the {what} is at its boundary: the data cannot tell it from zero (its variance's 1σ exceeds itself); held at {held} ({} of its start), not estimated",
                    crate::limits::show(LATENT_BOUNDARY)
                ));
            }
        }
        if (converged && !moved) || iteration >= VC_MAX_ITERATIONS {
            let cov = factor_covariance(&stats);
            if cov.is_none() {
                warnings.push("--joint-angles latent: these data cannot tell the σs apart (their information is singular or two are correlated beyond 0.999): they are kept at the last round's values, without an uncertainty".into());
            }
            if !converged {
                warnings
                    .push(format!("--joint-angles latent: the σs did not settle in {VC_MAX_ITERATIONS} rounds; the last round's are used"));
            }
            let cov = cov.map(|c| (c, idx, stats));
            return Ok(finish(b, wt, &names, &sigma, &active, cov, iteration, converged, warnings, summaries, &l0, points.len()));
        }
        for (i, _) in names.iter().enumerate() {
            if let Some(k) = idx[i] {
                if active[i] {
                    sigma[i] = (sigma[i] * f[k].max(VC_MIN_FACTOR).sqrt()).max(start[i] * VC_MIN_FACTOR);
                }
            }
        }
    }
}

/// σ̂ of the measurement rows (the first `points` residual blocks of `b`,
/// solved) with latent angles: `√(Σ q / Σ r)`, the rows' whitened squares
/// over their redundancy `tr(I − H)` (nlls::group_stats), which leaves out
/// the degrees of freedom the per-pose offsets absorb as well as the global
/// coordinates' (`3N − p` would not: biased low). 1 when no row is redundant.
pub(super) fn measurement_sigma(b: &Built, points: usize) -> Result<f64> {
    let stats = nlls::group_stats(&b.problem, b.solved.as_ref(), 1, |i, m, out| {
        if i < points {
            out.push((0, (0..m * m).map(|k| f64::from(u8::from(k / m == k % m))).collect()));
        }
    })?;
    let (q, r) = (stats.quadratic[0], stats.redundancy[0]);
    Ok(if r > crate::tol::TINY { (q / r).sqrt().max(crate::tol::TINY) } else { 1.0 })
}

/// `N⁻¹` of the factors, None when `N` is singular or two estimates are
/// correlated beyond [`VC_MAX_CORRELATION`].
fn factor_covariance(stats: &GroupStats) -> Option<DMatrix<f64>> {
    let inv = stats.fisher.clone().cholesky()?.inverse();
    let k = inv.nrows();
    for a in 0..k {
        for b in a + 1..k {
            let r = inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt();
            if r.is_nan() || r.abs() > VC_MAX_CORRELATION {
                return None;
            }
        }
    }
    Some(inv)
}

#[allow(clippy::too_many_arguments)]
fn finish(
    built: Built,
    weights: Weights,
    names: &[Sigma],
    sigma: &[f64],
    active: &[bool],
    cov: Option<(DMatrix<f64>, Vec<Option<usize>>, GroupStats)>,
    iterations: usize,
    converged: bool,
    warnings: Vec<String>,
    summaries: Vec<Summary>,
    l0: &LatentFit,
    points: usize,
) -> Estimated {
    let std = |i: usize| -> Option<f64> {
        let (c, idx, _) = cov.as_ref()?;
        let k = idx[i]?;
        Some(sigma[i] * c[(k, k)].max(0.0).sqrt() / 2.0)
    };
    // the measurement components as `--variance-components` reports them, where each has its own σ
    let meas: Vec<usize> = (0..names.len()).filter(|&i| matches!(names[i], Sigma::Measurement(_))).collect();
    let measurement = match &cov {
        Some((c, idx, st)) if !meas.is_empty() && meas.iter().all(|&i| idx[i].is_some()) => {
            let at: Vec<usize> = meas.iter().map(|&i| idx[i].expect("active")).collect();
            let components = meas
                .iter()
                .zip(&at)
                .map(|(&i, &k)| {
                    let Sigma::Measurement(component) = names[i] else { unreachable!("a measurement component") };
                    ComponentEstimate {
                        component,
                        sigma: sigma[i],
                        std: sigma[i] * c[(k, k)].max(0.0).sqrt() / 2.0,
                        redundancy: st.redundancy[k],
                        rows: st.rows[k],
                    }
                })
                .collect();
            let correlation = at.iter().map(|&a| at.iter().map(|&b| c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt()).collect()).collect();
            Some(VarianceComponents { components, correlation, iterations, converged })
        }
        _ => None,
    };
    let joint = |s: Sigma| -> Option<(f64, Option<f64>, bool)> {
        let i = names.iter().position(|x| *x == s)?;
        Some((sigma[i], std(i), !active[i]))
    };
    let joints = (0..l0.joints.len())
        .map(|k| {
            let (sq, sq_std, sq_b) = joint(Sigma::Reading(k)).expect("a reading σ per joint");
            let c = joint(Sigma::Command(k));
            JointSigma {
                joint: l0.joints[k],
                sigma_q: sq,
                sigma_q_std: sq_std,
                q_boundary: sq_b,
                sigma_c: c.map(|c| c.0),
                sigma_c_std: c.and_then(|c| c.1),
                c_boundary: c.is_some_and(|c| c.2),
            }
        })
        .collect();
    Estimated { built, weights, measurement, joints: LatentComponents { joints, iterations, converged, warnings }, summaries, points }
}
