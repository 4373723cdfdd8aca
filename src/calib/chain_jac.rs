//! The chain's points and their Jacobian columns, written once (issue #22
//! item 1; docs/theory.md §5): the chain fit's residual
//! ([`super::ChainPoint`]), the plan's design model (`plan::point_jacobian`)
//! and `--terms auto`'s linearisation ([`super::terms_auto`]) all call
//! [`ChainFrames`].
//!
//! A point is `x = E1(θ1)···En(θn) t`. With `s_n = t`,
//! `s_{k−1} = E_k(θ_k) s_k` and `R_k` the rotation of `E1···E_{k−1}`, the
//! columns, in the tangent coordinates of the family table's blocks
//! ([`super::params::Family`]):
//!
//! - [`Family::Axis`](super::params::Family::Axis), revolute (`Manifold::Line`,
//!   direction tilts along the tangent basis `b1, b2`, then the point
//!   across): `R_k ∂(Q_k v)/∂n b1`, `R_k ∂(Q_k v)/∂n b2`, `R_k (I − Q_k) b1`,
//!   `R_k (I − Q_k) b2` with `v = s_k − c_k`; prismatic (`UnitVector3`):
//!   `R_k b1 θ_k`, `R_k b2 θ_k`;
//! - [`Family::Target`](super::params::Family::Target): `R_{n+1}`;
//! - a joint value (the screw column, for the swept joint's value and the
//!   joint-angle terms' coefficients `∂x/∂c_m = φ_m ∂x/∂θ_j`):
//!   `R_k (n_k × (s_{k−1} − c_k))` (revolute) or `R_k n_k` (prismatic).

use crate::fit::residuals::d_rotated_dn;
use crate::geom::{rodrigues, tangent_basis, Mat3, Vec3};
use crate::kin::{Chain, JointKind};

/// One joint's transform at its value: rotation `Q_k`, centre `c_k`, axis
/// `n_k`, the axis' tangent basis (zero when no Jacobian is wanted).
#[derive(Clone, Copy, Debug)]
struct JointFrame {
    rot: Mat3,
    c: Vec3,
    n: Vec3,
    basis: (Vec3, Vec3),
}

/// A chain's per-joint transforms at one set of joint values, shared by the
/// points of a pose; [`ChainFrames::point`] then gives a target's position
/// and the points after each joint, from which the columns follow.
#[derive(Clone, Debug, Default)]
pub struct ChainFrames {
    kinds: Vec<JointKind>,
    joints: Vec<JointFrame>,
    /// `pre[k]`: rotation of `E1···E_k` (pre[0] = I).
    pre: Vec<Mat3>,
    theta: Vec<f64>,
}

impl ChainFrames {
    /// The transforms of the joints of kinds `kinds` at values `theta`, joint
    /// k's axis given by `axis(k)` = (point, unit direction; the point is
    /// not used for a prismatic joint). `jacobian`: also the tangent bases.
    pub fn set(&mut self, kinds: &[JointKind], axis: impl Fn(usize) -> (Vec3, Vec3), theta: &[f64], jacobian: bool) {
        let n = kinds.len();
        self.kinds.clear();
        self.kinds.extend_from_slice(kinds);
        self.theta.clear();
        self.theta.extend_from_slice(theta);
        self.joints.clear();
        self.pre.clear();
        self.pre.push(Mat3::identity());
        for k in 0..n {
            let (c, a) = axis(k);
            let (rot, c) = match kinds[k] {
                JointKind::Revolute => (rodrigues(&a, theta[k]), c),
                JointKind::Prismatic => (Mat3::identity(), Vec3::zeros()),
            };
            let basis = if jacobian { tangent_basis(&a) } else { (Vec3::zeros(), Vec3::zeros()) };
            self.joints.push(JointFrame { rot, c, n: a, basis });
            let next = self.pre[k] * rot;
            self.pre.push(next);
        }
    }

    /// [`ChainFrames::set`] from a chain's lines.
    pub fn of_chain(chain: &Chain, theta: &[f64], jacobian: bool) -> ChainFrames {
        let kinds: Vec<JointKind> = chain.joints.iter().map(|j| j.kind).collect();
        let mut f = ChainFrames::default();
        f.set(&kinds, |k| (chain.joints[k].line.point, chain.joints[k].line.dir), theta, jacobian);
        f
    }

    /// The joint values the frames were made at.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    pub fn joints(&self) -> usize {
        self.joints.len()
    }

    /// The position of target `t` (at the reference): `s[0]`, with `s[k]` the
    /// point after joints k+1..n (0-based: before joint k moves it) written
    /// into `s` (n + 1 entries) for the columns.
    pub fn point(&self, t: &Vec3, s: &mut Vec<Vec3>) -> Vec3 {
        let n = self.joints.len();
        s.clear();
        s.resize(n + 1, Vec3::zeros());
        s[n] = *t;
        for k in (0..n).rev() {
            let j = &self.joints[k];
            s[k] = match self.kinds[k] {
                JointKind::Revolute => j.rot * (s[k + 1] - j.c) + j.c,
                JointKind::Prismatic => s[k + 1] + j.n * self.theta[k],
            };
        }
        s[0]
    }

    /// Every axis' columns (module doc), joint by joint, through `put(column, value)`
    /// from column 0 (4 per revolute joint, 2 per prismatic one); returns the column count.
    pub fn axis_columns(&self, s: &[Vec3], mut put: impl FnMut(usize, Vec3)) -> usize {
        let mut at = 0;
        for k in 0..self.joints.len() {
            let JointFrame { rot, c, n: a, basis: (b1, b2) } = &self.joints[k];
            let pre = &self.pre[k];
            match self.kinds[k] {
                JointKind::Revolute => {
                    let dc = pre * (Mat3::identity() - rot);
                    let dn = pre * d_rotated_dn(a, self.theta[k], &(s[k + 1] - c));
                    put(at, dn * b1);
                    put(at + 1, dn * b2);
                    put(at + 2, dc * b1);
                    put(at + 3, dc * b2);
                    at += 4;
                }
                JointKind::Prismatic => {
                    put(at, pre * b1 * self.theta[k]);
                    put(at + 1, pre * b2 * self.theta[k]);
                    at += 2;
                }
            }
        }
        at
    }

    /// The target's columns: the rotation of the whole chain.
    pub fn target_columns(&self) -> &Mat3 {
        &self.pre[self.joints.len()]
    }

    /// The screw column `∂x/∂θ_k` (module doc) from the point's `s`.
    pub fn screw(&self, s: &[Vec3], k: usize) -> Vec3 {
        let j = &self.joints[k];
        match self.kinds[k] {
            JointKind::Revolute => self.pre[k] * j.n.cross(&(s[k] - j.c)),
            JointKind::Prismatic => self.pre[k] * j.n,
        }
    }
}

