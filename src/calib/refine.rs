//! Robust refinement shared by the circle fit (one sweep, `Scope::Sweep`) and
//! the chain fit (`Scope::Chain`), docs/theory.md §3 and §5.
//!
//! 1. A robust solve (Cauchy, scale 3σ̂ with σ̂ from the seed's residuals).
//! 2. σ̂ re-estimated from all whitened residual norms, robustly:
//!    `σ̂ = median ‖r_w‖ / 1.5382` (the median of a χ₃ variable is 1.5382).
//! 3. Points beyond `reject_sigma · σ̂` are outliers; the rest are fitted by
//!    plain least squares (efficient: it reaches the Cramér–Rao bound), and
//!    2-3 repeat while the outlier set changes.
//! 4. The covariance of the final fit, scaled by the a-posteriori σ².

use super::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::nlls::{self, Covariance, CovarianceOptions, Loss, Problem, Summary, Whitening};

use super::chain_cost::{ChainExtra, ChainPoint};
use super::kernel::SweepPoint;
pub use super::params::Estimate;
use super::params::{poses_in, Context, Coord, Family, Residual, Sigma, Table};
use std::sync::Arc;

mod held_pull;
mod latent;
mod outliers;
pub use held_pull::{held_pulls, Pull};
mod variance;
use outliers::{all_norms, refit_pose_values, robust_sigma, select_outliers};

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
    /// The directions held by the gauge, over `coordinates` (unit vectors).
    pub gauge: Vec<nalgebra::DVector<f64>>,
    /// Every `[[prior]]`, prior against posterior (chain fits with a covariance).
    pub priors: Vec<super::PriorReport>,
    /// The variance components the weights came from (`RefineOptions::variance`).
    pub variance: Option<super::variance::VarianceComponents>,
    /// With latent joint angles: their σs, estimated (`calib::latent`).
    pub latent: Option<super::latent::LatentComponents>,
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

/// The whitening of one point: its row's σ, else the tracker model, else none.
pub fn whitening(robot: &Robot, p: &super::Point) -> Whitening {
    if let Some(s) = p.sigma {
        return Whitening::Sigma(s);
    }
    match &robot.tracker {
        Some(t) => Whitening::SqrtInformation3(t.sqrt_information(&p.pos)),
        None => Whitening::None,
    }
}

/// Every point's whitening, computed once per refinement: `(pose, target)`
/// at `pose · targets + target`. Compact (16 bytes a point, a 3 × 3 matrix
/// only where the tracker model gives one): an `Option<Whitening>` is 80
/// bytes, a fifth of identify's peak per point (issue #25 item 12).
struct Weights {
    targets: usize,
    w: Vec<Weight>,
    mats: Vec<[f64; 9]>,
}

#[derive(Clone, Copy)]
enum Weight {
    /// No point there.
    Absent,
    None,
    Sigma(f64),
    /// `Whitening::SqrtInformation3(mats[i])`.
    Mat(u32),
}

impl Weights {
    /// Of the points of the poses in `scope`.
    fn new(ds: &Dataset, robot: &Robot, scope: Scope) -> Weights {
        let nt = ds.targets.len();
        let mut w = vec![Weight::Absent; ds.poses.len() * nt];
        let mut mats = Vec::new();
        for p in poses_in(ds, scope) {
            for (t, pt) in ds.poses[p].points.iter().enumerate() {
                let Some(pt) = pt else { continue };
                w[p * nt + t] = match whitening(robot, pt) {
                    Whitening::None => Weight::None,
                    Whitening::Sigma(s) => Weight::Sigma(s),
                    Whitening::SqrtInformation3(m) => {
                        mats.push(m);
                        Weight::Mat(u32::try_from(mats.len() - 1).expect("under 2^32 points"))
                    }
                    Whitening::SqrtInformation(_) => unreachable!("a point's whitening is 3 x 3"),
                };
            }
        }
        Weights { targets: nt, w, mats }
    }

