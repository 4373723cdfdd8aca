//! The normal equations in Schur-ready blocks and how residual blocks are
//! added to them: Triggs-corrected, whitened rows of any size (the dynamic
//! path) or of a fixed size `M` (monomorphised, for sized cost functions),
//! chunk by chunk (docs/theory.md §7.3-7.4).

use super::layout::{Layout, Slot};
use super::values::ParamId;
use crate::tol;
use nalgebra::{DMatrix, DVector};

/// Triggs' correction from `[ρ, ρ′, ρ″]` at `s = ‖r‖²`: the residual's
/// scale, `√ρ′` and `α/s`, for `r̃ = scale·r` and `J̃ = √ρ′ (I − (α/s) r rᵀ) J`
/// with `½α² − α − (ρ″/ρ′) s = 0`, so that `J̃ᵀJ̃ = Jᵀ(ρ′ I + 2ρ″ r rᵀ)J`
/// exactly; used while its discriminant `D = 1 + 2sρ″/ρ′` exceeds
/// [`tol::TRIGGS_MIN_D`], else plain `√ρ′` re-weighting (Ceres' corrector).
pub(crate) fn triggs(rho: [f64; 3], s: f64) -> (f64, f64, f64) {
    let sqrt_rho1 = rho[1].max(0.0).sqrt();
    if s > 0.0 && rho[1] > 0.0 && rho[2] != 0.0 {
        let d = 1.0 + 2.0 * s * rho[2] / rho[1];
        if d > tol::TRIGGS_MIN_D {
            let alpha = 1.0 - d.sqrt();
            return (sqrt_rho1 / (1.0 - alpha), sqrt_rho1, alpha / s);
        }
    }
    (sqrt_rho1, sqrt_rho1, 0.0)
}

/// The normal equations in Schur-ready blocks, stored flat: `a` (n_G × n_G,
/// row-major) and `g` over the global parameters; per eliminated block e its
/// `C_e` (t×t), `g_e` (t) and `B_e` (rows_e × t, row-major) at offsets.
/// Only this module writes them.
#[derive(Clone)]
pub(crate) struct Normal {
    pub a: Vec<f64>,
    pub g: Vec<f64>,
    pub c: Vec<f64>,
    pub ge: Vec<f64>,
    pub b: Vec<f64>,
    pub c_off: Vec<usize>,
    pub ge_off: Vec<usize>,
    pub b_off: Vec<usize>,
}

impl Normal {
    pub(crate) fn new(layout: &Layout) -> Normal {
        let ng = layout.n_global;
        let ne = layout.elim.len();
        let (mut c_off, mut ge_off, mut b_off) = (vec![0; ne], vec![0; ne], vec![0; ne]);
        let (mut nc, mut nge, mut nb) = (0, 0, 0);
        // Chunk by chunk, so that every chunk owns contiguous ranges.
        for &e in &layout.e_order {
            let blk = &layout.elim[e];
            c_off[e] = nc;
            ge_off[e] = nge;
            b_off[e] = nb;
            nc += blk.t * blk.t;
            nge += blk.t;
            nb += blk.rows.len() * blk.t;
        }
        Normal { a: vec![0.0; ng * ng], g: vec![0.0; ng], c: vec![0.0; nc], ge: vec![0.0; nge], b: vec![0.0; nb], c_off, ge_off, b_off }
    }

