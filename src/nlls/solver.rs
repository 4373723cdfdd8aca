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
use super::normal::{cost_with, normal_with, Kernel, Normal};
use super::problem::{Problem, Values};
use super::schur::{gradient_max, quad, solve_schur};
use crate::error::{Error, Result};
use std::time::{Duration, Instant};

/// How the linear system of each iteration is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinearSolver {
    /// Eliminate the blocks marked for elimination, then Cholesky on the reduced system.
    Schur,
    /// One dense system over every free parameter (for testing, small problems).
    Dense,
}

/// Solver options. `Options::default()` suits the calibration problems.
#[derive(Clone, Debug)]
pub struct Options {
    pub max_iterations: usize,
    pub max_time: Option<Duration>,
    /// Stop when |Δcost| ≤ function_tolerance · cost. With the default 1e-8
    /// the remaining cost decrease ½δᵀHδ ≤ 1e-8·cost ≈ 1e-8·m/2 (σ² units)
    /// puts the parameters within 1e-4·√m of their own σ of the minimum:
    /// 0.5 % of σ for m = 2,160 residuals, negligible against σ itself.
    /// (Ceres' default is 1e-6.)
    pub function_tolerance: f64,
    /// Stop when max |g| ≤ gradient_tolerance.
    pub gradient_tolerance: f64,
    /// Stop when ‖δ‖ ≤ parameter_tolerance · (‖x‖ + parameter_tolerance).
    pub parameter_tolerance: f64,
    /// μ₀ = 1 / initial_trust_radius.
    pub initial_trust_radius: f64,
    pub min_diagonal: f64,
    pub max_diagonal: f64,
    /// A step is accepted when actual/predicted decrease exceeds this.
    pub min_relative_decrease: f64,
    pub linear_solver: LinearSolver,
    /// Linearise residual blocks in parallel (rayon). The blocks are summed
    /// in a fixed chunk order either way, so results are bit-identical to
    /// the serial run; worth it from a few thousand residual blocks.
    pub parallel: bool,
    /// Always end linearised at the solution (a covariance follows and can
    /// use it). Otherwise a kernel-linearised run may take its converging
    /// last step on the cost alone.
    pub linearise_at_solution: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iterations: 100,
            max_time: None,
            function_tolerance: 1e-8,
            gradient_tolerance: 1e-12,
            parameter_tolerance: 1e-12,
            initial_trust_radius: 1e4,
            min_diagonal: 1e-6,
            max_diagonal: 1e32,
            min_relative_decrease: 1e-3,
            linear_solver: LinearSolver::Schur,
            parallel: false,
            linearise_at_solution: false,
        }
    }
}

impl Options {
    pub fn validate(&self) -> Result<()> {
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        let ok = self.max_iterations > 0
            && non_negative(self.function_tolerance)
            && non_negative(self.gradient_tolerance)
            && non_negative(self.parameter_tolerance)
            && self.initial_trust_radius.is_finite()
            && self.initial_trust_radius > 0.0
            && self.min_diagonal > 0.0
            && self.max_diagonal >= self.min_diagonal
            && (0.0..1.0).contains(&self.min_relative_decrease);
        if !ok {
            return Err(Error::Options(format!("nlls options out of range: {self:?}")));
        }
        Ok(())
    }
}

/// Why the solver stopped. Not converging is not an error: the last
/// parameters are kept.
#[derive(Clone, Debug, PartialEq)]
pub enum Termination {
    FunctionTolerance,
    GradientTolerance,
    ParameterTolerance,
    /// μ grew past 1e32 without an acceptable step: at a minimum to machine precision.
    TrustRegionTooSmall,
    MaxIterations,
    MaxTime,
    NoParameters,
    NumericalFailure(String),
}

impl Termination {
    pub fn converged(&self) -> bool {
        matches!(
            self,
            Termination::FunctionTolerance
                | Termination::GradientTolerance
                | Termination::ParameterTolerance
                | Termination::TrustRegionTooSmall
                | Termination::NoParameters
        )
    }
}

