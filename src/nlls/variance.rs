//! What variance-component estimation needs from a solved problem
//! (docs/theory.md §5.4c): for groups of whitened rows (each residual
//! block's rows split by orthogonal projections `D_k`, Σ_k D_k ≤ I), the
//! quadratic forms `q_k = r̃ᵀ D_k r̃`, the redundancies
//! `r_k = tr(D_k (I − H))` and the Fisher information of the groups'
//! variance factors `N_kl = ½ tr(D_k (I − H) D_l (I − H))`, with
//! `H = J (JᵀJ)⁺ Jᵀ` the hat matrix of the whitened Jacobian over every free
//! coordinate, eliminated ones included (Teunissen & Amiri-Simkooei 2008,
//! LS-VCE; REML's information at the current weights).
//!
//! Never formed as m × m: with the eliminated blocks (one per residual block
//! at most) `H = H_E + Z S⁺ Zᵀ`, `H_E` block-diagonal per eliminated block
//! (`E C⁻¹ Eᵀ`), `Z_i = G_i − E_i C_e⁻¹ B_eᵀ` the profiled rows and `S⁺` the
//! covariance of the global coordinates (σ² = 1, on the complement of held
//! coordinates and directions). Then, with `M_k = Σ Z_iᵀ D_k Z_i`,
//! `F_ke = Σ_{i∈e} Z_iᵀ D_k E_i`, `G_ke = Σ_{i∈e} E_iᵀ D_k E_i`:
//! `tr(D_k H D_l H) = tr(S⁺ M_l S⁺ M_k) + 2 Σ_e tr(S⁺ F_ke C_e⁻¹ F_leᵀ) + Σ_e tr(C_e⁻¹ G_le C_e⁻¹ G_ke)`.

use super::covariance::{covariance_with, CovarianceOptions};
use super::layout::Slot;
use super::problem::Problem;
use super::solver::Solved;
use crate::error::{Error, Result};
use nalgebra::DMatrix;

/// The groups' statistics at the problem's values ([`group_stats`]).
#[derive(Clone, Debug)]
pub struct GroupStats {
    /// `tr D_k`: the group's row count.
    pub rows: Vec<f64>,
    /// `q_k = r̃ᵀ D_k r̃`.
    pub quadratic: Vec<f64>,
    /// `r_k = tr(D_k (I − H))` (Σ_k r_k = m − n when the groups cover every row).
    pub redundancy: Vec<f64>,
    /// `N_kl = ½ tr(D_k (I − H) D_l (I − H))`: the Fisher information of
    /// the variance factors (1 at the current weights).
    pub fisher: DMatrix<f64>,
}

/// One residual block's rows of one group: the group and its m × m
/// projection (row-major, symmetric idempotent; a block's projections
/// mutually orthogonal).
pub type GroupRows = (usize, Vec<f64>);

