//! The latent joint angles' blocks and prior rows in the chain fit
//! ([`crate::calib::latent`]): one eliminated block of offsets δ per pose,
//! and per pose a reading row block `δ_k / σ_q,k` and (with commands) a
//! command row block `(δ_k − (c − q)_k) / σ_c,k`. Their σs are estimated
//! by the variance components' rounds (`super::variance`).

use super::{Built, Estimate};
use crate::calib::latent::LatentFit;
use crate::error::Result;
use crate::nlls::{self, Loss, Manifold, ParamId, Prior, Problem, Whitening};

/// Pose `pi`'s offsets' block (eliminated) at the estimate's values.
pub(super) fn add_block(problem: &mut Problem, est: &Estimate, pi: usize) -> ParamId {
    let l = est.latent.as_ref().expect("a latent model");
    let v = &est.latent_values[pi];
    let id = problem.add_parameter_block(v, Manifold::Euclidean(l.joints.len()));
    problem.set_eliminated(id, true);
    id
}

/// The prior rows of every pose's block `ids` (pose, block): per pose the
/// reading rows, then the command rows (residual blocks in this order).
pub(super) fn add_priors(problem: &mut Problem, l: &LatentFit, ids: &[(usize, ParamId)]) {
    let n = l.joints.len();
    for &(pi, id) in ids {
        let reading = Prior::new(n, l.reading_rows()).expect("positive finite reading σs");
        problem.add_residual_block(Box::new(reading), &[id], Loss::Trivial, Whitening::None);
        if let Some(rows) = l.command_rows(pi) {
            let command = Prior::new(n, rows).expect("positive finite command σs and gaps");
            problem.add_residual_block(Box::new(command), &[id], Loss::Trivial, Whitening::None);
        }
    }
}

/// σ̂ of the measurement rows (the first `points` residual blocks of `b`,
/// solved) with latent angles: `√(Σ q / Σ r)`, the rows' whitened squares
/// over their redundancy `tr(I − H)` (nlls::group_stats), which leaves out
/// the degrees of freedom the per-pose offsets absorb as well as the global
/// coordinates' (`3N − p` would not: biased low). 1 when no row is redundant.
pub(super) fn measurement_sigma(b: &Built, points: usize) -> Result<f64> {
    let stats = nlls::group_stats(&b.problem, b.solved.as_ref(), 1, |i, m, out| {
        if i < points {
            out.push((0, (0..m * m).map(|k| f64::from(u8::from(k / m == k % m))).collect()));
        }
    })?;
    let (q, r) = (stats.quadratic[0], stats.redundancy[0]);
    Ok(if r > crate::tol::TINY { (q / r).sqrt().max(crate::tol::TINY) } else { 1.0 })
}