    /// Of the points of the poses in `scope` under estimated components:
    /// a point with a row σ keeps it; the others the tracker model with
    /// `range`/`angle` σ, else the isotropic σ, else (neither estimated)
    /// the robot file's model.
    fn with_model(ds: &Dataset, robot: &Robot, scope: Scope, range_angle: Option<(f64, f64)>, iso: Option<f64>) -> Weights {
        let mut r = robot.clone();
        if let (Some((a, b)), Some(t)) = (range_angle, r.tracker.as_mut()) {
            t.sigma_range = a;
            t.sigma_angle = b;
        }
        if iso.is_some() {
            r.tracker = None;
        }
        let mut w = Weights::new(ds, &r, scope);
        if let Some(s) = iso {
            w.w.iter_mut().filter(|x| matches!(x, Weight::None)).for_each(|x| *x = Weight::Sigma(s));
        }
        w
    }

    fn at(&self, pose: usize, target: usize) -> Whitening {
        match self.w[pose * self.targets + target] {
            Weight::Absent => panic!("a point"),
            Weight::None => Whitening::None,
            Weight::Sigma(s) => Whitening::Sigma(s),
            Weight::Mat(i) => Whitening::SqrtInformation3(self.mats[i as usize]),
        }
    }
}

struct Built {
    problem: Problem,
    /// What the last solve left for the covariance (layout, final linearisation).
    solved: Option<nlls::Solved>,
    /// Each family instance's block.
    blocks: Table,
    /// With latent joint angles: (pose, its offsets' block), in pose order.
    latent: Vec<(usize, nlls::ParamId)>,
}

impl Built {
    fn solve(&mut self, opts: &nlls::Options) -> Result<Summary> {
        nlls::solve_keeping(&mut self.problem, opts).map(|(summary, solved)| {
            if std::env::var("AXCAL_PROBE").is_ok() {
                eprintln!("PROBE solve");
                for it in &summary.iterations {
                    eprintln!(
                        "PROBE {} cost {:.6e} mu {:.3e} rho {:.3} acc {} step {:.3e}",
                        it.iteration, it.cost, it.mu, it.relative_decrease, it.accepted, it.step_norm
                    );
                }
            }
            self.solved = Some(solved);
            summary
        })
    }

    /// The covariance at the last solve (reusing its final linearisation).
    fn covariance(&self, opts: &CovarianceOptions) -> Result<Covariance> {
        nlls::covariance_with(&self.problem, self.solved.as_ref(), opts)
    }
}

/// The fit's problem: sized residual blocks, [`ChainPoint`] for poses with
/// readings, [`SweepPoint`] otherwise.
///
/// `cx` (which instances exist) depends on `est` only through its term set,
/// fixed within a refinement. `gauge`: directions held ([`gauge`]).
fn build(cx: &Context, wt: &Weights, est: &Estimate, excluded: &[(usize, usize)], loss: Loss, gauge: &Gauge) -> Built {
    build_with(cx, wt, est, excluded, loss, gauge, &Priors::default())
}

/// The priors of a refinement and the measurement rows' σ̂ that weighs
/// them (calib::priors; none: the rows as they are).
#[derive(Default)]
struct Priors {
    placed: Vec<super::priors::Placed>,
    scale: f64,
    /// The repeatability σ (mm): an offset block per pose (eliminated) with
    /// its prior rows ([`super::variance`]).
    repeat: Option<f64>,
}

