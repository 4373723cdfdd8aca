//! The sweep model's residual as an nlls sized cost function (the engine's
//! fast path): a point measured at one pose of a sweep,
//! `r = R(n, θ)(t − c) + c − m` (revolute: line `[c, n]`, target `t`, the
//! pose's joint value θ) or `r = t + θ n − m` (prismatic: direction `n`),
//! with θ = 0 at the sweep's first pose (no value block). Three rows; the
//! Jacobian in the tangent coordinates of the blocks' manifolds (line 4 /
//! direction 2, target 3, value 1), each block and its columns where the
//! point's [`Slots`] (the family table, `calib::params`) put them. The points of one pose share the
//! joint's turn, computed once per pose ([`Turn`], the cost's scratch).
//! The circle and chain fits without readings are made of these.

use super::params::{Family, Slots};
use crate::geom::{tangent_basis, Vec3};
use crate::nlls::{Blocks, ParamId, SizedCostFunction};

/// Whether the sweep residual reads the family's blocks: every family says
/// (the compiler lists this match; the family table's walk,
/// `params/tests.rs`, holds it to the residuals' slots).
pub const fn reads(f: Family) -> bool {
    match f {
        // the swept joint's line or direction, the target, the pose's value
        Family::Axis | Family::Target | Family::Value => true,
        // the chain residual's (readings): a sweep without them has no terms, drift or curves
        Family::Terms | Family::Drift | Family::Curve => false,
    }
}

/// One measured point of a sweep. Blocks (found through `slots`): the
/// family `Axis`'s line (revolute, `Manifold::Line`) or direction
/// (prismatic, `Manifold::UnitVector3`), the `Target` (`Euclidean(3)`) and,
/// except at the sweep's first pose, the pose's joint `Value`
/// (`Euclidean(1)`).
#[derive(Clone, Debug)]
pub struct SweepPoint {
    pub revolute: bool,
    pub measured: Vec3,
    pub slots: Slots,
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
    /// At `x`, the point's blocks; `key` its axis' and value's blocks (and
    /// whether with Jacobian), `at` where they are in `x`.
    fn new(revolute: bool, x: &Blocks<'_>, key: (ParamId, Option<ParamId>, bool), at: (usize, usize)) -> Turn {
        let jac = key.2;
        let xl = x.value(at.0);
        let th = if key.1.is_some() { x.value(at.1)[0] } else { 0.0 };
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
        Turn { key, c, n, th, s, co, omc, b1, b2, r, dc }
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
        let sl = &self.slots;
        let value = sl.has(Family::Value);
        let at = (sl.block(Family::Axis), sl.block(Family::Value));
        let key = (x.id(at.0), value.then(|| x.id(at.1)), jac.is_some());
        let tn = match turn {
            Some(t) if t.key == key => *t,
            _ => *turn.insert(Turn::new(self.revolute, x, key, at)),
        };
        let tv = x.value(sl.block(Family::Target));
        let (ca, ct, cv) = (sl.col(Family::Axis), sl.col(Family::Target), sl.col(Family::Value));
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
                let ja: &mut [[f64; 3]; 4] = j[ca..].first_chunk_mut().expect("the line's columns");
                ja[0] = col(dn(&b1));
                ja[1] = col(dn(&b2));
                ja[2] = col(tn.dc[0]);
                ja[3] = col(tn.dc[1]);
                let jt: &mut [[f64; 3]; 3] = j[ct..].first_chunk_mut().expect("the target's columns");
                jt[0] = col(r0);
                jt[1] = col(r1);
                jt[2] = col(r2);
                if value {
                    j[cv] = col(n.cross(&rv));
                }
            }
            rv + c - self.measured
        } else {
            if let Some(j) = jac {
                let ja: &mut [[f64; 3]; 2] = j[ca..].first_chunk_mut().expect("the direction's columns");
                ja[0] = col(tn.b1 * th);
                ja[1] = col(tn.b2 * th);
                let jt: &mut [[f64; 3]; 3] = j[ct..].first_chunk_mut().expect("the target's columns");
                jt[0] = [1.0, 0.0, 0.0];
                jt[1] = [0.0, 1.0, 0.0];
                jt[2] = [0.0, 0.0, 1.0];
                if value {
                    j[cv] = col(n);
                }
            }
            t + n * th - self.measured
        };
        *r = col(e);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::SweepPoint;
    use crate::calib::params::test_cases::truth;
    use crate::calib::refine::{inspect, Scope};
    use crate::nlls::inject::assert_caught;
    use crate::sim::{presets, simulate, Noise, SimOptions};

    /// A 1e-5 relative error in any one Jacobian column of the sweep point
    /// (line direction, line point across, i.e. the small (I − R) b columns,
    /// target, joint value; a prismatic joint's direction and value) is
    /// caught by the per-column checker, on every preset's sweeps (each
    /// sweep's circle fit and the chain without readings), whitened by the
    /// points' σ, while the unperturbed columns pass.
    #[test]
    fn column_checker_catches_an_error_in_any_sweep_point_column() {
        let mut smallest = 0.0f64;
        for name in presets::NAMES {
            let robot = presets::by_name(name).unwrap();
            let opts =
                SimOptions { seed: 5, poses_per_sweep: 5, targets: 2, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() };
            let s = simulate(&robot, &opts);
            let (ds, robot) = (&s.dataset, &s.robot);
            let est = truth(&s);
            for scope in std::iter::once(Scope::Chain).chain((0..ds.sweeps.len()).map(Scope::Sweep)) {
                let (mut p, ..) = inspect(ds, robot, &est, scope);
                smallest = smallest.max(assert_caught::<3, SweepPoint>(&format!("{name} {scope:?}"), &mut p));
            }
        }
        println!("SweepPoint: every column's relative error caught down to {smallest:e}");
    }
}
