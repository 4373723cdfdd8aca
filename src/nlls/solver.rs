//! Levenberg–Marquardt with Schur elimination (docs/theory.md §7).
//!
//! Each iteration solves `(H + μD) δ = −g` with `H = J̃ᵀJ̃`, `g = J̃ᵀr̃` from the
//! loss-corrected, whitened residuals, `D = diag(H)` clamped to
//! `[min_diagonal, max_diagonal]`. Eliminated blocks `e` (one per pose, say)
//! are removed first: with `H = [[A, B], [Bᵀ, C]]`, `C` block-diagonal,
//! `S = A − Σ_e B_e C_e⁻¹ B_eᵀ`, `S δ_G = −g_G + Σ_e B_e C_e⁻¹ g_e`,
//! `δ_e = C_e⁻¹(−g_e − B_eᵀ δ_G)`. The reduced system is solved by Cholesky
//! (faer), falling back to an eigen-decomposition pseudo-inverse when it is
//! rank deficient. μ follows Nielsen: on success μ ← μ·max(1/3, 1 − (2ρ−1)³),
//! ν ← 2; on failure μ ← μν, ν ← 2ν (ρ: actual over predicted decrease).

use super::layout::{Layout, Slot};
use super::normal::Normal;
use super::options::{Iteration, LinearSolver, Options, Summary, Termination};
use super::problem::Problem;
use super::schur::{gradient_max, quad, solve_step, Damping, Step};
use super::values::Values;
use crate::error::Result;
use crate::tol;
use std::time::{Duration, Instant};

/// Runs LM on `problem` from its current values; writes the final values back.
///
/// ```
/// use axcal::nlls::{solve, CostFunction, Loss, Manifold, Options, Problem, Whitening};
/// struct Line { x: f64, y: f64 } // y = a x + b
/// impl CostFunction for Line {
///     fn num_residuals(&self) -> usize { 1 }
///     fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
///         r[0] = p[0][0] * self.x + p[0][1] - self.y;
///         if let Some(j) = j { j[0][0] = self.x; j[0][1] = 1.0; }
///         true
///     }
/// }
/// let mut pb = Problem::new();
/// let ab = pb.add_parameter_block(&[0.0, 0.0], Manifold::Euclidean(2));
/// for (x, y) in [(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)] {
///     pb.add_residual_block(Box::new(Line { x, y }), &[ab], Loss::Trivial, Whitening::None);
/// }
/// let summary = solve(&mut pb, &Options::default()).unwrap();
/// assert!(summary.converged());
/// assert!((pb.values(ab)[0] - 2.0).abs() < 1e-12 && (pb.values(ab)[1] - 1.0).abs() < 1e-12);
/// ```
pub fn solve(problem: &mut Problem, opts: &Options) -> Result<Summary> {
    solve_keeping(problem, opts).map(|(s, _)| s)
}

/// What a solve leaves for a covariance of the same problem
/// ([`super::covariance_with`]): its layout and the cost and normal
/// equations at the final values (none after a numerical failure or a last
/// step taken on the cost alone, unless `Options::linearise_at_solution`),
/// and those values, so that a covariance of a problem whose values have
/// changed since does not use them.
pub struct Solved {
    pub(crate) layout: Layout,
    pub(crate) last: Option<(f64, Normal)>,
    pub(crate) values: Vec<f64>,
}

impl Solved {
    /// Whether the last linearisation was kept (the covariance then needs
    /// no evaluation of the problem but the profiled singular values').
    pub fn has_linearisation(&self) -> bool {
        self.last.is_some()
    }
}

