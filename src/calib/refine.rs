//! Robust refinement shared by the circle fit (one sweep, `Scope::Sweep`) and
//! the chain fit (`Scope::Chain`), docs/theory.md §3 and §5.
//!
//! 1. A robust solve (Cauchy, scale 3σ̂ with σ̂ from the seed's residuals).
//! 2. σ̂ re-estimated from all whitened residual norms, robustly:
//!    `σ̂ = median ‖r_w‖ / 1.5382` (the median of a χ₃ variable is 1.5382).
//! 3. Points beyond their cut are outliers (`outliers::Cut`: `reject_sigma ·
//!    σ̂`, or for a tracker-whitened point the quantile of its range and
//!    across-beam variances' `f_r χ²₁ + f_a χ²₂` at a χ₃ norm's tail beyond
//!    `reject_sigma`); the rest are fitted by plain least squares
//!    (efficient: it reaches the Cramér–Rao bound), and 2-3 repeat while
//!    the outlier set changes.
//! 4. The covariance of the final fit, scaled by the a-posteriori σ².
//!
//! This file owns the stages above ([`refine_owned`]), their options and
//! result, and the problem-at-a-point entry points ([`problem_at`],
//! [`cramer_rao`], [`data_rss`]). The rest: `build` (the least-squares
//! problem and the gauge), `weights` (each point's whitening), `outliers`
//! (σ̂ and the rejection tests), `variance` and `latent` (the re-weighted
//! refits), `held_pull` (the held-nominal warning).

use super::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::nlls::{self, Covariance, CovarianceOptions, Loss, Problem, Summary};

pub use super::params::Estimate;
use super::params::{Context, Coord, Family, Sigma, Table};

mod build;
mod held_pull;
mod latent;
mod outliers;
mod weights;
pub use build::Gauge;
use build::{build, build_with, gauge_of, place_at_data, read_back, Built, Priors};
pub use held_pull::{held_pulls, Pull};
pub use weights::whitening;
use weights::Weights;
mod variance;
use outliers::{all_norms, norms_along, refit_pose_values, robust_sigma, select_outliers, Cut};

/// Median of ‖r‖ for r ~ N(0, I₃): √(χ²₃ median) = √2.36597.
pub const CHI3_MEDIAN: f64 = 1.538_170;

/// What a refinement fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// One sweep alone: its axis, the targets at its first pose, its angles
    /// (readings unused). The circle fit.
    Sweep(usize),
    /// Every pose: all axes at the reference, targets at the reference, and
    /// per pose the swept joint's value (without readings).
    Chain,
}

/// Options of the robust refinement.
#[derive(Clone, Debug)]
pub struct RefineOptions {
    /// Robust loss of the first stage, scale in units of σ̂.
    pub robust_scale: f64,
    /// Whitened residual norm beyond which a point is an outlier, in σ̂.
    pub reject_sigma: f64,
    pub max_rounds: usize,
    pub solver: nlls::Options,
    /// Use the robust stage at all.
    pub robust: bool,
    /// Compute the covariance (off for a fit that only seeds another).
    pub covariance: bool,
    /// Run plain least squares from the seed before the robust stage (needed
    /// when the seed is far off; unneeded when it is itself a least-squares fit).
    pub seed_least_squares: bool,
    /// The chain fit holds the directions the data cannot determine at the
    /// seed (the gauge, found before the first solve: [`gauge`]); false:
    /// they float (`identify --free-unidentifiable`).
    pub gauge: bool,
    /// Estimate variance components (`calib::variance`) after the robust
    /// rounds and refit with them as weights (chain fits with readings).
    pub variance: Option<super::variance::VcSpec>,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            robust_scale: 3.0,
            reject_sigma: 5.0,
            max_rounds: 10,
            solver: nlls::Options::default(),
            robust: true,
            covariance: true,
            seed_least_squares: true,
            gauge: true,
            variance: None,
        }
    }
}

