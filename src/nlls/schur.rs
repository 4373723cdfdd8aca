//! The damped step by Schur elimination of the eliminated blocks
//! (docs/theory.md §7.4): `S = A − Σ_e B_e C_e⁻¹ B_eᵀ`, Cholesky (faer) or
//! a pseudo-inverse when rank deficient, then back-substitution.

use super::layout::Layout;
use super::normal::Normal;
use super::solver::Options;
use crate::linalg;
use nalgebra::{DMatrix, DVector};

fn small_inverse(c: &DMatrix<f64>) -> (DMatrix<f64>, bool) {
    if let Some(ch) = c.clone().cholesky() {
        return (ch.inverse(), false);
    }
    let (p, _) = linalg::sym_pinv(c, 1e-14);
    (p, true)
}

/// `S −= (b bᵀ)·inv` on the upper triangle of the flat row-major n_G × n_G
/// `S`, over the global rows `rows` (ascending) of one eliminated value.
pub(crate) fn subtract_rank1_upper(s: &mut [f64], ng: usize, rows: &[usize], b: &[f64], inv: f64) {
    for (li, &gi) in rows.iter().enumerate() {
        let bi = b[li] * inv;
        let row = &mut s[gi * ng..(gi + 1) * ng];
        // rows ascend: the pairs (li, lj ≥ li) are the upper triangle
        for (&gj, &bj) in rows[li..].iter().zip(&b[li..]) {
            row[gj] -= bi * bj;
        }
    }
}

/// `S −= upd` (rows × rows, over the global rows `rows`) on S's upper triangle.
pub(crate) fn subtract_block_upper(s: &mut [f64], ng: usize, rows: &[usize], upd: &DMatrix<f64>) {
    for (li, &gi) in rows.iter().enumerate() {
        for (lj, &gj) in rows.iter().enumerate() {
            if gj >= gi {
                s[gi * ng + gj] -= upd[(li, lj)];
            }
        }
    }
}

/// Copies the upper triangle of a flat row-major n × n matrix into its lower one.
pub(crate) fn mirror_upper_flat(s: &mut [f64], n: usize) {
    for r in 0..n {
        for c in r + 1..n {
            s[c * n + r] = s[r * n + c];
        }
    }
}

/// The damped step: δ_G and, flat, δ_e of every eliminated block.
pub(crate) struct Step {
    pub dg: DVector<f64>,
    pub de: Vec<f64>,
    pub deficient: bool,
}

/// Solves the damped system by Schur elimination (module doc).
pub(crate) fn solve_schur(n: &Normal, layout: &Layout, mu: f64, opts: &Options) -> Option<Step> {
    let ng = layout.n_global;
    let damp = |v: f64| v.clamp(opts.min_diagonal, opts.max_diagonal);
    // S row-major, flat; the one-value blocks update its upper triangle only
    // (mirrored below), the others all of it.
    let mut sf = n.a.clone();
    for k in 0..ng {
        sf[k * ng + k] += mu * damp(n.a[k * ng + k]);
    }
    let mut rhs = DVector::from_iterator(ng, n.g.iter().map(|v| -v));
    // C_e⁻¹ of every block, flat (same offsets as C).
    let mut cinv = vec![0.0; n.c.len()];
    let mut deficient = false;
    for (e, blk) in layout.elim.iter().enumerate() {
        let (t, co, bo, go) = (blk.t, n.c_off[e], n.b_off[e], n.ge_off[e]);
        let b = &n.b[bo..bo + blk.rows.len() * t];
        if t == 1 {
            // One nuisance value (a pose's joint value): S −= b bᵀ/c, rhs += b g/c.
            let c = n.c[co] + mu * damp(n.c[co]);
            if c.is_nan() || c <= 0.0 {
                return None;
            }
            let inv = 1.0 / c;
            cinv[co] = inv;
            let g = n.ge[go];
            for (&gi, &bi) in blk.rows.iter().zip(b) {
                rhs[gi] += bi * inv * g;
            }
            subtract_rank1_upper(&mut sf, ng, &blk.rows, b, inv);
            continue;
        }
        let mut cd = n.c_matrix(layout, e);
        for k in 0..t {
            cd[(k, k)] += mu * damp(n.c[co + k * t + k]);
        }
        let (ci, def) = small_inverse(&cd);
        deficient |= def;
        for r in 0..t {
            for c in 0..t {
                cinv[co + r * t + c] = ci[(r, c)];
            }
        }
        let bm = n.b_matrix(layout, e);
        let w = &bm * &ci; // rows × t
        let upd = &w * bm.transpose();
        let wg = &w * n.ge_vector(layout, e);
        for (li, &gi) in blk.rows.iter().enumerate() {
            rhs[gi] += wg[li];
        }
        subtract_block_upper(&mut sf, ng, &blk.rows, &upd);
    }
    mirror_upper_flat(&mut sf, ng);
    let s = DMatrix::from_row_slice(ng, ng, &sf);
    let dg = match linalg::cholesky_solve(&s, &rhs) {
        Some(d) => d,
        None => {
            deficient = true;
            linalg::sym_pinv_solve(&s, &rhs, 1e-14).0
        }
    };
    if dg.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // δ_e = C_e⁻¹ (−g_e − B_eᵀ δ_G)
    let mut de = vec![0.0; n.ge.len()];
    let mut tmp = Vec::new();
    for (e, blk) in layout.elim.iter().enumerate() {
        let (t, co, bo, go) = (blk.t, n.c_off[e], n.b_off[e], n.ge_off[e]);
        tmp.clear();
        for c in 0..t {
            let mut acc = -n.ge[go + c];
            for (li, &gi) in blk.rows.iter().enumerate() {
                acc -= n.b[bo + li * t + c] * dg[gi];
            }
            tmp.push(acc);
        }
        for r in 0..t {
            de[go + r] = (0..t).map(|c| cinv[co + r * t + c] * tmp[c]).sum();
        }
    }
    Some(Step { dg, de, deficient })
}

/// δᵀHδ from the blocks.
pub(crate) fn quad(n: &Normal, layout: &Layout, st: &Step) -> f64 {
    let ng = layout.n_global;
    let dg = &st.dg;
    let mut q = 0.0;
    for r in 0..ng {
        let mut acc = 0.0;
        for c in 0..ng {
            acc += n.a[r * ng + c] * dg[c];
        }
        q += dg[r] * acc;
    }
    for (e, blk) in layout.elim.iter().enumerate() {
        let (t, co, bo, go) = (blk.t, n.c_off[e], n.b_off[e], n.ge_off[e]);
        for c in 0..t {
            let mut btd = 0.0;
            for (li, &gi) in blk.rows.iter().enumerate() {
                btd += n.b[bo + li * t + c] * dg[gi];
            }
            q += 2.0 * st.de[go + c] * btd;
            for c2 in 0..t {
                q += st.de[go + c] * n.c[co + c * t + c2] * st.de[go + c2];
            }
        }
    }
    q
}

pub(crate) fn gradient_max(n: &Normal) -> f64 {
    n.g.iter().chain(n.ge.iter()).fold(0.0f64, |m, v| m.max(v.abs()))
}
