//! The dynamic residual interface for nlls users (`CostFunction`: any
//! number of rows and blocks, ambient Jacobians) and the whitening of a
//! residual block.

use nalgebra::DMatrix;

/// A residual function with its analytic Jacobian.
pub trait CostFunction: Send + Sync {
    fn num_residuals(&self) -> usize;
    /// Fills `residuals`; when `jacobians` is given, also `jacobians[k]`: the
    /// derivative with respect to the k-th parameter block's *ambient*
    /// coordinates, `num_residuals × ambient_size`, row-major. Returns false
    /// when the residual cannot be evaluated at `params` (the step is rejected).
    fn evaluate(&self, params: &[&[f64]], residuals: &mut [f64], jacobians: Option<&mut [Vec<f64>]>) -> bool;
}

/// How a residual block is whitened before the loss: `r_w = W r`.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum Whitening {
    #[default]
    None,
    /// Isotropic 1σ: `W = I/σ`.
    Sigma(f64),
    /// A general square root of the information matrix (row-major m×m),
    /// `Wᵀ W = Σ⁻¹`.
    SqrtInformation(Vec<f64>),
    /// The same for a 3-residual block, without a heap allocation.
    SqrtInformation3([f64; 9]),
}

impl Whitening {
    /// From a covariance: `W = C⁻¹` with `Σ = C Cᵀ` (Cholesky). `None` when
    /// the covariance is not positive definite.
    pub fn from_covariance(cov: &DMatrix<f64>) -> Option<Whitening> {
        let c = cov.clone().cholesky()?.l();
        let w = c.try_inverse()?;
        let m = w.nrows();
        Some(Whitening::SqrtInformation((0..m * m).map(|k| w[(k / m, k % m)]).collect()))
    }

    /// Applies `W` to a residual vector.
    pub fn apply_to(&self, v: &mut [f64]) {
        let m = v.len();
        self.apply(v, m);
    }

    /// Applies `W` to the rows of `v` (length m, or m×cols row-major), in
    /// place, without allocating for m ≤ 16.
    pub(crate) fn apply(&self, v: &mut [f64], m: usize) {
        match self {
            Whitening::None => {}
            Whitening::Sigma(s) => {
                let inv = 1.0 / s;
                v.iter_mut().for_each(|x| *x *= inv);
            }
            Whitening::SqrtInformation3(w) => {
                debug_assert_eq!(m, 3);
                let cols = v.len() / 3;
                for c in 0..cols {
                    let t = [v[c], v[cols + c], v[2 * cols + c]];
                    for r in 0..3 {
                        v[r * cols + c] = w[r * 3] * t[0] + w[r * 3 + 1] * t[1] + w[r * 3 + 2] * t[2];
                    }
                }
            }
            Whitening::SqrtInformation(w) => {
                let cols = v.len() / m;
                let mut heap = Vec::new();
                let mut stack = [0.0f64; 16];
                let tmp: &mut [f64] = if m <= 16 {
                    &mut stack[..m]
                } else {
                    heap.resize(m, 0.0);
                    &mut heap
                };
                for c in 0..cols {
                    for k in 0..m {
                        tmp[k] = v[k * cols + c];
                    }
                    for r in 0..m {
                        let mut acc = 0.0;
                        for k in 0..m {
                            acc += w[r * m + k] * tmp[k];
                        }
                        v[r * cols + c] = acc;
                    }
                }
            }
        }
    }
}
