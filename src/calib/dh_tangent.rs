//! The DH table's derivative along one direction of the axes' lines, in
//! closed form (forward mode): each step of `kin`'s axis-invariant → DH
//! conversion (common normals, feet, plane crossings, signed angles,
//! Hayati's β; `kin::dh_from_chain`, `kin::dh_in_base`) carried as a value
//! and its derivative, the branches (parallel or not, the DH sign flips)
//! taken on the values as the conversion takes them. Used by
//! [`super::uncertainty::dh_jacobian`] (the DH σ and the DH priors' rows);
//! tested against central differences of the conversion itself.

use crate::geom::{AxisLine, Motion, Vec3};
use crate::kin::{DhRow, JointKind};
use nalgebra::Point3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A value and its derivative.
#[derive(Clone, Copy, Debug)]
pub(super) struct D {
    pub v: f64,
    pub d: f64,
}

impl D {
    fn c(v: f64) -> D {
        D { v, d: 0.0 }
    }

    fn atan2(self, x: D) -> D {
        let r2 = x.v * x.v + self.v * self.v;
        D { v: self.v.atan2(x.v), d: if r2 > 0.0 { (x.v * self.d - self.v * x.d) / r2 } else { 0.0 } }
    }

    /// `asin(clamp(x, −1, 1))` (derivative 0 where clamped).
    fn asin_clamped(self) -> D {
        let x = self.v.clamp(-1.0, 1.0);
        D { v: x.asin(), d: if x.abs() < 1.0 { self.d / (1.0 - x * x).sqrt() } else { 0.0 } }
    }

    fn sin(self) -> D {
        D { v: self.v.sin(), d: self.d * self.v.cos() }
    }

    fn cos(self) -> D {
        D { v: self.v.cos(), d: -self.d * self.v.sin() }
    }
}

impl Add for D {
    type Output = D;
    fn add(self, o: D) -> D {
        D { v: self.v + o.v, d: self.d + o.d }
    }
}

impl Sub for D {
    type Output = D;
    fn sub(self, o: D) -> D {
        D { v: self.v - o.v, d: self.d - o.d }
    }
}

impl Mul for D {
    type Output = D;
    fn mul(self, o: D) -> D {
        D { v: self.v * o.v, d: self.d * o.v + self.v * o.d }
    }
}

impl Div for D {
    type Output = D;
    fn div(self, o: D) -> D {
        D { v: self.v / o.v, d: (self.d * o.v - self.v * o.d) / (o.v * o.v) }
    }
}

impl Neg for D {
    type Output = D;
    fn neg(self) -> D {
        D { v: -self.v, d: -self.d }
    }
}

/// A 3-vector and its derivative.
#[derive(Clone, Copy, Debug)]
pub(super) struct V {
    pub v: Vec3,
    pub d: Vec3,
}

impl V {
    fn c(v: Vec3) -> V {
        V { v, d: Vec3::zeros() }
    }

    fn at(&self, k: usize) -> D {
        D { v: self.v[k], d: self.d[k] }
    }

    fn dot(&self, o: &V) -> D {
        D { v: self.v.dot(&o.v), d: self.d.dot(&o.v) + self.v.dot(&o.d) }
    }

    fn cross(&self, o: &V) -> V {
        V { v: self.v.cross(&o.v), d: self.d.cross(&o.v) + self.v.cross(&o.d) }
    }

    fn norm(&self) -> D {
        let n = self.v.norm();
        D { v: n, d: if n > 0.0 { self.v.dot(&self.d) / n } else { 0.0 } }
    }

    fn normalize(&self) -> V {
        let n = self.v.norm();
        let u = self.v / n;
        V { v: u, d: (self.d - u * u.dot(&self.d)) / n }
    }

    fn scale(&self, s: D) -> V {
        V { v: self.v * s.v, d: self.d * s.v + self.v * s.d }
    }

    fn over(&self, s: D) -> V {
        V { v: self.v / s.v, d: (self.d * s.v - self.v * s.d) / (s.v * s.v) }
    }
}

impl Add for V {
    type Output = V;
    fn add(self, o: V) -> V {
        V { v: self.v + o.v, d: self.d + o.d }
    }
}