    /// Decouples the held coordinates (`layout.held`): their rows and
    /// columns of A and B_e zero, their diagonal 1 and gradient 0, so that
    /// every step leaves them where they are (a subset manifold's tangent
    /// space) and the covariance of the rest is that of the reduced problem.
    pub(crate) fn hold(&mut self, layout: &Layout) {
        // the gradient along a held direction is no force on the step (the
        // reduced system is solved on their complement: schur::solve_step)
        for v in &layout.held_dirs {
            let c: f64 = v.iter().zip(&self.g).map(|(a, b)| a * b).sum();
            self.g.iter_mut().zip(v.iter()).for_each(|(g, a)| *g -= c * a);
        }
        if layout.held.is_empty() {
            return;
        }
        let ng = layout.n_global;
        for &i in &layout.held {
            for k in 0..ng {
                self.a[i * ng + k] = 0.0;
                self.a[k * ng + i] = 0.0;
            }
            self.a[i * ng + i] = 1.0;
            self.g[i] = 0.0;
        }
        for (e, blk) in layout.elim.iter().enumerate() {
            for (li, gi) in blk.rows.iter().enumerate() {
                if layout.held.binary_search(gi).is_ok() {
                    let o = self.b_off[e] + li * blk.t;
                    self.b[o..o + blk.t].iter_mut().for_each(|v| *v = 0.0);
                }
            }
        }
    }

    pub fn c_matrix(&self, layout: &Layout, e: usize) -> DMatrix<f64> {
        let t = layout.elim[e].t;
        DMatrix::from_row_slice(t, t, &self.c[self.c_off[e]..self.c_off[e] + t * t])
    }

    pub fn b_matrix(&self, layout: &Layout, e: usize) -> DMatrix<f64> {
        let (r, t) = (layout.elim[e].rows.len(), layout.elim[e].t);
        DMatrix::from_row_slice(r, t, &self.b[self.b_off[e]..self.b_off[e] + r * t])
    }

    pub fn ge_vector(&self, layout: &Layout, e: usize) -> DVector<f64> {
        let t = layout.elim[e].t;
        DVector::from_column_slice(&self.ge[self.ge_off[e]..self.ge_off[e] + t])
    }

