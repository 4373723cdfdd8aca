//! The latent joint angles' blocks and prior rows in the chain fit
//! ([`crate::calib::latent`]): one eliminated block of offsets δ per pose,
//! and per pose a reading row block `δ_k / σ_q,k` and (with commands) a
//! command row block `(δ_k − (c − q)_k) / σ_c,k`.

use super::Estimate;
use crate::calib::latent::LatentFit;
use crate::nlls::{Loss, Manifold, ParamId, Prior, Problem, Whitening};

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
