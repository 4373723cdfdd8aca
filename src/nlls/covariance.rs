//! Covariance of the free, non-eliminated parameters at the solution, and
//! the singular values of the whitened Jacobian with the eliminated
//! (nuisance) parameters profiled out (docs/theory.md §7.4).
//!
//! `Cov(x_G) = σ² S⁺`, `S = A − Σ_e B_e C_e⁻¹ B_eᵀ` (the Schur complement of
//! the undamped Gauss–Newton matrix, i.e. the inverse of the marginal
//! covariance), in the manifolds' tangent spaces; σ² is given (whitened
//! residuals: 1) or estimated as `2·cost/(m − n)`. The profiled Jacobian is
//! `J_red = (I − J_E (J_EᵀJ_E)⁻¹ J_Eᵀ) J_G`, assembled block by block.

use super::layout::{global_blocks, Layout, Slot};
use super::normal::{linearize, normal_with, Kernel};
use super::problem::{ParamId, Problem, Values};
use super::schur::{mirror_upper_flat, subtract_block_upper, subtract_rank1_upper};
use super::solver::Solved;
use crate::error::{Error, Result};
use crate::linalg;
use nalgebra::{DMatrix, DVector};

/// Options of [`covariance`].
#[derive(Clone, Debug)]
pub struct CovarianceOptions {
    /// Variance of a whitened residual; None: estimate from the residuals.
    pub sigma2: Option<f64>,
    /// Eigenvalues of S below `rel_tol · max` count as unidentified.
    pub rel_tol: f64,
    /// Also compute the singular values of the profiled Jacobian.
    pub singular_values: bool,
}

impl Default for CovarianceOptions {
    fn default() -> Self {
        CovarianceOptions { sigma2: None, rel_tol: 1e-12, singular_values: true }
    }
}

/// The covariance of the global parameters.
#[derive(Clone, Debug)]
pub struct Covariance {
    /// (block, offset, tangent size) of each global block in `matrix`.
    pub blocks: Vec<(ParamId, usize, usize)>,
    pub matrix: DMatrix<f64>,
    pub sigma2: f64,
    pub num_residuals: usize,
    pub num_parameters: usize,
    /// Singular values of the profiled whitened Jacobian, descending.
    pub singular_values: Vec<f64>,
    /// Unit tangent directions (over `matrix`'s coordinates) the data do not determine.
    pub null_space: Vec<DVector<f64>>,
}

impl Covariance {
    /// No covariance (for fits that only seed another).
    pub fn empty() -> Covariance {
        Covariance {
            blocks: vec![],
            matrix: DMatrix::zeros(0, 0),
            sigma2: 1.0,
            num_residuals: 0,
            num_parameters: 0,
            singular_values: vec![],
            null_space: vec![],
        }
    }

    /// The tangent-space covariance between two global blocks.
    pub fn block(&self, a: ParamId, b: ParamId) -> Option<DMatrix<f64>> {
        let fa = self.blocks.iter().find(|x| x.0 == a)?;
        let fb = self.blocks.iter().find(|x| x.0 == b)?;
        Some(self.matrix.view((fa.1, fb.1), (fa.2, fb.2)).into_owned())
    }

    /// Offset and size of a block in `matrix`.
    pub fn offset(&self, a: ParamId) -> Option<(usize, usize)> {
        self.blocks.iter().find(|x| x.0 == a).map(|x| (x.1, x.2))
    }

    /// Largest over smallest singular value (∞ when rank deficient).
    pub fn condition_number(&self) -> f64 {
        match (self.singular_values.first(), self.singular_values.last()) {
            (Some(&a), Some(&b)) if b > 0.0 => a / b,
            (Some(_), Some(_)) => f64::INFINITY,
            _ => f64::NAN,
        }
    }
}

/// Covariance of the global blocks at the problem's current values.
pub fn covariance(p: &Problem, opts: &CovarianceOptions) -> Result<Covariance> {
    covariance_with(p, None, None, None, opts)
}

/// Builds the evaluable twin of a structure-only problem (same blocks in the
/// same order), for the one path a kernel does not cover.
pub(crate) type Generic<'a> = &'a dyn Fn() -> Problem;

