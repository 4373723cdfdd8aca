//! Residual blocks stored by type: a problem's residual blocks are runs
//! ("groups") of one concrete kind, each evaluated and accumulated by its
//! own code with one dynamic dispatch per group and chunk, never per block.
//! The dynamic [`CostFunction`] blocks are one such kind ([`DynGroup`]);
//! every [`super::SizedCostFunction`] type is another
//! ([`super::sized::SizedGroup`], monomorphised).

use super::cost::{CostFunction, Whitening};
use super::layout::Slot;
use super::normal::{triggs, Sink};
use super::values::{ParamBlock, ParamId, Values};
use super::Loss;
use std::any::Any;

/// One run of residual blocks of the same kind. `l` is an index within the
/// group; `idx` lists problem-wide residual indices, ascending, of blocks
/// in this group, whose first block has problem-wide index `base`.
pub(crate) trait Group: Send + Sync {
    fn len(&self) -> usize;
    fn params(&self, l: usize) -> &[ParamId];
    /// Rows of block l.
    fn rows(&self, l: usize) -> usize;
    fn set_loss(&mut self, l: usize, loss: Loss);
    fn loss(&self, l: usize) -> Loss;
    /// The residual of block l at `x`, whitened or not (None: not evaluable).
    fn residual(&self, l: usize, x: &Values, whitened: bool) -> Option<Vec<f64>>;
    /// The whitened residual of block l and the whitened tangent Jacobian
    /// (m × t row-major) of each of its blocks, constant ones included,
    /// before the loss.
    fn tangent_jacobian(&self, l: usize, blocks: &[ParamBlock], x: &Values) -> Option<(Vec<f64>, Vec<Vec<f64>>)>;
    /// `½ Σ ρ` over `idx`, or None.
    fn cost(&self, x: &Values, idx: &[usize], base: usize) -> Option<f64>;
    /// Adds `idx` to the sink (linearised at `x`); returns their `½ Σ ρ`.
    fn accumulate(&self, blocks: &[ParamBlock], x: &Values, idx: &[usize], base: usize, sink: &mut Sink<'_>) -> Option<f64>;
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

/// A residual block's parameter blocks: up to four inline (no allocation),
/// more on the heap.
pub(crate) struct ParamList {
    inline: [ParamId; 4],
    len: usize,
    heap: Vec<ParamId>,
}

impl ParamList {
    pub fn new(p: &[ParamId]) -> ParamList {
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

pub(crate) struct DynBlock {
    pub cost: Box<dyn CostFunction>,
    pub params: ParamList,
    pub loss: Loss,
    pub whitening: Whitening,
}

/// Residual blocks behind the dynamic [`CostFunction`].
#[derive(Default)]
pub(crate) struct DynGroup {
    pub blocks: Vec<DynBlock>,
}

impl DynGroup {
    /// Evaluates block `rb` at `x`: whitened residual into `r`, whitened
    /// ambient Jacobians into `jac_amb` when asked.
    fn eval<'x>(
        rb: &DynBlock,
        blocks: &[ParamBlock],
        x: &'x Values,
        ps: &mut Vec<&'x [f64]>,
        r: &mut Vec<f64>,
        jac_amb: Option<&mut Vec<Vec<f64>>>,
    ) -> bool {
        let m = rb.cost.num_residuals();
        r.clear();
        r.resize(m, 0.0);
        ps.clear();
        ps.extend(rb.params.iter().map(|q| &x[q.0]));
        let ok = match jac_amb {
            Some(ja) => {
                if ja.len() < rb.params.len() {
                    ja.resize(rb.params.len(), Vec::new());
                }
                for (k, q) in rb.params.iter().enumerate() {
                    ja[k].clear();
                    ja[k].resize(m * blocks[q.0].manifold.ambient_size(), 0.0);
                }
                let ok = rb.cost.evaluate(ps, r, Some(&mut ja[..rb.params.len()]));
                for j in ja[..rb.params.len()].iter_mut() {
                    rb.whitening.apply(j, m);
                }
                ok
            }
            None => rb.cost.evaluate(ps, r, None),
        };
        if !ok || r.iter().any(|v| !v.is_finite()) {
            return false;
        }
        rb.whitening.apply(r, m);
        true
    }
}

impl Group for DynGroup {
    fn len(&self) -> usize {
        self.blocks.len()
    }

    fn params(&self, l: usize) -> &[ParamId] {
        &self.blocks[l].params
    }

    fn rows(&self, l: usize) -> usize {
        self.blocks[l].cost.num_residuals()
    }

    fn set_loss(&mut self, l: usize, loss: Loss) {
        self.blocks[l].loss = loss;
    }

    fn loss(&self, l: usize) -> Loss {
        self.blocks[l].loss
    }

    fn residual(&self, l: usize, x: &Values, whitened: bool) -> Option<Vec<f64>> {
        let rb = &self.blocks[l];
        let m = rb.cost.num_residuals();
        let mut out = vec![0.0; m];
        let ps: Vec<&[f64]> = rb.params.iter().map(|p| &x[p.0]).collect();
        rb.cost.evaluate(&ps, &mut out, None).then(|| {
            if whitened {
                rb.whitening.apply(&mut out, m);
            }
            out
        })
    }

    fn tangent_jacobian(&self, l: usize, blocks: &[ParamBlock], x: &Values) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
        let rb = &self.blocks[l];
        let (mut ps, mut r, mut ja) = (Vec::new(), Vec::new(), Vec::new());
        if !Self::eval(rb, blocks, x, &mut ps, &mut r, Some(&mut ja)) {
            return None;
        }
        let m = r.len();
        let jt = rb
            .params
            .iter()
            .enumerate()
            .map(|(k, q)| {
                let man = blocks[q.0].manifold;
                let mut out = vec![0.0; m * man.tangent_size()];
                man.project_jacobian(&x[q.0], &ja[k], m, 1.0, &mut out);
                out
            })
            .collect();
        Some((r, jt))
    }

    fn cost(&self, x: &Values, idx: &[usize], base: usize) -> Option<f64> {
        let mut cost = 0.0;
        let (mut ps, mut r) = (Vec::new(), Vec::new());
        for &i in idx {
            let rb = &self.blocks[i - base];
            if !Self::eval(rb, &[], x, &mut ps, &mut r, None) {
                return None;
            }
            cost += 0.5 * rb.loss.evaluate(r.iter().map(|v| v * v).sum())[0];
        }
        Some(cost)
    }

    fn accumulate(&self, blocks: &[ParamBlock], x: &Values, idx: &[usize], base: usize, sink: &mut Sink<'_>) -> Option<f64> {
        let layout = sink.layout();
        let mut cost = 0.0;
        let mut jac_amb: Vec<Vec<f64>> = Vec::new();
        // Tangent Jacobians: a pool reused across residual blocks (no allocation per block).
        let mut out_j: Vec<(usize, Vec<f64>)> = Vec::new();
        let (mut ps, mut r, mut rtj) = (Vec::new(), Vec::new(), Vec::new());
        for &i in idx {
            let rb = &self.blocks[i - base];
            if !Self::eval(rb, blocks, x, &mut ps, &mut r, Some(&mut jac_amb)) {
                return None;
            }
            let m = r.len();
            let s: f64 = r.iter().map(|v| v * v).sum();
            let rho = rb.loss.evaluate(s);
            cost += 0.5 * rho[0];
            let (scale_r, sqrt_rho1, alpha_s) = triggs(rho, s);
            let mut used = 0;
            for (k, q) in rb.params.iter().enumerate() {
                if matches!(layout.slots[q.0], Slot::Const) {
                    continue;
                }
                let man = blocks[q.0].manifold;
                let (a, t) = (man.ambient_size(), man.tangent_size());
                let ja = &mut jac_amb[k];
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
                slot.1.clear();
                slot.1.resize(m * t, 0.0);
                man.project_jacobian(&x[q.0], ja, m, sqrt_rho1, &mut slot.1);
                used += 1;
            }
            r.iter_mut().for_each(|v| *v *= scale_r);
            sink.add_rows(i, &rb.params, &r, &out_j[..used]);
        }
        Some(cost)
    }

    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}