/// [`solve`], keeping the layout and the last linearisation, which a
/// covariance at the solution needs: `covariance_with(&problem,
/// Some(&solved), opts)` then forms no Jacobian again (with
/// `Options::linearise_at_solution` the solve always ends linearised).
/// The calibration's refinement uses it for every fit it reports σ's of.
///
/// ```
/// use axcal::nlls::{covariance, covariance_with, solve_keeping, CostFunction, CovarianceOptions, Loss, Manifold, Options, Problem, Whitening};
/// struct Line { x: f64, y: f64 } // y = a x + b
/// impl CostFunction for Line {
///     fn num_residuals(&self) -> usize { 1 }
///     fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
///         r[0] = p[0][0] * self.x + p[0][1] - self.y;
///         if let Some(j) = j { j[0][0] = self.x; j[0][1] = 1.0; }
///         true
///     }
/// }
/// let mut pb = Problem::new();
/// let ab = pb.add_parameter_block(&[0.0, 0.0], Manifold::Euclidean(2));
/// for (x, y) in [(0.0, 1.1), (1.0, 2.9), (2.0, 5.05), (3.0, 7.0)] {
///     pb.add_residual_block(Box::new(Line { x, y }), &[ab], Loss::Trivial, Whitening::None);
/// }
/// let opts = Options { linearise_at_solution: true, ..Options::default() };
/// let (summary, solved) = solve_keeping(&mut pb, &opts).unwrap();
/// assert!(summary.converged() && solved.has_linearisation());
/// let kept = covariance_with(&pb, Some(&solved), &CovarianceOptions::default()).unwrap();
/// let fresh = covariance(&pb, &CovarianceOptions::default()).unwrap();
/// assert!((&kept.matrix - &fresh.matrix).norm() <= 1e-12 * fresh.matrix.norm());
/// ```
pub fn solve_keeping(problem: &mut Problem, opts: &Options) -> Result<(Summary, Solved)> {
    let mut run = LmRun::start(problem, opts)?;
    let mut iter = 1;
    while !run.done && iter <= opts.max_iterations {
        run.step(problem, opts, iter);
        iter += 1;
    }
    Ok(run.finish_keeping(problem))
}

/// Nielsen's damping strategy: μ shrinks after a good step by
/// `max(1/3, 1 − (2ρ − 1)³)` and grows after a rejected one by ν, which
/// doubles with every rejection in a row.
#[derive(Clone, Debug)]
pub(crate) struct Damper {
    pub mu: f64,
    nu: f64,
}

impl Damper {
    /// ν after an accepted step (Nielsen 1999).
    const NU_RESET: f64 = 2.0;
    /// The most μ shrinks after one step (a perfect model, ρ = 1).
    const MAX_SHRINK: f64 = 1.0 / 3.0;

    pub fn new(initial_trust_radius: f64) -> Damper {
        Damper { mu: 1.0 / initial_trust_radius, nu: Self::NU_RESET }
    }

    /// A step with actual over predicted decrease `rho` was accepted.
    pub fn step_accepted(&mut self, rho: f64) {
        self.mu *= Self::MAX_SHRINK.max(1.0 - (2.0 * rho - 1.0).powi(3));
        self.nu = Self::NU_RESET;
    }

    /// A step was rejected (or could not be solved): false once μ passes
    /// [`tol::MU_MAX`] (no acceptable step is left).
    pub fn step_rejected(&mut self) -> bool {
        self.mu *= self.nu;
        self.nu *= 2.0;
        self.mu <= tol::MU_MAX
    }
}

/// One Levenberg–Marquardt run, iteration by iteration: [`solve`] drives it
/// in a loop, [`super::ArgminLm`] through argmin's `Executor`.
#[derive(Clone)]
pub struct LmRun {
    layout: Layout,
    x: Values,
    x_new: Values,
    pub(crate) cost: f64,
    normal: Normal,
    pub(crate) damper: Damper,
    pub(crate) gmax: f64,
    pub(crate) summary: Summary,
    start: Instant,
    /// `normal` is not at `x` (the last step converged without a Jacobian).
    normal_stale: bool,
    /// The run has stopped (`summary.termination` says why).
    pub done: bool,
}

/// What an [`LmRun`] needs to continue where it was, apart from what the
/// problem gives (the layout, and the linearisation at `x`, formed again on
/// resuming): a file checkpoint's content.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct RunSnapshot {
    /// Every block's values, flattened block after block.
    #[serde(with = "super::serde_num::floats")]
    pub x: Vec<f64>,
    #[serde(with = "super::serde_num::float")]
    pub cost: f64,
    #[serde(with = "super::serde_num::float")]
    pub mu: f64,
    #[serde(with = "super::serde_num::float")]
    pub nu: f64,
    #[serde(rename = "gradient_max", with = "super::serde_num::float")]
    pub gmax: f64,
    pub summary: Summary,
    /// Time spent before the snapshot.
    #[serde(with = "super::serde_num::duration")]
    pub elapsed: Duration,
    pub normal_stale: bool,
    pub done: bool,
}

/// How a trial point was evaluated: its cost, and its linearisation when it
/// was linearised straight away.
struct Trial {
    cost: Option<f64>,
    linearised: Option<Option<(f64, Normal)>>,
    /// Predicted to be the converging last step: evaluated on the cost alone.
    likely_last: bool,
}