    /// Cost and normal equations from `accumulate`, called once per chunk of
    /// `layout` with the chunk's residual blocks (ascending) and the chunk's
    /// sink; None when any chunk returns None. Chunks are summed in chunk
    /// order.
    pub(crate) fn assemble(layout: &Layout, accumulate: impl Fn(&[usize], &mut Sink<'_>) -> Option<f64>) -> Option<(f64, Normal)> {
        let ng = layout.n_global;
        let mut n = Normal::new(layout);
        // Split the eliminated storage into the chunks' contiguous ranges.
        let span = |r: &std::ops::Range<usize>, off: &[usize], size: &dyn Fn(usize) -> usize| -> Option<(usize, usize)> {
            match (layout.e_order[r.clone()].first(), layout.e_order[r.clone()].last()) {
                (Some(&f), Some(&l)) => Some((off[f], off[l] + size(l))),
                _ => None,
            }
        };
        let offs = (n.c_off.clone(), n.ge_off.clone(), n.b_off.clone());
        let mut cost = 0.0;
        {
            let (mut c_rest, mut g_rest, mut b_rest) = (&mut n.c[..], &mut n.ge[..], &mut n.b[..]);
            let (mut c_pos, mut g_pos, mut b_pos) = (0, 0, 0);
            let mut sinks = Vec::with_capacity(layout.chunks.len());
            for r in &layout.chunk_e {
                // empty chunks own empty ranges at the current position
                let (c0, c1) = span(r, &offs.0, &|e| layout.elim[e].t * layout.elim[e].t).unwrap_or((c_pos, c_pos));
                let (g0, g1) = span(r, &offs.1, &|e| layout.elim[e].t).unwrap_or((g_pos, g_pos));
                let (b0, b1) = span(r, &offs.2, &|e| layout.elim[e].rows.len() * layout.elim[e].t).unwrap_or((b_pos, b_pos));
                let (_, cr) = std::mem::take(&mut c_rest).split_at_mut(c0 - c_pos);
                let (cm, cr) = cr.split_at_mut(c1 - c0);
                let (_, gr) = std::mem::take(&mut g_rest).split_at_mut(g0 - g_pos);
                let (gm, gr) = gr.split_at_mut(g1 - g0);
                let (_, br) = std::mem::take(&mut b_rest).split_at_mut(b0 - b_pos);
                let (bm, br) = br.split_at_mut(b1 - b0);
                c_rest = cr;
                g_rest = gr;
                b_rest = br;
                (c_pos, g_pos, b_pos) = (c1, g1, b1);
                sinks.push(Sink {
                    layout,
                    a: Vec::new(),
                    g: Vec::new(),
                    c: cm,
                    ge: gm,
                    b: bm,
                    c_off: &offs.0,
                    ge_off: &offs.1,
                    b_off: &offs.2,
                    c0,
                    ge0: g0,
                    b0,
                    flat: Vec::new(),
                });
            }
            // One chunk's A and g at a time, in one pair of buffers zeroed
            // per chunk and summed into the total in chunk order (the same
            // sums as a buffer per chunk, without their allocation and page
            // faults: n_G² per chunk, 3.7 MB each at 680 parameters).
            let (mut a, mut g) = (vec![0.0; ng * ng], vec![0.0; ng]);
            for (k, (idx, mut sink)) in layout.chunks.iter().zip(sinks).enumerate() {
                if k > 0 {
                    a.fill(0.0);
                    g.fill(0.0);
                }
                sink.a = std::mem::take(&mut a);
                sink.g = std::mem::take(&mut g);
                let c = accumulate(idx, &mut sink)?;
                (a, g) = (std::mem::take(&mut sink.a), std::mem::take(&mut sink.g));
                cost += c;
                n.a.iter_mut().zip(&a).for_each(|(x, y)| *x += y);
                n.g.iter_mut().zip(&g).for_each(|(x, y)| *x += y);
            }
        }
        // Every off-diagonal pair was accumulated in exactly one of its two
        // cells: the symmetric matrix is their sum in both.
        symmetrise(&mut n.a, 0, ng);
        for (e, blk) in layout.elim.iter().enumerate() {
            symmetrise(&mut n.c, n.c_off[e], blk.t);
        }
        Some((cost, n))
    }
}

/// `m[o + r t + c] = m[o + c t + r] = their sum` for r < c.
fn symmetrise(m: &mut [f64], o: usize, t: usize) {
    for r in 0..t {
        for c in r + 1..t {
            let v = m[o + r * t + c] + m[o + c * t + r];
            m[o + r * t + c] = v;
            m[o + c * t + r] = v;
        }
    }
}

/// Where one chunk accumulates: its own A and g (summed over chunks in
/// chunk order afterwards) and its eliminated blocks' C, g_e, B (owned
/// outright). Each unordered pair of columns goes to one cell only (a
/// block's own pairs to its upper triangle); [`Normal::assemble`]
/// completes both triangles.
pub(crate) struct Sink<'a> {
    layout: &'a Layout,
    a: Vec<f64>,
    g: Vec<f64>,
    c: &'a mut [f64],
    ge: &'a mut [f64],
    b: &'a mut [f64],
    c_off: &'a [usize],
    ge_off: &'a [usize],
    b_off: &'a [usize],
    c0: usize,
    ge0: usize,
    b0: usize,
    /// [`Sink::add_sized_flat`]'s (global index, column) of a residual's free columns.
    flat: Vec<(usize, usize)>,
}

/// From this many parameter blocks a sized residual block is added column
/// by column ([`Sink::add_sized_flat`]); fewer (the geometric chain's
/// axes and target) keep the block-pair path's unrolled products.
const FLAT_BLOCKS: usize = 12;

/// Where the pair (block a, block b) of residual block i lands: a target
/// slice, its row stride and the row and column offsets; None when the pair
/// adds nothing.
type Cell<'s> = (&'s mut [f64], usize, usize, usize);