impl Sub for V {
    type Output = V;
    fn sub(self, o: V) -> V {
        V { v: self.v - o.v, d: self.d - o.d }
    }
}

/// A line (point, unit direction) and its derivative.
#[derive(Clone, Copy, Debug)]
pub(super) struct L {
    pub p: V,
    pub n: V,
}

impl L {
    /// `line` moving by `dp`, `dn`.
    pub fn new(line: &AxisLine, dp: Vec3, dn: Vec3) -> L {
        L { p: V { v: line.point, d: dp }, n: V { v: line.dir, d: dn } }
    }

    /// Moved by a rigid motion (as `AxisLine::transformed`).
    pub fn transformed(&self, m: &Motion) -> L {
        let r = m.rotation;
        L { p: V { v: (m * Point3::from(self.p.v)).coords, d: r * self.p.d }, n: V { v: r * self.n.v, d: r * self.n.d } }
    }

    fn foot(&self, x: &V) -> V {
        self.p + self.n.scale(self.n.dot(&(*x - self.p)))
    }

    fn intersect_plane(&self, p0: &V, m: &V) -> Option<V> {
        let den = m.dot(&self.n);
        if den.v.abs() < crate::tol::PARALLEL_PLANE_COS {
            return None;
        }
        Some(self.p + self.n.scale(m.dot(&(*p0 - self.p)) / den))
    }
}

struct Cn {
    foot1: V,
    foot2: V,
    u: Option<V>,
    sin_angle: f64,
}

/// `geom::common_normal`.
fn common_normal(l1: &L, l2: &L, sin_eps: f64) -> Cn {
    let c = l1.n.cross(&l2.n);
    let s = c.norm();
    let w = l2.p - l1.p;
    if s.v <= sin_eps {
        let foot2 = l2.foot(&l1.p);
        let d = foot2 - l1.p;
        let u = (d.norm().v > crate::tol::COINCIDENT_MM).then(|| d.normalize());
        return Cn { foot1: l1.p, foot2, u, sin_angle: s.v };
    }
    let b = l1.n.dot(&l2.n);
    let d1 = l1.n.dot(&w);
    let d2 = l2.n.dot(&w);
    let den = D::c(1.0) - b * b;
    let t1 = (d1 - b * d2) / den;
    let t2 = (b * d1 - d2) / den;
    Cn { foot1: l1.p + l1.n.scale(t1), foot2: l2.p + l2.n.scale(t2), u: Some(c.over(s)), sin_angle: s.v }
}

/// `geom::signed_angle`.
fn signed_angle(a: &V, b: &V, n: &V) -> D {
    n.dot(&a.cross(b)).atan2(a.dot(b))
}

/// `geom::any_perpendicular` (Duff et al.'s first basis vector).
fn any_perpendicular(n: &V) -> V {
    let s = D::c(if n.v.z >= 0.0 { 1.0 } else { -1.0 });
    let (x, y, z) = (n.at(0), n.at(1), n.at(2));
    let a = D::c(-1.0) / (s + z);
    let b = x * y * a;
    let (e0, e1, e2) = (D::c(1.0) + s * x * x * a, s * b, -(s * x));
    V { v: Vec3::new(e0.v, e1.v, e2.v), d: Vec3::new(e0.d, e1.d, e2.d) }
}

fn hayati_x(l: &L, next: &L, o: &V) -> Option<V> {
    let p = next.intersect_plane(o, &l.n)?;
    let v = p - *o;
    (v.norm().v > crate::tol::COINCIDENT_MM).then(|| v.normalize())
}

/// A DH row and its derivative (β where Hayati's).
#[derive(Clone, Copy, Debug)]
pub(super) struct RowD {
    pub theta: D,
    pub d: D,
    pub a: D,
    pub alpha: D,
    pub beta: Option<D>,
}

impl RowD {
    fn of(r: &DhRow) -> RowD {
        RowD { theta: D::c(r.theta), d: D::c(r.d), a: D::c(r.a), alpha: D::c(r.alpha), beta: r.beta.map(D::c) }
    }