/// [`covariance`], linearising through a hand-written `kernel` of the same
/// problem, or taking the layout and final linearisation of a Schur solve of
/// it (`solved`: the problem's values are that solve's result). A problem
/// whose residual blocks only declare structure needs `generic` for the
/// profiled Jacobian of an ill-conditioned fit.
pub(crate) fn covariance_with(
    p: &Problem,
    kernel: Option<&dyn Kernel>,
    solved: Option<&Solved>,
    generic: Option<Generic<'_>>,
    opts: &CovarianceOptions,
) -> Result<Covariance> {
    let x = &p.values;
    // A solve's layout and last linearisation serve when it was a Schur solve.
    let solved = solved.filter(|s| s.layout.is_schur());
    let (own_layout, own_normal);
    let layout = match solved {
        Some(s) => &s.layout,
        None => {
            own_layout = Layout::new(p, true)?;
            &own_layout
        }
    };
    let (cost, n) = match solved.and_then(|s| s.last.as_ref()) {
        Some((cost, n)) => (*cost, n),
        None => {
            own_normal = normal_with(p, kernel, layout, x, false)
                .ok_or_else(|| Error::Degenerate("covariance: a residual cannot be evaluated at the solution".into()))?;
            (own_normal.0, &own_normal.1)
        }
    };
    let ng = layout.n_global;
    // S row-major and flat; one-value blocks update its upper triangle by
    // slices (mirrored below), larger ones all of it.
    let mut sf = n.a.clone();
    let mut cinv = Vec::with_capacity(layout.elim.len());
    for (e, blk) in layout.elim.iter().enumerate() {
        if blk.t == 1 {
            // One nuisance value (a pose's joint value): its pseudo-inverse is a
            // reciprocal (zero when the value is not determined at all).
            let v = n.c[n.c_off[e]];
            let inv = if v > 1e-300 { 1.0 / v } else { 0.0 };
            subtract_rank1_upper(&mut sf, ng, &blk.rows, &n.b[n.b_off[e]..n.b_off[e] + blk.rows.len()], inv);
            cinv.push(DMatrix::from_element(1, 1, inv));
            continue;
        }
        let ci = linalg::sym_pinv(&n.c_matrix(layout, e), 1e-14).0;
        let b = n.b_matrix(layout, e);
        subtract_block_upper(&mut sf, ng, &blk.rows, &(&b * &ci * b.transpose()));
        cinv.push(ci);
    }
    mirror_upper_flat(&mut sf, ng);
    let s = DMatrix::from_row_slice(ng, ng, &sf);
    let m: usize = p.scalar_residual_count();
    let nparams = layout.n_total();
    let sigma2 = opts.sigma2.unwrap_or(if m > nparams { 2.0 * cost / (m - nparams) as f64 } else { 1.0 });
    let (vals, vecs) = linalg::sym_eigen(&s);
    let (pinv, null_space) = linalg::pinv_from_eigen(&vals, &vecs, opts.rel_tol);
    let singular_values = if opts.singular_values { singular_values_of_j(&vals, p, generic, layout, x, &cinv, ng)? } else { Vec::new() };
    Ok(Covariance {
        blocks: global_blocks(p, layout),
        matrix: pinv * sigma2,
        sigma2,
        num_residuals: m,
        num_parameters: nparams,
        singular_values,
        null_space,
    })
}

/// Singular values of the profiled Jacobian from the eigenvalues `vals` of
/// `S = J_redᵀ J_red`: √eig(S), accurate to about ε·κ² relative for the smallest; where κ > 1e6
/// that is not good enough and J_red is decomposed itself.
fn singular_values_of_j(
    vals: &DVector<f64>,
    p: &Problem,
    generic: Option<Generic<'_>>,
    layout: &Layout,
    x: &Values,
    cinv: &[DMatrix<f64>],
    ng: usize,
) -> Result<Vec<f64>> {
    let mut sv: Vec<f64> = vals.iter().rev().map(|v| v.max(0.0).sqrt()).collect();
    let (max, min) = (sv.first().copied().unwrap_or(0.0), sv.last().copied().unwrap_or(0.0));
    if min > 0.0 && max / min <= 1e6 {
        return Ok(std::mem::take(&mut sv));
    }
    if !p.structural {
        return Ok(profiled_singular_values(p, layout, x, cinv, ng));
    }
    let twin = generic.ok_or_else(|| Error::Options("covariance of a structure-only problem needs its generic twin".into()))?();
    if twin.residual_count() != p.residual_count() || twin.params.len() != p.params.len() {
        return Err(Error::Options("the generic twin does not match the structure-only problem".into()));
    }
    Ok(profiled_singular_values(&twin, layout, x, cinv, ng))
}

fn profiled_singular_values(p: &Problem, layout: &Layout, x: &Values, cinv: &[DMatrix<f64>], ng: usize) -> Vec<f64> {
    if ng == 0 {
        return Vec::new();
    }
    let m: usize = p.residuals.iter().map(|r| r.cost.num_residuals()).sum();
    let mut jg = DMatrix::zeros(m, ng);
    // Rows of each eliminated block: (row start, rows, J_E rows).
    let mut je_rows: Vec<Vec<(usize, DMatrix<f64>)>> = vec![Vec::new(); layout.elim.len()];
    let mut row = 0;
    linearize(p, layout, x, |i, lin| {
        let rb = &p.residuals[i];
        let mm = lin.residual.len();
        for (k, j) in lin.jacobians {
            match layout.slots[rb.params[*k].0] {
                Slot::Global { off, t } => {
                    for r in 0..mm {
                        for c in 0..t {
                            jg[(row + r, off + c)] += j[r * t + c];
                        }
                    }
                }
                Slot::Elim { e, t } => je_rows[e].push((row, DMatrix::from_row_slice(mm, t, j))),
                Slot::Const => {}
            }
        }
        row += mm;
    });
    for (e, rows) in je_rows.iter().enumerate() {
        // J_Eᵀ J_G over this block's rows, then subtract J_E C⁻¹ (J_Eᵀ J_G).
        let t = layout.elim[e].t;
        let mut etg = DMatrix::zeros(t, ng);
        for (r0, je) in rows {
            etg += je.transpose() * jg.rows(*r0, je.nrows());
        }
        let w = &cinv[e] * etg;
        for (r0, je) in rows {
            let upd = je * &w;
            let mut block = jg.rows_mut(*r0, je.nrows());
            block -= upd;
        }
    }
    linalg::singular_values(&jg)
}