/// [`build`] with the prior rows, the measurement rows whitened by `priors.scale`.
fn build_with(
    cx: &Context,
    wt: &Weights,
    est: &Estimate,
    excluded: &[(usize, usize)],
    loss: Loss,
    gauge: &Gauge,
    priors: &Priors,
) -> Built {
    let (ds, robot) = (cx.ds, cx.robot);
    let n = robot.joints.len();
    let mut problem = Problem::new();
    let points: usize = cx.poses().iter().map(|&p| ds.poses[p].points.iter().flatten().count()).sum();
    problem.reserve(n + ds.targets.len() + ds.poses.len(), points);
    let blocks = Table::add(&mut problem, cx, est);
    // With terms the cost adds Σ c φ to the base values itself.
    let term_fit = est.terms.as_ref().filter(|_| blocks.get(Family::Terms, 0).is_some());
    let prismatic = super::chain_cost::prismatic_mask(&robot.joints);
    let mut ids = Vec::with_capacity(n + Family::COUNT);
    match cx.residual {
        Residual::Chain => problem.reserve_sized::<3, ChainPoint>(points, n + 1),
        Residual::Sweep => problem.reserve_sized::<3, SweepPoint>(points, 3),
    }
    let mut offsets = Vec::new();
    let latent_joints: Option<Arc<[usize]>> =
        est.latent.as_ref().filter(|_| cx.residual == Residual::Chain).map(|l| l.joints.clone().into());
    let mut latent_ids = Vec::new();
    for &pi in cx.poses() {
        let pose = &ds.poses[pi];
        // (the chain residual's joint values, shared by the pose's points; none for a sweep point)
        let curve = est.curve.as_ref().filter(|_| cx.residual == Residual::Chain);
        let theta: Option<Arc<[f64]>> = match (cx.residual, term_fit) {
            (Residual::Chain, _) if curve.is_some() => curve.map(|c| c.base[pi].clone().into()),
            (Residual::Chain, Some(f)) => Some(f.base[pi].clone().into()),
            // (with latent offsets the values before them: the cost adds δ itself)
            (Residual::Chain, None) => match &est.latent {
                Some(l) => Some(l.base[pi].clone().into()),
                None => Some(est.thetas[pi].clone().into()),
            },
            (Residual::Sweep, _) => None,
        };
        // the pose's drift blocks' weights (the run's first function is held: no block)
        let drift = match (&est.drift, cx.residual) {
            (Some(d), Residual::Chain) => {
                let (first, w) = d.basis.at(d.times[pi]);
                let weights = if first == 0 { [w[1], w[2], w[3], 0.0] } else { w };
                Some(super::chain_cost::DriftAt { weights, centre: d.basis.centre })
            }
            _ => None,
        };
        // (terms, drift and curves shared by the pose's points; none for the geometric model)
        let extra = match cx.residual {
            Residual::Chain => {
                ChainExtra::with_latent(term_fit.map(|f| f.phi_of(pi)), drift, curve.map(|c| c.rows[pi].to_vec()), latent_joints.clone())
            }
            Residual::Sweep => None,
        };
        // the pose's repeatability offset (poses with a point in the fit; their prior rows after every point)
        let offset = match (priors.repeat, &theta) {
            (Some(_), Some(_)) if pose.points.iter().enumerate().any(|(t, p)| p.is_some() && excluded.binary_search(&(pi, t)).is_err()) => {
                let id = problem.add_parameter_block(&[0.0; 3], crate::nlls::Manifold::Euclidean(3));
                problem.set_eliminated(id, true);
                offsets.push(id);
                Some(id)
            }
            _ => None,
        };
        // the pose's latent offsets (one eliminated block; its prior rows after every point)
        let latent = match (&latent_joints, &theta) {
            (Some(_), Some(_)) if pose.points.iter().enumerate().any(|(t, p)| p.is_some() && excluded.binary_search(&(pi, t)).is_err()) => {
                let id = latent::add_block(&mut problem, est, pi);
                latent_ids.push((pi, id));
                Some(id)
            }
            _ => None,
        };
        assert!(
            !(offset.is_some() && latent.is_some()),
            "latent joint angles with a repeatability offset (refused where the options are read)"
        );
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            if excluded.binary_search(&(pi, t)).is_ok() {
                continue;
            }
            let w = wt.at(pi, t);
            let w = if priors.placed.is_empty() { w } else { super::priors::scaled(w, priors.scale) };
            let slots = blocks.for_point(cx, pi, t, &mut ids);
            ids.extend(offset);
            ids.extend(latent);
            match &theta {
                Some(theta) => {
                    let cost = ChainPoint {
                        theta: theta.clone(),
                        measured: pt.pos,
                        extra: extra.clone(),
                        slots,
                        prismatic,
                        offset: offset.is_some(),
                    };
                    problem.add_sized_residual_block(cost, &ids, loss, w);
                }
                None => {
                    let revolute = robot.joints[pose.joint.saturating_sub(1)] == JointKind::Revolute;
                    problem.add_sized_residual_block(SweepPoint { revolute, measured: pt.pos, slots }, &ids, loss, w);
                }
            }
        }
    }
    if let Some(s) = priors.repeat {
        for id in offsets {
            let prior = crate::nlls::Prior::new(3, (0..3).map(|k| (k, 0.0, s)).collect()).expect("a positive repeatability σ");
            problem.add_residual_block(Box::new(prior), &[id], Loss::Trivial, Whitening::None);
        }
    }
    if let Some(l) = est.latent.as_ref().filter(|_| cx.residual == Residual::Chain) {
        latent::add_priors(&mut problem, l, &latent_ids);
    }
    super::priors::add(&mut problem, &blocks, &priors.placed);
    if !gauge.is_empty() {
        let dirs = gauge.iter().map(|d| d.iter().map(|&(f, i, k, w)| (blocks.get(f, i).expect("a gauge block"), k, w)).collect()).collect();
        problem.set_held_directions(dirs);
    }
    if let Some(c) = est.curve.as_ref().filter(|_| cx.residual == Residual::Chain) {
        add_curve_penalties(&mut problem, &blocks, c);
    }
    if let Some(d) = est.drift.as_ref().filter(|_| cx.residual == Residual::Chain) {
        add_drift_penalties(&mut problem, &blocks, d);
    }
    Built { problem, solved: None, blocks, latent: latent_ids }
}

