//! Levenberg–Marquardt with Schur elimination (docs/theory.md §7).
//!
//! Each iteration solves `(H + μD) δ = −g` with `H = J̃ᵀJ̃`, `g = J̃ᵀr̃` from the
//! loss-corrected, whitened residuals, `D = diag(H)` clamped to
//! `[min_diagonal, max_diagonal]`. Eliminated blocks `e` (one per pose, say)
//! are removed first: with `H = [[A, B], [Bᵀ, C]]`, `C` block-diagonal,
//! `S = A − Σ_e B_e C_e⁻¹ B_eᵀ`, `S δ_G = −g_G + Σ_e B_e C_e⁻¹ g_e`,
//! `δ_e = C_e⁻¹(−g_e − B_eᵀ δ_G)`. The reduced system is solved by Cholesky
//! (faer), falling back to an eigen-decomposition pseudo-inverse when it is
//! rank deficient. μ follows Nielsen: on success μ ← μ·max(1/3, 1 − (2ρ−1)³),
//! ν ← 2; on failure μ ← μν, ν ← 2ν (ρ: actual over predicted decrease).

use super::problem::{ParamId, Problem};
use crate::error::{Error, Result};
use crate::linalg;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// How the linear system of each iteration is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinearSolver {
    /// Eliminate the blocks marked for elimination, then Cholesky on the reduced system.
    Schur,
    /// One dense system over every free parameter (for testing, small problems).
    Dense,
}

/// Solver options. `Options::default()` suits the calibration problems.
#[derive(Clone, Debug)]
pub struct Options {
    pub max_iterations: usize,
    pub max_time: Option<Duration>,
    /// Stop when |Δcost| ≤ function_tolerance · cost.
    pub function_tolerance: f64,
    /// Stop when max |g| ≤ gradient_tolerance.
    pub gradient_tolerance: f64,
    /// Stop when ‖δ‖ ≤ parameter_tolerance · (‖x‖ + parameter_tolerance).
    pub parameter_tolerance: f64,
    /// μ₀ = 1 / initial_trust_radius.
    pub initial_trust_radius: f64,
    pub min_diagonal: f64,
    pub max_diagonal: f64,
    /// A step is accepted when actual/predicted decrease exceeds this.
    pub min_relative_decrease: f64,
    pub linear_solver: LinearSolver,
    /// Linearise residual blocks in parallel (rayon). The blocks are summed
    /// in a fixed chunk order either way, so results are bit-identical to
    /// the serial run; worth it from a few thousand residual blocks.
    pub parallel: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iterations: 100,
            max_time: None,
            function_tolerance: 1e-12,
            gradient_tolerance: 1e-12,
            parameter_tolerance: 1e-12,
            initial_trust_radius: 1e4,
            min_diagonal: 1e-6,
            max_diagonal: 1e32,
            min_relative_decrease: 1e-3,
            linear_solver: LinearSolver::Schur,
            parallel: false,
        }
    }
}

impl Options {
    pub fn validate(&self) -> Result<()> {
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        let ok = self.max_iterations > 0
            && non_negative(self.function_tolerance)
            && non_negative(self.gradient_tolerance)
            && non_negative(self.parameter_tolerance)
            && self.initial_trust_radius.is_finite()
            && self.initial_trust_radius > 0.0
            && self.min_diagonal > 0.0
            && self.max_diagonal >= self.min_diagonal
            && (0.0..1.0).contains(&self.min_relative_decrease);
        if !ok {
            return Err(Error::Options(format!("nlls options out of range: {self:?}")));
        }
        Ok(())
    }
}

/// Why the solver stopped. Not converging is not an error: the last
/// parameters are kept.
#[derive(Clone, Debug, PartialEq)]
pub enum Termination {
    FunctionTolerance,
    GradientTolerance,
    ParameterTolerance,
    /// μ grew past 1e32 without an acceptable step: at a minimum to machine precision.
    TrustRegionTooSmall,
    MaxIterations,
    MaxTime,
    NoParameters,
    NumericalFailure(String),
}

impl Termination {
    pub fn converged(&self) -> bool {
        matches!(
            self,
            Termination::FunctionTolerance
                | Termination::GradientTolerance
                | Termination::ParameterTolerance
                | Termination::TrustRegionTooSmall
                | Termination::NoParameters
        )
    }
}