/// A refined fit.
pub struct Refined {
    pub estimate: Estimate,
    /// (pose, target) of rejected points.
    pub outliers: Vec<(usize, usize)>,
    pub covariance: Covariance,
    /// Every family instance's parameter block (`blocks.get(Family::Axis, j)`;
    /// None: not fitted), as in `covariance`.
    pub blocks: Table,
    /// σ̂ of a whitened residual (1 when the noise model is right).
    pub sigma_hat: f64,
    pub summaries: Vec<Summary>,
    /// What each tangent coordinate of `covariance.matrix` is (its name for reports: `to_string`).
    pub coordinates: Vec<Coord>,
    /// Per coordinate: the index in `robot.fix` of the fix holding it (None: fitted).
    pub held: Vec<Option<usize>>,
    /// The directions held by the gauge (those the data do not determine,
    /// not the normals the fit is held by: build::Gauge), over
    /// `coordinates` (unit vectors).
    pub gauge: Vec<nalgebra::DVector<f64>>,
    /// Every `[[prior]]`, prior against posterior (chain fits with a covariance).
    pub priors: Vec<super::PriorReport>,
    /// The variance components the weights came from (`RefineOptions::variance`).
    pub variance: Option<super::variance::VarianceComponents>,
    /// With latent joint angles: their σs, estimated (`calib::latent`).
    pub latent: Option<super::latent::LatentComponents>,
    /// What the variance components' rounds could not estimate (without
    /// latent angles; with them in `latent`).
    pub variance_warnings: Vec<String>,
}

/// σ̂ of the measurement rows alone at `est` (the points not `outliers`):
/// `√(Σ‖r_w‖² / (3N − p))`, p the fit's free coordinates less `held_dirs`
/// gauge directions (calib::priors).
fn measurement_sigma(cx: &Context, wt: &Weights, est: &Estimate, outliers: &[(usize, usize)], held_dirs: usize) -> f64 {
    let (norms, _) = all_norms(cx, wt, est);
    let (mut ss, mut m) = (0.0, 0usize);
    for &(p, t, n, _) in &norms {
        if outliers.binary_search(&(p, t)).is_err() {
            ss += n * n;
            m += 3;
        }
    }
    let p = super::params::parameter_count(cx).saturating_sub(held_dirs);
    if m > p {
        (ss / (m - p) as f64).sqrt().max(crate::tol::TINY)
    } else {
        1.0
    }
}

impl Refined {
    /// Instance `i` of family `f`: its 1σ in the result (params::Family::sigma;
    /// an axis' position at the point of its line nearest `at`).
    pub fn sigma(&self, robot: &Robot, f: Family, i: usize, at: &Vec3) -> Option<Sigma> {
        self.blocks.sigma(&self.covariance, robot, &self.estimate, f, i, at)
    }
}

/// Robust refinement from `seed` (module doc).
pub fn refine(ds: &Dataset, robot: &Robot, seed: &Estimate, scope: Scope, opts: &RefineOptions) -> Result<Refined> {
    refine_owned(ds, robot, seed.clone(), scope, opts)
}

