//! Parameter blocks, residual blocks, whitening.

use super::{Loss, Manifold};
use nalgebra::DMatrix;

/// Typed id of a parameter block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParamId(pub usize);

/// Typed id of a residual block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ResidualId(pub usize);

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

/// Every parameter block's values, flat: block i at `off[i]..off[i + 1]`
/// (one allocation for a problem, however many blocks).
#[derive(Clone, Debug, Default)]
pub(crate) struct Values {
    data: Vec<f64>,
    off: Vec<usize>,
}

impl Values {
    fn push(&mut self, v: &[f64]) {
        if self.off.is_empty() {
            self.off.push(0);
        }
        self.data.extend_from_slice(v);
        self.off.push(self.data.len());
    }

    fn reserve(&mut self, blocks: usize, values: usize) {
        self.data.reserve(values);
        self.off.reserve(blocks + 1);
    }

    /// Number of blocks.
    pub fn len(&self) -> usize {
        self.off.len().saturating_sub(1)
    }

    /// Every block's values, in order.
    pub fn iter(&self) -> impl Iterator<Item = &[f64]> + '_ {
        (0..self.len()).map(move |i| &self[i])
    }

    /// All values, block after block.
    pub fn flat(&self) -> &[f64] {
        &self.data
    }
}

impl std::ops::Index<usize> for Values {
    type Output = [f64];
    fn index(&self, i: usize) -> &[f64] {
        &self.data[self.off[i]..self.off[i + 1]]
    }
}

impl std::ops::IndexMut<usize> for Values {
    fn index_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[self.off[i]..self.off[i + 1]]
    }
}

pub(crate) struct ParamBlock {
    pub manifold: Manifold,
    pub constant: bool,
    pub eliminate: bool,
}

pub(crate) struct ResidualBlock {
    pub cost: Box<dyn CostFunction>,
    pub params: ParamList,
    pub loss: Loss,
    pub whitening: Whitening,
}

/// A residual block's parameter blocks: up to four inline (no allocation),
/// more on the heap.
pub(crate) struct ParamList {
    inline: [ParamId; 4],
    len: usize,
    heap: Vec<ParamId>,
}

impl ParamList {
    fn new(p: &[ParamId]) -> ParamList {
        let mut inline = [ParamId(0); 4];
        if p.len() <= 4 {
            inline[..p.len()].copy_from_slice(p);
            ParamList { inline, len: p.len(), heap: Vec::new() }
        } else {
            ParamList { inline, len: p.len(), heap: p.to_vec() }
        }
    }
}

impl std::ops::Deref for ParamList {
    type Target = [ParamId];
    fn deref(&self) -> &[ParamId] {
        if self.len <= 4 {
            &self.inline[..self.len]
        } else {
            &self.heap
        }
    }
}

/// A robust non-linear least-squares problem, `min ½ Σ ρ_i(‖W_i r_i(x)‖²)`.
#[derive(Default)]
pub struct Problem {
    pub(crate) params: Vec<ParamBlock>,
    pub(crate) values: Values,
    pub(crate) residuals: Vec<ResidualBlock>,
    /// Residual blocks that only declare their structure (a `Kernel`
    /// evaluates them): three residuals each, parameter blocks of block i at
    /// `structure[structure_off[i]..structure_off[i + 1]]`. A problem has
    /// these or `residuals`, never both.
    pub(crate) structural: bool,
    structure: Vec<ParamId>,
    structure_off: Vec<usize>,
}

impl Problem {
    pub fn new() -> Self {
        Self::default()
    }

    /// Reserves room for `params` more parameter blocks and `residuals` more residual blocks.
    pub fn reserve(&mut self, params: usize, residuals: usize) {
        self.params.reserve(params);
        self.values.reserve(params, 2 * params);
        self.residuals.reserve(residuals);
    }

    /// Adds a parameter block with its initial value.
    pub fn add_parameter_block(&mut self, values: &[f64], manifold: Manifold) -> ParamId {
        assert_eq!(values.len(), manifold.ambient_size(), "parameter block size does not match its manifold");
        self.params.push(ParamBlock { manifold, constant: false, eliminate: false });
        self.values.push(values);
        ParamId(self.params.len() - 1)
    }

    /// Holds a block constant (or frees it).
    pub fn set_constant(&mut self, id: ParamId, constant: bool) {
        self.params[id.0].constant = constant;
    }

    /// Marks a block for Schur elimination. Every residual block may touch at
    /// most one eliminated block (checked by the solver).
    pub fn set_eliminated(&mut self, id: ParamId, eliminate: bool) {
        self.params[id.0].eliminate = eliminate;
    }

