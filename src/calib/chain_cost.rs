//! The chain model's residual for a pose with joint readings (INTERFACE.md
//! "model", docs/theory.md §5): `r = E1(θ1)···En(θn) t − m`.
//!
//! With `s_n = t`, `s_{k−1} = E_k(θ_k) s_k` and `R_k` the rotation of
//! `E1···E_{k−1}`: `∂r/∂c_k = R_k (I − Q_k)`, `∂r/∂n_k = R_k ∂(Q_k v)/∂n` with
//! `v = s_k − c_k` (revolute, `Q_k` the joint's rotation), `∂r/∂n_k = R_k θ_k`
//! (prismatic), `∂r/∂t = R_{n+1}`.

use crate::fit::residuals::d_rotated_dn;
use crate::geom::{rodrigues, Mat3, Vec3};
use crate::kin::JointKind;
use crate::nlls::CostFunction;

/// Parameter blocks: one per joint (revolute: line `[c, n]`; prismatic:
/// direction `n`), then the target `t`.
pub struct ChainPoint {
    pub kinds: Vec<JointKind>,
    pub theta: Vec<f64>,
    pub measured: Vec3,
}

impl CostFunction for ChainPoint {
    fn num_residuals(&self) -> usize {
        3
    }

    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let n = self.kinds.len();
        let t = Vec3::new(p[n][0], p[n][1], p[n][2]);
        // Per joint: rotation Q_k, centre c_k, axis n_k.
        let mut q = Vec::with_capacity(n);
        for k in 0..n {
            let b = p[k];
            match self.kinds[k] {
                JointKind::Revolute => {
                    let c = Vec3::new(b[0], b[1], b[2]);
                    let a = Vec3::new(b[3], b[4], b[5]);
                    q.push((rodrigues(&a, self.theta[k]), c, a));
                }
                JointKind::Prismatic => {
                    let a = Vec3::new(b[0], b[1], b[2]);
                    q.push((Mat3::identity(), Vec3::zeros(), a));
                }
            }
        }
        // Backward: s_k, the point after joints k+1..n (0-based: s[k] is before joint k).
        let mut s = vec![Vec3::zeros(); n + 1];
        s[n] = t;
        for k in (0..n).rev() {
            let (rot, c, a) = &q[k];
            s[k] = match self.kinds[k] {
                JointKind::Revolute => rot * (s[k + 1] - c) + c,
                JointKind::Prismatic => s[k + 1] + a * self.theta[k],
            };
        }
        let e = s[0] - self.measured;
        r.copy_from_slice(e.as_slice());
        if let Some(j) = jac {
            let mut pre = Mat3::identity();
            for k in 0..n {
                let (rot, c, a) = &q[k];
                let jk = &mut j[k];
                match self.kinds[k] {
                    JointKind::Revolute => {
                        let dc = pre * (Mat3::identity() - rot);
                        let dn = pre * d_rotated_dn(a, self.theta[k], &(s[k + 1] - c));
                        for rr in 0..3 {
                            for cc in 0..3 {
                                jk[rr * 6 + cc] = dc[(rr, cc)];
                                jk[rr * 6 + 3 + cc] = dn[(rr, cc)];
                            }
                        }
                    }
                    JointKind::Prismatic => {
                        let dn = pre * self.theta[k];
                        for rr in 0..3 {
                            for cc in 0..3 {
                                jk[rr * 3 + cc] = dn[(rr, cc)];
                            }
                        }
                    }
                }
                pre *= rot;
            }
            for rr in 0..3 {
                for cc in 0..3 {
                    j[n][rr * 3 + cc] = pre[(rr, cc)];
                }
            }
        }
        true
    }
}