/// [`refine`] from a seed the caller no longer needs (no copy of its per-pose values).
pub fn refine_owned(ds: &Dataset, robot: &Robot, seed: Estimate, scope: Scope, opts: &RefineOptions) -> Result<Refined> {
    let mut est = seed;
    let wt = Weights::new(ds, robot, scope);
    let cx = Context::new(ds, robot, scope, &est);
    if scope == Scope::Chain {
        place_at_data(&cx, &mut est);
    }
    let gauged = scope == Scope::Chain && opts.gauge;
    // From a seed that is no fit (the nominal), the gauge is found at the
    // least-squares fit from it (below): such a seed need not share the
    // data's null space. Otherwise at the seed.
    let seed_stage = opts.robust && opts.seed_least_squares;
    let mut pr = Priors::default();
    if scope == Scope::Chain && !robot.priors.is_empty() {
        pr.placed = super::priors::place(&cx, &est)?;
        let (norms, dof) = all_norms(&cx, &wt, &est);
        pr.scale = robust_sigma(&norms, dof);
    }
    let with_priors = !pr.placed.is_empty();
    let mut gauge = if gauged && !seed_stage {
        gauge_of(&build_with(&cx, &wt, &est, &[], Loss::Trivial, &Gauge::default(), &pr))?
    } else {
        Gauge::default()
    };
    let mut summaries = Vec::new();
    let mut outliers: Vec<(usize, usize)> = Vec::new();
    // The robust stage only has to come close enough for the outlier tests:
    // the least-squares stages after it run to full precision.
    let loose = nlls::Options {
        function_tolerance: crate::tol::ROBUST_STAGE_FTOL,
        parameter_tolerance: crate::tol::ROBUST_STAGE_PTOL,
        ..opts.solver.clone()
    };
    // The least-squares seed has no point beyond the rejection threshold.
    let mut clean = false;
    if opts.robust {
        // A seed (the closed form) can be far off: plain least squares first
        // converges fast from it; the Cauchy stage then starts where residuals
        // are noise plus outliers, not seed error.
        if opts.seed_least_squares {
            let mut b = build_with(&cx, &wt, &est, &[], Loss::Trivial, &gauge, &pr);
            // (ending linearised, the gauge needs no evaluation of its own)
            summaries.push(b.solve(&nlls::Options { linearise_at_solution: gauged, ..loose.clone() })?);
            read_back(&b, &cx, &mut est);
            if gauged {
                gauge = gauge_of(&b)?;
            }
        }
        let (norms, dof, radial) = norms_along(&cx, &wt, &est);
        let s0 = robust_sigma(&norms, dof);
        // (with priors the rows are whitened by σ̂: the loss' scale in those units)
        let loss_unit = if with_priors {
            pr.scale = s0;
            s0
        } else {
            1.0
        };
        // The robust stage is for data with outliers: when no point of the
        // least-squares fit lies beyond the rejection threshold (judged on
        // its own circle, immune to the pull of an outlier), it would keep
        // every point, and the rounds below start from the same place.
        clean = select_outliers(ds, robot, &wt, &est, scope, &norms, &Cut::of(&norms, &radial, dof, opts.reject_sigma)).is_empty();
        drop((norms, radial)); // not alive beside the robust stage's problem (peak memory)
        if !clean {
            let mut b = build_with(&cx, &wt, &est, &[], Loss::Cauchy(opts.robust_scale * s0 / loss_unit), &gauge, &pr);
            summaries.push(b.solve(&loose)?);
            read_back(&b, &cx, &mut est);
        }
    }
    let mut last: Option<Built> = None;
    let mut rescaled = false;
    for _ in 0..opts.max_rounds.max(1) {
        // The outlier tests (and what they need) only when robust.
        // (Each pose's value is refitted first: the round then starts closer.
        // A clean seed needs no test before the first round: it just found none.)
        let new_out = if opts.robust {
            refit_pose_values(ds, robot, &wt, &mut est, scope, &outliers);
            if clean && last.is_none() {
                Vec::new()
            } else {
                let (norms, dof, radial) = norms_along(&cx, &wt, &est);
                select_outliers(ds, robot, &wt, &est, scope, &norms, &Cut::of(&norms, &radial, dof, opts.reject_sigma))
            }
        } else {
            vec![]
        };
        if last.is_some() && new_out == outliers && !rescaled {
            break;
        }
        outliers = new_out;
        // One problem alive at a time (issue #25's peak memory): the last
        // round's is not needed once this round builds its own.
        drop(last.take());
        let mut b = build_with(&cx, &wt, &est, &outliers, Loss::Trivial, &gauge, &pr);
        // the covariance (if asked) takes this solve's last linearisation
        summaries.push(b.solve(&nlls::Options { linearise_at_solution: opts.covariance, ..opts.solver.clone() })?);
        // with priors the measurement rows' RSS is not stationary at the
        // mode, so σ̂ (and the posterior) follows the mean's error: the mode
        // to rounding by one Gauss–Newton step (nlls::polish; the covariance
        // then re-linearises at the polished values)
        if with_priors {
            nlls::polish(&mut b.problem)?;
        }
        read_back(&b, &cx, &mut est);
        last = Some(b);
        // with priors: σ̂ of the measurement rows alone at this fit (calib::priors), refitted while it moves
        if with_priors {
            let s = measurement_sigma(&cx, &wt, &est, &outliers, gauge.len());
            rescaled = (s / pr.scale - 1.0).abs() > crate::tol::PRIOR_SIGMA_REL;
            pr.scale = s;
        }
    }
    let mut b = last.expect("at least one round");
    // variance components: re-weighted and refitted with them (the outliers as the rounds left them)
    let (mut wt, mut variance, mut latent_sigmas, mut latent_points) = (wt, None, None, None);
    let mut vc_warnings = Vec::new();
    if scope == Scope::Chain && (est.latent.is_some() || opts.variance.is_some()) {
        // the measurement components and, with latent angles, the joints' σs beside them (one LS-VCE)
        let latent = est.latent.is_some();
        let v = variance::estimate(&cx, &mut est, &outliers, &gauge, &mut pr, opts.variance.as_ref(), opts)?;
        (b, wt, variance, latent_sigmas) = (v.built, v.weights, v.measurement, v.joints);
        latent_points = latent.then_some(v.points);
        vc_warnings = v.warnings;
        summaries.extend(v.summaries);
    }
    let absolute = with_priors || variance.is_some() || latent_sigmas.is_some();
    // with priors the measurement rows carry σ̂ (of the fit before the last
    // solve; within PRIOR_SIGMA_REL of the last's), with variance components
    // their estimated σs: the covariance unscaled
    let cov_opts = CovarianceOptions { sigma2: absolute.then_some(1.0), ..Default::default() };
    let cov = if opts.covariance { b.covariance(&cov_opts)? } else { Covariance::empty() };
    if !cov.matrix.iter().all(|v| v.is_finite()) {
        return Err(Error::Degenerate("the covariance of the fit is not finite".into()));
    }
    let coordinates = b.blocks.coordinates(&cx, &est);
    let held = b.blocks.held_by(&cx);
    // (named as the directions the data do not determine, not the normals
    // the problem is held by: build::Gauge::named)
    let gauge: Vec<nalgebra::DVector<f64>> = b.named.iter().map(|d| direction_over(&b, d, coordinates.len())).collect();
    let sigma_hat = match (opts.covariance, absolute) {
        (false, _) => f64::NAN,
        (true, false) => cov.sigma2.sqrt(),
        // with latent angles over the rows' redundancy (the per-pose offsets absorb degrees of freedom too)
        (true, true) => match latent_points {
            Some(n) => latent::measurement_sigma(&b, n)?,
            None => measurement_sigma(&cx, &wt, &est, &outliers, gauge.len()),
        },
    };
    let priors = if opts.covariance { super::priors::report(robot, &pr.placed, &est, &b.blocks, &cov, &b.problem) } else { Vec::new() };
    Ok(Refined {
        held,
        gauge,
        priors,
        variance,
        latent: latent_sigmas,
        variance_warnings: vc_warnings,
        estimate: est,
        outliers,
        sigma_hat,
        covariance: cov,
        blocks: b.blocks,
        summaries,
        coordinates,
    })
}