/// One row of the iteration table.
#[derive(Clone, Debug)]
pub struct Iteration {
    pub iteration: usize,
    pub cost: f64,
    pub cost_change: f64,
    /// At the iteration's point; NaN where the converging last step of a
    /// kernel-linearised problem needed no Jacobian.
    pub gradient_max_norm: f64,
    pub step_norm: f64,
    pub mu: f64,
    pub relative_decrease: f64,
    pub accepted: bool,
    pub time: Duration,
}

/// What the solver did.
#[derive(Clone, Debug)]
pub struct Summary {
    pub initial_cost: f64,
    pub final_cost: f64,
    pub iterations: Vec<Iteration>,
    pub termination: Termination,
    pub residual_evaluations: usize,
    pub jacobian_evaluations: usize,
    pub linear_solver_requested: LinearSolver,
    pub linear_solver_used: LinearSolver,
    /// Reduced systems solved by pseudo-inverse (rank deficient).
    pub rank_deficient_solves: usize,
    pub num_residuals: usize,
    pub num_parameters: usize,
    pub num_eliminated_parameters: usize,
    pub total_time: Duration,
}

impl Summary {
    pub fn converged(&self) -> bool {
        self.termination.converged()
    }

    /// A Ceres-style report: the iteration table and the totals.
    pub fn full_report(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>4} {:>14} {:>11} {:>10} {:>10} {:>9} {:>9} {:>10}",
            "iter", "cost", "cost_change", "|gradient|", "|step|", "mu", "rho", "time_ms"
        );
        for it in &self.iterations {
            let _ = writeln!(
                s,
                "{:>4} {:>14.6e} {:>11.3e} {:>10.3e} {:>10.3e} {:>9.2e} {:>9.2e} {:>10.3}{}",
                it.iteration,
                it.cost,
                it.cost_change,
                it.gradient_max_norm,
                it.step_norm,
                it.mu,
                it.relative_decrease,
                it.time.as_secs_f64() * 1e3,
                if it.accepted { "" } else { "  (rejected)" }
            );
        }
        let _ = writeln!(
            s,
            "residuals {} | parameters {} ({} eliminated)",
            self.num_residuals, self.num_parameters, self.num_eliminated_parameters
        );
        let _ = writeln!(
            s,
            "linear solver: requested {:?}, used {:?} ({} rank-deficient solves)",
            self.linear_solver_requested, self.linear_solver_used, self.rank_deficient_solves
        );
        let _ = writeln!(s, "cost: initial {:.6e}, final {:.6e}", self.initial_cost, self.final_cost);
        let _ = writeln!(
            s,
            "evaluations: {} residual, {} jacobian; time {:.3} ms",
            self.residual_evaluations,
            self.jacobian_evaluations,
            self.total_time.as_secs_f64() * 1e3
        );
        let _ = writeln!(s, "termination: {:?}", self.termination);
        s
    }
}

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
    solve_with(problem, None, opts)
}

/// [`solve`], linearising through a hand-written `kernel` of the same problem.
pub(crate) fn solve_with(problem: &mut Problem, kernel: Option<&dyn Kernel>, opts: &Options) -> Result<Summary> {
    solve_keeping(problem, kernel, opts).map(|(s, _)| s)
}

/// What a solve leaves for a covariance of the same problem: its layout and
/// the cost and normal equations at the final values (None after a
/// numerical failure).
pub(crate) struct Solved {
    pub layout: Layout,
    pub last: Option<(f64, Normal)>,
}

/// [`solve_with`], keeping the layout and the last linearisation (a
/// covariance at the solution needs exactly these).
pub(crate) fn solve_keeping(problem: &mut Problem, kernel: Option<&dyn Kernel>, opts: &Options) -> Result<(Summary, Solved)> {
    let mut run = LmRun::start_with(problem, kernel, opts)?;
    let mut iter = 1;
    while !run.done && iter <= opts.max_iterations {
        run.step_with(problem, kernel, opts, iter);
        iter += 1;
    }
    Ok(run.finish_keeping(problem))
}