/// The tangent size of an axis block of a joint of kind `kind` (the
/// family table's manifold: 4 for a line, 2 for a direction).
pub fn axis_tangent(kind: JointKind) -> usize {
    super::params::axis_manifold(kind).tangent_size()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::AxisLine;
    use crate::kin::Joint;
    use nalgebra::UnitQuaternion;

    /// Every column (axes, target, screws) against central differences of
    /// [`Chain::predict`] (the perturbations the columns name, applied to the
    /// lines: a direction tilted towards b1 or b2 with the point held, a line
    /// shifted along b1 or b2, the target moved, a joint value changed), on a
    /// skew 6-joint chain with R and P joints, at large and near-zero angles.
    #[test]
    fn columns_match_central_differences() {
        let lines = [
            AxisLine::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.01, -0.02, 1.0)),
            AxisLine::new(Vec3::new(80.0, 10.0, 400.0), Vec3::new(0.03, 1.0, 0.05)),
            AxisLine::new(Vec3::new(500.0, -20.0, 390.0), Vec3::new(-0.02, 0.99, 0.1)),
            AxisLine::new(Vec3::new(700.0, 30.0, 420.0), Vec3::new(1.0, 0.2, -0.1)),
            AxisLine::new(Vec3::new(900.0, 0.0, 300.0), Vec3::new(0.1, 0.0, -1.0)),
            AxisLine::new(Vec3::new(950.0, 5.0, 250.0), Vec3::new(0.05, 1.0, 0.3)),
        ];
        let kinds =
            [JointKind::Revolute, JointKind::Revolute, JointKind::Prismatic, JointKind::Revolute, JointKind::Revolute, JointKind::Revolute];
        let chain = Chain { joints: lines.iter().zip(kinds).map(|(l, k)| Joint { kind: k, line: *l }).collect() };
        let t = Vec3::new(1010.0, 60.0, 180.0);
        // central differences: O(h²) truncation, rounding ~1e-16·|x|/h
        let close = |an: Vec3, fd: Vec3, what: &str| assert!((an - fd).norm() <= 1e-6 * (1.0 + fd.norm()), "{what}: {an:?} vs FD {fd:?}");
        for th in [[0.7, -1.2, 85.0, 2.9, -0.4, 1.6], [1e-6, -3e-5, 0.0, 2e-5, 0.0, -1e-7]] {
            let f = ChainFrames::of_chain(&chain, &th, true);
            let mut s = Vec::new();
            let x = f.point(&t, &mut s);
            assert!((x - chain.predict(&th, &t)).norm() < 1e-9, "point");
            let mut cols = Vec::new();
            let count = f.axis_columns(&s, |c, v| {
                assert_eq!(c, cols.len());
                cols.push(v)
            });
            assert_eq!(count, kinds.iter().map(|k| axis_tangent(*k)).sum::<usize>());
            let mut c = 0;
            for j in 0..6 {
                let l = lines[j];
                let (b1, b2) = tangent_basis(&l.dir);
                // a tilt about b2 moves the direction towards b1 (b2 × n = b1), about −b1 towards b2
                let tilt = |a: Vec3, h: f64| AxisLine::new(l.point, UnitQuaternion::from_scaled_axis(a * h) * l.dir);
                let shift = |d: Vec3, h: f64| AxisLine::new(l.point + d * h, l.dir);
                let moves: [(&dyn Fn(f64) -> AxisLine, f64); 4] =
                    [(&|h| tilt(b2, h), 1e-6), (&|h| tilt(-b1, h), 1e-6), (&|h| shift(b1, h), 1e-4), (&|h| shift(b2, h), 1e-4)];
                for (mv, h) in &moves[..axis_tangent(kinds[j])] {
                    let mut cp = chain.clone();
                    cp.joints[j].line = mv(*h);
                    let a = cp.predict(&th, &t);
                    cp.joints[j].line = mv(-*h);
                    let b = cp.predict(&th, &t);
                    close(cols[c], (a - b) / (2.0 * h), &format!("joint {} column {c}", j + 1));
                    c += 1;
                }
                let h = 1e-6;
                let (mut up, mut dn) = (th, th);
                up[j] += h;
                dn[j] -= h;
                close(f.screw(&s, j), (chain.predict(&up, &t) - chain.predict(&dn, &t)) / (2.0 * h), &format!("joint {} screw", j + 1));
            }
            for d in 0..3 {
                let h = 1e-4;
                let e = Vec3::ith(d, h);
                let fd = (chain.predict(&th, &(t + e)) - chain.predict(&th, &(t - e))) / (2.0 * h);
                close(f.target_columns().column(d).into_owned(), fd, &format!("target {d}"));
            }
        }
    }
}