/// A held direction of `b`'s problem as a unit vector over the covariance's coordinates.
fn direction_over(b: &Built, d: &[(nlls::ParamId, usize, f64)], n: usize) -> nalgebra::DVector<f64> {
    let mut v = nalgebra::DVector::zeros(n);
    let mut off = 0;
    let mut at = std::collections::HashMap::new();
    for f in Family::ALL.into_iter().filter(|f| !f.eliminated()) {
        for id in b.blocks.of(f).iter().flatten() {
            at.insert(*id, off);
            off += b.problem.manifold(*id).tangent_size();
        }
    }
    for &(id, k, w) in d {
        v[at[&id] + k] += w;
    }
    let norm = v.norm();
    if norm > 0.0 {
        v /= norm;
    }
    v
}

/// The whitened residual sum of squares of every point of the chain at
/// `est` (outliers included) and its row count (3 per point).
pub fn data_rss(ds: &Dataset, robot: &Robot, est: &Estimate) -> (f64, usize) {
    let cx = Context::new(ds, robot, Scope::Chain, est);
    let (norms, _) = all_norms(&cx, &Weights::new(ds, robot, Scope::Chain), est);
    (norms.iter().map(|n| n.2 * n.2).sum(), 3 * norms.len())
}

/// The fit's least-squares problem at `est` with every point included and
/// no robust loss (for gradient checks and bounds).
pub fn problem_at(ds: &Dataset, robot: &Robot, est: &Estimate, scope: Scope) -> Problem {
    build(&Context::new(ds, robot, scope, est), &Weights::new(ds, robot, scope), est, &[], Loss::Trivial, &Gauge::default()).problem
}

/// The Cramér–Rao bound of a scope at the truth: the covariance of the
/// global parameters (axes, targets) with the per-pose joint values as
/// nuisance parameters, for whitened residuals of variance `sigma2` (1 when
/// the points carry their σ). Returns the covariance and each family
/// instance's block in it.
pub fn cramer_rao(ds: &Dataset, robot: &Robot, truth: &Estimate, scope: Scope, sigma2: f64) -> Result<(Covariance, Table)> {
    let wt = Weights::new(ds, robot, scope);
    let b = build(&Context::new(ds, robot, scope, truth), &wt, truth, &[], Loss::Trivial, &Gauge::default());
    let cov = b.covariance(&CovarianceOptions { sigma2: Some(sigma2), singular_values: false, ..Default::default() })?;
    Ok((cov, b.blocks))
}

/// The fit's problem and family table at `est` (every point, no robust
/// loss), its coordinates' names and the outlier tests' degrees-of-freedom
/// factor: what the family table's test (`calib/params/tests.rs`) checks.
#[cfg(test)]
pub(crate) fn inspect<'a>(
    ds: &'a Dataset,
    robot: &'a Robot,
    est: &Estimate,
    scope: Scope,
) -> (Problem, Table, Context<'a>, Vec<Coord>, f64) {
    let wt = Weights::new(ds, robot, scope);
    let cx = Context::new(ds, robot, scope, est);
    let b = build(&cx, &wt, est, &[], Loss::Trivial, &Gauge::default());
    let coordinates = b.blocks.coordinates(&cx, est);
    let (_, dof) = all_norms(&cx, &wt, est);
    (b.problem, b.blocks, cx, coordinates, dof)
}
