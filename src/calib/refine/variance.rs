//! The variance components' rounds of the chain fit, the one LS-VCE
//! implementation ([`crate::calib::variance`]): the measurement components
//! (`--variance-components`) and, with latent joint angles
//! ([`crate::calib::latent`]), each latent joint's reading and command σ
//! beside them. Re-weight, refit with the one nlls engine, take an LS-VCE
//! step ([`variance::step`]) from the groups' statistics
//! ([`nlls::group_stats`]), until the factors settle ([`Rule`]); the
//! components' covariance is [`variance::factor_inverse`]'s `N⁻¹`. The
//! outlier set is the robust rounds'.

use super::outliers::all_norms;
use super::{build_with, read_back, Built, Estimate, Gauge, Priors, RefineOptions, Scope, Weights};
use crate::calib::latent::{JointSigma, LatentComponents};
use crate::calib::params::Context;
use crate::calib::variance::{
    self, Component, ComponentEstimate, VarianceComponents, VcSpec, VC_BOUNDARY, VC_FACTOR_TOL, VC_MAX_ITERATIONS, VC_MIN_FACTOR,
};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::nlls::{self, GroupRows, GroupStats, Loss, Summary};
use nalgebra::DMatrix;

/// The latent rounds stop when every σ² factor is within this of 1: σ
/// moves by under 5e-5 of itself, far below its own uncertainty (≥ 1 % with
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

/// What the rounds leave: the last problem (solved at the final σs, for
/// the covariance), the points' weights, the measurement components (as
/// `--variance-components` reports them), with latent angles the joints'
/// σs, the solves.
pub(super) struct Estimated {
    pub built: Built,
    pub weights: Weights,
    pub measurement: Option<VarianceComponents>,
    pub joints: Option<LatentComponents>,
    pub summaries: Vec<Summary>,
    /// Without latent angles, what the rounds could not estimate (with
    /// them: in `joints`).
    pub warnings: Vec<String>,
    /// The point residual blocks (the first ones of `built`; [`super::latent::measurement_sigma`]).
    pub points: usize,
}

/// One σ of the rounds: a measurement component or a latent joint's reading or command σ.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Sigma {
    Measurement(Component),
    Reading(usize),
    Command(usize),
}

/// When the rounds stop and what becomes of σs the data cannot tell
/// apart. The measurement components alone (`--variance-components`):
/// every factor within [`VC_FACTOR_TOL`] of 1, components not told apart
/// refused. With latent angles: within [`LATENT_FACTOR_TOL`] or a
/// hundredth of the factor's own 1σ ([`LATENT_STEP_OF_STD`], at most
/// [`LATENT_STEP_MAX`]); σs not told apart kept without a 1σ, warned.
/// The boundary is one rule for every σ, measurement or joint: a σ whose
/// step takes it below [`VC_BOUNDARY`] of its start, or falling while
/// zero is within [`LATENT_ZERO_SIGMAS`] of its own 1σ, is held at
/// [`VC_BOUNDARY`] of its start, not estimated, named.
#[derive(Clone, Copy, Debug)]
struct Rule {
    tol: f64,
    of_std: f64,
    refuse_inseparable: bool,
    /// The warnings' prefix (the option that asked).
    what: &'static str,
}

impl Rule {
    fn of(latent: bool) -> Rule {
        if latent {
            Rule { tol: LATENT_FACTOR_TOL, of_std: LATENT_STEP_OF_STD, refuse_inseparable: false, what: "--joint-angles latent" }
        } else {
            Rule { tol: VC_FACTOR_TOL, of_std: 0.0, refuse_inseparable: true, what: "--variance-components" }
        }
    }
}