/// Moves each fitted axis line's stored point along the line to the foot of
/// the targets' centroid (the same line: every prediction is unchanged).
/// A line's tangent coordinates are tilts about its stored point and moves
/// across it: with the point far from the targets it moves, a tilt and a
/// move across nearly cancel (|ρ| → 1, one SMR near the last axis: 1 −
/// 1e-9), a direction only the LM's damping stops (26 iterations); at the
/// targets' foot the two decouple. An axis with a held coordinate keeps its
/// point (held values stay bit for bit).
fn place_at_data(cx: &Context, est: &mut Estimate) {
    let seen: Vec<Vec3> = (0..est.targets.len()).filter(|&t| Family::Target.exists(cx, t)).map(|t| est.targets[t]).collect();
    if seen.is_empty() {
        return;
    }
    let centre = seen.iter().sum::<Vec3>() / seen.len() as f64;
    for j in 0..est.lines.len().min(cx.robot.joints.len()) {
        if cx.robot.joints[j] == JointKind::Revolute && cx.held(Family::Axis, j).is_empty() {
            est.lines[j] = super::uncertainty::relocate(&est.lines[j], &centre).0;
        }
    }
}

/// The curves' second-difference rows (`calib::curve`), prior-like rows of
/// the same problem over the coefficients' blocks (held ones absent).
fn add_curve_penalties(problem: &mut Problem, blocks: &Table, c: &super::curve::CurveFit) {
    for (curve, off) in c.curves.iter().zip(&c.offset) {
        if !(curve.sigma_d2.is_finite() && curve.sigma_d2 > 0.0) {
            continue;
        }
        for row in curve.penalty_rows() {
            let (mut w, mut ids) = (Vec::new(), Vec::new());
            for (k, a) in row {
                if let Some(id) = blocks.get(Family::Curve, off + k) {
                    w.push(a / curve.sigma_d2);
                    ids.push(id);
                }
            }
            if !ids.is_empty() {
                let cost = Box::new(super::curve::SecondDifference { w });
                problem.add_residual_block(cost, &ids, Loss::Trivial, Whitening::None);
            }
        }
    }
}

/// The drift's second-difference rows (`calib::drift::DriftPenalty`) when
/// it has a stiffness; the held first function left out of its rows.
fn add_drift_penalties(problem: &mut Problem, blocks: &Table, d: &super::drift::DriftFit) {
    let Some(k) = d.stiffness.filter(|k| k.is_finite() && *k > 0.0) else { return };
    for row in super::drift::penalty_triples(&d.basis) {
        let (mut w, mut ids) = (Vec::new(), Vec::new());
        for (i, a) in row.iter().zip([1.0, -2.0, 1.0]) {
            if let Some(id) = blocks.get(Family::Drift, *i) {
                w.push(a / k);
                ids.push(id);
            }
        }
        if !ids.is_empty() {
            problem.add_residual_block(Box::new(super::drift::DriftPenalty { w }), &ids, Loss::Trivial, Whitening::None);
        }
    }
}

/// Held directions as (family, instance, tangent coordinate, weight) lists:
/// the same for every problem a refinement builds.
pub type Gauge = Vec<Vec<(Family, usize, usize, f64)>>;

