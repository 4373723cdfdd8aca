//! One Gauss–Newton step at a converged LM solution ("polish").
//!
//! The LM accepts a step by the cost it measures, and a cost of N residual
//! rows carries rounding of its own: a chain's residual, formed from points
//! ~1000 mm from the axes at σ ~0.02 mm, is whitened-noisy at ~ε·1000/0.02 ≈
//! 1e-11 per row, so the cost moves by ~1e-10 for any step, however small.
//! Near the solution the model's decrease falls below that, every trial is
//! rejected, the damping grows until the step passes the parameter tolerance,
//! and the run stops where the cost stops resolving: ~1e-9 mm from the mode
//! on calib::prior_tests' axis-position toy (measured: GN step 5.4e-9, seven
//! trials rejected at ρ < −700). The gradient does not cancel so (each row's
//! Jacobian times its residual), so the undamped step from the last
//! linearisation reaches the mode to rounding. Taken only when the model's
//! decrease is below [`POLISH_MODEL_REL`] of the cost (a converged run), and
//! kept only when the cost measured after it is within [`POLISH_COST_REL`].

use super::layout::Slot;
use super::problem::Problem;
use super::schur::{quad, solve_step, Damping};

/// The polish is a last step, not a solver: taken only when the model's
/// decrease is at most this fraction of the cost (well below the default
/// function tolerance 1e-8: the LM had converged on the cost).
pub const POLISH_MODEL_REL: f64 = 1e-10;

/// The polished point is kept when its measured cost is within this
/// fraction of the cost before: the cost's own rounding (the ~1e-10
/// absolute of a few hundred rows against a cost ~100, ~1e-12 relative,
/// measured), with room for larger fits; a step that makes the fit worse
/// by more than that is not a polish.
pub const POLISH_COST_REL: f64 = 1e-9;

/// One Gauss–Newton step from `problem`'s current values, taken when the
/// model says the values are converged (see the module doc). Returns the
/// step's norm when the values moved.
pub fn polish(problem: &mut Problem) -> crate::error::Result<Option<f64>> {
    let layout = problem.layout(true)?;
    if layout.n_free() == 0 {
        return Ok(None);
    }
    let x = problem.values.clone();
    let Some((cost, normal)) = problem.normal(&layout, &x) else { return Ok(None) };
    let Some(mut step) = solve_step(&normal, &layout, Damping::Marginal) else { return Ok(None) };
    for &i in &layout.held {
        step.dg[i] = -0.0;
    }
    let g_dot: f64 = normal.g.iter().zip(step.dg.iter()).map(|(a, b)| a * b).sum::<f64>()
        + normal.ge.iter().zip(&step.de).map(|(a, b)| a * b).sum::<f64>();
    let model = -(g_dot + 0.5 * quad(&normal, &layout, &step));
    if !(model.is_finite() && model >= 0.0 && model <= POLISH_MODEL_REL * cost) {
        return Ok(None);
    }
    let mut y = x.clone();
    for (bi, b) in problem.params.iter().enumerate() {
        match layout.slots[bi] {
            Slot::Const => {}
            Slot::Global { off, t } => b.manifold.plus(&x[bi], &step.dg.as_slice()[off..off + t], &mut y[bi]),
            Slot::Elim { e, t } => {
                let o = normal.ge_off[e];
                b.manifold.plus(&x[bi], &step.de[o..o + t], &mut y[bi])
            }
        }
    }
    match problem.cost_at(&layout, &y) {
        Some(c) if c.is_finite() && c <= cost * (1.0 + POLISH_COST_REL) => {
            problem.values = y;
            Ok(Some((step.dg.norm_squared() + step.de.iter().map(|d| d * d).sum::<f64>()).sqrt()))
        }
        _ => Ok(None),
    }
}