impl LmRun {
    /// Linearises at the problem's current values.
    pub fn start(problem: &Problem, opts: &Options) -> Result<LmRun> {
        opts.validate()?;
        let start = Instant::now();
        let layout = problem.layout(opts.linear_solver == LinearSolver::Schur)?;
        let x = problem.values.clone();
        let mut summary = Summary {
            initial_cost: f64::NAN,
            final_cost: f64::NAN,
            iterations: vec![],
            termination: Termination::MaxIterations,
            residual_evaluations: 0,
            jacobian_evaluations: 1,
            linear_solver_requested: opts.linear_solver,
            linear_solver_used: opts.linear_solver,
            rank_deficient_solves: 0,
            num_residuals: problem.scalar_residual_count(),
            num_parameters: layout.n_free(),
            num_eliminated_parameters: layout.n_elim,
            total_time: Duration::ZERO,
        };
        let damper = Damper::new(opts.initial_trust_radius);
        let x_new = x.clone();
        let Some((cost, normal)) = problem.normal(&layout, &x) else {
            summary.termination = Termination::NumericalFailure("a residual could not be evaluated at the initial point".into());
            let normal = Normal::new(&layout);
            return Ok(LmRun {
                layout,
                x,
                x_new,
                cost: f64::NAN,
                normal,
                damper,
                gmax: f64::NAN,
                summary,
                start,
                normal_stale: false,
                done: true,
            });
        };
        summary.initial_cost = cost;
        summary.final_cost = cost;
        let gmax = gradient_max(&normal);
        let mut run = LmRun { layout, x, x_new, cost, normal, damper, gmax, summary, start, normal_stale: false, done: false };
        if run.layout.n_free() == 0 {
            run.stop(Termination::NoParameters);
            return Ok(run);
        }
        run.record(0, cost, 0.0, gmax, 0.0, 0.0, true);
        if gmax <= opts.gradient_tolerance {
            run.stop(Termination::GradientTolerance);
        }
        Ok(run)
    }

    /// The run's resumable state.
    pub(crate) fn snapshot(&self) -> RunSnapshot {
        RunSnapshot {
            x: self.flat_values(),
            cost: self.cost,
            mu: self.damper.mu,
            nu: self.damper.nu,
            gmax: self.gmax,
            summary: self.summary.clone(),
            elapsed: self.start.elapsed(),
            normal_stale: self.normal_stale,
            done: self.done,
        }
    }

    /// The run of `snap` on `problem` (the problem the snapshot was taken
    /// of: same structure, constant values and data). A run not yet done is
    /// linearised again at its values, and that linearisation's cost and
    /// gradient must equal the snapshot's bit for bit, else the problem's
    /// data differ from the snapshot's and the run is refused. Continuing
    /// it then repeats the uninterrupted run's iterations exactly.
    pub(crate) fn restore(problem: &Problem, opts: &Options, snap: RunSnapshot) -> std::result::Result<LmRun, String> {
        opts.validate().map_err(|e| e.to_string())?;
        let layout = problem.layout(opts.linear_solver == LinearSolver::Schur).map_err(|e| e.to_string())?;
        let mut x = problem.values.clone();
        if snap.x.len() != x.flat().len() {
            return Err(format!("it holds {} parameter values, this problem has {}", snap.x.len(), x.flat().len()));
        }
        let mut at = 0;
        for (bi, slot) in layout.slots.iter().enumerate() {
            let n = x[bi].len();
            let saved = &snap.x[at..at + n];
            if matches!(slot, Slot::Const) {
                if saved.iter().zip(&x[bi]).any(|(a, b)| a.to_bits() != b.to_bits()) {
                    return Err(format!("constant parameter block {bi} has other values than in this problem"));
                }
            } else {
                x[bi].copy_from_slice(saved);
            }
            at += n;
        }
        let (normal, normal_stale) = if snap.done {
            // A finished run only hands out its values and summary; its cost
            // (the same sum as the linearisation's) still tells other data.
            let cost = problem.cost_at(&layout, &x);
            if snap.cost.is_finite() && cost.map(f64::to_bits) != Some(snap.cost.to_bits()) {
                return Err(format!(
                    "at its values this problem's cost is {:e}, the checkpoint recorded {:e}: the data differ",
                    cost.unwrap_or(f64::NAN),
                    snap.cost
                ));
            }
            (Normal::new(&layout), true)
        } else {
            let Some((cost, normal)) = problem.normal(&layout, &x) else {
                return Err("a residual cannot be evaluated at its values in this problem".into());
            };
            let gmax = gradient_max(&normal);
            if cost.to_bits() != snap.cost.to_bits() || gmax.to_bits() != snap.gmax.to_bits() {
                return Err(format!(
                    "at its values this problem's cost is {cost:e} and max |gradient| {gmax:e}, the checkpoint recorded {:e} and {:e}: the data differ",
                    snap.cost, snap.gmax
                ));
            }
            (normal, snap.normal_stale)
        };
        let start = Instant::now().checked_sub(snap.elapsed).unwrap_or_else(Instant::now);
        Ok(LmRun {
            layout,
            x_new: x.clone(),
            x,
            cost: snap.cost,
            normal,
            damper: Damper { mu: snap.mu, nu: snap.nu },
            gmax: snap.gmax,
            summary: snap.summary,
            start,
            normal_stale,
            done: snap.done,
        })
    }