impl<'a> Sink<'a> {
    pub fn layout(&self) -> &'a Layout {
        self.layout
    }

    /// The gradient entries of a (free) parameter block.
    #[inline(always)]
    fn grad(&mut self, slot: Slot) -> &mut [f64] {
        match slot {
            Slot::Global { off, t } => &mut self.g[off..off + t],
            Slot::Elim { e, t } => {
                let o = self.ge_off[e] - self.ge0;
                &mut self.ge[o..o + t]
            }
            Slot::Const => &mut [],
        }
    }

    /// Target of the pair (slot_a, slot_b) of residual block i, with `kg` the
    /// index (in the residual's block list) of the global block of a
    /// (global, eliminated) pair; the pair is given as (global, eliminated)
    /// for B_e. None: nothing to add (a constant block).
    #[inline(always)]
    fn cell(&mut self, i: usize, slot_a: Slot, slot_b: Slot, kg: usize) -> Option<Cell<'_>> {
        let ng = self.layout.n_global;
        match (slot_a, slot_b) {
            (Slot::Global { off: oa, .. }, Slot::Global { off: ob, .. }) => Some((&mut self.a[..], ng, oa, ob)),
            (Slot::Global { .. }, Slot::Elim { e, t }) => {
                let (o, len) = (self.b_off[e] - self.b0, self.layout.elim[e].rows.len() * t);
                Some((&mut self.b[o..o + len], t, self.layout.brow(i)[kg], 0))
            }
            (Slot::Elim { e, t }, Slot::Elim { .. }) => {
                let o = self.c_off[e] - self.c0;
                Some((&mut self.c[o..o + t * t], t, 0, 0))
            }
            _ => None,
        }
    }

    /// Adds residual block i (rows `r`, tangent Jacobians `jac` as
    /// (index in `params`, m × t row-major), free blocks only) of any size.
    pub fn add_rows(&mut self, i: usize, params: &[ParamId], r: &[f64], jac: &[(usize, Vec<f64>)]) {
        let m = r.len();
        let layout: &'a Layout = self.layout;
        let slots = &layout.slots;
        for (pa, (ka, ja)) in jac.iter().enumerate() {
            let slot_a = slots[params[*ka].0];
            let ta = ja.len() / m.max(1);
            for (c, gv) in self.grad(slot_a).iter_mut().enumerate() {
                *gv += (0..m).map(|rr| ja[rr * ta + c] * r[rr]).sum::<f64>();
            }
            for (kb, jb) in &jac[pa..] {
                let slot_b = slots[params[*kb].0];
                let tb = jb.len() / m.max(1);
                let same = kb == ka;
                // (G, E) and (E, G) both go to B_e, rows from the global block.
                let (ja, ta, jb, tb, sa, sb, kg) = match (slot_a, slot_b) {
                    (Slot::Elim { .. }, Slot::Global { .. }) => (jb.as_slice(), tb, ja.as_slice(), ta, slot_b, slot_a, *kb),
                    _ => (ja.as_slice(), ta, jb.as_slice(), tb, slot_a, slot_b, *ka),
                };
                let Some((dst, stride, r0, c0)) = self.cell(i, sa, sb, kg) else { continue };
                // dst block += Σ_rows ja_rowᵀ ⊗ jb_row
                for (ra, rbw) in ja.chunks_exact(ta).zip(jb.chunks_exact(tb)).take(m) {
                    for (ia, &va) in ra.iter().enumerate() {
                        let o = (r0 + ia) * stride + c0;
                        let from = if same { ia } else { 0 };
                        for (d, &vb) in dst[o + from..o + tb].iter_mut().zip(&rbw[from..]) {
                            *d += va * vb;
                        }
                    }
                }
            }
        }
    }

    /// Adds residual block i of `M` rows: `r` and the Jacobian's columns
    /// `cols`, block k of `params` at `cols[col[k]..col[k + 1]]` (constant
    /// blocks' columns are skipped). Monomorphised per `M`; each pair of
    /// blocks is written straight into its cell by [`outer`], which is also
    /// monomorphised per pair of block sizes (Ceres' `SchurEliminator<kRow,
    /// kE, kF>`).
    #[inline(always)]
    pub fn add_sized<const M: usize>(&mut self, i: usize, params: &[ParamId], col: &[usize], cols: &[[f64; M]], r: &[f64; M]) {
        let layout: &'a Layout = self.layout;
        let ng = layout.n_global;
        let slots = &layout.slots;
        if params.len() >= FLAT_BLOCKS && params.iter().all(|q| !matches!(slots[q.0], Slot::Elim { .. })) {
            return self.add_sized_flat(params, col, cols, r);
        }
        for (ka, qa) in params.iter().enumerate() {
            let slot_a = slots[qa.0];
            let ca = &cols[col[ka]..col[ka + 1]];
            match slot_a {
                Slot::Const => continue,
                Slot::Global { off: oa, .. } => {
                    grad(&mut self.g[oa..oa + ca.len()], ca, r);
                    // this block's own upper triangle, then the blocks after it
                    outer::<M, true>(&mut self.a[oa * ng + oa..], ng, ca, ca);
                    for (kb, qb) in params.iter().enumerate().skip(ka + 1) {
                        let cb = &cols[col[kb]..col[kb + 1]];
                        match slots[qb.0] {
                            Slot::Global { off: ob, .. } => outer::<M, false>(&mut self.a[oa * ng + ob..], ng, ca, cb),
                            Slot::Elim { e, t } => self.add_b(i, e, t, ka, ca, cb),
                            Slot::Const => {}
                        }
                    }
                }
                Slot::Elim { e, t } => {
                    let o = self.ge_off[e] - self.ge0;
                    grad(&mut self.ge[o..o + t], ca, r);
                    let o = self.c_off[e] - self.c0;
                    outer::<M, true>(&mut self.c[o..o + t * t], t, ca, ca);
                    for (kb, qb) in params.iter().enumerate().skip(ka + 1) {
                        if let Slot::Global { .. } = slots[qb.0] {
                            let cb = &cols[col[kb]..col[kb + 1]];
                            self.add_b(i, e, t, kb, cb, ca);
                        }
                    }
                }
            }
        }
    }

    /// [`Sink::add_sized`] of a residual block of many parameter blocks, none
    /// eliminated (a point of a curve table touches four one-value blocks per
    /// curved joint, a drift four more): column by column instead of block
    /// pair by block pair, the pair (p, q) of free columns, p before q in
    /// the block list, into the same cell `A[g_p, g_q]` with the same
    /// product as the block path (so the same sums, bit for bit), without a
    /// dispatch per pair of blocks.
    #[inline(never)]
    fn add_sized_flat<const M: usize>(&mut self, params: &[ParamId], col: &[usize], cols: &[[f64; M]], r: &[f64; M]) {
        let layout: &'a Layout = self.layout;
        let ng = layout.n_global;
        let mut flat = std::mem::take(&mut self.flat);
        flat.clear();
        for (k, q) in params.iter().enumerate() {
            if let Slot::Global { off, .. } = layout.slots[q.0] {
                flat.extend((col[k]..col[k + 1]).enumerate().map(|(c, at)| (off + c, at)));
            }
        }
        for (p, &(gp, cp)) in flat.iter().enumerate() {
            let ca = &cols[cp];
            self.g[gp] += dot(ca, r);
            let row = &mut self.a[gp * ng..(gp + 1) * ng];
            for &(gq, cq) in &flat[p..] {
                row[gq] += dot(ca, &cols[cq]);
            }
        }
        self.flat = flat;
    }

    /// `B_e += J_gᵀ J_e` for the global block at index `kg` of residual i's
    /// list (columns `cg`) and eliminated block e (t columns `ce`).
    #[inline(always)]
    fn add_b<const M: usize>(&mut self, i: usize, e: usize, t: usize, kg: usize, cg: &[[f64; M]], ce: &[[f64; M]]) {
        let o = self.b_off[e] - self.b0 + self.layout.brow(i)[kg] * t;
        outer::<M, false>(&mut self.b[o..], t, cg, ce);
    }
}

