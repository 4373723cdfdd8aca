//! A robust sparse Levenberg–Marquardt engine with Schur elimination, in
//! the shape of Ceres: parameter blocks on manifolds (held constant or
//! marked for elimination), residual blocks with analytic Jacobians, robust
//! losses with the Triggs correction, per-block whitening, covariance and a
//! gradient checker. It knows nothing about robots. The maths is in
//! docs/theory.md §7.

mod argmin_lm;
mod check;
mod covariance;
mod layout;
mod loss;
mod manifold;
mod normal;
mod problem;
mod schur;
mod solver;

pub use argmin_lm::{ArgminLm, LmState};
pub use check::{check_gradients, GradientCheck};
pub use covariance::{covariance, Covariance, CovarianceOptions};
pub(crate) use covariance::{covariance_with, Generic};
pub(crate) use layout::{Layout, Slot};
pub use loss::Loss;
pub use manifold::Manifold;
#[cfg(test)]
pub(crate) use normal::assert_kernel_matches;
pub(crate) use normal::{add_runs3, apply_loss3, mirror_upper, Kernel, Normal, Run};
pub(crate) use problem::Values;
pub use problem::{CostFunction, ParamId, Problem, ResidualId, Whitening};
pub use solver::{solve, Iteration, LinearSolver, LmRun, Options, Summary, Termination};
pub(crate) use solver::{solve_keeping, solve_with, Solved};