    fn stop(&mut self, why: Termination) {
        self.summary.termination = why;
        self.done = true;
    }

    #[allow(clippy::too_many_arguments)]
    fn record(&mut self, iteration: usize, cost: f64, cost_change: f64, gmax: f64, step_norm: f64, rho: f64, accepted: bool) {
        self.summary.iterations.push(Iteration {
            iteration,
            cost,
            cost_change,
            gradient_max_norm: gmax,
            step_norm,
            mu: self.damper.mu,
            relative_decrease: rho,
            accepted,
            time: self.start.elapsed(),
        });
    }

    /// One iteration (numbered `iter`): a step accepted or rejected.
    pub fn step(&mut self, problem: &Problem, opts: &Options, iter: usize) {
        if self.done {
            return;
        }
        if opts.max_time.is_some_and(|t| self.start.elapsed() > t) {
            self.stop(Termination::MaxTime);
            return;
        }
        let damping = Damping::Lm { mu: self.damper.mu, min_diagonal: opts.min_diagonal, max_diagonal: opts.max_diagonal };
        let Some(mut step) = solve_step(&self.normal, &self.layout, damping) else {
            if !self.damper.step_rejected() {
                self.stop(Termination::NumericalFailure("the linear system could not be solved".into()));
            }
            return;
        };
        // held coordinates do not move: -0.0, so that x + δ is x bit for bit (also x = -0.0)
        for &i in &self.layout.held {
            step.dg[i] = -0.0;
        }
        self.summary.rank_deficient_solves += step.deficient as usize;
        let step_norm = (step.dg.norm_squared() + step.de.iter().map(|d| d * d).sum::<f64>()).sqrt();
        if step_norm <= opts.parameter_tolerance * (self.free_norm() + opts.parameter_tolerance) {
            self.stop(Termination::ParameterTolerance);
            return;
        }
        self.move_to_trial(problem, &step);
        let model = self.predicted_decrease(&step);
        let trial = self.evaluate_trial(problem, opts, model);
        let (accepted, rho) = match trial.cost {
            Some(c) if model > 0.0 => {
                let r = (self.cost - c) / model;
                (r > opts.min_relative_decrease, r)
            }
            Some(c) if c < self.cost => (true, 1.0),
            _ => (false, f64::NEG_INFINITY),
        };
        if accepted {
            self.accept(problem, opts, iter, trial, rho, step_norm);
        } else {
            let ok = self.damper.step_rejected();
            self.record(iter, self.cost, 0.0, self.gmax, step_norm, rho, false);
            if !ok {
                self.stop(Termination::TrustRegionTooSmall);
            }
        }
        if !self.done && iter >= opts.max_iterations {
            self.summary.termination = Termination::MaxIterations;
        }
    }

    /// ‖x‖ over the free blocks.
    fn free_norm(&self) -> f64 {
        self.x
            .iter()
            .zip(&self.layout.slots)
            .filter(|(_, s)| !matches!(s, Slot::Const))
            .map(|(v, _)| v.iter().map(|a| a * a).sum::<f64>())
            .sum::<f64>()
            .sqrt()
    }

