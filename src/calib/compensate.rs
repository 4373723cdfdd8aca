//! Compensation (`axcal compensate`, docs/theory.md §6.2): for a desired
//! position of a target in the robot's base frame, the joint values that put
//! it there under the calibrated model (damped least squares from a seed),
//! and the "filtered" Cartesian target: where the nominal model puts the
//! target at those joint values, i.e. what a controller that knows only the
//! nominal model must be sent so that the real robot reaches the desired
//! position.

use super::register::Registration;
use super::verify::Model;
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::nlls::{solve, Blocks, LinearSolver, Loss, Manifold, Options, Prior, Problem, SizedCostFunction, Whitening};
use crate::tol;
use nalgebra::{DMatrix, Point3};

/// The solution for one desired position.
#[derive(Clone, Debug)]
pub struct Compensation {
    /// Physical joint values (rad / mm) under the calibrated model.
    pub q: Vec<f64>,
    /// Where the nominal model puts the target at `q`, base frame (mm).
    pub filtered: Vec3,
    /// ‖calibrated prediction − desired‖ at `q` (mm).
    pub residual: f64,
    pub iterations: usize,
    /// Whether the solve converged (else it ran out of iterations).
    pub converged: bool,
}

/// Where an IK solve ended ([`solve_ik`]).
#[derive(Clone, Debug)]
pub struct IkSolution {
    /// The joint values (rad / mm).
    pub q: Vec<f64>,
    /// ‖r(q)‖ at the end (the residual's units: mm for a position).
    pub residual: f64,
    /// LM iterations, rejected steps included.
    pub iterations: usize,
    /// Whether nlls stopped on a convergence test (false: iteration limit,
    /// or a numerical failure).
    pub converged: bool,
}

/// The IK's residual block for nlls: `r(q)` of `M` rows (already the
/// difference to the goal) over one parameter block, the joint values, with
/// its Jacobian by central differences of step [`tol::IK_FD_STEP`] (the
/// calibrated model's terms have no analytic derivative in q here).
struct IkCost<const M: usize, F> {
    r: F,
}

impl<const M: usize, F> SizedCostFunction<M> for IkCost<M, F>
where
    F: Fn(&[f64]) -> Option<[f64; M]> + Send + Sync + 'static,
{
    type Scratch = ();

    fn evaluate(&self, x: &Blocks<'_>, _: &mut (), r: &mut [f64; M], jac: Option<&mut [[f64; M]]>) -> bool {
        let q = x.value(0);
        let Some(v) = (self.r)(q) else { return false };
        *r = v;
        if let Some(j) = jac {
            let h = tol::IK_FD_STEP;
            let mut qh = q.to_vec();
            for k in 0..q.len() {
                qh[k] = q[k] + h;
                let Some(p) = (self.r)(&qh) else { return false };
                qh[k] = q[k] - h;
                let Some(m) = (self.r)(&qh) else { return false };
                qh[k] = q[k];
                for i in 0..M {
                    j[k][i] = (p[i] - m[i]) / (2.0 * h);
                }
            }
        }
        v.iter().all(|x| x.is_finite())
    }
}

