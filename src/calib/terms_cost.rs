//! What the chain residual with joint-angle terms needs per pose
//! (docs/theory.md §8; the residual is [`super::ChainPoint`] with its
//! `terms`): the joint values are `θ = base + Σ c φ` ([`super::terms`]), and
//! the Jacobian of the coefficient block is `∂r/∂c_m = φ_m · ∂r/∂θ_{j(m)}`
//! with the joint's screw column `∂r/∂θ_k = R_k (n_k × (s_k − c_k))`
//! (revolute; `s_k` the point after joints k..n, `R_k` the rotation of
//! joints 1..k−1) or `R_k n_k` (prismatic).

use std::sync::Arc;

/// What the fit of a term set needs per pose: its base joint values (the
/// readings relative to the reference) and every coefficient's (joint, φ).
#[derive(Debug)]
pub struct TermFit {
    pub set: super::TermSet,
    pub base: Vec<Vec<f64>>,
    /// φ divided by `scale` (coefficient order).
    pub phi: Vec<Arc<[(usize, f64)]>>,
    /// Per coefficient, the unit of the fitted value: the fit's coefficient
    /// is the physical one times `scale` (1 unless [`TermFit::normalised`]).
    pub scale: Vec<f64>,
}

impl TermFit {
    /// The same fit with each φ divided by its RMS over the poses, so every
    /// coefficient is a joint-angle correction of RMS size (rad or mm).
    /// Without it a gravity coefficient (rad per N·m, φ of tens of N·m)
    /// weighs a hundred times an angle in the normal matrix, and the
    /// covariance's relative eigenvalue cut (nlls) drops well-determined
    /// directions as if unidentifiable (quoted σ too small: Monte Carlo in
    /// tests/terms_sim.rs).
    pub fn normalised(self) -> TermFit {
        let m = self.set.coefficient_count();
        let mut sum = vec![0.0; m];
        let mut count = 0usize;
        for row in self.phi.iter().filter(|r| r.len() == m) {
            for (i, (_, f)) in row.iter().enumerate() {
                sum[i] += f * f;
            }
            count += 1;
        }
        let scale: Vec<f64> = sum
            .iter()
            .zip(&self.scale)
            .map(|(s2, old)| {
                let rms = (s2 / count.max(1) as f64).sqrt();
                // a φ that is zero on every pose keeps its unit (unobservable either way)
                if rms.is_finite() && rms > 0.0 {
                    old * rms
                } else {
                    *old
                }
            })
            .collect();
        let ratio: Vec<f64> = scale.iter().zip(&self.scale).map(|(new, old)| new / old).collect();
        let phi = self.phi.iter().map(|row| row.iter().zip(&ratio).map(|((j, f), r)| (*j, f / r)).collect::<Vec<_>>().into()).collect();
        TermFit { set: self.set, base: self.base, phi, scale }
    }

    /// Physical coefficients of the fit's `c`.
    pub fn to_physical(&self, c: &[f64]) -> Vec<f64> {
        c.iter().zip(&self.scale).map(|(c, s)| c / s).collect()
    }

    /// Pose `p`'s (joint, φ) of every coefficient, shared.
    pub fn phi_of(&self, p: usize) -> Arc<[(usize, f64)]> {
        self.phi[p].clone()
    }

    /// The joint values of pose `p` with coefficients `c`.
    pub fn theta(&self, p: usize, c: &[f64]) -> Vec<f64> {
        let mut th = self.base[p].clone();
        for ((j, f), ci) in self.phi[p].iter().zip(c) {
            th[*j] += ci * f;
        }
        th
    }
}
