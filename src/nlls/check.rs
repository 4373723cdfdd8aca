//! Gradient checker: every residual block's analytic Jacobian against
//! central differences through the manifold's plus (Ceres' GradientChecker).

use super::problem::{ParamId, Problem};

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
/// (whitened, before the loss) with central differences of step `h`.
pub fn check_gradients(p: &Problem, h: f64) -> Vec<GradientCheck> {
    let mut out = Vec::new();
    for (i, rb) in p.residuals.iter().enumerate() {
        let m = rb.cost.num_residuals();
        let vals: Vec<Vec<f64>> = rb.params.iter().map(|q| p.values[q.0].to_vec()).collect();
        let mut jac: Vec<Vec<f64>> = rb.params.iter().map(|q| vec![0.0; m * p.params[q.0].manifold.ambient_size()]).collect();
        let mut r = vec![0.0; m];
        {
            let ps: Vec<&[f64]> = vals.iter().map(|v| v.as_slice()).collect();
            if !rb.cost.evaluate(&ps, &mut r, Some(&mut jac)) {
                continue;
            }
        }
        let mut per_block = Vec::new();
        for (k, q) in rb.params.iter().enumerate() {
            let blk = &p.params[q.0];
            if blk.constant {
                continue;
            }
            let (a, t) = (blk.manifold.ambient_size(), blk.manifold.tangent_size());
            let mut pj = vec![0.0; a * t];
            blk.manifold.plus_jacobian(&vals[k], &mut pj);
            let mut ja = jac[k].clone();
            rb.whitening.apply(&mut ja, m);
            let analytic: Vec<f64> = (0..m * t).map(|idx| (0..a).map(|kk| ja[(idx / t) * a + kk] * pj[kk * t + idx % t]).sum()).collect();
            let mut numeric = vec![0.0; m * t];
            for c in 0..t {
                let eval = |sign: f64| -> Vec<f64> {
                    let mut d = vec![0.0; t];
                    d[c] = sign * h;
                    let mut moved = vals.clone();
                    blk.manifold.plus(&vals[k], &d, &mut moved[k]);
                    let ps: Vec<&[f64]> = moved.iter().map(|v| v.as_slice()).collect();
                    let mut rr = vec![0.0; m];
                    rb.cost.evaluate(&ps, &mut rr, None);
                    rb.whitening.apply(&mut rr, m);
                    rr
                };
                let (rp, rm) = (eval(1.0), eval(-1.0));
                for row in 0..m {
                    numeric[row * t + c] = (rp[row] - rm[row]) / (2.0 * h);
                }
            }
            let max_abs = analytic.iter().zip(&numeric).fold(0.0f64, |mx, (x, y)| mx.max((x - y).abs()));
            let scale = analytic.iter().chain(&numeric).fold(0.0f64, |mx, v| mx.max(v.abs()));
            per_block.push((*q, max_abs, scale));
        }
        let scale = per_block.iter().fold(1e-300f64, |m, b| m.max(b.2));
        for (q, max_abs, _) in per_block {
            out.push(GradientCheck { residual: i, param: q, max_abs_error: max_abs, max_rel_error: max_abs / scale });
        }
    }
    out
}
