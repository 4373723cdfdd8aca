//! The sweep model's residuals (`fit::residuals::{RotatedPoint, SlidPoint}`)
//! linearised by hand, for the circle and the chain fits without readings:
//! every residual block has three rows and touches one axis, one target and
//! at most one eliminated joint value, so the whole linearisation is
//! fixed-size arithmetic on the stack, accumulated straight into the normal
//! equations (no per-block dispatch, `Vec` or generic pair loop).
//!
//! It is an implementation of the same problem, not another model: the nlls
//! problem solved with it declares only which blocks each point touches, and
//! `refine::build(.., generic: true)` builds the same problem with evaluable
//! residual blocks (`RotatedPoint`, `SlidPoint`) for gradient checks, bounds
//! and the covariance's ill-conditioned fallback; unit tests in
//! `calib::refine` check that both give the same cost and normal equations.

use crate::geom::{tangent_basis, Vec3};
use crate::nlls::{add_runs3, apply_loss3, mirror_upper, Kernel, Layout, Loss, Normal, Run, Slot, Values, Whitening};

/// A whitening in fixed form.
#[derive(Clone, Copy, Debug)]
enum W3 {
    None,
    Scale(f64),
    Mat([f64; 9]),
}

impl W3 {
    fn from(w: &Whitening) -> W3 {
        match w {
            Whitening::None => W3::None,
            Whitening::Sigma(s) => W3::Scale(1.0 / s),
            Whitening::SqrtInformation3(m) => W3::Mat(*m),
            Whitening::SqrtInformation(m) => W3::Mat(m.as_slice().try_into().expect("a 3×3 whitening for a 3-residual block")),
        }
    }

    #[inline(always)]
    fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        match self {
            W3::None => v,
            W3::Scale(s) => [v[0] * s, v[1] * s, v[2] * s],
            W3::Mat(w) => {
                [w[0] * v[0] + w[1] * v[1] + w[2] * v[2], w[3] * v[0] + w[4] * v[1] + w[5] * v[2], w[6] * v[0] + w[7] * v[1] + w[8] * v[2]]
            }
        }
    }
}

/// One measured point: its blocks (indices into the problem's parameter
/// blocks, in the order the residual block lists them) and whitening.
#[derive(Clone, Debug)]
struct KPoint {
    revolute: bool,
    measured: Vec3,
    w: W3,
    line: usize,
    target: usize,
    /// The joint-value block, or None at the sweep's first pose (value 0).
    angle: Option<usize>,
}

/// The kernel of one sweep-model problem, its points in residual-block order.
#[derive(Clone, Debug)]
pub(crate) struct SweepKernel {
    /// The loss of every point.
    loss: Loss,
    points: Vec<KPoint>,
}

/// Columns of one point's tangent Jacobian: line (4, or 2 for a prismatic
/// direction), target (3), joint value (1).
const COLS: usize = 8;

impl SweepKernel {
    pub fn new(loss: Loss, points: usize) -> SweepKernel {
        SweepKernel { loss, points: Vec::with_capacity(points) }
    }

    /// Adds the point of the next residual block (block indices as given to
    /// the problem: `line` is the line (revolute) or direction (prismatic)
    /// block, `angle` the joint-value block or None for the sweep's first pose).
    pub fn push(&mut self, revolute: bool, measured: Vec3, whitening: &Whitening, line: usize, target: usize, angle: Option<usize>) {
        self.points.push(KPoint { revolute, measured, w: W3::from(whitening), line, target, angle });
    }

    /// Whitened residual and, when asked, the whitened tangent Jacobian
    /// (columns as [`COLS`]; unused columns zero) of point `p` at `x`, with
    /// `turn` the line's frame and the joint's turn at this point's pose.
    #[inline(always)]
    fn eval(p: &KPoint, x: &Values, turn: &Turn, jac: Option<&mut [[f64; 3]; COLS]>) -> [f64; 3] {
        let t = Vec3::new(x[p.target][0], x[p.target][1], x[p.target][2]);
        let w = &p.w;
        let Turn { c, n, s, co, omc, th, .. } = *turn;
        let e = if p.revolute {
            let v = t - c;
            let nv = n.dot(&v);
            // Rodrigues: R v = cos θ v + sin θ (n × v) + (1 − cos θ)(n·v) n
            let rv = v * co + n.cross(&v) * s + n * (omc * nv);
            if let Some(j) = jac {
                let (b1, b2) = (turn.b1, turn.b2);
                // For b ⊥ n: ∂(Rv)/∂n · b = −sin θ (v × b) + (1 − cos θ)((n·v) b + (v·b) n)
                // (fit::residuals::d_rotated_dn times b); (I − R) b and R's columns are the turn's.
                let dn = |b: &Vec3| -v.cross(b) * s + (b * nv + n * v.dot(b)) * omc;
                let [r0, r1, r2] = turn.r;
                let cols = [dn(&b1), dn(&b2), turn.dc[0], turn.dc[1], r0, r1, r2, n.cross(&rv)];
                for (k, col) in cols.iter().enumerate() {
                    j[k] = w.apply([col.x, col.y, col.z]);
                }
            }
            rv + c - p.measured
        } else {
            if let Some(j) = jac {
                let cols = [turn.b1 * th, turn.b2 * th, Vec3::zeros(), Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z(), n];
                for (k, col) in cols.iter().enumerate() {
                    j[k] = w.apply([col.x, col.y, col.z]);
                }
            }
            t + n * th - p.measured
        };
        w.apply([e.x, e.y, e.z])
    }
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// What the points of one pose share: the line (point `c`, direction `n`,
/// tangent basis), the joint value and, revolute, its turn: `sin θ`,
/// `cos θ`, R's columns `cos θ e_k + sin θ (n × e_k) + (1 − cos θ) n_k n`
/// and `(I − R) b = (1 − cos θ) b − sin θ (n × b)` for the basis vectors.
#[derive(Clone, Copy)]
struct Turn {
    key: (usize, usize, u64),
    c: Vec3,
    n: Vec3,
    th: f64,
    s: f64,
    co: f64,
    omc: f64,
    b1: Vec3,
    b2: Vec3,
    r: [Vec3; 3],
    dc: [Vec3; 2],
}

impl Turn {
    fn key(p: &KPoint, x: &Values) -> (usize, usize, u64) {
        (p.line, p.angle.unwrap_or(usize::MAX), p.angle.map_or(0.0, |a| x[a][0]).to_bits())
    }