/// One row of the iteration table.
#[derive(Clone, Debug)]
pub struct Iteration {
    pub iteration: usize,
    pub cost: f64,
    pub cost_change: f64,
    pub gradient_max_norm: f64,
    pub step_norm: f64,
    pub mu: f64,
    pub relative_decrease: f64,
    pub accepted: bool,
    pub time: Duration,
}

/// What the solver did.
#[derive(Clone, Debug)]
pub struct Summary {
    pub initial_cost: f64,
    pub final_cost: f64,
    pub iterations: Vec<Iteration>,
    pub termination: Termination,
    pub residual_evaluations: usize,
    pub jacobian_evaluations: usize,
    pub linear_solver_requested: LinearSolver,
    pub linear_solver_used: LinearSolver,
    /// Reduced systems solved by pseudo-inverse (rank deficient).
    pub rank_deficient_solves: usize,
    pub num_residuals: usize,
    pub num_parameters: usize,
    pub num_eliminated_parameters: usize,
    pub total_time: Duration,
}

impl Summary {
    pub fn converged(&self) -> bool {
        self.termination.converged()
    }

    /// A Ceres-style report: the iteration table and the totals.
    pub fn full_report(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>4} {:>14} {:>11} {:>10} {:>10} {:>9} {:>9} {:>10}",
            "iter", "cost", "cost_change", "|gradient|", "|step|", "mu", "rho", "time_ms"
        );
        for it in &self.iterations {
            let _ = writeln!(
                s,
                "{:>4} {:>14.6e} {:>11.3e} {:>10.3e} {:>10.3e} {:>9.2e} {:>9.2e} {:>10.3}{}",
                it.iteration,
                it.cost,
                it.cost_change,
                it.gradient_max_norm,
                it.step_norm,
                it.mu,
                it.relative_decrease,
                it.time.as_secs_f64() * 1e3,
                if it.accepted { "" } else { "  (rejected)" }
            );
        }
        let _ = writeln!(
            s,
            "residuals {} | parameters {} ({} eliminated)",
            self.num_residuals, self.num_parameters, self.num_eliminated_parameters
        );
        let _ = writeln!(
            s,
            "linear solver: requested {:?}, used {:?} ({} rank-deficient solves)",
            self.linear_solver_requested, self.linear_solver_used, self.rank_deficient_solves
        );
        let _ = writeln!(s, "cost: initial {:.6e}, final {:.6e}", self.initial_cost, self.final_cost);
        let _ = writeln!(
            s,
            "evaluations: {} residual, {} jacobian; time {:.3} ms",
            self.residual_evaluations,
            self.jacobian_evaluations,
            self.total_time.as_secs_f64() * 1e3
        );
        let _ = writeln!(s, "termination: {:?}", self.termination);
        s
    }
}

#[derive(Clone, Copy, Debug)]
pub(crate) enum Slot {
    Const,
    Global { off: usize, t: usize },
    Elim { e: usize, t: usize },
}

pub(crate) struct ElimBlock {
    pub t: usize,
    /// Global tangent rows this block couples to, ascending.
    pub rows: Vec<usize>,
}

/// Index of the free parameters.
pub(crate) struct Layout {
    pub slots: Vec<Slot>,
    pub n_global: usize,
    pub elim: Vec<ElimBlock>,
    pub n_elim: usize,
    /// Per residual block, per parameter: row of that (global) block inside B_e.
    pub res_brow: Vec<Vec<usize>>,
    /// Residual blocks in chunks of about [`CHUNK`]; all residuals of one
    /// eliminated block are in one chunk.
    pub chunks: Vec<Vec<usize>>,
    /// Eliminated blocks in storage order: chunk by chunk.
    pub e_order: Vec<usize>,
    /// Per chunk, the range of `e_order` it owns.
    pub chunk_e: Vec<std::ops::Range<usize>>,
}

/// Residual blocks per chunk of the (parallel or serial) linearisation.
pub const CHUNK: usize = 256;

