//! Solver options, the per-iteration record, the summary and why a run
//! stopped.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// How the linear system of each iteration is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LinearSolver {
    /// Eliminate the blocks marked for elimination, then Cholesky on the reduced system.
    Schur,
    /// One dense system over every free parameter (for testing, small problems).
    Dense,
}

/// Solver options. `Options::default()` suits the calibration problems.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Options {
    pub max_iterations: usize,
    #[serde(with = "super::serde_num::opt_duration")]
    pub max_time: Option<Duration>,
    /// Stop when |Δcost| ≤ function_tolerance · cost. With the default 1e-8
    /// the remaining cost decrease ½δᵀHδ ≤ 1e-8·cost ≈ 1e-8·m/2 (σ² units)
    /// puts the parameters within 1e-4·√m of their own σ of the minimum:
    /// 0.5 % of σ for m = 2,160 residuals, negligible against σ itself.
    /// (Ceres' default is 1e-6.)
    #[serde(with = "super::serde_num::float")]
    pub function_tolerance: f64,
    /// Stop when max |g| ≤ gradient_tolerance.
    #[serde(with = "super::serde_num::float")]
    pub gradient_tolerance: f64,
    /// Stop when ‖δ‖ ≤ parameter_tolerance · (‖x‖ + parameter_tolerance).
    #[serde(with = "super::serde_num::float")]
    pub parameter_tolerance: f64,
    /// μ₀ = 1 / initial_trust_radius.
    #[serde(with = "super::serde_num::float")]
    pub initial_trust_radius: f64,
    #[serde(with = "super::serde_num::float")]
    pub min_diagonal: f64,
    #[serde(with = "super::serde_num::float")]
    pub max_diagonal: f64,
    /// A step is accepted when actual/predicted decrease exceeds this.
    #[serde(with = "super::serde_num::float")]
    pub min_relative_decrease: f64,
    pub linear_solver: LinearSolver,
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
            max_diagonal: crate::tol::MU_MAX,
            min_relative_decrease: 1e-3,
            linear_solver: LinearSolver::Schur,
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Termination {
    FunctionTolerance,
    GradientTolerance,
    ParameterTolerance,
    /// μ grew past `tol::MU_MAX` without an acceptable step: at a minimum to machine precision.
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
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Iteration {
    pub iteration: usize,
    #[serde(with = "super::serde_num::float")]
    pub cost: f64,
    #[serde(with = "super::serde_num::float")]
    pub cost_change: f64,
    /// At the iteration's point; NaN where the converging last step of a
    /// kernel-linearised problem needed no Jacobian.
    #[serde(with = "super::serde_num::float")]
    pub gradient_max_norm: f64,
    #[serde(with = "super::serde_num::float")]
    pub step_norm: f64,
    #[serde(with = "super::serde_num::float")]
    pub mu: f64,
    #[serde(with = "super::serde_num::float")]
    pub relative_decrease: f64,
    pub accepted: bool,
    #[serde(with = "super::serde_num::duration")]
    pub time: Duration,
}

/// What the solver did.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    #[serde(with = "super::serde_num::float")]
    pub initial_cost: f64,
    #[serde(with = "super::serde_num::float")]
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
    #[serde(with = "super::serde_num::duration")]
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