/// The variance components of the chain fit at `est` (refitted in place):
/// the measurement components of `spec` (with latent angles and no `spec`:
/// the tracker's range and angle, else isotropic where a point has no row
/// σ, else none) and, where `est` has a latent model, its joints' σs.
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
    let l0 = est.latent.clone();
    let nl = l0.as_ref().map_or(0, |l| l.joints.len());
    let commands = l0.as_ref().is_some_and(|l| l.sigma_c.is_some());
    let rule = Rule::of(l0.is_some());
    let meas: Vec<Component> = match spec {
        Some(s) => s.components.clone(),
        None if robot.tracker.is_some() => vec![Component::Range, Component::Angle],
        None if ds.poses.iter().flat_map(|p| p.points.iter().flatten()).any(|p| p.sigma.is_none()) => vec![Component::Isotropic],
        None => vec![],
    };
    // starts: the robot file's tracker σs; the residuals' RMS per coordinate (isotropic, half of it for the
    // repeatability); the latent model's σs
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
            Sigma::Measurement(Component::Isotropic) => rms,
            Sigma::Measurement(Component::Repeatability) => 0.5 * rms,
            Sigma::Reading(k) => l0.as_ref().expect("latent").sigma_q[*k],
            Sigma::Command(k) => l0.as_ref().expect("latent").sigma_c.as_ref().expect("commands")[*k],
        })
        .collect();
    let mut sigma = start.clone();
    // a σ started where an earlier fit's rounds held it (LatentFit::held_q/held_c, a warm start): its
    // boundary is that fit's (the held value), and its first round holds it again when its data cannot tell
    // it from zero, whichever way its step points (from the held value Fisher scoring's first step is
    // ×940-2,100 on σ², own 1σ in the thousands, and falls back over 4-5 rounds: docs/benchmarks.md, session 15)
    let from_boundary: Vec<bool> = names
        .iter()
        .map(|n| {
            let l = l0.as_deref();
            match n {
                Sigma::Reading(k) => l.is_some_and(|l| l.held_q.get(*k) == Some(&true)),
                Sigma::Command(k) => l.is_some_and(|l| l.held_c.get(*k) == Some(&true)),
                Sigma::Measurement(_) => false,
            }
        })
        .collect();
    let start: Vec<f64> = start.iter().zip(&from_boundary).map(|(&s, &b)| if b { s / VC_BOUNDARY } else { s }).collect();
    let mut active: Vec<bool> = vec![true; names.len()];
    // each σ's last plain round (log σ², log factor, log own 1σ): the Aitken step's history
    let mut creep: Vec<Option<(f64, f64, f64)>> = vec![None; names.len()];
    // each σ's group's (redundancy, rows) at the last round it was estimated in
    let mut last_stats: Vec<(f64, f64)> = vec![(0.0, 0.0); names.len()];
    // each σ held at its boundary: its one-sided upper bound (variance::boundary_upper)
    let mut upper: Vec<Option<f64>> = vec![None; names.len()];
    // residual blocks in build order: the points (their position where a component weighs them), then per
    // pose with a point its repeatability offset's prior rows, or its latent reading (and command) rows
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
    let (range, angle, iso, rep) = (
        find(Sigma::Measurement(Component::Range)),
        find(Sigma::Measurement(Component::Angle)),
        find(Sigma::Measurement(Component::Isotropic)),
        find(Sigma::Measurement(Component::Repeatability)),
    );
    let mut summaries = Vec::new();
    let mut warnings = Vec::new();
    let mut iteration = 0;
    pr.scale = 1.0;
    loop {
        iteration += 1;
        let ra = range.zip(angle).map(|(r, a)| (sigma[r], sigma[a]));
        pr.repeat = rep.map(|k| sigma[k]);
        let wt = Weights::with_model(ds, robot, Scope::Chain, ra, iso.map(|k| sigma[k]));
        if let Some(l0) = &l0 {
            let mut l = (**l0).clone();
            l.held_q = vec![false; nl];
            l.held_c = if commands { vec![false; nl] } else { Vec::new() };
            for (i, n) in names.iter().enumerate() {
                match n {
                    Sigma::Reading(k) => (l.sigma_q[*k], l.held_q[*k]) = (sigma[i], !active[i]),
                    Sigma::Command(k) => (l.sigma_c.as_mut().expect("commands")[*k], l.held_c[*k]) = (sigma[i], !active[i]),
                    Sigma::Measurement(_) => {}
                }
            }
            est.latent = Some(std::sync::Arc::new(l));
        }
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
        #[allow(clippy::too_many_arguments)]
        let done = |b: Built,
                    wt: Weights,
                    cov: Option<&Cov>,
                    sigma: &[f64],
                    active: &[bool],
                    last: &[(f64, f64)],
                    upper: &[Option<f64>],
                    converged: bool,
                    warnings: Vec<String>,
                    summaries: Vec<Summary>| {
            let latent = l0.is_some();
            Estimated {
                built: b,
                weights: wt,
                measurement: measurement_of(&names, sigma, active, last, upper, cov, iteration, converged),
                joints: l0.as_ref().map(|l| LatentComponents {
                    joints: joints_of(&names, sigma, active, upper, cov, &l.joints),
                    iterations: iteration,
                    converged,
                    warnings: if latent { warnings.clone() } else { Vec::new() },
                }),
                summaries,
                warnings: if latent { Vec::new() } else { warnings },
                points: points.len(),
            }
        };
        if count == 0 {
            // every σ asked held: the rounds are over (settled), not failed (review of 7fceebc)
            warnings.push(format!(
                "{}: every σ it estimates is at its boundary (the data cannot tell them from zero): none is estimated",
                rule.what
            ));
            return Ok(done(b, wt, None, &sigma, &active, &last_stats, &upper, true, warnings, summaries));
        }
        let groups = |i: usize, m: usize, out: &mut Vec<GroupRows>| {
            if i < points.len() {
                let Some(p) = points[i] else { return };
                // range and angle each while active: one held at its boundary leaves the other its rows (review of 7fceebc)
                let (r, a) = (range.and_then(|r| idx[r]), angle.and_then(|a| idx[a]));
                if r.is_some() || a.is_some() {
                    let d = p - tracker;
                    let e = if d.norm() > 0.0 { d / d.norm() } else { Vec3::x() };
                    let radial: Vec<f64> = (0..9).map(|k| e[k / 3] * e[k % 3]).collect();
                    if let Some(a) = a {
                        out.push((a, (0..9).map(|k| f64::from(u8::from(k / 3 == k % 3)) - radial[k]).collect()));
                    }
                    if let Some(r) = r {
                        out.push((r, radial));
                    }
                } else if let Some(s) = iso.and_then(|s| idx[s]) {
                    out.push((s, identity(m)));
                }
            } else if i < points.len() + per_pose * poses {
                if let Some(g) = rep.and_then(|r| idx[r]) {
                    out.push((g, identity(m)));
                    return;
                }
                let command = (i - points.len()) % per_pose == 1;
                for k in 0..m.min(nl) {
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
        for (i, k) in idx.iter().enumerate() {
            if let Some(k) = k {
                last_stats[i] = (stats.redundancy[*k], stats.rows[*k]);
            }
        }
        let f = variance::step(&stats)?;
        // (the factors' covariance N⁻¹: a σ² whose own 1σ is LATENT_ZERO_SIGMAS times it or more cannot be told from zero)
        let inv = stats.fisher.clone().cholesky().map(|c| c.inverse());
        let own = |k: usize| inv.as_ref().map_or(0.0, |v| v[(k, k)].max(0.0).sqrt());
        let settled = |k: usize, f: f64| (f - 1.0).abs() < rule.tol.max((rule.of_std * own(k)).min(LATENT_STEP_MAX));
        let converged = f.iter().enumerate().all(|(k, f)| settled(k, *f));
        let mut moved = false;
        for (i, n) in names.iter().enumerate() {
            let Some(k) = idx[i] else { continue };
            let next = sigma[i] * f[k].max(VC_MIN_FACTOR).sqrt();
            let unresolved = (f[k] < 1.0 || (from_boundary[i] && iteration == 1)) && inv.is_some() && own(k) > LATENT_ZERO_SIGMAS;
            let below = next < start[i] * VC_BOUNDARY;
            if below || unresolved {
                let held = start[i] * VC_BOUNDARY;
                // the bound at the rule's threshold (see boundary_upper): any f < 1 holds an unresolved σ
                let f_hold = if unresolved { 1.0 } else { (held / sigma[i]).powi(2) };
                upper[i] = variance::boundary_upper(sigma[i], k, &stats, f_hold).map(|u| u.max(held));
                sigma[i] = held;
                active[i] = false;
                moved = true;
                let why = if below { Held::Below } else { Held::WithinOneSigma };
                warnings.push(boundary_warning(robot, rule.what, l0.as_deref().map_or(&[][..], |l| &l.joints), *n, held, why, upper[i]));
            }
        }
        if (converged && !moved) || iteration >= VC_MAX_ITERATIONS {
            let cov = match variance::factor_inverse(&stats) {
                Ok(c) => Some(c),
                Err((a, c)) if rule.refuse_inseparable => {
                    let of = |k: usize| names[idx.iter().position(|x| *x == Some(k)).expect("an active σ")];
                    return Err(inseparable(of(a), of(c)));
                }
                Err(_) => {
                    warnings.push("--joint-angles latent: these data cannot tell the σs apart (their information is singular or two are correlated beyond 0.999): they are kept at the last round's values, without an uncertainty".into());
                    None
                }
            };
            if !converged && l0.is_some() {
                warnings
                    .push(format!("--joint-angles latent: the σs did not settle in {VC_MAX_ITERATIONS} rounds; the last round's are used"));
            }
            let cov = cov.map(|c| (c, idx, stats));
            return Ok(done(b, wt, cov.as_ref(), &sigma, &active, &last_stats, &upper, converged, warnings, summaries));
        }
        for (i, k) in idx.iter().enumerate() {
            if let (Some(k), true) = (k, active[i]) {
                let d = f[*k].max(VC_MIN_FACTOR).ln();
                let x = 2.0 * sigma[i].ln();
                // a latent joint's σ falling slowly: the Aitken step (capped), else Fisher scoring's own
                let jump = match (names[i], inv.is_some()) {
                    (Sigma::Reading(_) | Sigma::Command(_), true) => creep[i].and_then(|c| aitken(c, (x, d, own(*k).ln()))),
                    _ => None,
                };
                creep[i] = if jump.is_some() || inv.is_none() { None } else { Some((x, d, own(*k).ln())) };
                let plain = sigma[i] * f[*k].max(VC_MIN_FACTOR).sqrt();
                let next = match jump {
                    // never past the boundary (the hold rule, not the step, puts a σ there)
                    Some(t) => (sigma[i] * (0.5 * t).exp()).max(start[i] * VC_BOUNDARY).min(plain),
                    None => plain,
                };
                sigma[i] = next.max(start[i] * VC_MIN_FACTOR);
            }
        }
    }
}

/// A latent σ's step is accelerated when its σ² falls slowly (Fisher
/// scoring's creep toward a boundary: factors 0.78 → 0.965 a round for
/// 20-28 rounds on exact commands, docs/benchmarks.md session 14) once its
/// successive log-factors shrink by less than this ratio a round (a linear
/// rate slower than ½).
pub const LATENT_AITKEN_RATIO: f64 = 0.5;
/// The accelerated step stops where its own 1σ is predicted to reach
/// this many times [`LATENT_ZERO_SIGMAS`] (a secant of log own 1σ against
/// log σ² over the last round), just past the hold rule's threshold, so
/// the next round holds it as the creep would have a round after crossing
/// it (the creep's last step crosses it by 0-7 %).
pub const LATENT_AITKEN_PAST: f64 = 1.02;

/// The Aitken step on `x = log σ²` from the round before (`prev`) and this
/// one (`now`), each `(x, d, o)`: `d` the log of Fisher scoring's factor,
/// `o` the log of the factor's own 1σ. Only a σ heading for the hold
/// threshold: both factors below 1, its own 1σ rising as σ² falls and not
/// yet at the threshold, and `r = d/d_prev` above [`LATENT_AITKEN_RATIO`].
/// Then the sequence's limit `d / (1 − r)` (−∞ from a ratio of 1 or more:
/// no limit above zero), capped where the own 1σ is predicted to reach the
/// threshold ([`LATENT_AITKEN_PAST`]); None: Fisher scoring's step `d`.
/// The rule that holds a σ and the value it holds at are untouched: the
/// step only skips the rounds of the creep.
fn aitken(prev: (f64, f64, f64), now: (f64, f64, f64)) -> Option<f64> {
    let ((x0, d0, o0), (x, d, o)) = (prev, now);
    if !(d < 0.0 && d0 < 0.0 && x < x0) {
        return None;
    }
    let r = d / d0;
    if r.is_nan() || r <= LATENT_AITKEN_RATIO {
        return None;
    }
    let b = (o - o0) / (x - x0);
    let threshold = (LATENT_AITKEN_PAST * LATENT_ZERO_SIGMAS).ln();
    if !(b < 0.0 && o < threshold) {
        return None;
    }
    let limit = if r < 1.0 { d / (1.0 - r) } else { f64::NEG_INFINITY };
    let total = limit.max((threshold - o) / b);
    (total.is_finite() && total < d).then_some(total)
}

/// The components' covariance at the last round: `N⁻¹`, each σ's group in
/// it (None: at its boundary), the groups' statistics.
type Cov = (DMatrix<f64>, Vec<Option<usize>>, GroupStats);

/// Why a σ was held at its boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Held {
    /// Its step would take it below [`VC_BOUNDARY`] of its start.
    Below,
    /// Falling while its σ²'s own 1σ exceeds [`LATENT_ZERO_SIGMAS`] times itself.
    WithinOneSigma,
}

/// The warning of a σ held at its boundary (why, and its upper bound), the
/// held value in the unit a user reads (internal rad as arcsec, internal
/// lengths in mm).
fn boundary_warning(
    robot: &crate::calib::Robot,
    option: &str,
    joints: &[usize],
    n: Sigma,
    held: f64,
    why: Held,
    upper: Option<f64>,
) -> String {
    let what = match n {
        Sigma::Reading(k) => format!("reading's σ of joint {} (the angle follows the reading)", joints[k] + 1),
        Sigma::Command(k) => format!("command's σ of joint {} (the angle follows the command)", joints[k] + 1),
        Sigma::Measurement(Component::Repeatability) => {
            "repeatability σ (the poses show no offset of their own beyond the points' noise)".to_string()
        }
        Sigma::Measurement(c) => format!("measurement's {} σ (the points are fitted within the other σs' noise)", c.name()),
    };
    let show = |v: f64| match n {
        Sigma::Reading(k) | Sigma::Command(k) if robot.joints[joints[k]] == JointKind::Revolute => {
            format!("{:.3e}″", v.to_degrees() * 3600.0)
        }
        Sigma::Measurement(Component::Angle) => format!("{v:.3e} rad"),
        _ => format!("{v:.3e} mm"),
    };
    let why = match why {
        Held::Below => format!("its estimate fell below {} of its start", crate::limits::show(VC_BOUNDARY)),
        Held::WithinOneSigma => "its variance, still falling, is within its own 1σ of zero".to_string(),
    };
    let bound = match upper {
        Some(u) => format!(
            "; its one-sided {} % upper bound {} is what a prediction's σ uses (it covers the true σ unless this hold was itself a rarer than {} % chance, in which case the true σ may exceed it)",
            crate::limits::show(100.0 * variance::VC_UPPER_CONFIDENCE),
            show(u),
            crate::limits::show(100.0 - 100.0 * variance::VC_UPPER_CONFIDENCE)
        ),
        None => "; no upper bound could be formed (a prediction's σ uses the held value: a lower bound)".to_string(),
    };
    format!(
        "{option}: the {what} is at its boundary: the data cannot tell it from zero ({why}); held at {} ({} of its start), not estimated{bound}",
        show(held),
        crate::limits::show(VC_BOUNDARY)
    )
}

/// The refusal of two components the data cannot tell apart.
fn inseparable(a: Sigma, b: Sigma) -> Error {
    let name = |s: Sigma| match s {
        Sigma::Measurement(c) => c.name().to_string(),
        Sigma::Reading(k) => format!("latent reading {}", k + 1),
        Sigma::Command(k) => format!("latent command {}", k + 1),
    };
    Error::Degenerate(format!(
        "variance components: these data cannot tell the {} component from the {} one (their estimates are correlated beyond {}): estimate fewer (--variance-components LIST)",
        name(a),
        name(b),
        crate::limits::show(variance::VC_MAX_CORRELATION)
    ))
}

/// The measurement components as `--variance-components` reports them
/// (None: none asked, or no covariance); one at its boundary with
/// `at_boundary`, std 0, the redundancy of its last estimated round, and
/// correlation 0 with the others.
#[allow(clippy::too_many_arguments)]
fn measurement_of(
    names: &[Sigma],
    sigma: &[f64],
    active: &[bool],
    last: &[(f64, f64)],
    upper: &[Option<f64>],
    cov: Option<&Cov>,
    iterations: usize,
    converged: bool,
) -> Option<VarianceComponents> {
    let meas: Vec<usize> = (0..names.len()).filter(|&i| matches!(names[i], Sigma::Measurement(_))).collect();
    if meas.is_empty() {
        return None;
    }
    let held = |i: usize| !active[i];
    let (c, idx) = match cov {
        Some((c, idx, _)) => (Some(c), idx.clone()),
        // every σ at its boundary: nothing estimated, nothing to correlate
        None if meas.iter().all(|&i| held(i)) => (None, vec![None; names.len()]),
        None => return None,
    };
    let components = meas
        .iter()
        .map(|&i| {
            let Sigma::Measurement(component) = names[i] else { unreachable!("a measurement component") };
            let std = match (c, idx[i]) {
                (Some(c), Some(k)) => sigma[i] * c[(k, k)].max(0.0).sqrt() / 2.0,
                _ => 0.0,
            };
            ComponentEstimate {
                component,
                sigma: sigma[i],
                std,
                redundancy: last[i].0,
                rows: last[i].1,
                at_boundary: held(i),
                upper: upper[i].filter(|_| held(i)),
            }
        })
        .collect();
    let correlation = meas
        .iter()
        .map(|&a| {
            meas.iter()
                .map(|&b| match (c, idx[a], idx[b]) {
                    (Some(c), Some(x), Some(y)) => c[(x, y)] / (c[(x, x)] * c[(y, y)]).sqrt(),
                    _ => f64::from(u8::from(a == b)),
                })
                .collect()
        })
        .collect();
    Some(VarianceComponents { components, correlation, iterations, converged })
}

/// The latent joints' σs, their 1σ and boundaries.
fn joints_of(
    names: &[Sigma],
    sigma: &[f64],
    active: &[bool],
    upper: &[Option<f64>],
    cov: Option<&Cov>,
    joints: &[usize],
) -> Vec<JointSigma> {
    let std = |i: usize| -> Option<f64> {
        let (c, idx, _) = cov?;
        let k = idx[i]?;
        Some(sigma[i] * c[(k, k)].max(0.0).sqrt() / 2.0)
    };
    let joint = |s: Sigma| -> Option<(f64, Option<f64>, bool, Option<f64>)> {
        let i = names.iter().position(|x| *x == s)?;
        Some((sigma[i], std(i), !active[i], upper[i].filter(|_| !active[i])))
    };
    // the correlation of a joint's two σ² estimates in N⁻¹ (both estimated): σ_q's and σ_c's to first order
    let correlation = |k: usize| -> Option<f64> {
        let (c, idx, _) = cov?;
        let at = |s: Sigma| names.iter().position(|x| *x == s).and_then(|i| idx[i]);
        let (a, b) = (at(Sigma::Reading(k))?, at(Sigma::Command(k))?);
        let r = c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt();
        r.is_finite().then(|| r.clamp(-1.0, 1.0))
    };
    (0..joints.len())
        .map(|k| {
            let (sq, sq_std, sq_b, sq_u) = joint(Sigma::Reading(k)).expect("a reading σ per joint");
            let c = joint(Sigma::Command(k));
            JointSigma {
                qc_correlation: correlation(k),
                joint: joints[k],
                sigma_q: sq,
                sigma_q_std: sq_std,
                q_boundary: sq_b,
                sigma_q_upper: sq_u,
                sigma_c: c.map(|c| c.0),
                sigma_c_std: c.and_then(|c| c.1),
                c_boundary: c.is_some_and(|c| c.2),
                sigma_c_upper: c.and_then(|c| c.3),
            }
        })
        .collect()
}

fn identity(m: usize) -> Vec<f64> {
    (0..m * m).map(|k| f64::from(u8::from(k / m == k % m))).collect()
}

#[cfg(test)]
mod aitken_tests {
    use super::{aitken, LATENT_AITKEN_PAST, LATENT_ZERO_SIGMAS};

    /// A σ² converging linearly to a positive fixed point x*: the log
    /// factors d_n = x_{n+1} − x_n = −c rⁿ, own 1σ still small. The step
    /// lands on x* (the closed form of the geometric series), to rounding.
    #[test]
    fn a_linear_sequence_lands_on_its_limit() {
        let (x_star, c, r): (f64, f64, f64) = (-3.0, 0.4, 0.8);
        let x = |n: i32| x_star + c * r.powi(n) / (1.0 - r);
        let d = |n: i32| x(n + 1) - x(n);
        // own 1σ rising slowly as σ² falls, far from the threshold
        let o = |n: i32| -2.0 - 0.5 * (x(n) - x(0));
        let total = aitken((x(3), d(3), o(3)), (x(4), d(4), o(4))).expect("a slow linear rate is accelerated");
        assert!((x(4) + total - x_star).abs() < 1e-12, "{} vs {x_star}", x(4) + total);
    }

    /// A σ² creeping to zero (factors → 1 from below too slowly to have a
    /// limit: ratio ≥ 1 here), own 1σ ∝ σ^-1.8: the step stops where own
    /// 1σ reaches LATENT_AITKEN_PAST × the hold threshold.
    #[test]
    fn a_creep_stops_just_past_the_hold_threshold() {
        let b = -0.9; // d log own / d log σ² (own ∝ σ^-1.8)
        let own = |x: f64| 0.14_f64.ln() + b * x;
        let (x0, x1) = (0.0, -0.05);
        let (d0, d1) = (-0.05, -0.05);
        let total = aitken((x0, d0, own(x0)), (x1, d1, own(x1))).expect("accelerated");
        let landed = own(x1 + total).exp();
        assert!((landed - LATENT_AITKEN_PAST * LATENT_ZERO_SIGMAS).abs() < 1e-12, "{landed}");
    }

    /// No acceleration: a fast rate (ratio ≤ ½), a rising σ², an own 1σ
    /// that does not rise as σ² falls, or one already past the threshold.
    #[test]
    fn no_step_outside_the_creep() {
        assert_eq!(aitken((0.0, -0.4, -2.0), (-0.4, -0.1, -1.8)), None);
        assert_eq!(aitken((0.0, 0.1, -2.0), (0.1, 0.09, -2.1)), None);
        assert_eq!(aitken((0.0, -0.1, -2.0), (-0.1, -0.09, -2.1)), None);
        assert_eq!(aitken((0.0, -0.1, 0.1), (-0.1, -0.09, 0.2)), None);
    }
}
