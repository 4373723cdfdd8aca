//! Which parameters are free, which are eliminated, and how residual blocks
//! are chunked (docs/theory.md §7.4).

use super::values::{ParamBlock, ParamId};
use crate::error::{Error, Result};

#[derive(Clone, Copy, Debug)]
pub(crate) enum Slot {
    Const,
    Global { off: usize, t: usize },
    Elim { e: usize, t: usize },
}

#[derive(Clone)]
pub(crate) struct ElimBlock {
    pub t: usize,
    /// Global tangent rows this block couples to, ascending.
    pub rows: Vec<usize>,
}

/// Index of the free parameters.
#[derive(Clone)]
pub(crate) struct Layout {
    /// Built for Schur elimination (else every free block is global).
    schur: bool,
    pub slots: Vec<Slot>,
    pub n_global: usize,
    pub elim: Vec<ElimBlock>,
    pub n_elim: usize,
    /// Global coordinates held at their value ([`super::Problem::set_held`]), ascending.
    pub held: Vec<usize>,
    /// Held directions ([`super::Problem::set_held_directions`]) over the
    /// global coordinates, orthonormal, zero on `held`.
    pub held_dirs: Vec<nalgebra::DVector<f64>>,
    /// Per residual block, per parameter: row of that (global) block inside
    /// B_e, flat (residual i's at `res_brow_off[i]..res_brow_off[i + 1]`).
    res_brow: Vec<usize>,
    res_brow_off: Vec<usize>,
    /// Residual blocks in chunks of about [`CHUNK`]; all residuals of one
    /// eliminated block are in one chunk.
    pub chunks: Vec<Vec<usize>>,
    /// Eliminated blocks in storage order: chunk by chunk.
    pub e_order: Vec<usize>,
    /// Per chunk, the range of `e_order` it owns.
    pub chunk_e: Vec<std::ops::Range<usize>>,
}

/// Residual blocks per chunk of the linearisation (a chunk owns its
/// eliminated blocks' storage; sized groups restart their scratch per chunk).
pub const CHUNK: usize = 256;