    /// `x_new = x ⊞ δ`.
    fn move_to_trial(&mut self, problem: &Problem, step: &Step) {
        for (bi, b) in problem.params.iter().enumerate() {
            match self.layout.slots[bi] {
                Slot::Const => {}
                Slot::Global { off, t } => b.manifold.plus(&self.x[bi], &step.dg.as_slice()[off..off + t], &mut self.x_new[bi]),
                Slot::Elim { e, t } => {
                    let o = self.normal.ge_off[e];
                    b.manifold.plus(&self.x[bi], &step.de[o..o + t], &mut self.x_new[bi])
                }
            }
        }
    }

    /// The decrease the quadratic model predicts, `−(gᵀδ + ½ δᵀHδ)`.
    fn predicted_decrease(&self, step: &Step) -> f64 {
        let n = &self.normal;
        let g_dot: f64 =
            n.g.iter().zip(step.dg.iter()).map(|(a, b)| a * b).sum::<f64>() + n.ge.iter().zip(&step.de).map(|(a, b)| a * b).sum::<f64>();
        -(g_dot + 0.5 * quad(n, &self.layout, step))
    }

    /// The trial point's cost. LM steps here are nearly always accepted, so
    /// the trial point is linearised straight away (its cost is the same sum,
    /// bit for bit), saving a separate cost pass per step; except a step
    /// predicted to change the cost by less than the function tolerance,
    /// most likely the last, which needs no Jacobian.
    fn evaluate_trial(&mut self, problem: &Problem, opts: &Options, model: f64) -> Trial {
        self.summary.residual_evaluations += 1;
        let likely_last = !opts.linearise_at_solution && model >= 0.0 && model <= opts.function_tolerance * self.cost;
        if likely_last {
            let cost = problem.cost_at(&self.layout, &self.x_new);
            return Trial { cost, linearised: None, likely_last };
        }
        self.summary.jacobian_evaluations += 1;
        let lin = problem.normal(&self.layout, &self.x_new);
        Trial { cost: lin.as_ref().map(|(c, _)| *c), linearised: Some(lin), likely_last }
    }

    fn accept(&mut self, problem: &Problem, opts: &Options, iter: usize, trial: Trial, rho: f64, step_norm: f64) {
        let c = trial.cost.expect("an accepted step has a cost");
        let change = self.cost - c;
        self.damper.step_accepted(rho);
        std::mem::swap(&mut self.x, &mut self.x_new);
        self.cost = c;
        let converged = change.abs() <= opts.function_tolerance * c;
        if trial.likely_last && converged {
            // Converged: the linearisation stays at the previous point.
            self.normal_stale = true;
            self.record(iter, c, change, f64::NAN, step_norm, rho, true);
            self.stop(Termination::FunctionTolerance);
            return;
        }
        let lin = trial.linearised.unwrap_or_else(|| {
            self.summary.jacobian_evaluations += 1;
            problem.normal(&self.layout, &self.x)
        });
        let Some((_, normal)) = lin else {
            self.stop(Termination::NumericalFailure("a Jacobian could not be evaluated".into()));
            return;
        };
        self.normal = normal;
        self.gmax = gradient_max(&self.normal);
        self.record(iter, c, change, self.gmax, step_norm, rho, true);
        if converged {
            self.stop(Termination::FunctionTolerance);
        } else if self.gmax <= opts.gradient_tolerance {
            self.stop(Termination::GradientTolerance);
        }
    }

    /// The current values, flattened block after block.
    pub fn flat_values(&self) -> Vec<f64> {
        self.x.flat().to_vec()
    }

    /// μ now.
    pub fn mu(&self) -> f64 {
        self.damper.mu
    }

    /// Writes the final values into the problem and returns the summary.
    pub fn finish(self, problem: &mut Problem) -> Summary {
        self.finish_keeping(problem).0
    }

    pub(crate) fn finish_keeping(mut self, problem: &mut Problem) -> (Summary, Solved) {
        problem.values = self.x;
        self.summary.final_cost = if self.cost.is_finite() { self.cost } else { self.summary.final_cost };
        self.summary.total_time = self.start.elapsed();
        // `normal` is the linearisation at the final values except after a
        // numerical failure (a step accepted whose Jacobian failed).
        let valid = !matches!(self.summary.termination, Termination::NumericalFailure(_)) && self.cost.is_finite() && !self.normal_stale;
        let last = valid.then_some((self.cost, self.normal));
        let values = problem.values.flat().to_vec();
        (self.summary, Solved { layout: self.layout, last, values })
    }
}