/// One Levenberg–Marquardt run, iteration by iteration: [`solve`] drives it
/// in a loop, [`super::ArgminLm`] through argmin's `Executor`.
pub struct LmRun {
    layout: Layout,
    x: Values,
    x_new: Values,
    pub(crate) cost: f64,
    normal: Normal,
    pub(crate) mu: f64,
    nu: f64,
    pub(crate) gmax: f64,
    pub(crate) summary: Summary,
    start: Instant,
    /// `normal` is not at `x` (the last step converged without a Jacobian).
    normal_stale: bool,
    /// The run has stopped (`summary.termination` says why).
    pub done: bool,
}

impl LmRun {
    /// Linearises at the problem's current values.
    pub fn start(problem: &Problem, opts: &Options) -> Result<LmRun> {
        Self::start_with(problem, None, opts)
    }

    pub(crate) fn start_with(problem: &Problem, kernel: Option<&dyn Kernel>, opts: &Options) -> Result<LmRun> {
        opts.validate()?;
        let start = Instant::now();
        let layout = Layout::new(problem, opts.linear_solver == LinearSolver::Schur)?;
        let x = problem.values.clone();
        let num_residuals = problem.scalar_residual_count();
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
            num_residuals,
            num_parameters: layout.n_total(),
            num_eliminated_parameters: layout.n_elim,
            total_time: Duration::ZERO,
        };
        let mu = 1.0 / opts.initial_trust_radius;
        let x_new = x.clone();
        let Some((cost, normal)) = normal_with(problem, kernel, &layout, &x, opts.parallel) else {
            summary.termination = Termination::NumericalFailure("a residual could not be evaluated at the initial point".into());
            let normal = Normal::new(&layout);
            return Ok(LmRun {
                layout,
                x,
                x_new,
                cost: f64::NAN,
                normal,
                mu,
                nu: 2.0,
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
        let mut run = LmRun { layout, x, x_new, cost, normal, mu, nu: 2.0, gmax, summary, start, normal_stale: false, done: false };
        if run.layout.n_total() == 0 {
            run.summary.termination = Termination::NoParameters;
            run.done = true;
            return Ok(run);
        }
        run.summary.iterations.push(Iteration {
            iteration: 0,
            cost,
            cost_change: 0.0,
            gradient_max_norm: gmax,
            step_norm: 0.0,
            mu,
            relative_decrease: 0.0,
            accepted: true,
            time: start.elapsed(),
        });
        if gmax <= opts.gradient_tolerance {
            run.summary.termination = Termination::GradientTolerance;
            run.done = true;
        }
        Ok(run)
    }

    /// One iteration (numbered `iter`): a step accepted or rejected.
    pub fn step(&mut self, problem: &Problem, opts: &Options, iter: usize) {
        self.step_with(problem, None, opts, iter)
    }

    pub(crate) fn step_with(&mut self, problem: &Problem, kernel: Option<&dyn Kernel>, opts: &Options, iter: usize) {
        if self.done {
            return;
        }
        if opts.max_time.is_some_and(|t| self.start.elapsed() > t) {
            self.summary.termination = Termination::MaxTime;
            self.done = true;
            return;
        }
        let Some(step) = solve_schur(&self.normal, &self.layout, self.mu, opts) else {
            self.mu *= self.nu;
            self.nu *= 2.0;
            if self.mu > 1e32 {
                self.summary.termination = Termination::NumericalFailure("the linear system could not be solved".into());
                self.done = true;
            }
            return;
        };
        self.summary.rank_deficient_solves += step.deficient as usize;
        let step_norm = (step.dg.norm_squared() + step.de.iter().map(|d| d * d).sum::<f64>()).sqrt();
        let x_norm = self
            .x
            .iter()
            .zip(&self.layout.slots)
            .filter(|(_, s)| !matches!(s, Slot::Const))
            .map(|(v, _)| v.iter().map(|a| a * a).sum::<f64>())
            .sum::<f64>()
            .sqrt();
        if step_norm <= opts.parameter_tolerance * (x_norm + opts.parameter_tolerance) {
            self.summary.termination = Termination::ParameterTolerance;
            self.done = true;
            return;
        }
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
        let n = &self.normal;
        let g_dot: f64 =
            n.g.iter().zip(step.dg.iter()).map(|(a, b)| a * b).sum::<f64>() + n.ge.iter().zip(&step.de).map(|(a, b)| a * b).sum::<f64>();
        let model = -(g_dot + 0.5 * quad(n, &self.layout, &step));
        self.summary.residual_evaluations += 1;
        // A kernel linearises at the trial point straight away (its cost is
        // the same sum, bit for bit): LM steps here are nearly always
        // accepted, and this saves the separate cost pass of each. Not when
        // the step is predicted to change the cost by less than the function
        // tolerance: that one is most likely the last, and needs no Jacobian.
        let likely_last = kernel.is_some() && !opts.linearise_at_solution && model >= 0.0 && model <= opts.function_tolerance * self.cost;
        let speculative = if likely_last { None } else { kernel.map(|k| k.normal(&self.layout, &self.x_new)) };
        if speculative.is_some() {
            self.summary.jacobian_evaluations += 1;
        }
        let new_cost = match &speculative {
            Some(lin) => lin.as_ref().map(|(c, _)| *c),
            None => cost_with(problem, kernel, &self.layout, &self.x_new, opts.parallel),
        };
        let (accepted, ratio) = match new_cost {
            Some(c) if model > 0.0 => {
                let r = (self.cost - c) / model;
                (r > opts.min_relative_decrease, r)
            }
            Some(c) if c < self.cost => (true, 1.0),
            _ => (false, f64::NEG_INFINITY),
        };
        if accepted {
            let c = new_cost.expect("accepted");
            let change = self.cost - c;
            self.mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * ratio - 1.0).powi(3));
            self.nu = 2.0;
            std::mem::swap(&mut self.x, &mut self.x_new);
            self.cost = c;
            if likely_last && change.abs() <= opts.function_tolerance * c {
                // Converged: the linearisation stays at the previous point.
                self.normal_stale = true;
                self.summary.iterations.push(Iteration {
                    iteration: iter,
                    cost: c,
                    cost_change: change,
                    gradient_max_norm: f64::NAN,
                    step_norm,
                    mu: self.mu,
                    relative_decrease: ratio,
                    accepted: true,
                    time: self.start.elapsed(),
                });
                self.summary.termination = Termination::FunctionTolerance;
                self.done = true;
                return;
            }
            let lin = match speculative {
                Some(lin) => lin,
                None => {
                    self.summary.jacobian_evaluations += 1;
                    normal_with(problem, kernel, &self.layout, &self.x, opts.parallel)
                }
            };
            match lin {
                Some((_, nn)) => self.normal = nn,
                None => {
                    self.summary.termination = Termination::NumericalFailure("a Jacobian could not be evaluated".into());
                    self.done = true;
                    return;
                }
            }
            self.gmax = gradient_max(&self.normal);
            self.summary.iterations.push(Iteration {
                iteration: iter,
                cost: c,
                cost_change: change,
                gradient_max_norm: self.gmax,
                step_norm,
                mu: self.mu,
                relative_decrease: ratio,
                accepted: true,
                time: self.start.elapsed(),
            });
            if change.abs() <= opts.function_tolerance * c {
                self.summary.termination = Termination::FunctionTolerance;
                self.done = true;
            } else if self.gmax <= opts.gradient_tolerance {
                self.summary.termination = Termination::GradientTolerance;
                self.done = true;
            }
        } else {
            self.mu *= self.nu;
            self.nu *= 2.0;
            self.summary.iterations.push(Iteration {
                iteration: iter,
                cost: self.cost,
                cost_change: 0.0,
                gradient_max_norm: self.gmax,
                step_norm,
                mu: self.mu,
                relative_decrease: ratio,
                accepted: false,
                time: self.start.elapsed(),
            });
            if self.mu > 1e32 {
                self.summary.termination = Termination::TrustRegionTooSmall;
                self.done = true;
            }
        }
        if !self.done && iter >= opts.max_iterations {
            self.summary.termination = Termination::MaxIterations;
        }
    }

    /// The current values, flattened block after block.
    pub fn flat_values(&self) -> Vec<f64> {
        self.x.flat().to_vec()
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
        (self.summary, Solved { layout: self.layout, last })
    }
}
