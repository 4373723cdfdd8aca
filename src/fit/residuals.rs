//! Residuals of a point moved by one joint, for the circle fits and the
//! sweep part of the chain fit (docs/theory.md §3):
//!
//! - revolute: `r = R(n, θ)(t − c) + c − m`, parameters line `[c, n]`
//!   (nlls `Manifold::Line`), target `t` and angle `θ`;
//! - prismatic: `r = t + θ n − m`, parameters direction `n`
//!   (`Manifold::UnitVector3`), `t`, `θ`.
//!
//! `∂(Rv)/∂n = −sin θ [v]× + (1 − cos θ)((nᵀv) I + n vᵀ − 2 v nᵀ)` (from
//! Rodrigues with n unconstrained; the manifold projects it), `∂(Rv)/∂θ = n × Rv`.

use crate::geom::{skew, Mat3, Vec3};
use crate::nlls::CostFunction;

/// `∂(R(n, θ) v)/∂n` for unit `n`, as a 3×3 matrix.
pub fn d_rotated_dn(n: &Vec3, theta: f64, v: &Vec3) -> Mat3 {
    let (s, c) = theta.sin_cos();
    d_rotated_dn_sc(n, s, c, v)
}

/// [`d_rotated_dn`] from `sin θ`, `cos θ`.
pub fn d_rotated_dn_sc(n: &Vec3, s: f64, c: f64, v: &Vec3) -> Mat3 {
    -skew(v) * s + (Mat3::identity() * n.dot(v) + n * v.transpose() - v * n.transpose() * 2.0) * (1.0 - c)
}

/// Rodrigues from `sin θ`, `cos θ` (eq. 11).
pub fn rodrigues_sc(n: &Vec3, s: f64, c: f64) -> Mat3 {
    let k = skew(n);
    Mat3::identity() + k * s + k * k * (1.0 - c)
}

fn put(j: &mut [f64], cols: usize, col0: usize, m: &Mat3) {
    for r in 0..3 {
        for c in 0..3 {
            j[r * cols + col0 + c] = m[(r, c)];
        }
    }
}

/// A measured point of a target turned by one revolute joint. Parameter
/// blocks: `[line(6), target(3), angle(1)]`, or `[line, target]` with a fixed angle.
pub struct RotatedPoint {
    pub measured: Vec3,
    /// Some: the angle is this constant, and there is no angle block.
    pub fixed_angle: Option<f64>,
}

impl CostFunction for RotatedPoint {
    fn num_residuals(&self) -> usize {
        3
    }

    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let c = Vec3::new(p[0][0], p[0][1], p[0][2]);
        let n = Vec3::new(p[0][3], p[0][4], p[0][5]);
        let t = Vec3::new(p[1][0], p[1][1], p[1][2]);
        let theta = self.fixed_angle.unwrap_or_else(|| p[2][0]);
        let (sn, cs) = theta.sin_cos();
        let rot = rodrigues_sc(&n, sn, cs);
        let v = t - c;
        let rv = rot * v;
        let e = rv + c - self.measured;
        r.copy_from_slice(e.as_slice());
        if let Some(j) = jac {
            put(&mut j[0], 6, 0, &(Mat3::identity() - rot));
            put(&mut j[0], 6, 3, &d_rotated_dn_sc(&n, sn, cs, &v));
            put(&mut j[1], 3, 0, &rot);
            if self.fixed_angle.is_none() {
                let d = n.cross(&rv);
                j[2].copy_from_slice(d.as_slice());
            }
        }
        true
    }
}

/// A measured point of a target moved by one prismatic joint. Parameter
/// blocks: `[direction(3), target(3), displacement(1)]`, or without the last
/// with a fixed displacement.
pub struct SlidPoint {
    pub measured: Vec3,
    pub fixed_displacement: Option<f64>,
}

impl CostFunction for SlidPoint {
    fn num_residuals(&self) -> usize {
        3
    }

    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let n = Vec3::new(p[0][0], p[0][1], p[0][2]);
        let t = Vec3::new(p[1][0], p[1][1], p[1][2]);
        let s = self.fixed_displacement.unwrap_or_else(|| p[2][0]);
        let e = t + n * s - self.measured;
        r.copy_from_slice(e.as_slice());
        if let Some(j) = jac {
            put(&mut j[0], 3, 0, &(Mat3::identity() * s));
            put(&mut j[1], 3, 0, &Mat3::identity());
            if self.fixed_displacement.is_none() {
                j[2].copy_from_slice(n.as_slice());
            }
        }
        true
    }
}