impl Layout {
    pub fn new(p: &Problem, schur: bool) -> Result<Layout> {
        let mut slots = Vec::with_capacity(p.params.len());
        let (mut n_global, mut elim) = (0, Vec::new());
        let mut n_elim = 0;
        for b in &p.params {
            let t = b.manifold.tangent_size();
            slots.push(if b.constant {
                Slot::Const
            } else if b.eliminate && schur {
                elim.push(ElimBlock { t, rows: vec![] });
                n_elim += t;
                Slot::Elim { e: elim.len() - 1, t }
            } else {
                n_global += t;
                Slot::Global { off: n_global - t, t }
            });
        }
        let mut res_elim = Vec::with_capacity(p.residuals.len());
        for (i, r) in p.residuals.iter().enumerate() {
            let es: Vec<usize> =
                r.params.iter().filter_map(|q| if let Slot::Elim { e, .. } = slots[q.0] { Some(e) } else { None }).collect();
            if es.len() > 1 && es.iter().any(|&e| e != es[0]) {
                return Err(Error::Options(format!(
                    "residual block {i} touches two eliminated parameter blocks: Schur elimination needs at most one"
                )));
            }
            let e = es.first().copied();
            if let Some(e) = e {
                for q in &r.params {
                    if let Slot::Global { off, t } = slots[q.0] {
                        elim[e].rows.extend(off..off + t);
                    }
                }
            }
            res_elim.push(e);
        }
        for e in elim.iter_mut() {
            e.rows.sort_unstable();
            e.rows.dedup();
        }
        let res_brow = p
            .residuals
            .iter()
            .zip(&res_elim)
            .map(|(r, e)| {
                r.params
                    .iter()
                    .map(|q| match (slots[q.0], e) {
                        (Slot::Global { off, .. }, Some(e)) => elim[*e].rows.binary_search(&off).expect("row present"),
                        _ => usize::MAX,
                    })
                    .collect()
            })
            .collect();
        // Chunks: a residual joins the chunk of its eliminated block if that
        // block already has one, else the current chunk.
        let mut chunks: Vec<Vec<usize>> = vec![Vec::new()];
        let mut e_chunk = vec![usize::MAX; elim.len()];
        for (i, e) in res_elim.iter().enumerate() {
            match e.map(|e| (e, e_chunk[e])) {
                Some((_, c)) if c != usize::MAX => chunks[c].push(i),
                other => {
                    if chunks.last().is_some_and(|c| c.len() >= CHUNK) {
                        chunks.push(Vec::new());
                    }
                    let cur = chunks.len() - 1;
                    if let Some((e, _)) = other {
                        e_chunk[e] = cur;
                    }
                    chunks[cur].push(i);
                }
            }
        }
        let mut e_order = Vec::with_capacity(elim.len());
        let mut chunk_e = Vec::with_capacity(chunks.len());
        for k in 0..chunks.len() {
            let start = e_order.len();
            e_order.extend((0..elim.len()).filter(|&e| e_chunk[e] == k));
            chunk_e.push(start..e_order.len());
        }
        // blocks touched by no residual: stored last, owned by no chunk
        e_order.extend((0..elim.len()).filter(|&e| e_chunk[e] == usize::MAX));
        Ok(Layout { slots, n_global, elim, n_elim, res_brow, chunks, e_order, chunk_e })
    }

    pub fn n_total(&self) -> usize {
        self.n_global + self.n_elim
    }
}

/// The corrected, whitened linearisation of one residual block.
pub(crate) struct Linearized<'a> {
    pub residual: &'a [f64],
    /// (parameter index within the block, tangent Jacobian m×t row-major)
    pub jacobians: &'a [(usize, Vec<f64>)],
}

