//! A robust sparse Levenberg–Marquardt engine with Schur elimination, in
//! the shape of Ceres: parameter blocks on manifolds (held constant or
//! marked for elimination), residual blocks with analytic Jacobians, robust
//! losses with the Triggs correction, per-block whitening, covariance and a
//! gradient checker. It knows nothing about robots. The maths is in
//! docs/theory.md §7.
//!
//! Residual blocks come in two forms in one problem type: the dynamic
//! [`CostFunction`] (any size, ambient Jacobians) for convenience, and
//! [`SizedCostFunction`] (a fixed number of rows, tangent Jacobians), which
//! nlls linearises by monomorphised code: the fast path every residual of
//! axcal uses.
//!
//! Two entry points run the same Levenberg–Marquardt stepper ([`LmRun`]):
//! [`solve`], a plain loop, and [`ArgminLm`], an argmin `Solver` for
//! argmin's `Executor` (observers, limits, timeouts, checkpointing in memory
//! with [`LmCheckpoint`] or to a file with [`FileCheckpoint`]); their results
//! are bit-identical, a resumed run's included. [`solve_keeping`] also
//! hands back the layout and final linearisation, which
//! [`covariance_with`] reuses (the calibration's path; public, so a user of
//! nlls has the same).
//!
//! Modules, leaves first (no import cycle): `values`, `loss`, `manifold`,
//! `cost` → `layout` → `normal` → `group`, `sized` → `problem` → `schur`,
//! `options` → `solver` → `covariance`, `check`, `argmin_lm` → `checkpoint`.

mod argmin_lm;
mod check;
mod checkpoint;
mod cost;
mod covariance;
mod group;
mod layout;
mod loss;
mod manifold;
mod normal;
mod options;
mod polish;
#[cfg(test)]
mod polish_tests;
mod prior;
mod problem;
mod schur;
mod serde_num;
mod sized;
mod solver;
#[cfg(test)]
mod tests;
mod values;
mod variance;

pub use argmin_lm::{ArgminLm, LmCheckpoint, LmState};
/// Test-only: adaptors that inject an error into one Jacobian column (the checker's own tests).
#[cfg(test)]
pub(crate) use check::inject;
pub use check::{check_columns, check_gradients, ColumnCheck, ColumnOptions, GradientCheck};
pub use checkpoint::{FileCheckpoint, CHECKPOINT_VERSION};
pub use cost::{CostFunction, Whitening};
pub use covariance::{covariance, covariance_with, Covariance, CovarianceOptions};
pub use loss::Loss;
pub use manifold::Manifold;
pub use options::{Iteration, LinearSolver, Options, Summary, Termination};
pub use polish::{polish, POLISH_COST_REL, POLISH_MODEL_REL};
pub use prior::Prior;
pub use problem::Problem;
pub use sized::{Blocks, SizedCostFunction};
pub use solver::{solve, solve_keeping, LmRun, Solved};
pub use values::{ParamId, ResidualId};
pub use variance::{group_stats, GroupRows, GroupStats};