    fn new(p: &KPoint, x: &Values, jac: bool) -> Turn {
        let xl = &x[p.line];
        let th = p.angle.map_or(0.0, |a| x[a][0]);
        let (c, n) = if p.revolute {
            (Vec3::new(xl[0], xl[1], xl[2]), Vec3::new(xl[3], xl[4], xl[5]))
        } else {
            (Vec3::zeros(), Vec3::new(xl[0], xl[1], xl[2]))
        };
        let (s, co) = if p.revolute { th.sin_cos() } else { (0.0, 1.0) };
        let omc = 1.0 - co;
        let (b1, b2) = if jac { tangent_basis(&n) } else { (Vec3::zeros(), Vec3::zeros()) };
        let (r, dc) = if jac && p.revolute {
            let r0 = Vec3::new(co, n.z * s, -n.y * s) + n * (omc * n.x);
            let r1 = Vec3::new(-n.z * s, co, n.x * s) + n * (omc * n.y);
            let r2 = Vec3::new(n.y * s, -n.x * s, co) + n * (omc * n.z);
            let dc = |b: &Vec3| b * omc - n.cross(b) * s;
            ([r0, r1, r2], [dc(&b1), dc(&b2)])
        } else {
            ([Vec3::zeros(); 3], [Vec3::zeros(); 2])
        };
        Turn { key: Self::key(p, x), c, n, th, s, co, omc, b1, b2, r, dc }
    }
}

impl Kernel for SweepKernel {
    fn cost(&self, x: &Values) -> Option<f64> {
        let mut cost = 0.0;
        let mut turn: Option<Turn> = None;
        for p in &self.points {
            let key = Turn::key(p, x);
            let tn = match turn {
                Some(t) if t.key == key => t,
                _ => *turn.insert(Turn::new(p, x, false)),
            };
            let r = Self::eval(p, x, &tn, None);
            if !r.iter().all(|v| v.is_finite()) {
                return None;
            }
            cost += 0.5 * self.loss.evaluate(dot3(&r, &r))[0];
        }
        Some(cost)
    }

    fn normal(&self, layout: &Layout, x: &Values) -> Option<(f64, Normal)> {
        let mut n = Normal::new(layout);
        let mut cost = 0.0;
        let mut j = [[0.0f64; 3]; COLS];
        let mut turn: Option<Turn> = None;
        for (i, p) in self.points.iter().enumerate() {
            let key = Turn::key(p, x);
            let tn = match turn {
                Some(t) if t.key == key => t,
                _ => *turn.insert(Turn::new(p, x, true)),
            };
            let mut r = Self::eval(p, x, &tn, Some(&mut j));
            if !r.iter().all(|v| v.is_finite()) {
                return None;
            }
            cost += apply_loss3(&self.loss, &mut r, &mut j);
            // Column runs: the line's tangent (4 revolute, 2 prismatic), the target's 3,
            // and a joint value that is not eliminated (the dense solver).
            let mut runs = [Run { col: 0, off: 0, len: 0 }; 3];
            let mut nr = 0;
            if let Slot::Global { off, .. } = layout.slots[p.line] {
                runs[nr] = Run { col: 0, off, len: if p.revolute { 4 } else { 2 } };
                nr += 1;
            }
            if let Slot::Global { off, .. } = layout.slots[p.target] {
                runs[nr] = Run { col: 4, off, len: 3 };
                nr += 1;
            }
            match p.angle.map(|a| layout.slots[a]) {
                Some(Slot::Global { off, .. }) => {
                    runs[nr] = Run { col: COLS - 1, off, len: 1 };
                    nr += 1;
                }
                Some(Slot::Elim { e, .. }) => {
                    let jt = &j[COLS - 1];
                    n.c[n.c_off[e]] += dot3(jt, jt);
                    n.ge[n.ge_off[e]] += dot3(jt, &r);
                    let (bo, rows) = (n.b_off[e], layout.brow(i));
                    // B_e rows: the line block's from brow(i)[0], the target's from [1].
                    for (k, run) in runs[..nr].iter().enumerate() {
                        for c in 0..run.len {
                            n.b[bo + rows[k] + c] += dot3(&j[run.col + c], jt);
                        }
                    }
                }
                _ => {}
            }
            add_runs3(&mut n, &j, &runs[..nr], &r);
        }
        mirror_upper(&mut n);
        Some((cost, n))
    }
}