/// `g += Jᵀ r` over one block's columns.
#[inline(always)]
fn grad<const M: usize>(g: &mut [f64], ca: &[[f64; M]], r: &[f64; M]) {
    for (gv, cv) in g.iter_mut().zip(ca) {
        *gv += dot(cv, r);
    }
}

/// `dst[ia·stride + ib] += ca[ia]·cb[ib]` (with `UPPER`, a block's own
/// pairs: `ib ≥ ia` only), dispatched to a loop of fixed trip counts for
/// the block sizes axcal's manifolds have (1, 2, 3, 4, 6): fully unrolled,
/// one bounds check per row (the generic loop spent more on its set-up per
/// row than on the products). Other sizes take the generic loop.
#[inline(always)]
fn outer<const M: usize, const UPPER: bool>(dst: &mut [f64], stride: usize, ca: &[[f64; M]], cb: &[[f64; M]]) {
    if UPPER {
        match ca.len() {
            1 => outer_fixed::<M, 1, 1, true>(dst, stride, ca, cb),
            2 => outer_fixed::<M, 2, 2, true>(dst, stride, ca, cb),
            3 => outer_fixed::<M, 3, 3, true>(dst, stride, ca, cb),
            4 => outer_fixed::<M, 4, 4, true>(dst, stride, ca, cb),
            6 => outer_fixed::<M, 6, 6, true>(dst, stride, ca, cb),
            _ => outer_any::<M, true>(dst, stride, ca, cb),
        }
    } else {
        match ca.len() {
            1 => outer_a::<M, 1>(dst, stride, ca, cb),
            2 => outer_a::<M, 2>(dst, stride, ca, cb),
            3 => outer_a::<M, 3>(dst, stride, ca, cb),
            4 => outer_a::<M, 4>(dst, stride, ca, cb),
            6 => outer_a::<M, 6>(dst, stride, ca, cb),
            _ => outer_any::<M, false>(dst, stride, ca, cb),
        }
    }
}