impl Layout {
    /// Of parameter blocks `params` and `nres` residual blocks, residual
    /// block i touching `res_params(i)`.
    pub fn new<'a>(params: &[ParamBlock], nres: usize, res_params: impl Fn(usize) -> &'a [ParamId], schur: bool) -> Result<Layout> {
        let mut slots = Vec::with_capacity(params.len());
        let (mut n_global, mut elim) = (0, Vec::new());
        let mut n_elim = 0;
        let mut held = Vec::new();
        for (bi, b) in params.iter().enumerate() {
            let t = b.manifold.tangent_size();
            if !b.constant && !b.held.is_empty() {
                if b.eliminate && schur {
                    return Err(Error::Options(format!(
                        "parameter block {bi} is eliminated and has held coordinates: hold an eliminated block whole (set_constant)"
                    )));
                }
                held.extend(b.held.iter().map(|k| n_global + k));
            }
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
        let mut res_elim = Vec::with_capacity(nres);
        for i in 0..nres {
            let params = res_params(i);
            let mut e: Option<usize> = None;
            for q in params {
                if let Slot::Elim { e: eq, .. } = slots[q.0] {
                    if e.is_some_and(|e0| e0 != eq) {
                        return Err(Error::Options(format!(
                            "residual block {i} touches two eliminated parameter blocks: Schur elimination needs at most one"
                        )));
                    }
                    e = Some(eq);
                }
            }
            if let Some(e) = e {
                // Kept ascending and without repeats as it grows (a global
                // block's rows are one range, shared by most of the block's
                // residuals): no sort, and one allocation for most blocks
                // (room for twice the first residual's rows).
                let rows = &mut elim[e].rows;
                for q in params {
                    if let Slot::Global { off, t } = slots[q.0] {
                        if let Err(at) = rows.binary_search(&off) {
                            if rows.capacity() == 0 {
                                rows.reserve_exact(
                                    2 * params.iter().map(|q| if let Slot::Global { t, .. } = slots[q.0] { t } else { 0 }).sum::<usize>(),
                                );
                            }
                            if at == rows.len() {
                                rows.extend(off..off + t); // (the common case: blocks in order)
                            } else {
                                rows.splice(at..at, off..off + t);
                            }
                        }
                    }
                }
            }
            res_elim.push(e);
        }
        let mut res_brow = Vec::with_capacity(if elim.is_empty() { 0 } else { 3 * nres });
        let mut res_brow_off = Vec::with_capacity(nres + 1);
        res_brow_off.push(0);
        for (i, e) in res_elim.iter().enumerate() {
            // (none for a residual without an eliminated block: `brow` is read
            // only for B_e; 56 bytes a point of a chain with readings)
            if let Some(e) = e {
                res_brow.extend(res_params(i).iter().map(|q| match slots[q.0] {
                    Slot::Global { off, .. } => elim[*e].rows.binary_search(&off).expect("row present"),
                    _ => usize::MAX,
                }));
            }
            res_brow_off.push(res_brow.len());
        }
        // Chunks: a residual joins the chunk of its eliminated block if that
        // block already has one, else the current chunk.
        // (each chunk's list sized for a full chunk: no regrowth as it fills)
        let mut chunks: Vec<Vec<usize>> = vec![Vec::with_capacity(CHUNK.min(nres))];
        let mut e_chunk = vec![usize::MAX; elim.len()];
        for (i, e) in res_elim.iter().enumerate() {
            match e.map(|e| (e, e_chunk[e])) {
                Some((_, c)) if c != usize::MAX => chunks[c].push(i),
                other => {
                    if chunks.last().is_some_and(|c| c.len() >= CHUNK) {
                        chunks.push(Vec::with_capacity(CHUNK.min(nres - i)));
                    }
                    let cur = chunks.len() - 1;
                    if let Some((e, _)) = other {
                        e_chunk[e] = cur;
                    }
                    chunks[cur].push(i);
                }
            }
        }
        // chunk by chunk, ascending within a chunk; blocks touched by no
        // residual stored last, owned by no chunk (a counting sort: one pass
        // over the blocks, not one per chunk; 2,400 blocks in 29 chunks).
        // Groups 0..chunks.len() are the chunks, group chunks.len() the
        // unowned blocks; group g's count goes to start[g + 2], so after the
        // prefix sums start[g + 1] is its first place: chunks.len() + 3 slots
        let mut start = vec![0usize; chunks.len() + 3];
        for &c in &e_chunk {
            start[if c == usize::MAX { chunks.len() } else { c } + 2] += 1;
        }
        for k in 2..start.len() {
            start[k] += start[k - 1];
        }
        let chunk_e: Vec<std::ops::Range<usize>> = (0..chunks.len()).map(|k| start[k + 1]..start[k + 2]).collect();
        let mut e_order = vec![0usize; elim.len()];
        for (e, &c) in e_chunk.iter().enumerate() {
            let slot = &mut start[if c == usize::MAX { chunks.len() } else { c } + 1];
            e_order[*slot] = e;
            *slot += 1;
        }
        Ok(Layout { schur, slots, n_global, elim, n_elim, held, held_dirs: Vec::new(), res_brow, res_brow_off, chunks, e_order, chunk_e })
    }

    /// Places the held directions in the global coordinates and
    /// orthonormalises them (Gram–Schmidt twice; a direction left shorter
    /// than [`crate::tol::HELD_DIRECTION_MIN`] of itself adds nothing and is dropped).
    pub fn set_directions(&mut self, params: &[ParamBlock], dirs: &[Vec<(ParamId, usize, f64)>]) -> Result<()> {
        self.held_dirs.clear();
        for (d, dir) in dirs.iter().enumerate() {
            let mut v = nalgebra::DVector::<f64>::zeros(self.n_global);
            for &(id, k, w) in dir {
                let bad = |why: &str| Error::Options(format!("held direction {d}: parameter block {} {why}", id.0));
                match self.slots[id.0] {
                    Slot::Global { .. } if params[id.0].held.contains(&k) => return Err(bad("has that coordinate held already")),
                    Slot::Global { off, .. } => v[off + k] += w,
                    Slot::Elim { .. } => return Err(bad("is eliminated: a held direction is over global blocks")),
                    Slot::Const => return Err(bad("is constant")),
                }
            }
            let norm0 = v.norm();
            if !(norm0.is_finite() && norm0 > 0.0) {
                return Err(Error::Options(format!("held direction {d} is zero or not finite")));
            }
            for _ in 0..2 {
                for u in &self.held_dirs {
                    let c = u.dot(&v);
                    v.axpy(-c, u, 1.0);
                }
            }
            let norm = v.norm();
            if norm > crate::tol::HELD_DIRECTION_MIN * norm0 {
                self.held_dirs.push(v / norm);
            }
        }
        Ok(())
    }

    /// Per parameter of residual block `i`: the row of that (global) block
    /// inside its eliminated block's B_e (usize::MAX: none); empty for a
    /// residual block with no eliminated block.
    pub fn brow(&self, i: usize) -> &[usize] {
        &self.res_brow[self.res_brow_off[i]..self.res_brow_off[i + 1]]
    }

    pub fn is_schur(&self) -> bool {
        self.schur
    }

    pub fn n_total(&self) -> usize {
        self.n_global + self.n_elim
    }

    /// Free coordinates: [`Layout::n_total`] less the held ones.
    pub fn n_free(&self) -> usize {
        self.n_total() - self.held.len() - self.held_dirs.len()
    }

    /// The global coordinates not held, ascending.
    pub fn free_globals(&self) -> Vec<usize> {
        let mut h = self.held.iter().peekable();
        (0..self.n_global)
            .filter(|i| {
                if h.peek() == Some(&i) {
                    h.next();
                    false
                } else {
                    true
                }
            })
            .collect()
    }
}

/// Ids of the parameter blocks that are free and not eliminated, in order,
/// with their offset and tangent size among the global parameters.
pub(crate) fn global_blocks(layout: &Layout) -> Vec<(ParamId, usize, usize)> {
    (0..layout.slots.len())
        .filter_map(|i| if let Slot::Global { off, t } = layout.slots[i] { Some((ParamId(i), off, t)) } else { None })
        .collect()
}