    pub fn add_residual_block(&mut self, cost: Box<dyn CostFunction>, params: &[ParamId], loss: Loss, whitening: Whitening) -> ResidualId {
        for (k, p) in params.iter().enumerate() {
            assert!(p.0 < self.params.len(), "unknown parameter block");
            assert!(!params[..k].contains(p), "a parameter block appears twice in one residual block");
        }
        self.residuals.push(ResidualBlock { cost, params: ParamList::new(params), loss, whitening });
        ResidualId(self.residuals.len() - 1)
    }

    /// Adds a residual block of three residuals that only declares which
    /// parameter blocks it touches: for a problem solved through a
    /// `Kernel`, which evaluates it (the generic path cannot). Stored flat:
    /// no allocation per block.
    pub(crate) fn add_residual_structure(&mut self, params: &[ParamId]) -> ResidualId {
        assert!(self.residuals.is_empty(), "a problem has evaluable or structure-only residual blocks, not both");
        debug_assert!(params.iter().all(|p| p.0 < self.params.len()));
        if self.structure_off.is_empty() {
            self.structure_off.push(0);
        }
        self.structural = true;
        self.structure.extend_from_slice(params);
        self.structure_off.push(self.structure.len());
        ResidualId(self.structure_off.len() - 2)
    }

    /// Reserves room for `blocks` structure-only residual blocks of `per` parameter blocks.
    pub(crate) fn reserve_structure(&mut self, blocks: usize, per: usize) {
        self.structure.reserve(blocks * per);
        self.structure_off.reserve(blocks + 1);
    }

    /// Residual blocks, evaluable or structure-only.
    pub(crate) fn residual_count(&self) -> usize {
        if self.structural {
            self.structure_off.len() - 1
        } else {
            self.residuals.len()
        }
    }

    /// The parameter blocks of residual block `i`.
    pub(crate) fn residual_params(&self, i: usize) -> &[ParamId] {
        if self.structural {
            &self.structure[self.structure_off[i]..self.structure_off[i + 1]]
        } else {
            &self.residuals[i].params
        }
    }

    /// Total number of scalar residuals.
    pub(crate) fn scalar_residual_count(&self) -> usize {
        if self.structural {
            3 * self.residual_count()
        } else {
            self.residuals.iter().map(|r| r.cost.num_residuals()).sum()
        }
    }

    pub fn values(&self, id: ParamId) -> &[f64] {
        &self.values[id.0]
    }

    pub fn set_values(&mut self, id: ParamId, v: &[f64]) {
        self.values[id.0].copy_from_slice(v);
    }

    pub fn num_parameter_blocks(&self) -> usize {
        self.params.len()
    }

    /// Degrees of freedom of the blocks that are not held constant.
    pub fn num_free_parameters(&self) -> usize {
        self.params.iter().filter(|b| !b.constant).map(|b| b.manifold.tangent_size()).sum()
    }

    pub fn num_residual_blocks(&self) -> usize {
        self.residual_count()
    }

    pub fn is_constant(&self, id: ParamId) -> bool {
        self.params[id.0].constant
    }

    pub fn manifold(&self, id: ParamId) -> Manifold {
        self.params[id.0].manifold
    }

    /// The whitened residual of one block at the current values, before the
    /// loss (None if it cannot be evaluated).
    pub fn whitened_residual(&self, r: ResidualId) -> Option<Vec<f64>> {
        let rb = &self.residuals[r.0];
        let m = rb.cost.num_residuals();
        let mut out = vec![0.0; m];
        let ps: Vec<&[f64]> = rb.params.iter().map(|p| &self.values[p.0]).collect();
        rb.cost.evaluate(&ps, &mut out, None).then(|| {
            rb.whitening.apply(&mut out, m);
            out
        })
    }

    /// The residual of one block at the current values, not whitened.
    pub fn raw_residual(&self, r: ResidualId) -> Option<Vec<f64>> {
        let rb = &self.residuals[r.0];
        let mut out = vec![0.0; rb.cost.num_residuals()];
        let ps: Vec<&[f64]> = rb.params.iter().map(|p| &self.values[p.0]).collect();
        rb.cost.evaluate(&ps, &mut out, None).then_some(out)
    }

    /// Changes the loss of a residual block.
    pub fn set_loss(&mut self, r: ResidualId, loss: Loss) {
        self.residuals[r.0].loss = loss;
    }

    /// `½ Σ ρ(‖W r‖²)` at the current values.
    pub fn cost(&self) -> f64 {
        (0..self.residuals.len())
            .map(|i| {
                self.whitened_residual(ResidualId(i))
                    .map_or(f64::INFINITY, |r| 0.5 * self.residuals[i].loss.evaluate(r.iter().map(|x| x * x).sum())[0])
            })
            .sum()
    }
}
