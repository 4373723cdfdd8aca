//! Linearisation (whitening, Triggs-corrected losses, tangent Jacobians)
//! and the normal equations in Schur-ready blocks, serial or in parallel
//! with the same bits (docs/theory.md §7.3-7.4).

use super::layout::{Layout, Slot};
use super::problem::{Problem, Values};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// The corrected, whitened linearisation of one residual block.
pub(crate) struct Linearized<'a> {
    pub residual: &'a [f64],
    /// (parameter index within the block, tangent Jacobian m×t row-major)
    pub jacobians: &'a [(usize, Vec<f64>)],
}

/// Triggs' correction from `[ρ, ρ′, ρ″]` at `s = ‖r‖²`: the residual's
/// scale, `√ρ′` and `α/s`, for `r̃ = scale·r` and `J̃ = √ρ′ (I − (α/s) r rᵀ) J`.
pub(crate) fn triggs(rho: [f64; 3], s: f64) -> (f64, f64, f64) {
    let sqrt_rho1 = rho[1].max(0.0).sqrt();
    if s > 0.0 && rho[1] > 0.0 && rho[2] != 0.0 {
        let d = 1.0 + 2.0 * s * rho[2] / rho[1];
        if d > 0.0 {
            let alpha = 1.0 - d.sqrt();
            return (sqrt_rho1 / (1.0 - alpha), sqrt_rho1, alpha / s);
        }
    }
    (sqrt_rho1, sqrt_rho1, 0.0)
}

/// For kernels: one 3-row residual block's whitened residual `r` and
/// Jacobian columns `j` (each 3 rows), loss-corrected in place (Triggs);
/// returns `½ρ`.
#[inline(always)]
pub(crate) fn apply_loss3(loss: &super::Loss, r: &mut [f64; 3], j: &mut [[f64; 3]]) -> f64 {
    let s = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let rho = loss.evaluate(s);
    let (scale_r, sqrt_rho1, alpha_s) = triggs(rho, s);
    if sqrt_rho1 != 1.0 || alpha_s != 0.0 {
        for col in j.iter_mut() {
            let k = alpha_s * (r[0] * col[0] + r[1] * col[1] + r[2] * col[2]);
            for c in 0..3 {
                col[c] = sqrt_rho1 * (col[c] - k * r[c]);
            }
        }
    }
    r.iter_mut().for_each(|v| *v *= scale_r);
    0.5 * rho[0]
}

/// For kernels: a run of Jacobian columns `j[col..col + len]` that belongs
/// to the global rows `off..off + len` (one parameter block's tangent).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Run {
    pub col: usize,
    pub off: usize,
    pub len: usize,
}

/// For kernels: adds `Jᵀr` to `g` and `JᵀJ` to the upper triangle of `A`
/// for the column runs `runs` (distinct blocks); [`mirror_upper`] completes
/// `A` once all points are in.
#[inline(always)]
pub(crate) fn add_runs3(n: &mut Normal, j: &[[f64; 3]], runs: &[Run], r: &[f64; 3]) {
    let ng = n.ng;
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for (ia, ra) in runs.iter().enumerate() {
        for (g, col) in n.g[ra.off..ra.off + ra.len].iter_mut().zip(&j[ra.col..ra.col + ra.len]) {
            *g += dot(col, r);
        }
        for rb in &runs[ia..] {
            // rows from the block that comes first in A: the upper triangle
            let (lo, hi) = if ra.off <= rb.off { (ra, rb) } else { (rb, ra) };
            let same = ra.off == rb.off;
            for a in 0..lo.len {
                let ja = &j[lo.col + a];
                let from = if same { a } else { 0 };
                let row = &mut n.a[(lo.off + a) * ng + hi.off + from..(lo.off + a) * ng + hi.off + hi.len];
                for (dst, jb) in row.iter_mut().zip(&j[hi.col + from..hi.col + hi.len]) {
                    *dst += dot(ja, jb);
                }
            }
        }
    }
}

/// Copies `A`'s upper triangle into its lower one.
pub(crate) fn mirror_upper(n: &mut Normal) {
    super::schur::mirror_upper_flat(&mut n.a, n.ng);
}