/// [`GroupStats`] of `groups` groups at the values of `p` (each residual
/// block at its loss' linearisation; variance components are estimated
/// with the trivial loss). `of(i, m, out)` pushes residual block `i`'s
/// ([`Problem`] order) groups into `out` (none: the block's rows are in no
/// group, their variance known). `solved`: a solve of `p` left as it left
/// it (its linearisation serves the covariance).
pub fn group_stats(
    p: &Problem,
    solved: Option<&Solved>,
    groups: usize,
    mut of: impl FnMut(usize, usize, &mut Vec<GroupRows>),
) -> Result<GroupStats> {
    let cov = covariance_with(p, solved, &CovarianceOptions { sigma2: Some(1.0), singular_values: false, ..Default::default() })?;
    let layout = p.layout(true)?;
    let x = &p.values;
    let ng = layout.n_global;
    let ne = layout.elim.len();
    let sp = &cov.matrix;
    // each residual block's rows as (elim block, E_i, dense G_i)
    let split = |params: &[super::values::ParamId], jac: &[(usize, Vec<f64>)], m: usize| {
        let mut g = DMatrix::zeros(m, ng);
        let mut e = None;
        for (k, j) in jac {
            match layout.slots[params[*k].0] {
                Slot::Global { off, t } => {
                    for r in 0..m {
                        for c in 0..t {
                            g[(r, off + c)] += j[r * t + c];
                        }
                    }
                }
                Slot::Elim { e: ei, t } => e = Some((ei, DMatrix::from_row_slice(m, t, j))),
                Slot::Const => {}
            }
        }
        (e, g)
    };
    // pass 1: B_e = Σ G_iᵀ E_i and C_e = Σ E_iᵀ E_i
    let mut b: Vec<DMatrix<f64>> = layout.elim.iter().map(|e| DMatrix::zeros(ng, e.t)).collect();
    let mut c: Vec<DMatrix<f64>> = layout.elim.iter().map(|e| DMatrix::zeros(e.t, e.t)).collect();
    p.linearize_dense(&layout, x, |i, r, jac| {
        if let (Some((ei, ej)), g) = split(p.residual_params(i), jac, r.len()) {
            b[ei] += g.transpose() * &ej;
            c[ei] += ej.transpose() * &ej;
        }
    })
    .ok_or_else(|| Error::Degenerate("variance components: a residual cannot be evaluated at the solution".into()))?;
    let mut cinv = Vec::with_capacity(ne);
    for ce in &c {
        let (vals, vecs) = crate::linalg::sym_eigen(ce);
        cinv.push(crate::linalg::pinv_from_eigen(&vals, &vecs, CovarianceOptions::default().rel_tol).0);
    }
    // pass 2: the groups' sums
    let kk = groups;
    let mut rows = vec![0.0; kk];
    let mut quad = vec![0.0; kk];
    let mut t1 = vec![0.0; kk];
    let mut mk: Vec<DMatrix<f64>> = vec![DMatrix::zeros(ng, ng); kk];
    let mut fk: Vec<Vec<Option<DMatrix<f64>>>> = vec![vec![None; ne]; kk];
    let mut gk: Vec<Vec<Option<DMatrix<f64>>>> = vec![vec![None; ne]; kk];
    let mut list = Vec::new();
    p.linearize_dense(&layout, x, |i, r, jac| {
        let m = r.len();
        list.clear();
        of(i, m, &mut list);
        if list.is_empty() {
            return;
        }
        let (e, g) = split(p.residual_params(i), jac, m);
        let (z, he) = match &e {
            Some((ei, ej)) => (&g - ej * (&cinv[*ei] * b[*ei].transpose()), ej * &cinv[*ei] * ej.transpose()),
            None => (g, DMatrix::zeros(m, m)),
        };
        let h = he + &z * sp * z.transpose();
        let rv = nalgebra::DVector::from_column_slice(r);
        for (k, d) in list.iter() {
            let d = DMatrix::from_row_slice(m, m, d);
            rows[*k] += d.trace();
            quad[*k] += (rv.transpose() * &d * &rv)[(0, 0)];
            t1[*k] += (&d * &h).trace();
            let dz = &d * &z;
            mk[*k] += z.transpose() * &dz;
            if let Some((ei, ej)) = &e {
                let f = dz.transpose() * ej;
                let gg = ej.transpose() * &d * ej;
                match &mut fk[*k][*ei] {
                    Some(a) => *a += f,
                    x => *x = Some(f),
                }
                match &mut gk[*k][*ei] {
                    Some(a) => *a += gg,
                    x => *x = Some(gg),
                }
            }
        }
    })
    .ok_or_else(|| Error::Degenerate("variance components: a residual cannot be evaluated at the solution".into()))?;
    let spm: Vec<DMatrix<f64>> = mk.iter().map(|m| sp * m).collect();
    let mut t2 = DMatrix::<f64>::zeros(kk, kk);
    for k in 0..kk {
        for l in k..kk {
            t2[(k, l)] = (&spm[l] * &spm[k]).trace();
        }
    }
    // per eliminated block, each group's S⁺ F_ke and F_ke C_e⁻¹ once (not per
    // pair: ng² t per group instead of per pair of groups), then
    // tr(S⁺ F_ke C_e⁻¹ F_leᵀ) = Σ_ij (S⁺ F_ke)_ij (F_le C_e⁻¹)_ij (C_e⁻¹ symmetric)
    let mut sf: Vec<Option<DMatrix<f64>>> = vec![None; kk];
    let mut fc: Vec<Option<DMatrix<f64>>> = vec![None; kk];
    let mut cg: Vec<Option<DMatrix<f64>>> = vec![None; kk];
    for e in 0..ne {
        for k in 0..kk {
            sf[k] = fk[k][e].as_ref().map(|f| sp * f);
            fc[k] = fk[k][e].as_ref().map(|f| f * &cinv[e]);
            cg[k] = gk[k][e].as_ref().map(|g| &cinv[e] * g);
        }
        for k in 0..kk {
            for l in k..kk {
                if let (Some(a), Some(b)) = (&sf[k], &fc[l]) {
                    t2[(k, l)] += 2.0 * a.component_mul(b).sum();
                }
                // tr(C⁻¹ G_le C⁻¹ G_ke) = Σ_ij (C⁻¹G_le)_ij (C⁻¹G_ke)_ji
                if let (Some(a), Some(b)) = (&cg[l], &cg[k]) {
                    t2[(k, l)] += a.component_mul(&b.transpose()).sum();
                }
            }
        }
    }
    let mut fisher = DMatrix::zeros(kk, kk);
    for k in 0..kk {
        for l in k..kk {
            let diag = if k == l { rows[k] - 2.0 * t1[k] } else { 0.0 };
            fisher[(k, l)] = 0.5 * (diag + t2[(k, l)]);
            fisher[(l, k)] = fisher[(k, l)];
        }
    }
    let redundancy = (0..kk).map(|k| rows[k] - t1[k]).collect();
    Ok(GroupStats { rows, quadratic: quad, redundancy, fisher })
}