    /// The derivatives in `uncertainty::dh_flat`'s order.
    pub fn derivatives(&self) -> [f64; 5] {
        [self.theta.d, self.d.d, self.a.d, self.alpha.d, self.beta.map_or(0.0, |b| b.d)]
    }
}

/// `kin`'s DH rows of `lines` (joint kinds `kinds`) with their derivatives,
/// the last the placeholder (zero); None where the conversion refuses.
pub(super) fn dh_rows(lines: &[L], kinds: &[JointKind], parallel_deg: f64, in_base: bool) -> Option<Vec<RowD>> {
    let n = lines.len();
    if n == 0 || !(parallel_deg.is_finite() && (0.0..crate::tol::PARALLEL_DEG_RANGE.1).contains(&parallel_deg)) {
        return None;
    }
    let sin_par = parallel_deg.to_radians().sin();
    let mut lines = lines.to_vec();
    for i in 0..n - 1 {
        if kinds[i] == JointKind::Prismatic {
            let cn = common_normal(&lines[i], &lines[i + 1], sin_par);
            lines[i].p = if cn.sin_angle > sin_par {
                cn.foot2
            } else {
                lines[i + 1].intersect_plane(&lines[0].p, &lines[i].n).unwrap_or(lines[i + 1].p)
            };
        }
    }
    for l in &lines {
        if !(l.p.v.iter().chain(l.n.v.iter()).all(|v| v.is_finite())) || (l.n.v.norm() - 1.0).abs() > crate::tol::UNIT_NORM_TOL {
            return None;
        }
    }
    let z0 = lines[0].n;
    let (o0, x0) = if in_base {
        let bx = V::c(Vec3::x()) - z0.scale(z0.at(0));
        let x0 = if bx.v.norm() > crate::tol::PROJECTION_MIN { bx.normalize() } else { (V::c(Vec3::y()) - z0.scale(z0.at(1))).normalize() };
        (lines[0].foot(&V::c(Vec3::zeros())), x0)
    } else if n >= 2 {
        let cn = common_normal(&lines[0], &lines[1], sin_par);
        let x0 = if cn.sin_angle > sin_par {
            cn.u.expect("non-parallel")
        } else {
            hayati_x(&lines[0], &lines[1], &lines[0].p).unwrap_or_else(|| any_perpendicular(&z0))
        };
        (lines[0].p, x0)
    } else {
        (lines[0].p, any_perpendicular(&z0))
    };
    let mut rows = Vec::with_capacity(n);
    let (mut o_prev, mut x_prev) = (o0, x0);
    for i in 0..n - 1 {
        let (li, lj) = (&lines[i], &lines[i + 1]);
        let ni = li.n;
        let cn = common_normal(li, lj, sin_par);
        if cn.sin_angle > sin_par {
            let u = cn.u.expect("non-parallel");
            rows.push(RowD {
                theta: signed_angle(&x_prev, &u, &ni),
                d: ni.dot(&(cn.foot1 - o_prev)),
                a: u.dot(&(cn.foot2 - cn.foot1)),
                alpha: signed_angle(&ni, &lj.n, &u),
                beta: None,
            });
            o_prev = cn.foot2;
            x_prev = u;
        } else {
            let oi = lj.intersect_plane(&o_prev, &ni)?;
            let v = oi - o_prev;
            let v = v - ni.scale(ni.dot(&v));
            let a = v.norm();
            let xp = if a.v > crate::tol::COINCIDENT_MM { v.over(a) } else { x_prev };
            let yp = ni.cross(&xp);
            let (wx, wy, wz) = (xp.dot(&lj.n), yp.dot(&lj.n), ni.dot(&lj.n));
            let beta = wx.asin_clamped();
            let alpha = (-wy).atan2(wz);
            let (sa, ca, sb, cb) = (alpha.sin(), alpha.cos(), beta.sin(), beta.cos());
            let xi = xp.scale(cb) + yp.scale(sa * sb) - ni.scale(ca * sb);
            rows.push(RowD { theta: signed_angle(&x_prev, &xp, &ni), d: D::c(0.0), a, alpha, beta: Some(beta) });
            o_prev = oi;
            x_prev = xi;
        }
    }
    rows.push(RowD::of(&DhRow::default()));
    Some(rows)
}