/// Inverse kinematics `r(q) → 0` from `q0` by nlls: one residual block
/// [`IkCost`] over the joint values (one Euclidean block) and a weak prior
/// tying them to an anchor, `(q − a)/σ` with σ = [`tol::IK_ANCHOR_SIGMA`]:
/// of the joint values that reach the goal, the solve finds those nearest
/// the anchor (a point IK on 6 joints is redundant by three; the prior makes
/// the normal equations positive definite there, where `JᵀJ` alone is
/// singular and rounding in its null directions would decide the answer).
/// Two solves: anchored at `q0`, then re-anchored at the first one's end,
/// which removes the prior's pull on the residual (‖r‖ ≈ ‖q − a‖/(σ²σ_min),
/// ~1e-9 mm after the first, at rounding after the second). Solved to
/// convergence, not to a tolerance: the caller decides reached.
///
/// This replaced a hand-written LM (`Jᵀ(JJᵀ + λ²I)⁻¹e` from the seed, stopped
/// at 1e-3 of the tolerance, which on a redundant IK gives the point its
/// path reaches): tests/compensate_ik.rs keeps it as the reference and
/// prints both solvers' time. nlls is measurably slower: about 77 µs per
/// calibrated 6-joint point solve against the old 6 µs (three runs on the
/// shared 2-core machine; two solves, the problem's set-up and a model
/// clone, and convergence to rounding instead of to 1e-6 mm), so a
/// 10,000-row program takes about a second.
pub fn solve_ik<const M: usize, F>(r: F, q0: &[f64], max_iterations: usize) -> Option<IkSolution>
where
    F: Fn(&[f64]) -> Option<[f64; M]> + Clone + Send + Sync + 'static,
{
    let n = q0.len();
    // Levenberg's damping `JᵀJ + μI` (D = I: the diagonal clamped to [1, 1]),
    // not Marquardt's diag(JᵀJ): a wrist column of a small lever would
    // otherwise get a small damping and a step of turns; so each step is the
    // damped minimum-norm one, μ from [`tol::IK_MU_START`].
    let opts = Options {
        max_iterations,
        linear_solver: LinearSolver::Dense,
        min_diagonal: 1.0,
        max_diagonal: 1.0,
        initial_trust_radius: 1.0 / tol::IK_MU_START,
        // steps down to rounding of q (the default 1e-12 stops the second
        // solve before its one step of ~1e-12 rad)
        parameter_tolerance: tol::IK_STEP_TOLERANCE,
        function_tolerance: tol::IK_STEP_TOLERANCE,
        ..Options::default()
    };
    let mut q = q0.to_vec();
    let (mut iterations, mut converged) = (0, true);
    for _stage in 0..2 {
        let mut pb = Problem::new();
        let id = pb.add_parameter_block(&q, Manifold::Euclidean(n));
        pb.add_sized_residual_block(IkCost { r: r.clone() }, &[id], Loss::Trivial, Whitening::None);
        let prior = Prior::new(n, (0..n).map(|k| (k, q[k], tol::IK_ANCHOR_SIGMA)).collect())?;
        pb.add_residual_block(Box::new(prior), &[id], Loss::Trivial, Whitening::None);
        let summary = solve(&mut pb, &opts).ok()?;
        iterations += summary.iterations.len().saturating_sub(1);
        converged &= summary.converged() || stalled(&summary);
        q = pb.values(id).to_vec();
    }
    let e = r(&q)?;
    let residual = e.iter().map(|v| v * v).sum::<f64>().sqrt();
    residual.is_finite().then_some(IkSolution { q, residual, iterations, converged })
}

/// A solve that ran out of iterations crawling: the cost fell by less than
/// [`tol::IK_STALL_REL`] over its last [`tol::IK_STALL_ITERATIONS`]
/// iterations (a narrow valley at a nonzero minimum, the arm stretched
/// toward a point beyond its reach), as opposed to one still converging.
fn stalled(s: &crate::nlls::Summary) -> bool {
    let it = &s.iterations;
    let k = tol::IK_STALL_ITERATIONS;
    it.len() > k && {
        let before = it[it.len() - 1 - k].cost;
        before - s.final_cost <= tol::IK_STALL_REL * before
    }
}

/// `goal − p` as the IK's residual of a position.
fn position_residual(p: Option<Vec3>, goal: &Vec3) -> Option<[f64; 3]> {
    let e = p? - goal;
    Some([e.x, e.y, e.z])
}

/// Compensates one desired position `desired_base` (base frame, mm) of
/// target `name`, from the seed `q_seed` (physical joint values), solved to
/// convergence ([`solve_ik`]); the caller calls it unreachable beyond its
/// tolerance.
pub fn compensate(model: &Model, reg: &Registration, name: &str, desired_base: &Vec3, q_seed: &[f64]) -> Result<Compensation> {
    compensate_approach(model, reg, name, desired_base, q_seed, &[], None)
}

