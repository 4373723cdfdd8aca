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

/// Group rows gathered per matrix product in [`group_stats`]: M_k's rank-one
/// updates and each row's `S⁺ y` were one pass over an n_G × n_G matrix per
/// row (memory-bound: 65 % of `--terms auto` with latent angles and tables,
/// n_G ≈ 600); a product of 64 rows reads it once (the rounding of the sums
/// changes, not what they add).
const GEMM_ROWS: usize = 64;

/// One row of a group in an eliminated block ([`group_stats`]): the group, `y_a = u_aᵀ Z_i`, `x_a = u_aᵀ E_i`.
type GroupRow = (usize, Vec<f64>, Vec<f64>);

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
///
/// One linearisation. Each group's projection `D = U Uᵀ` with `U` its
/// non-zero columns (`D` symmetric idempotent: `D = D Dᵀ`), so a group of
/// one row (a latent prior row) costs one row: per group row `a`, `y_a =
/// u_aᵀ Z_i` (1 × n_G) and `x_a = u_aᵀ E_i`. Then `tr(D_k H) = Σ_a (y_a S⁺
/// y_aᵀ + x_a C_e⁻¹ x_aᵀ)`, `M_k = Σ y_aᵀ y_a`, and per eliminated block,
/// with `P = Y S⁺ Yᵀ` and `Q = X C_e⁻¹ Xᵀ` over its rows, the pair terms
/// `2 Σ_{a∈k, b∈l} P_ab Q_ab + Σ_{a∈k, b∈l} Q_ab²`.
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
    // each residual block once: its whitened residual, eliminated block and E_i (m × t row-major), dense G_i (m × n_G
    // row-major; None: no global column); B_e = Σ G_iᵀ E_i and C_e = Σ E_iᵀ E_i on the way
    struct Block {
        r: Vec<f64>,
        e: Option<(usize, Vec<f64>)>,
        g: Option<Vec<f64>>,
        groups: Vec<GroupRows>,
    }
    let mut blocks: Vec<Block> = Vec::new();
    let mut b: Vec<DMatrix<f64>> = layout.elim.iter().map(|e| DMatrix::zeros(ng, e.t)).collect();
    let mut c: Vec<DMatrix<f64>> = layout.elim.iter().map(|e| DMatrix::zeros(e.t, e.t)).collect();
    let mut list = Vec::new();
    p.linearize_dense(&layout, x, |i, r, jac| {
        let m = r.len();
        list.clear();
        of(i, m, &mut list);
        let params = p.residual_params(i);
        let mut g: Option<Vec<f64>> = None;
        let mut e = None;
        for (k, j) in jac {
            match layout.slots[params[*k].0] {
                Slot::Global { off, t } => {
                    let g = g.get_or_insert_with(|| vec![0.0; m * ng]);
                    for rr in 0..m {
                        for cc in 0..t {
                            g[rr * ng + off + cc] += j[rr * t + cc];
                        }
                    }
                }
                Slot::Elim { e: ei, t } => e = Some((ei, t, j.clone())),
                Slot::Const => {}
            }
        }
        if let Some((ei, t, ej)) = &e {
            let (t, be, ce) = (*t, &mut b[*ei], &mut c[*ei]);
            for rr in 0..m {
                let er = &ej[rr * t..(rr + 1) * t];
                for a in 0..t {
                    for bb in 0..t {
                        ce[(a, bb)] += er[a] * er[bb];
                    }
                }
                if let Some(g) = &g {
                    for (col, gv) in g[rr * ng..(rr + 1) * ng].iter().enumerate() {
                        if *gv != 0.0 {
                            for a in 0..t {
                                be[(col, a)] += gv * er[a];
                            }
                        }
                    }
                }
            }
        }
        if !list.is_empty() {
            blocks.push(Block { r: r.to_vec(), e: e.map(|(ei, _, ej)| (ei, ej)), g, groups: std::mem::take(&mut list) });
        }
    })
    .ok_or_else(|| Error::Degenerate("variance components: a residual cannot be evaluated at the solution".into()))?;
    let mut cinv = Vec::with_capacity(ne);
    for ce in &c {
        let (vals, vecs) = crate::linalg::sym_eigen(ce);
        cinv.push(crate::linalg::pinv_from_eigen(&vals, &vecs, CovarianceOptions::default().rel_tol).0);
    }
    // W_e = C_e⁻¹ B_eᵀ (t × n_G, row-major), once per eliminated block: Z_i = G_i − E_i W_e
    let w: Vec<Vec<f64>> = (0..ne).map(|e| (&cinv[e] * b[e].transpose()).transpose().as_slice().to_vec()).collect();
    let kk = groups;
    let mut rows = vec![0.0; kk];
    let mut quad = vec![0.0; kk];
    let mut t1 = vec![0.0; kk];
    // M_k (n_G × n_G), each added as Y_kᵀ Y_k over chunks of GEMM_ROWS of its group rows y_a (the columns of yt[k])
    let mut mk: Vec<DMatrix<f64>> = vec![DMatrix::zeros(ng, ng); kk];
    let mut yt: Vec<(DMatrix<f64>, usize)> = (0..kk).map(|_| (DMatrix::zeros(ng, GEMM_ROWS), 0)).collect();
    let flush = |m: &mut DMatrix<f64>, y: &mut (DMatrix<f64>, usize)| {
        if y.1 > 0 {
            let v = y.0.columns(0, y.1);
            m.gemm(1.0, &v, &v.transpose(), 1.0);
            y.1 = 0;
        }
    };
    // per eliminated block, its group rows: (group, y_a, x_a)
    let mut per_e: Vec<Vec<GroupRow>> = vec![Vec::new(); ne];
    let mut z = Vec::new();
    for blk in &blocks {
        let m = blk.r.len();
        // Z_i (m × n_G row-major)
        z.clear();
        match &blk.g {
            Some(g) => z.extend_from_slice(g),
            None => z.resize(m * ng, 0.0),
        }
        if let Some((ei, ej)) = &blk.e {
            let t = layout.elim[*ei].t;
            let we = &w[*ei];
            for rr in 0..m {
                for a in 0..t {
                    let v = ej[rr * t + a];
                    if v != 0.0 {
                        let (zr, wr) = (&mut z[rr * ng..(rr + 1) * ng], &we[a * ng..(a + 1) * ng]);
                        zr.iter_mut().zip(wr).for_each(|(zv, wv)| *zv -= v * wv);
                    }
                }
            }
        }
        for (k, d) in blk.groups.iter() {
            let k = *k;
            // tr D and r̃ᵀ D r̃ of the block first, then added (the order of the sums before: a count of rows stays exact)
            rows[k] += (0..m).map(|rr| d[rr * m + rr]).sum::<f64>();
            quad[k] += (0..m).map(|rr| blk.r[rr] * (0..m).map(|cc| d[rr * m + cc] * blk.r[cc]).sum::<f64>()).sum::<f64>();
            // U's columns: D's non-zero columns
            for col in (0..m).filter(|&cc| (0..m).any(|rr| d[rr * m + cc] != 0.0)) {
                let u = |rr: usize| d[rr * m + col];
                if yt[k].1 == GEMM_ROWS {
                    flush(&mut mk[k], &mut yt[k]);
                }
                let (buf, used) = &mut yt[k];
                let mut y = buf.column_mut(*used);
                y.fill(0.0);
                *used += 1;
                for rr in 0..m {
                    let ur = u(rr);
                    if ur != 0.0 {
                        y.iter_mut().zip(&z[rr * ng..(rr + 1) * ng]).for_each(|(yv, zv)| *yv += ur * zv);
                    }
                }
                // y S⁺ yᵀ summed over the group's rows is tr(S⁺ M_k), taken once M_k is complete
                if let Some((ei, ej)) = &blk.e {
                    let t = layout.elim[*ei].t;
                    let xr: Vec<f64> = (0..t).map(|a| (0..m).map(|rr| u(rr) * ej[rr * t + a]).sum()).collect();
                    let ci = &cinv[*ei];
                    t1[k] += (0..t).map(|a| xr[a] * (0..t).map(|bb| ci[(a, bb)] * xr[bb]).sum::<f64>()).sum::<f64>();
                    per_e[*ei].push((k, y.iter().copied().collect(), xr));
                }
            }
        }
    }
    for (m, y) in mk.iter_mut().zip(yt.iter_mut()) {
        flush(m, y);
    }
    drop(yt);
    for (t, m) in t1.iter_mut().zip(&mk) {
        *t += sp.dot(m);
    }
    let mut t2 = DMatrix::<f64>::zeros(kk, kk);
    // per eliminated block: P = Y S⁺ Yᵀ, Q = X C_e⁻¹ Xᵀ over its group rows;
    // tr(S⁺ F_ke C_e⁻¹ F_leᵀ) = Σ_{a∈k, b∈l} P_ab Q_ab, tr(C_e⁻¹ G_le C_e⁻¹ G_ke) = Σ_{a∈k, b∈l} Q_ab².
    // S⁺ Yᵀ for several blocks' rows at once (one product of GEMM_ROWS or more columns, not one per block)
    let mut e0 = 0;
    while e0 < ne {
        let mut e1 = e0;
        let mut width = 0;
        while e1 < ne && (width < GEMM_ROWS || e1 == e0) {
            width += per_e[e1].len();
            e1 += 1;
        }
        let yb = DMatrix::from_fn(ng, width, {
            let cols: Vec<&Vec<f64>> = per_e[e0..e1].iter().flatten().map(|r| &r.1).collect();
            move |a, c| cols[c][a]
        });
        let sy = sp * &yb;
        let mut at = 0;
        for (e, list) in per_e.iter().enumerate().take(e1).skip(e0) {
            let n = list.len();
            if n == 0 {
                continue;
            }
            let t = layout.elim[e].t;
            let xm = DMatrix::from_fn(n, t, |a, cc| list[a].2[cc]);
            let qm = &xm * &cinv[e] * xm.transpose();
            for a in 0..n {
                for bb in 0..n {
                    let (ka, kb) = (list[a].0, list[bb].0);
                    if ka <= kb {
                        let p = yb.column(at + a).dot(&sy.column(at + bb));
                        let q = qm[(a, bb)];
                        t2[(ka, kb)] += 2.0 * p * q + q * q;
                    }
                }
            }
            at += n;
        }
        e0 = e1;
    }
    // tr(S⁺ M_l S⁺ M_k) = Σ_ij (S⁺M_l)_ij (S⁺M_k)_ji
    let spm: Vec<DMatrix<f64>> = mk.iter().map(|full| sp * full).collect();
    for k in 0..kk {
        for l in k..kk {
            t2[(k, l)] += spm[l].component_mul(&spm[k].transpose()).sum();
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
