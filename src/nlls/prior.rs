//! A Gaussian prior on coordinates of a Euclidean parameter block as
//! residual rows, `r_i = (x_{k_i} − μ_i) / σ_i` (Ceres users write it as a
//! cost function; here it is one): with whitened data rows the solve is the
//! posterior mode and the covariance (σ² = 1) the posterior covariance
//! `(JᵀJ + Σ₀⁻¹)⁻¹`.

use super::cost::CostFunction;

/// A prior `N(μ_i, σ_i²)` on coordinates `k_i` of one block of
/// `Manifold::Euclidean(n)` (independent coordinates).
#[derive(Clone, Debug)]
pub struct Prior {
    /// (coordinate of the block, mean, σ), σ > 0 and finite.
    pub rows: Vec<(usize, f64, f64)>,
    /// The block's size (its ambient = tangent size).
    pub size: usize,
}

impl Prior {
    /// A prior on coordinates of a block of `size`; None when a σ is not
    /// positive and finite, a mean not finite, or a coordinate out of the block.
    pub fn new(size: usize, rows: Vec<(usize, f64, f64)>) -> Option<Prior> {
        let ok = rows.iter().all(|&(k, m, s)| k < size && m.is_finite() && s.is_finite() && s > 0.0);
        (ok && !rows.is_empty()).then_some(Prior { rows, size })
    }
}

impl CostFunction for Prior {
    fn num_residuals(&self) -> usize {
        self.rows.len()
    }

    fn evaluate(&self, params: &[&[f64]], residuals: &mut [f64], jacobians: Option<&mut [Vec<f64>]>) -> bool {
        let x = params[0];
        for (i, &(k, m, s)) in self.rows.iter().enumerate() {
            residuals[i] = (x[k] - m) / s;
        }
        if let Some(j) = jacobians {
            j[0].iter_mut().for_each(|v| *v = 0.0);
            for (i, &(k, _, s)) in self.rows.iter().enumerate() {
                j[0][i * self.size + k] = 1.0 / s;
            }
        }
        true
    }
}