/// [`compensate`] with each joint's approach sign `dir` (±1, 0; empty: 0)
/// for a `direction` term, at time `time` of the calibration run's clock
/// for a drift model (None: the run's end, as verify predicts).
///
/// The calibrated model is inverted whole: its terms, its curve tables
/// (continued at their range's ends while the solve searches, so that a
/// solution outside a table's calibrated range is found and flagged by
/// [`compensate_row_approach`] rather than lost as unreachable) and the
/// tracker's drift (the desired position is in the base frame the nominal
/// registration ties to the tracker; the calibrated chain's point reaches
/// it through the drift's transform at `time`). A `commanded` blend needs
/// no inversion: the joint values written are the commands, and the
/// reading a controller reaches is the command, so `c − q` is zero.
pub fn compensate_approach(
    model: &Model,
    reg: &Registration,
    name: &str,
    desired_base: &Vec3,
    q_seed: &[f64],
    dir: &[f64],
    time: Option<f64>,
) -> Result<Compensation> {
    let t = reg
        .names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| Error::Unidentifiable(format!("target '{name}' is not in the result's nominal registration")))?;
    let goal = (reg.tracker_from_base * Point3::from(*desired_base)).coords;
    let tcp = model.targets.iter().find(|(n, _)| n == name).map(|x| x.1);
    let (m, d) = (model.clone(), dir.to_vec());
    let f = move |q: &[f64]| {
        let y = m.thetas(q, &d, None, true).zip(tcp).map(|(th, t)| m.drifted(time, m.chain.predict(&th, &t)));
        position_residual(y, &goal)
    };
    let ik = solve_ik(f, q_seed, tol::IK_MAX_ITERATIONS)
        .ok_or_else(|| Error::Degenerate(format!("target '{name}': the model cannot be evaluated")))?;
    let filtered_w = reg
        .predict(&ik.q, t)
        .ok_or_else(|| Error::Unidentifiable(format!("target '{name}' has no flange position in the registration")))?;
    let filtered = (reg.tracker_from_base.inverse() * Point3::from(filtered_w)).coords;
    Ok(Compensation { q: ik.q, filtered, residual: ik.residual, iterations: ik.iterations, converged: ik.converged })
}

/// The nominal model's inverse kinematics for a desired base-frame position
/// (the seed a controller would use), from `q0`: the joint values when the
/// solve converged (reached or not: the caller tests the residual).
pub fn nominal_ik(reg: &Registration, t: usize, desired_base: &Vec3, q0: &[f64]) -> Option<Vec<f64>> {
    nominal_ik_within(reg, t, desired_base, q0, tol::IK_MAX_ITERATIONS)
}

/// [`nominal_ik`] with at most `max_iterations` LM iterations a stage (a
/// position out of reach crawls to the limit in both stages).
pub fn nominal_ik_within(reg: &Registration, t: usize, desired_base: &Vec3, q0: &[f64], max_iterations: usize) -> Option<Vec<f64>> {
    let goal = (reg.tracker_from_base * Point3::from(*desired_base)).coords;
    let nominal = NominalTcp { chain: reg.chain_base.clone(), flange_zero: reg.flange_zero, tracker_from_base: reg.tracker_from_base };
    let tcp = reg.targets_flange.get(t).copied().flatten()?;
    let f = move |q: &[f64]| position_residual(Some(nominal.point(q, &tcp)), &goal);
    solve_ik(f, q0, max_iterations).map(|r| r.q)
}

/// The nominal model's flange as a registration holds it (what the IK's
/// cost owns: nlls residuals are `'static`).
#[derive(Clone, Debug)]
struct NominalTcp {
    chain: crate::kin::Chain,
    flange_zero: crate::geom::Motion,
    tracker_from_base: crate::geom::Motion,
}