/// The gauge of a chain fit at the last solve of `b` (or at its values when
/// it was not solved): the directions the data cannot determine there, the
/// null space the identifiability analysis names
/// ([`CovarianceOptions::rel_tol`] of the largest eigenvalue of the
/// profiled information; docs/theory.md §5.4a), over every point of `b`.
/// Predictions do not move along them: holding them at their value leaves
/// the fit's determined part as it is and takes from the LM and the
/// covariance what only damping and a pseudo-inverse would settle.
fn gauge_of(b: &Built) -> Result<Gauge> {
    let cov =
        b.covariance(&CovarianceOptions { sigma2: Some(1.0), singular_values: false, null_space_only: true, ..Default::default() })?;
    if cov.null_space.is_empty() {
        return Ok(Vec::new());
    }
    // (family, instance) of each block of the covariance
    let mut owner = std::collections::HashMap::new();
    for f in Family::ALL {
        for (i, id) in b.blocks.of(f).iter().enumerate() {
            if let Some(id) = id {
                owner.insert(*id, (f, i));
            }
        }
    }
    Ok(cov
        .null_space
        .iter()
        .map(|v| {
            let mut d = Vec::new();
            for &(id, off, t) in &cov.blocks {
                let (f, i) = owner[&id];
                d.extend((0..t).filter(|&k| v[off + k] != 0.0).map(|k| (f, i, k, v[off + k])));
            }
            d
        })
        .collect())
}

fn read_back(b: &Built, cx: &Context, out: &mut Estimate) {
    if !b.latent.is_empty() {
        for &(pi, id) in &b.latent {
            out.latent_values[pi].copy_from_slice(b.problem.values(id));
        }
        out.refresh_thetas();
    }
    b.blocks.read_back(&b.problem, cx, out);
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
    let mut gauge =
        if gauged && !seed_stage { gauge_of(&build_with(&cx, &wt, &est, &[], Loss::Trivial, &Vec::new(), &pr))? } else { Vec::new() };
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
        let (norms, dof) = all_norms(&cx, &wt, &est);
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
        clean = select_outliers(ds, robot, &wt, &est, scope, &norms, opts.reject_sigma * s0).is_empty();
        drop(norms); // not alive beside the robust stage's problem (peak memory)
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
                let (norms, dof) = all_norms(&cx, &wt, &est);
                let s = robust_sigma(&norms, dof);
                select_outliers(ds, robot, &wt, &est, scope, &norms, opts.reject_sigma * s)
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
    if let (Some(_), Scope::Chain) = (&est.latent, scope) {
        // the latent joints' σs as variance components, beside the measurement's
        let v = latent::estimate(&cx, &mut est, &outliers, &gauge, &mut pr, opts.variance.as_ref(), opts)?;
        (b, wt, variance, latent_sigmas, latent_points) = (v.built, v.weights, v.measurement, Some(v.joints), Some(v.points));
        summaries.extend(v.summaries);
    } else if let (Some(spec), Scope::Chain) = (&opts.variance, scope) {
        let v = variance::estimate(&cx, &mut est, &outliers, &gauge, &mut pr, spec, opts)?;
        (b, wt, variance) = (v.built, v.weights, Some(v.components));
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
    let gauge: Vec<nalgebra::DVector<f64>> = b.problem.held_directions().iter().map(|d| direction_over(&b, d, coordinates.len())).collect();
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
    build(&Context::new(ds, robot, scope, est), &Weights::new(ds, robot, scope), est, &[], Loss::Trivial, &Vec::new()).problem
}

/// The Cramér–Rao bound of a scope at the truth: the covariance of the
/// global parameters (axes, targets) with the per-pose joint values as
/// nuisance parameters, for whitened residuals of variance `sigma2` (1 when
/// the points carry their σ). Returns the covariance and each family
/// instance's block in it.
pub fn cramer_rao(ds: &Dataset, robot: &Robot, truth: &Estimate, scope: Scope, sigma2: f64) -> Result<(Covariance, Table)> {
    let wt = Weights::new(ds, robot, scope);
    let b = build(&Context::new(ds, robot, scope, truth), &wt, truth, &[], Loss::Trivial, &Vec::new());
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
    let b = build(&cx, &wt, est, &[], Loss::Trivial, &Vec::new());
    let coordinates = b.blocks.coordinates(&cx, est);
    let (_, dof) = all_norms(&cx, &wt, est);
    (b.problem, b.blocks, cx, coordinates, dof)
}
