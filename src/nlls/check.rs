//! Gradient checker: every residual block's analytic Jacobian against
//! central differences through the manifold's plus (Ceres' GradientChecker).

use super::problem::Problem;
use super::values::ParamId;

/// The comparison for one (residual block, parameter block) pair.
#[derive(Clone, Debug)]
pub struct GradientCheck {
    pub residual: usize,
    pub param: ParamId,
    /// max |analytic − numeric| over the tangent Jacobian's entries.
    pub max_abs_error: f64,
    /// max_abs_error over the largest Jacobian entry of the whole residual
    /// block (so that a block whose true Jacobian is zero is judged against
    /// the rounding of its neighbours' scale, as central differences see it).
    pub max_rel_error: f64,
}

/// Compares analytic and numeric tangent Jacobians of every residual block
/// (whitened, before the loss) with central differences of step `h`
/// through each block's manifold: dynamic cost functions (ambient Jacobian
/// times the plus-Jacobian) and sized ones (their tangent columns) alike.
pub fn check_gradients(p: &Problem, h: f64) -> Vec<GradientCheck> {
    let mut out = Vec::new();
    for i in 0..p.residual_count() {
        let Some((r, analytic)) = p.tangent_jacobian_at(i, &p.values) else { continue };
        let m = r.len();
        let params = p.residual_params(i);
        let mut per_block = Vec::new();
        for (k, q) in params.iter().enumerate() {
            let blk = &p.params[q.0];
            if blk.constant {
                continue;
            }
            let t = blk.manifold.tangent_size();
            let mut numeric = vec![0.0; m * t];
            for c in 0..t {
                let eval = |sign: f64| -> Vec<f64> {
                    let mut d = vec![0.0; t];
                    d[c] = sign * h;
                    let mut moved = p.values.clone();
                    blk.manifold.plus(&p.values[q.0], &d, &mut moved[q.0]);
                    p.whitened_at(i, &moved).unwrap_or_else(|| vec![f64::NAN; m])
                };
                let (rp, rm) = (eval(1.0), eval(-1.0));
                for row in 0..m {
                    numeric[row * t + c] = (rp[row] - rm[row]) / (2.0 * h);
                }
            }
            let a = &analytic[k];
            let max_abs = a.iter().zip(&numeric).fold(0.0f64, |mx, (x, y)| mx.max((x - y).abs()));
            let scale = a.iter().chain(&numeric).fold(0.0f64, |mx, v| mx.max(v.abs()));
            per_block.push((*q, max_abs, scale));
        }
        let scale = per_block.iter().fold(crate::tol::TINY, |m, b| m.max(b.2));
        for (q, max_abs, _) in per_block {
            out.push(GradientCheck { residual: i, param: q, max_abs_error: max_abs, max_rel_error: max_abs / scale });
        }
    }
    out
}
