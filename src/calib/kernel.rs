//! The sweep model's residual as an nlls sized cost function (the engine's
//! fast path): a point measured at one pose of a sweep,
//! `r = R(n, θ)(t − c) + c − m` (revolute: line `[c, n]`, target `t`, the
//! pose's joint value θ) or `r = t + θ n − m` (prismatic: direction `n`),
//! with θ = 0 at the sweep's first pose (no value block). Three rows; the
//! Jacobian in the tangent coordinates of the blocks' manifolds (line 4 /
//! direction 2, target 3, value 1). The points of one pose share the
//! joint's turn, computed once per pose ([`Turn`], the cost's scratch).
//! The circle and chain fits without readings are made of these.

use crate::geom::{tangent_basis, Vec3};
use crate::nlls::{Blocks, ParamId, SizedCostFunction};

/// One measured point of a sweep. Blocks: the line (revolute, `Manifold::Line`)
/// or direction (prismatic, `Manifold::UnitVector3`), the target
/// (`Euclidean(3)`) and, except at the sweep's first pose, the pose's joint
/// value (`Euclidean(1)`).
#[derive(Clone, Debug)]
pub struct SweepPoint {
    pub revolute: bool,
    pub measured: Vec3,
}

/// What the points of one pose share: the line (point `c`, direction `n`,
/// tangent basis), the joint value and, revolute, its turn: `sin θ`,
/// `cos θ`, R's columns `cos θ e_k + sin θ (n × e_k) + (1 − cos θ) n_k n`
/// and `(I − R) b = (1 − cos θ) b − sin θ (n × b)` for the basis vectors.
#[derive(Clone, Copy)]
pub struct Turn {
    key: (ParamId, Option<ParamId>, bool),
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
    fn new(revolute: bool, x: &Blocks<'_>, jac: bool) -> Turn {
        let xl = x.value(0);
        let angle = (x.len() > 2).then(|| x.id(2));
        let th = if x.len() > 2 { x.value(2)[0] } else { 0.0 };
        let (c, n) = if revolute {
            (Vec3::new(xl[0], xl[1], xl[2]), Vec3::new(xl[3], xl[4], xl[5]))
        } else {
            (Vec3::zeros(), Vec3::new(xl[0], xl[1], xl[2]))
        };
        let (s, co) = if revolute { th.sin_cos() } else { (0.0, 1.0) };
        let omc = 1.0 - co;
        let (b1, b2) = if jac { tangent_basis(&n) } else { (Vec3::zeros(), Vec3::zeros()) };
        let (r, dc) = if jac && revolute {
            let r0 = Vec3::new(co, n.z * s, -n.y * s) + n * (omc * n.x);
            let r1 = Vec3::new(-n.z * s, co, n.x * s) + n * (omc * n.y);
            let r2 = Vec3::new(n.y * s, -n.x * s, co) + n * (omc * n.z);
            let dc = |b: &Vec3| b * omc - n.cross(b) * s;
            ([r0, r1, r2], [dc(&b1), dc(&b2)])
        } else {
            ([Vec3::zeros(); 3], [Vec3::zeros(); 2])
        };
        Turn { key: (x.id(0), angle, jac), c, n, th, s, co, omc, b1, b2, r, dc }
    }
}

fn col(v: Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl SizedCostFunction<3> for SweepPoint {
    /// The last pose's turn (the line's block, the value's block, whether with Jacobian).
    type Scratch = Option<Turn>;

    #[inline(always)]
    fn evaluate(&self, x: &Blocks<'_>, turn: &mut Option<Turn>, r: &mut [f64; 3], jac: Option<&mut [[f64; 3]]>) -> bool {
        // Within one pass the values do not change: the blocks identify the turn.
        let key = (x.id(0), (x.len() > 2).then(|| x.id(2)), jac.is_some());
        let tn = match turn {
            Some(t) if t.key == key => *t,
            _ => *turn.insert(Turn::new(self.revolute, x, jac.is_some())),
        };
        let tv = x.value(1);
        let t = Vec3::new(tv[0], tv[1], tv[2]);
        let Turn { c, n, s, co, omc, th, .. } = tn;
        let e = if self.revolute {
            let v = t - c;
            let nv = n.dot(&v);
            // Rodrigues: R v = cos θ v + sin θ (n × v) + (1 − cos θ)(n·v) n
            let rv = v * co + n.cross(&v) * s + n * (omc * nv);
            if let Some(j) = jac {
                let (b1, b2) = (tn.b1, tn.b2);
                // For b ⊥ n: ∂(Rv)/∂n · b = −sin θ (v × b) + (1 − cos θ)((n·v) b + (v·b) n)
                // (fit::residuals::d_rotated_dn times b); (I − R) b and R's columns are the turn's.
                let dn = |b: &Vec3| -v.cross(b) * s + (b * nv + n * v.dot(b)) * omc;
                let [r0, r1, r2] = tn.r;
                // Line tangent: direction (b1, b2), then the point across (b1, b2).
                j[0] = col(dn(&b1));
                j[1] = col(dn(&b2));
                j[2] = col(tn.dc[0]);
                j[3] = col(tn.dc[1]);
                j[4] = col(r0);
                j[5] = col(r1);
                j[6] = col(r2);
                if x.len() > 2 {
                    j[7] = col(n.cross(&rv));
                }
            }
            rv + c - self.measured
        } else {
            if let Some(j) = jac {
                j[0] = col(tn.b1 * th);
                j[1] = col(tn.b2 * th);
                j[2] = [1.0, 0.0, 0.0];
                j[3] = [0.0, 1.0, 0.0];
                j[4] = [0.0, 0.0, 1.0];
                if x.len() > 2 {
                    j[5] = col(n);
                }
            }
            t + n * th - self.measured
        };
        *r = col(e);
        true
    }
}