/// `kin::dh_in_base`'s rows with their derivatives: [`dh_rows`] in the
/// base frame, each x signed to keep θ within 90° of the nominal's (a flip
/// negates a, α, β and leaves θ's derivative), the last row the nominal's.
pub(super) fn dh_in_base(lines: &[L], kinds: &[JointKind], nominal: &[DhRow], parallel_deg: f64) -> Option<Vec<RowD>> {
    let n = lines.len();
    if nominal.len() != n {
        return None;
    }
    let mut t = dh_rows(lines, kinds, parallel_deg, true)?;
    let pi = std::f64::consts::PI;
    for i in 0..n.saturating_sub(1) {
        if crate::geom::wrap_pi(t[i].theta.v - nominal[i].theta).abs() > std::f64::consts::FRAC_PI_2 {
            let r = &mut t[i];
            r.theta.v = crate::geom::wrap_pi(r.theta.v + pi);
            (r.a, r.alpha, r.beta) = (-r.a, -r.alpha, r.beta.map(|b| -b));
            t[i + 1].theta.v = crate::geom::wrap_pi(t[i + 1].theta.v - pi);
        }
    }
    t[n - 1] = RowD::of(&nominal[n - 1]);
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::super::params::axis_manifold;
    use super::super::uncertainty::{dh_flat, dh_jacobian, DhOf};
    use crate::geom::{wrap_pi, AxisLine, Motion, Vec3};
    use crate::kin::{chain_from_dh, dh_from_chain, dh_in_base, Chain};
    use crate::nlls::Manifold;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    /// The reference, formed from `kin`'s conversion alone: central
    /// differences of `table` over each axis' tangent coordinates at steps
    /// `h` and `h/2` (rad, mm), angle differences wrapped, extrapolated
    /// (Richardson: `(4 D(h/2) − D(h))/3`, truncation O(h⁴)); with each
    /// entry a bound on its error: the rounding of values computed from
    /// coordinates of size `S` (the chain's largest, mm), `(5/3) 8 ε S / h`,
    /// plus 1e-8 of the derivative for the truncation.
    fn central(chain: &Chain, table: &dyn Fn(&Chain) -> Vec<f64>, h: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let size = chain.joints.iter().map(|j| j.line.point.norm()).fold(1.0, f64::max);
        let (mut cols, mut bounds) = (Vec::new(), Vec::new());
        for j in 0..chain.len() {
            let man = axis_manifold(chain.joints[j].kind);
            let l = chain.joints[j].line;
            let x = match man {
                Manifold::Line => vec![l.point.x, l.point.y, l.point.z, l.dir.x, l.dir.y, l.dir.z],
                _ => l.dir.as_slice().to_vec(),
            };
            for c in 0..man.tangent_size() {
                let eval = |step: f64| {
                    let mut d = vec![0.0; man.tangent_size()];
                    d[c] = step;
                    let mut y = vec![0.0; x.len()];
                    man.plus(&x, &d, &mut y);
                    let mut ch = chain.clone();
                    ch.joints[j].line = match man {
                        Manifold::Line => AxisLine { point: Vec3::new(y[0], y[1], y[2]), dir: Vec3::new(y[3], y[4], y[5]) },
                        _ => AxisLine { point: l.point, dir: Vec3::new(y[0], y[1], y[2]) },
                    };
                    table(&ch)
                };
                let diff = |h: f64| -> Vec<f64> {
                    let (p, q) = (eval(h), eval(-h));
                    (0..p.len()).map(|k| if k % 5 == 1 || k % 5 == 2 { p[k] - q[k] } else { wrap_pi(p[k] - q[k]) } / (2.0 * h)).collect()
                };
                let (d1, d2) = (diff(h), diff(h / 2.0));
                let col: Vec<f64> = d1.iter().zip(&d2).map(|(a, b)| (4.0 * b - a) / 3.0).collect();
                bounds.push(col.iter().map(|v| (5.0 / 3.0) * 8.0 * f64::EPSILON * size / h + 1e-8 * v.abs()).collect());
                cols.push(col);
            }
        }
        (cols, bounds)
    }

    /// Every entry of the closed-form Jacobian within its central
    /// difference's error bound; returns the worst |error| / bound.
    fn check(chain: &Chain, of: &DhOf, table: &dyn Fn(&Chain) -> Vec<f64>, what: &str) -> f64 {
        let joints: Vec<usize> = (0..chain.len()).collect();
        let jac = dh_jacobian(chain, &joints, crate::tol::PARALLEL_AXES_DEG, of);
        let mut worst = 0.0f64;
        let (cols, bounds) = central(chain, table, 1e-6);
        assert_eq!(jac.ncols(), cols.len(), "{what}: columns");
        // A Hayati row's x is the direction of a vector of length |a| formed
        // as a difference of coordinates of size S: its θ, α, β and the next
        // row's θ carry rounding S ε / |a| (scara's prismatic row: |a| ~ 1e-4
        // mm, where the axes nearly meet), the bound 1/|a| wider there.
        let rows = dh_from_chain(chain, crate::tol::PARALLEL_AXES_DEG).unwrap().rows;
        let mut widen = vec![1.0f64; 5 * rows.len()];
        for (r, row) in rows.iter().enumerate() {
            if row.beta.is_some() && row.a.abs() < 1.0 {
                let f = 1.0 / row.a.abs().max(1e-9);
                for k in [5 * r, 5 * r + 3, 5 * r + 4, 5 * (r + 1)] {
                    widen[k] = widen[k].max(f);
                }
            }
        }
        for (c, (col, bound)) in cols.iter().zip(&bounds).enumerate() {
            for k in 0..col.len() {
                let e = (jac[(k, c)] - col[k]).abs() / (bound[k] * widen[k]);
                assert!(e <= 1.0, "{what}: entry {k} column {c}: {} vs central {} (bound {:e})", jac[(k, c)], col[k], bound[k]);
                worst = worst.max(e);
            }
        }
        worst
    }

    /// Robots near each preset (every DH entry moved at random: angles by up
    /// to 0.5°, so a parallel pair stays Hayati's, lengths by up to 2 mm)
    /// placed at random in the tracker frame: the tracker-frame table (the
    /// DH σ's) and the base-frame table laid out like the nominal (the DH
    /// priors'), each entry against central differences of `kin`'s own
    /// conversion. industrial6 and ur-like have Hayati rows, scara a
    /// prismatic axis placed through a plane crossing.
    #[test]
    fn closed_form_dh_jacobian_matches_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(24);
        let mut worst = 0.0f64;
        for robot in crate::sim::presets::NAMES.iter().map(|n| crate::sim::presets::by_name(n).unwrap()) {
            let nominal = robot.nominal.clone().unwrap();
            for _ in 0..8 {
                let mut r = |s: f64| rng.random_range(-s..s);
                let rows = crate::kin::perturbed_rows(&nominal, &mut r);
                let place = Motion::from_parts(
                    nalgebra::Translation3::new(r(2000.0), r(2000.0), r(500.0)),
                    nalgebra::UnitQuaternion::from_scaled_axis(Vec3::new(r(3.0), r(3.0), r(3.0))),
                );
                let (chain, _) = chain_from_dh(&rows, &robot.joints, &place);
                let own = |c: &Chain| dh_flat(&dh_from_chain(c, crate::tol::PARALLEL_AXES_DEG).unwrap().rows);
                worst = worst.max(check(&chain, &DhOf::Own, &own, &robot.name));
                let m = place.inverse();
                let in_base = |c: &Chain| {
                    let b = Chain {
                        joints: c.joints.iter().map(|j| crate::kin::Joint { kind: j.kind, line: j.line.transformed(&m) }).collect(),
                    };
                    dh_flat(&dh_in_base(&b, &nominal, crate::tol::PARALLEL_AXES_DEG).unwrap().1.rows)
                };
                let of = DhOf::InBase { base_from_tracker: &m, nominal: &nominal };
                worst = worst.max(check(&chain, &of, &in_base, &format!("{} in base", robot.name)));
            }
        }
        eprintln!("closed-form DH Jacobian: worst |error| / central-difference bound {worst:.3}");
    }
}