/// Evaluates every residual block at `x`, applying whitening and the loss
/// correction (Triggs), and calls `f` with each. Returns the cost, or None
/// when a residual cannot be evaluated.
pub(crate) fn linearize(p: &Problem, layout: &Layout, x: &[Vec<f64>], f: impl FnMut(usize, Linearized<'_>)) -> Option<f64> {
    let all: Vec<usize> = (0..p.residuals.len()).collect();
    linearize_some(p, layout, x, &all, f)
}

/// [`linearize`] over the residual blocks `indices`, in that order.
pub(crate) fn linearize_some(
    p: &Problem,
    layout: &Layout,
    x: &[Vec<f64>],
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
        ps.extend(rb.params.iter().map(|q| x[q.0].as_slice()));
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
        let sqrt_rho1 = rho[1].max(0.0).sqrt();
        let (scale_r, alpha_s) = if s > 0.0 && rho[1] > 0.0 && rho[2] != 0.0 {
            let d = 1.0 + 2.0 * s * rho[2] / rho[1];
            if d > 0.0 {
                let alpha = 1.0 - d.sqrt();
                (sqrt_rho1 / (1.0 - alpha), alpha / s)
            } else {
                (sqrt_rho1, 0.0)
            }
        } else {
            (sqrt_rho1, 0.0)
        };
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
pub(crate) fn evaluate_cost(p: &Problem, layout: &Layout, x: &[Vec<f64>], parallel: bool) -> Option<f64> {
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
            ps.extend(rb.params.iter().map(|q| x[q.0].as_slice()));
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
    fn new(layout: &Layout) -> Normal {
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

    pub fn a_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.ng, self.ng, &self.a)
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
    x: &[Vec<f64>],
    idx: &[usize],
    sink: &mut ChunkSink<'_>,
) -> Option<f64> {
    let ng = layout.n_global;
    let (c_off, ge_off, b_off) = n_offs;
    linearize_some(p, layout, x, idx, |i, lin| {
        let rb = &p.residuals[i];
        let m = lin.residual.len();
        let r = lin.residual;
        for (ka, ja) in lin.jacobians {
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
            for (kb, jb) in lin.jacobians {
                let slot_b = layout.slots[rb.params[*kb].0];
                let tb = match slot_b {
                    Slot::Global { t, .. } | Slot::Elim { t, .. } => t,
                    Slot::Const => unreachable!(),
                };
                // (target slice, its row stride, row offset, column offset)
                let (dst, stride, r0, c0): (&mut [f64], usize, usize, usize) = match (slot_a, slot_b) {
                    (Slot::Global { off: oa, .. }, Slot::Global { off: ob, .. }) => (&mut sink.a[..], ng, oa, ob),
                    (Slot::Global { .. }, Slot::Elim { e, .. }) => {
                        let (o, len) = (b_off[e] - sink.b0, layout.elim[e].rows.len() * tb);
                        (&mut sink.b[o..o + len], tb, layout.res_brow[i][*ka], 0)
                    }
                    (Slot::Elim { e, .. }, Slot::Elim { .. }) => {
                        let o = c_off[e] - sink.c0;
                        (&mut sink.c[o..o + tb * tb], tb, 0, 0)
                    }
                    _ => continue,
                };
                // dst block += Σ_rows ja_rowᵀ ⊗ jb_row (outer products over slices).
                for (ra, rb) in ja.chunks_exact(ta).zip(jb.chunks_exact(tb)).take(m) {
                    for (ia, &va) in ra.iter().enumerate() {
                        let o = (r0 + ia) * stride + c0;
                        for (d, &vb) in dst[o..o + tb].iter_mut().zip(rb) {
                            *d += va * vb;
                        }
                    }
                }
            }
        }
    })
}

pub(crate) fn build_normal(p: &Problem, layout: &Layout, x: &[Vec<f64>], parallel: bool) -> Option<(f64, Normal)> {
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
    Some((cost, n))
}

fn small_inverse(c: &DMatrix<f64>) -> (DMatrix<f64>, bool) {
    if let Some(ch) = c.clone().cholesky() {
        return (ch.inverse(), false);
    }
    let (p, _) = linalg::sym_pinv(c, 1e-14);
    (p, true)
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
    let mut s = n.a_matrix();
    for k in 0..ng {
        s[(k, k)] += mu * damp(n.a[k * ng + k]);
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
            for (li, &gi) in blk.rows.iter().enumerate() {
                let bi = b[li] * inv;
                rhs[gi] += bi * g;
                for (lj, &gj) in blk.rows.iter().enumerate() {
                    s[(gi, gj)] -= bi * b[lj];
                }
            }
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
            for (lj, &gj) in blk.rows.iter().enumerate() {
                s[(gi, gj)] -= upd[(li, lj)];
            }
        }
    }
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
fn quad(n: &Normal, layout: &Layout, st: &Step) -> f64 {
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

fn gradient_max(n: &Normal) -> f64 {
    n.g.iter().chain(n.ge.iter()).fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Runs LM on `problem` from its current values; writes the final values back.
///
/// ```
/// use axcal::nlls::{solve, CostFunction, Loss, Manifold, Options, Problem, Whitening};
/// struct Line { x: f64, y: f64 } // y = a x + b
/// impl CostFunction for Line {
///     fn num_residuals(&self) -> usize { 1 }
///     fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
///         r[0] = p[0][0] * self.x + p[0][1] - self.y;
///         if let Some(j) = j { j[0][0] = self.x; j[0][1] = 1.0; }
///         true
///     }
/// }
/// let mut pb = Problem::new();
/// let ab = pb.add_parameter_block(&[0.0, 0.0], Manifold::Euclidean(2));
/// for (x, y) in [(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)] {
///     pb.add_residual_block(Box::new(Line { x, y }), &[ab], Loss::Trivial, Whitening::None);
/// }
/// let summary = solve(&mut pb, &Options::default()).unwrap();
/// assert!(summary.converged());
/// assert!((pb.values(ab)[0] - 2.0).abs() < 1e-12 && (pb.values(ab)[1] - 1.0).abs() < 1e-12);
/// ```
pub fn solve(problem: &mut Problem, opts: &Options) -> Result<Summary> {
    let mut run = LmRun::start(problem, opts)?;
    let mut iter = 1;
    while !run.done && iter <= opts.max_iterations {
        run.step(problem, opts, iter);
        iter += 1;
    }
    Ok(run.finish(problem))
}

/// One Levenberg–Marquardt run, iteration by iteration: [`solve`] drives it
/// in a loop, [`super::ArgminLm`] through argmin's `Executor`.
pub struct LmRun {
    layout: Layout,
    x: Vec<Vec<f64>>,
    x_new: Vec<Vec<f64>>,
    pub(crate) cost: f64,
    normal: Normal,
    pub(crate) mu: f64,
    nu: f64,
    pub(crate) gmax: f64,
    pub(crate) summary: Summary,
    start: Instant,
    /// The run has stopped (`summary.termination` says why).
    pub done: bool,
}

impl LmRun {
    /// Linearises at the problem's current values.
    pub fn start(problem: &Problem, opts: &Options) -> Result<LmRun> {
        opts.validate()?;
        let start = Instant::now();
        let layout = Layout::new(problem, opts.linear_solver == LinearSolver::Schur)?;
        let x: Vec<Vec<f64>> = problem.params.iter().map(|b| b.values.clone()).collect();
        let num_residuals = problem.residuals.iter().map(|r| r.cost.num_residuals()).sum();
        let mut summary = Summary {
            initial_cost: f64::NAN,
            final_cost: f64::NAN,
            iterations: vec![],
            termination: Termination::MaxIterations,
            residual_evaluations: 0,
            jacobian_evaluations: 1,
            linear_solver_requested: opts.linear_solver,
            linear_solver_used: opts.linear_solver,
            rank_deficient_solves: 0,
            num_residuals,
            num_parameters: layout.n_total(),
            num_eliminated_parameters: layout.n_elim,
            total_time: Duration::ZERO,
        };
        let mu = 1.0 / opts.initial_trust_radius;
        let x_new = x.clone();
        let Some((cost, normal)) = build_normal(problem, &layout, &x, opts.parallel) else {
            summary.termination = Termination::NumericalFailure("a residual could not be evaluated at the initial point".into());
            let normal = Normal::new(&layout);
            return Ok(LmRun { layout, x, x_new, cost: f64::NAN, normal, mu, nu: 2.0, gmax: f64::NAN, summary, start, done: true });
        };
        summary.initial_cost = cost;
        summary.final_cost = cost;
        let gmax = gradient_max(&normal);
        let mut run = LmRun { layout, x, x_new, cost, normal, mu, nu: 2.0, gmax, summary, start, done: false };
        if run.layout.n_total() == 0 {
            run.summary.termination = Termination::NoParameters;
            run.done = true;
            return Ok(run);
        }
        run.summary.iterations.push(Iteration {
            iteration: 0,
            cost,
            cost_change: 0.0,
            gradient_max_norm: gmax,
            step_norm: 0.0,
            mu,
            relative_decrease: 0.0,
            accepted: true,
            time: start.elapsed(),
        });
        if gmax <= opts.gradient_tolerance {
            run.summary.termination = Termination::GradientTolerance;
            run.done = true;
        }
        Ok(run)
    }

    /// One iteration (numbered `iter`): a step accepted or rejected.
    pub fn step(&mut self, problem: &Problem, opts: &Options, iter: usize) {
        if self.done {
            return;
        }
        if opts.max_time.is_some_and(|t| self.start.elapsed() > t) {
            self.summary.termination = Termination::MaxTime;
            self.done = true;
            return;
        }
        let Some(step) = solve_schur(&self.normal, &self.layout, self.mu, opts) else {
            self.mu *= self.nu;
            self.nu *= 2.0;
            if self.mu > 1e32 {
                self.summary.termination = Termination::NumericalFailure("the linear system could not be solved".into());
                self.done = true;
            }
            return;
        };
        self.summary.rank_deficient_solves += step.deficient as usize;
        let step_norm = (step.dg.norm_squared() + step.de.iter().map(|d| d * d).sum::<f64>()).sqrt();
        let x_norm = self
            .x
            .iter()
            .zip(&self.layout.slots)
            .filter(|(_, s)| !matches!(s, Slot::Const))
            .map(|(v, _)| v.iter().map(|a| a * a).sum::<f64>())
            .sum::<f64>()
            .sqrt();
        if step_norm <= opts.parameter_tolerance * (x_norm + opts.parameter_tolerance) {
            self.summary.termination = Termination::ParameterTolerance;
            self.done = true;
            return;
        }
        for (bi, b) in problem.params.iter().enumerate() {
            match self.layout.slots[bi] {
                Slot::Const => {}
                Slot::Global { off, t } => b.manifold.plus(&self.x[bi], &step.dg.as_slice()[off..off + t], &mut self.x_new[bi]),
                Slot::Elim { e, t } => {
                    let o = self.normal.ge_off[e];
                    b.manifold.plus(&self.x[bi], &step.de[o..o + t], &mut self.x_new[bi])
                }
            }
        }
        let n = &self.normal;
        let g_dot: f64 =
            n.g.iter().zip(step.dg.iter()).map(|(a, b)| a * b).sum::<f64>() + n.ge.iter().zip(&step.de).map(|(a, b)| a * b).sum::<f64>();
        let model = -(g_dot + 0.5 * quad(n, &self.layout, &step));
        self.summary.residual_evaluations += 1;
        let new_cost = evaluate_cost(problem, &self.layout, &self.x_new, opts.parallel);
        let (accepted, ratio) = match new_cost {
            Some(c) if model > 0.0 => {
                let r = (self.cost - c) / model;
                (r > opts.min_relative_decrease, r)
            }
            Some(c) if c < self.cost => (true, 1.0),
            _ => (false, f64::NEG_INFINITY),
        };
        if accepted {
            let c = new_cost.expect("accepted");
            let change = self.cost - c;
            self.mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * ratio - 1.0).powi(3));
            self.nu = 2.0;
            std::mem::swap(&mut self.x, &mut self.x_new);
            self.cost = c;
            self.summary.jacobian_evaluations += 1;
            match build_normal(problem, &self.layout, &self.x, opts.parallel) {
                Some((_, nn)) => self.normal = nn,
                None => {
                    self.summary.termination = Termination::NumericalFailure("a Jacobian could not be evaluated".into());
                    self.done = true;
                    return;
                }
            }
            self.gmax = gradient_max(&self.normal);
            self.summary.iterations.push(Iteration {
                iteration: iter,
                cost: c,
                cost_change: change,
                gradient_max_norm: self.gmax,
                step_norm,
                mu: self.mu,
                relative_decrease: ratio,
                accepted: true,
                time: self.start.elapsed(),
            });
            if change.abs() <= opts.function_tolerance * c {
                self.summary.termination = Termination::FunctionTolerance;
                self.done = true;
            } else if self.gmax <= opts.gradient_tolerance {
                self.summary.termination = Termination::GradientTolerance;
                self.done = true;
            }
        } else {
            self.mu *= self.nu;
            self.nu *= 2.0;
            self.summary.iterations.push(Iteration {
                iteration: iter,
                cost: self.cost,
                cost_change: 0.0,
                gradient_max_norm: self.gmax,
                step_norm,
                mu: self.mu,
                relative_decrease: ratio,
                accepted: false,
                time: self.start.elapsed(),
            });
            if self.mu > 1e32 {
                self.summary.termination = Termination::TrustRegionTooSmall;
                self.done = true;
            }
        }
        if !self.done && iter >= opts.max_iterations {
            self.summary.termination = Termination::MaxIterations;
        }
    }

    /// The current values, flattened block after block.
    pub fn flat_values(&self) -> Vec<f64> {
        self.x.iter().flatten().copied().collect()
    }

    /// Writes the final values into the problem and returns the summary.
    pub fn finish(mut self, problem: &mut Problem) -> Summary {
        for (b, v) in problem.params.iter_mut().zip(self.x) {
            b.values = v;
        }
        self.summary.final_cost = if self.cost.is_finite() { self.cost } else { self.summary.final_cost };
        self.summary.total_time = self.start.elapsed();
        self.summary
    }
}

/// Ids of the parameter blocks that are free and not eliminated, in order.
pub(crate) fn global_blocks(p: &Problem, layout: &Layout) -> Vec<(ParamId, usize, usize)> {
    (0..p.params.len())
        .filter_map(|i| if let Slot::Global { off, t } = layout.slots[i] { Some((ParamId(i), off, t)) } else { None })
        .collect()
}