/// Evaluates every residual block at `x`, applying whitening and the loss
/// correction (Triggs), and calls `f` with each. Returns the cost, or None
/// when a residual cannot be evaluated.
pub(crate) fn linearize(p: &Problem, layout: &Layout, x: &Values, f: impl FnMut(usize, Linearized<'_>)) -> Option<f64> {
    let all: Vec<usize> = (0..p.residuals.len()).collect();
    linearize_some(p, layout, x, &all, f)
}

/// [`linearize`] over the residual blocks `indices`, in that order.
pub(crate) fn linearize_some(
    p: &Problem,
    layout: &Layout,
    x: &Values,
    indices: &[usize],
    mut f: impl FnMut(usize, Linearized<'_>),
) -> Option<f64> {
    let mut cost = 0.0;
    let mut jac_amb: Vec<Vec<f64>> = Vec::new();
    // Tangent Jacobians: a pool reused across residual blocks (no allocation per block).
    let mut out_j: Vec<(usize, Vec<f64>)> = Vec::new();
    let mut r = Vec::new();
    let mut ps: Vec<&[f64]> = Vec::new();
    let mut rtj = Vec::new();
    for &i in indices {
        let rb = &p.residuals[i];
        let m = rb.cost.num_residuals();
        r.clear();
        r.resize(m, 0.0);
        if jac_amb.len() < rb.params.len() {
            jac_amb.resize(rb.params.len(), Vec::new());
        }
        for (k, q) in rb.params.iter().enumerate() {
            jac_amb[k].clear();
            jac_amb[k].resize(m * p.params[q.0].manifold.ambient_size(), 0.0);
        }
        ps.clear();
        ps.extend(rb.params.iter().map(|q| &x[q.0]));
        if !rb.cost.evaluate(&ps, &mut r, Some(&mut jac_amb[..rb.params.len()])) || r.iter().any(|v| !v.is_finite()) {
            return None;
        }
        rb.whitening.apply(&mut r, m);
        let s: f64 = r.iter().map(|v| v * v).sum();
        let rho = rb.loss.evaluate(s);
        cost += 0.5 * rho[0];
        // Triggs correction: r̃ = (√ρ′/(1−α)) r, J̃ = √ρ′ (I − α r rᵀ/‖r‖²) J with
        // ½α² − α − (ρ″/ρ′) s = 0, so that J̃ᵀJ̃ = Jᵀ(ρ′ I + 2ρ″ r rᵀ)J exactly; used
        // while its discriminant is positive, else plain √ρ′ re-weighting.
        let (scale_r, sqrt_rho1, alpha_s) = triggs(rho, s);
        let mut used = 0;
        for (k, q) in rb.params.iter().enumerate() {
            if matches!(layout.slots[q.0], Slot::Const) {
                continue;
            }
            let man = p.params[q.0].manifold;
            let (a, t) = (man.ambient_size(), man.tangent_size());
            let ja = &mut jac_amb[k];
            rb.whitening.apply(ja, m);
            if alpha_s != 0.0 {
                rtj.clear();
                rtj.extend((0..a).map(|c| (0..m).map(|rr| r[rr] * ja[rr * a + c]).sum::<f64>()));
                for rr in 0..m {
                    for c in 0..a {
                        ja[rr * a + c] -= alpha_s * r[rr] * rtj[c];
                    }
                }
            }
            if out_j.len() <= used {
                out_j.push((0, Vec::new()));
            }
            let slot = &mut out_j[used];
            slot.0 = k;
            let jt = &mut slot.1;
            jt.clear();
            jt.resize(m * t, 0.0);
            man.project_jacobian(&x[q.0], ja, m, sqrt_rho1, jt);
            used += 1;
        }
        r.iter_mut().for_each(|v| *v *= scale_r);
        f(i, Linearized { residual: &r, jacobians: &out_j[..used] });
    }
    Some(cost)
}

/// Cost at `x` without Jacobians.
pub(crate) fn evaluate_cost(p: &Problem, layout: &Layout, x: &Values, parallel: bool) -> Option<f64> {
    let chunk_cost = |idx: &Vec<usize>| -> Option<f64> {
        let mut cost = 0.0;
        let mut r = Vec::new();
        let mut ps: Vec<&[f64]> = Vec::new();
        for &i in idx {
            let rb = &p.residuals[i];
            let m = rb.cost.num_residuals();
            r.clear();
            r.resize(m, 0.0);
            ps.clear();
            ps.extend(rb.params.iter().map(|q| &x[q.0]));
            if !rb.cost.evaluate(&ps, &mut r, None) || r.iter().any(|v| !v.is_finite()) {
                return None;
            }
            rb.whitening.apply(&mut r, m);
            cost += 0.5 * rb.loss.evaluate(r.iter().map(|v| v * v).sum())[0];
        }
        Some(cost)
    };
    let parts: Vec<Option<f64>> =
        if parallel { layout.chunks.par_iter().map(chunk_cost).collect() } else { layout.chunks.iter().map(chunk_cost).collect() };
    // summed in chunk order: the same bits serial or parallel
    parts.into_iter().sum()
}

/// A hand-written linearisation of a whole problem: the same cost and
/// normal equations as [`build_normal`] / [`evaluate_cost`] on the problem's
/// residual blocks, from fixed-size code with no per-block dispatch or
/// allocation (a caller's kernel for its own residual; `calib::kernel`).
pub(crate) trait Kernel: Sync {
    /// Cost and normal equations at `x` (A and every C symmetric, both
    /// triangles filled), or None when a residual cannot be evaluated.
    fn normal(&self, layout: &Layout, x: &Values) -> Option<(f64, Normal)>;
    /// Cost at `x`, or None.
    fn cost(&self, x: &Values) -> Option<f64>;
}

/// [`build_normal`] through `kernel` when there is one.
pub(crate) fn normal_with(p: &Problem, kernel: Option<&dyn Kernel>, layout: &Layout, x: &Values, parallel: bool) -> Option<(f64, Normal)> {
    match kernel {
        Some(k) => k.normal(layout, x),
        None => {
            assert!(!p.structural, "a structure-only problem is linearised by its kernel");
            build_normal(p, layout, x, parallel)
        }
    }
}

/// [`evaluate_cost`] through `kernel` when there is one.
pub(crate) fn cost_with(p: &Problem, kernel: Option<&dyn Kernel>, layout: &Layout, x: &Values, parallel: bool) -> Option<f64> {
    match kernel {
        Some(k) => k.cost(x),
        None => {
            assert!(!p.structural, "a structure-only problem is evaluated by its kernel");
            evaluate_cost(p, layout, x, parallel)
        }
    }
}

/// The normal equations in Schur-ready blocks, stored flat: `a` (n_G × n_G,
/// row-major) and `g` over the global parameters; per eliminated block e its
/// `C_e` (t×t), `g_e` (t) and `B_e` (rows_e × t, row-major) at offsets.
pub(crate) struct Normal {
    pub ng: usize,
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
        Normal { ng, a: vec![0.0; ng * ng], g: vec![0.0; ng], c: vec![0.0; nc], ge: vec![0.0; nge], b: vec![0.0; nb], c_off, ge_off, b_off }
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
}

/// A chunk's cost, A and g, to be summed in chunk order.
type ChunkSums = (f64, Vec<f64>, Vec<f64>);

/// Where a chunk accumulates: its own A and g (summed over chunks in chunk
/// order afterwards) and its eliminated blocks' C, g_e, B (owned outright).
struct ChunkSink<'a> {
    a: Vec<f64>,
    g: Vec<f64>,
    c: &'a mut [f64],
    ge: &'a mut [f64],
    b: &'a mut [f64],
    c0: usize,
    ge0: usize,
    b0: usize,
}

fn accumulate_chunk(
    p: &Problem,
    layout: &Layout,
    n_offs: (&[usize], &[usize], &[usize]),
    x: &Values,
    idx: &[usize],
    sink: &mut ChunkSink<'_>,
) -> Option<f64> {
    let ng = layout.n_global;
    let (c_off, ge_off, b_off) = n_offs;
    linearize_some(p, layout, x, idx, |i, lin| {
        let rb = &p.residuals[i];
        let m = lin.residual.len();
        let r = lin.residual;
        for (pa, (ka, ja)) in lin.jacobians.iter().enumerate() {
            let slot_a = layout.slots[rb.params[*ka].0];
            let ta = match slot_a {
                Slot::Global { t, .. } | Slot::Elim { t, .. } => t,
                Slot::Const => unreachable!(),
            };
            for c in 0..ta {
                let mut acc = 0.0;
                for rr in 0..m {
                    acc += ja[rr * ta + c] * r[rr];
                }
                match slot_a {
                    Slot::Global { off, .. } => sink.g[off + c] += acc,
                    Slot::Elim { e, .. } => sink.ge[ge_off[e] - sink.ge0 + c] += acc,
                    Slot::Const => {}
                }
            }
            // Each unordered pair once: blocks after this one, and this
            // block's own upper triangle; A and the C blocks are mirrored
            // once at the end (build_normal).
            for (kb, jb) in &lin.jacobians[pa..] {
                let slot_b = layout.slots[rb.params[*kb].0];
                let tb = match slot_b {
                    Slot::Global { t, .. } | Slot::Elim { t, .. } => t,
                    Slot::Const => unreachable!(),
                };
                let same = kb == ka;
                // (G, E) and (E, G) both go to B_e, rows from the global block.
                let (ja, ta, jb, tb, slot_a, slot_b, kg) = match (slot_a, slot_b) {
                    (Slot::Elim { .. }, Slot::Global { .. }) => (jb.as_slice(), tb, ja.as_slice(), ta, slot_b, slot_a, *kb),
                    _ => (ja.as_slice(), ta, jb.as_slice(), tb, slot_a, slot_b, *ka),
                };
                // (target slice, its row stride, row offset, column offset)
                let (dst, stride, r0, c0): (&mut [f64], usize, usize, usize) = match (slot_a, slot_b) {
                    (Slot::Global { off: oa, .. }, Slot::Global { off: ob, .. }) => (&mut sink.a[..], ng, oa, ob),
                    (Slot::Global { .. }, Slot::Elim { e, .. }) => {
                        let (o, len) = (b_off[e] - sink.b0, layout.elim[e].rows.len() * tb);
                        (&mut sink.b[o..o + len], tb, layout.brow(i)[kg], 0)
                    }
                    (Slot::Elim { e, .. }, Slot::Elim { .. }) => {
                        let o = c_off[e] - sink.c0;
                        (&mut sink.c[o..o + tb * tb], tb, 0, 0)
                    }
                    _ => continue,
                };
                // dst block += Σ_rows ja_rowᵀ ⊗ jb_row (outer products over slices).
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
    })
}

pub(crate) fn build_normal(p: &Problem, layout: &Layout, x: &Values, parallel: bool) -> Option<(f64, Normal)> {
    let ng = layout.n_global;
    let mut n = Normal::new(layout);
    // Split the eliminated storage into the chunks' contiguous ranges.
    let ranges: Vec<(usize, usize, usize, usize, usize, usize)> = layout
        .chunk_e
        .iter()
        .map(|r| {
            let span = |off: &[usize], size: &dyn Fn(usize) -> usize| -> (usize, usize) {
                match (layout.e_order[r.clone()].first(), layout.e_order[r.clone()].last()) {
                    (Some(&f), Some(&l)) => (off[f], off[l] + size(l)),
                    _ => (0, 0),
                }
            };
            let (c0, c1) = span(&n.c_off, &|e| layout.elim[e].t * layout.elim[e].t);
            let (g0, g1) = span(&n.ge_off, &|e| layout.elim[e].t);
            let (b0, b1) = span(&n.b_off, &|e| layout.elim[e].rows.len() * layout.elim[e].t);
            (c0, c1, g0, g1, b0, b1)
        })
        .collect();
    let offs = (n.c_off.clone(), n.ge_off.clone(), n.b_off.clone());
    let results: Vec<Option<ChunkSums>> = {
        let (mut c_rest, mut g_rest, mut b_rest) = (&mut n.c[..], &mut n.ge[..], &mut n.b[..]);
        let (mut c_pos, mut g_pos, mut b_pos) = (0, 0, 0);
        let mut sinks = Vec::with_capacity(ranges.len());
        for &(c0, c1, g0, g1, b0, b1) in &ranges {
            // empty chunks own empty ranges at the current position
            let (c0, c1) = if c1 > c0 { (c0, c1) } else { (c_pos, c_pos) };
            let (g0, g1) = if g1 > g0 { (g0, g1) } else { (g_pos, g_pos) };
            let (b0, b1) = if b1 > b0 { (b0, b1) } else { (b_pos, b_pos) };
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
            sinks.push(ChunkSink { a: Vec::new(), g: Vec::new(), c: cm, ge: gm, b: bm, c0, ge0: g0, b0 });
        }
        let run = |(idx, mut sink): (&Vec<usize>, ChunkSink<'_>)| -> Option<ChunkSums> {
            sink.a = vec![0.0; ng * ng];
            sink.g = vec![0.0; ng];
            let cost = accumulate_chunk(p, layout, (&offs.0, &offs.1, &offs.2), x, idx, &mut sink)?;
            Some((cost, std::mem::take(&mut sink.a), std::mem::take(&mut sink.g)))
        };
        if parallel {
            layout.chunks.par_iter().zip(sinks.into_par_iter()).map(run).collect()
        } else {
            layout.chunks.iter().zip(sinks).map(run).collect()
        }
    };
    // Sum the chunks' A, g and cost in chunk order: the same bits either way.
    let mut cost = 0.0;
    for r in results {
        let (c, a, g) = r?;
        cost += c;
        n.a.iter_mut().zip(&a).for_each(|(x, y)| *x += y);
        n.g.iter_mut().zip(&g).for_each(|(x, y)| *x += y);
    }
    // Every off-diagonal pair was accumulated in exactly one of its two
    // cells: the symmetric matrix is their sum in both.
    for r in 0..ng {
        for c in r + 1..ng {
            let v = n.a[r * ng + c] + n.a[c * ng + r];
            n.a[r * ng + c] = v;
            n.a[c * ng + r] = v;
        }
    }
    for (e, blk) in layout.elim.iter().enumerate() {
        let (t, o) = (blk.t, n.c_off[e]);
        for r in 0..t {
            for c in r + 1..t {
                let v = n.c[o + r * t + c] + n.c[o + c * t + r];
                n.c[o + r * t + c] = v;
                n.c[o + c * t + r] = v;
            }
        }
    }
    Some((cost, n))
}

/// For tests: asserts that kernel `k` gives problem `p`'s generic cost and
/// normal equations at `x` (Schur or dense layout), every part to 1e-9 of its
/// largest entry. `context` names the case in a failure.
#[cfg(test)]
pub(crate) fn assert_kernel_matches(p: &Problem, k: &dyn Kernel, x: &Values, schur: bool, context: &str) {
    let layout = Layout::new(p, schur).expect("layout");
    let named = |(cost, n): (f64, Normal), only: f64| {
        vec![("cost", vec![cost]), ("cost without Jacobians", vec![only]), ("A", n.a), ("g", n.g), ("C", n.c), ("g_e", n.ge), ("B", n.b)]
    };
    let generic = named(build_normal(p, &layout, x, false).expect("generic"), evaluate_cost(p, &layout, x, false).expect("cost"));
    let fast = named(k.normal(&layout, x).expect("kernel"), k.cost(x).expect("kernel cost"));
    for ((name, a), (_, f)) in generic.iter().zip(&fast) {
        assert_eq!(a.len(), f.len(), "{context} Schur {schur} {name}");
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        let worst = a.iter().zip(f).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        // r = Rv + c − m cancels metres down to micrometres: rounding of ε·1e3/1e-3 ≈ 2e-10
        // relative is the floor for two correct evaluations (a wrong term is O(1)).
        assert!(worst <= 1e-9 * scale, "{context} Schur {schur} {name}: differs by {worst:e} of {scale:e}");
    }
}
