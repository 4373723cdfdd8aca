//! The prior rows in the problem: a coordinate's (`nlls::Prior`), an
//! axis' direction or position ([`AxisPrior`]) and a DH entry's ([`DhPrior`]).

use super::*;

/// The prior rows into `problem` (one residual block per prior).
pub(crate) fn add(problem: &mut Problem, blocks: &Table, placed: &[Placed]) {
    for p in placed {
        match &p.on {
            On::Coordinate { family, instance, k } => {
                let id = blocks.get(*family, *instance).expect("a prior's block");
                let size = problem.manifold(id).tangent_size();
                let prior = Prior::new(size, vec![(*k, p.mean, p.sigma)]).expect("a validated prior");
                problem.add_residual_block(Box::new(prior), &[id], Loss::Trivial, Whitening::None);
            }
            On::Axis { joint, position, b, p0, .. } => {
                let id = blocks.get(Family::Axis, *joint).expect("an axis block");
                let line = problem.manifold(id).ambient_size() == 6;
                let cost = AxisPrior { line, position: *position, b: *b, p0: *p0, sigma: p.sigma };
                problem.add_residual_block(Box::new(cost), &[id], Loss::Trivial, Whitening::None);
            }
            On::Dh { row, entry, frame } => {
                let joints = dh_joints(*row, frame.kinds.len());
                let ids: Vec<_> = joints.iter().map(|&j| blocks.get(Family::Axis, j).expect("an axis block")).collect();
                let cost = DhPrior { row: *row, entry: *entry, joints, frame: frame.clone(), mean: p.mean, sigma: p.sigma };
                problem.add_residual_block(Box::new(cost), &ids, Loss::Trivial, Whitening::None);
            }
        }
    }
}

/// An axis prior's two rows on the axis' block (ambient `[p, n]` for a
/// line, `n` for a direction): direction `bₖ · n / σ`; position
/// `bₖ · (q − p₀) / σ` with `q − p₀ = (I − n nᵀ)(p − p₀)` the foot of `p₀` on
/// the line less `p₀` (invariant to where the line's point is stored).
struct AxisPrior {
    line: bool,
    position: bool,
    b: (Vec3, Vec3),
    p0: Vec3,
    sigma: f64,
}

impl CostFunction for AxisPrior {
    fn num_residuals(&self) -> usize {
        2
    }

    fn evaluate(&self, params: &[&[f64]], residuals: &mut [f64], jacobians: Option<&mut [Vec<f64>]>) -> bool {
        let x = params[0];
        let (p, n) = if self.line {
            (Vec3::new(x[0], x[1], x[2]), Vec3::new(x[3], x[4], x[5]))
        } else {
            (Vec3::zeros(), Vec3::new(x[0], x[1], x[2]))
        };
        let s = self.sigma;
        let bs = [self.b.0, self.b.1];
        let amb = if self.line { 6 } else { 3 };
        let w = self.p0 - p;
        let off = p - self.p0 + n * n.dot(&w);
        for (k, b) in bs.iter().enumerate() {
            residuals[k] = if self.position { b.dot(&off) } else { b.dot(&n) } / s;
        }
        if let Some(j) = jacobians {
            let jac = &mut j[0];
            jac.iter_mut().for_each(|v| *v = 0.0);
            let nd = if self.line { 3 } else { 0 };
            for (k, b) in bs.iter().enumerate() {
                if self.position {
                    // ∂/∂p = bᵀ(I − n nᵀ), ∂/∂n = ((n·w) b + (b·n) w)ᵀ
                    let dp = b - n * n.dot(b);
                    let dn = b * n.dot(&w) + w * b.dot(&n);
                    for c in 0..3 {
                        jac[k * amb + c] = dp[c] / s;
                        jac[k * amb + nd + c] = dn[c] / s;
                    }
                } else {
                    for c in 0..3 {
                        jac[k * amb + nd + c] = b[c] / s;
                    }
                }
            }
        }
        true
    }
}

/// A DH prior's row `(DH(axes) − μ)/σ` (angles wrapped) over the blocks of
/// axes `joints` (1 through the row's next axis); its Jacobian the DH σ's
/// in each block's tangent coordinates ([`dh_jacobian`], closed form),
/// taken to the ambient ones through the plus-Jacobian
/// `P` (orthonormal columns: `J_a = J_t Pᵀ` gives back `J_a P = J_t`).
struct DhPrior {
    row: usize,
    entry: usize,
    joints: Vec<usize>,
    frame: Arc<DhFrame>,
    mean: f64,
    sigma: f64,
}

impl DhPrior {
    fn lines(&self, params: &[&[f64]]) -> Vec<AxisLine> {
        let mut lines: Vec<AxisLine> = self.frame.points.iter().map(|&p| AxisLine { point: p, dir: Vec3::z() }).collect();
        for (i, &j) in self.joints.iter().enumerate() {
            let x = params[i];
            lines[j] = if x.len() == 6 {
                AxisLine { point: Vec3::new(x[0], x[1], x[2]), dir: Vec3::new(x[3], x[4], x[5]) }
            } else {
                AxisLine { point: self.frame.points[j], dir: Vec3::new(x[0], x[1], x[2]) }
            };
        }
        lines
    }
}

impl CostFunction for DhPrior {
    fn num_residuals(&self) -> usize {
        1
    }

    fn evaluate(&self, params: &[&[f64]], residuals: &mut [f64], jacobians: Option<&mut [Vec<f64>]>) -> bool {
        let chain = self.frame.chain(&self.lines(params));
        let k = 5 * self.row + self.entry;
        let Some(v) = self.frame.table(&chain, self.row) else { return false };
        let angle = !(self.entry == 1 || self.entry == 2);
        let d = v[k] - self.mean;
        residuals[0] = if angle { wrap_pi(d) } else { d } / self.sigma;
        if let Some(jac) = jacobians {
            let g = self.frame.jacobian(&chain, &self.joints);
            let mut col = 0;
            for (i, &j) in self.joints.iter().enumerate() {
                let man = axis_manifold(self.frame.kinds[j]);
                let (a, t) = (man.ambient_size(), man.tangent_size());
                let mut pj = vec![0.0; a * t];
                man.plus_jacobian(params[i], &mut pj);
                for r in 0..a {
                    jac[i][r] = (0..t).map(|c| g[(k, col + c)] * pj[r * t + c]).sum::<f64>() / self.sigma;
                }
                col += t;
            }
        }
        true
    }
}