impl NominalTcp {
    /// A point given in the flange frame at physical `q`, tracker frame (what [`Registration::predict`] computes).
    fn point(&self, q: &[f64], p_flange: &Vec3) -> Vec3 {
        let f = self.chain.forward(q) * self.flange_zero;
        (self.tracker_from_base * f * Point3::from(*p_flange)).coords
    }
}

/// What became of one desired position.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowStatus {
    /// Reached within the tolerance, inside the limits, away from singularities.
    Ok,
    /// The calibrated model cannot put the target there (residual beyond the tolerance).
    Unreachable,
    /// Reached, but the position Jacobian's smallest singular value is below
    /// the threshold: joint values amplify position errors (a wrist, elbow or
    /// shoulder singularity).
    NearSingularity,
    /// Reached only with a joint beyond its `[[limits]]` (revolute joints are
    /// first tried a full turn either way).
    OutsideLimits,
    /// Not reached, and the solve ran out of iterations before converging
    /// (it may be reachable from another seed).
    NotConverged,
    /// Reached only with a joint outside a curve table's calibrated range
    /// (the tables are never extrapolated: the joint values are the
    /// continuation's, the message names the joint and the range).
    OutsideTableRange,
}

impl RowStatus {
    pub fn name(self) -> &'static str {
        match self {
            RowStatus::Ok => "ok",
            RowStatus::Unreachable => "unreachable",
            RowStatus::NearSingularity => "near-singularity",
            RowStatus::OutsideLimits => "outside-limits",
            RowStatus::NotConverged => "not-converged",
            RowStatus::OutsideTableRange => "outside-table-range",
        }
    }
}

/// The smallest singular value of the 3×n position Jacobian of target
/// `name` at `q` (mm per rad, or per mm for prismatic columns), by central
/// differences; the third one (a position has three directions).
pub fn position_sigma_min(model: &Model, name: &str, q: &[f64]) -> Option<f64> {
    // tables continued at their ends (the row is flagged there), no drift
    // (a rigid motion of the tracker frame leaves the singular values)
    let t = model.targets.iter().find(|(n, _)| n == name)?.1;
    let n = q.len();
    let h = tol::SINGULARITY_FD_STEP;
    let mut j = DMatrix::zeros(3, n);
    for k in 0..n {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[k] += h;
        qm[k] -= h;
        let at = |q: &[f64]| model.thetas(q, &[], None, true).map(|th| model.chain.predict(&th, &t));
        let d = (at(&qp)? - at(&qm)?) / (2.0 * h);
        j.set_column(k, &d);
    }
    let sv = j.singular_values();
    let mut v: Vec<f64> = sv.iter().copied().collect();
    v.sort_by(|a, b| b.total_cmp(a));
    Some(if v.len() >= 3 { v[2] } else { 0.0 })
}

/// Brings revolute joint values into `limits` by whole turns where that
/// helps (the same pose); returns whether every joint is inside its limits.
pub fn fit_limits(q: &mut [f64], kinds: &[crate::kin::JointKind], limits: &[Option<super::JointLimit>]) -> bool {
    let tau = std::f64::consts::TAU;
    let mut inside = true;
    for (j, v) in q.iter_mut().enumerate() {
        let Some(l) = limits.get(j).copied().flatten() else { continue };
        if kinds[j] == crate::kin::JointKind::Revolute {
            for shift in [0.0, -tau, tau, -2.0 * tau, 2.0 * tau] {
                let c = *v + shift;
                if c >= l.min && c <= l.max {
                    *v = c;
                    break;
                }
            }
        }
        inside &= *v >= l.min && *v <= l.max;
    }
    inside
}

/// The answer for one desired position ([`compensate_row`]).
#[derive(Clone, Debug)]
pub struct RowResult {
    pub status: RowStatus,
    /// The solution when reached (status ok, near-singularity or
    /// outside-limits; revolute values moved into the limits by whole turns
    /// where that helps); None when unreachable.
    pub solution: Option<Compensation>,
    /// The position Jacobian's smallest singular value at the solution (mm per rad).
    pub sigma_min: Option<f64>,
    /// ‖calibrated prediction − desired‖ of the best solve (mm), also when
    /// unreachable; None when the model cannot be evaluated there.
    pub residual: Option<f64>,
    /// Status outside-table-range: which joint, its value and the table's
    /// calibrated range (degrees or mm).
    pub message: Option<String>,
}