#[inline(always)]
fn outer_a<const M: usize, const TA: usize>(dst: &mut [f64], stride: usize, ca: &[[f64; M]], cb: &[[f64; M]]) {
    match cb.len() {
        1 => outer_fixed::<M, TA, 1, false>(dst, stride, ca, cb),
        2 => outer_fixed::<M, TA, 2, false>(dst, stride, ca, cb),
        3 => outer_fixed::<M, TA, 3, false>(dst, stride, ca, cb),
        4 => outer_fixed::<M, TA, 4, false>(dst, stride, ca, cb),
        6 => outer_fixed::<M, TA, 6, false>(dst, stride, ca, cb),
        _ => outer_any::<M, false>(dst, stride, ca, cb),
    }
}

#[inline(always)]
fn outer_fixed<const M: usize, const TA: usize, const TB: usize, const UPPER: bool>(
    dst: &mut [f64],
    stride: usize,
    ca: &[[f64; M]],
    cb: &[[f64; M]],
) {
    let ca: &[[f64; M]; TA] = ca.try_into().expect("TA columns");
    let cb: &[[f64; M]; TB] = cb.try_into().expect("TB columns");
    for ia in 0..TA {
        let row: &mut [f64; TB] = (&mut dst[ia * stride..ia * stride + TB]).try_into().expect("TB entries");
        for ib in if UPPER { ia } else { 0 }..TB {
            row[ib] += dot(&ca[ia], &cb[ib]);
        }
    }
}

#[inline(never)]
fn outer_any<const M: usize, const UPPER: bool>(dst: &mut [f64], stride: usize, ca: &[[f64; M]], cb: &[[f64; M]]) {
    for (ia, va) in ca.iter().enumerate() {
        let from = if UPPER { ia } else { 0 };
        for (d, vb) in dst[ia * stride + from..ia * stride + cb.len()].iter_mut().zip(&cb[from..]) {
            *d += dot(va, vb);
        }
    }
}

#[inline(always)]
pub(crate) fn dot<const M: usize>(a: &[f64; M], b: &[f64; M]) -> f64 {
    let mut s = 0.0;
    for k in 0..M {
        s += a[k] * b[k];
    }
    s
}