/// One row of `axcal compensate` (the CLI and the Python module): target
/// `t` (index into `reg.names`, name `name`) to `desired_base` (mm, base
/// frame), from `seed` (physical joint values, coupling applied) or else
/// the nominal inverse kinematics from home; reached when the residual is
/// within `tol_mm`; near a singularity when the position Jacobian's
/// smallest singular value is below `singular` (mm per rad). A solution
/// that is not finite is no solution (a degenerate model).
#[allow(clippy::too_many_arguments)]
pub fn compensate_row(
    model: &Model,
    reg: &Registration,
    robot: &super::Robot,
    t: usize,
    name: &str,
    desired_base: &Vec3,
    seed: Option<&[f64]>,
    tol_mm: f64,
    singular: f64,
) -> RowResult {
    compensate_row_approach(model, reg, robot, t, name, desired_base, seed, (&[], None), tol_mm, singular)
}

/// [`compensate_row`] with each joint's approach sign `dir` (±1, 0; empty:
/// 0) and the row's time on the calibration run's clock for a drift model
/// (None: the run's end): `(dir, time)`.
#[allow(clippy::too_many_arguments)]
pub fn compensate_row_approach(
    model: &Model,
    reg: &Registration,
    robot: &super::Robot,
    t: usize,
    name: &str,
    desired_base: &Vec3,
    seed: Option<&[f64]>,
    (dir, time): (&[f64], Option<f64>),
    tol_mm: f64,
    singular: f64,
) -> RowResult {
    let seed = match seed {
        Some(q) => q.to_vec(),
        None => nominal_ik(reg, t, desired_base, &robot.home_q).unwrap_or_else(|| robot.home_q.clone()),
    };
    let c = compensate_approach(model, reg, name, desired_base, &seed, dir, time)
        .ok()
        .filter(|c| c.residual.is_finite() && c.q.iter().chain(c.filtered.iter()).all(|v| v.is_finite()));
    match c {
        Some(mut c) if c.residual <= tol_mm => {
            let inside = fit_limits_tables(model, &mut c.q, robot);
            let smin = position_sigma_min(model, name, &c.q).unwrap_or(0.0);
            let message = model.out_of_range(&c.q);
            let status = if message.is_some() {
                RowStatus::OutsideTableRange
            } else if !inside {
                RowStatus::OutsideLimits
            } else if smin < singular {
                RowStatus::NearSingularity
            } else {
                RowStatus::Ok
            };
            RowResult { status, residual: Some(c.residual), solution: Some(c), sigma_min: Some(smin), message }
        }
        Some(c) => {
            let status = if c.converged { RowStatus::Unreachable } else { RowStatus::NotConverged };
            RowResult { status, residual: Some(c.residual), solution: None, sigma_min: None, message: None }
        }
        None => RowResult { status: RowStatus::Unreachable, residual: None, solution: None, sigma_min: None, message: None },
    }
}

/// [`fit_limits`] that keeps a joint with a curve table where the solve
/// put it: a table is a function of the reading itself, so a whole turn
/// moves the reading along (or off) the table and changes the correction
/// (a periodic table is unchanged by it, and takes the turn).
pub fn fit_limits_tables(model: &Model, q: &mut [f64], robot: &super::Robot) -> bool {
    let solved = q.to_vec();
    fit_limits(q, &robot.joints, &robot.limits);
    if let Some(c) = &model.curves {
        for t in c.tables.iter().filter(|t| !t.curve.periodic) {
            q[t.curve.joint] = solved[t.curve.joint];
        }
    }
    q.iter().enumerate().all(|(j, v)| robot.limits.get(j).copied().flatten().is_none_or(|l| *v >= l.min && *v <= l.max))
}
