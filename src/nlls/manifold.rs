//! Manifolds of parameter blocks: `x ⊞ δ` (plus), `y ⊟ x` (minus) and the
//! Jacobian of plus at δ = 0 (docs/theory.md §7.2).

use crate::geom::{tangent_basis, Vec3};
use nalgebra::{Quaternion, UnitQuaternion};

/// The manifold a parameter block lives on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Manifold {
    /// ℝⁿ, `x ⊞ δ = x + δ`.
    Euclidean(usize),
    /// A unit vector in ℝ³ (S²): 2-DOF update by the exponential map in the
    /// tangent plane spanned by [`tangent_basis`].
    UnitVector3,
    /// A line in space stored as `[point(3), direction(3)]`: the direction on
    /// S² (δ₀, δ₁) and the point moved in the plane ⊥ the direction (δ₂, δ₃).
    /// Sliding along the line is not a degree of freedom: 4 DOF.
    Line,
    /// A rotation as a unit quaternion `[w, x, y, z]`, `q ⊞ δ = q ⊗ exp(δ)`.
    Rotation,
}

fn sphere_plus(n: &Vec3, d0: f64, d1: f64) -> Vec3 {
    let (b1, b2) = tangent_basis(n);
    let v = b1 * d0 + b2 * d1;
    let t = v.norm();
    if t < crate::tol::TINY {
        return *n;
    }
    (n * t.cos() + v * (t.sin() / t)).normalize()
}

fn sphere_minus(y: &Vec3, x: &Vec3) -> (f64, f64) {
    let (b1, b2) = tangent_basis(x);
    let w = y - x * x.dot(y);
    let wn = w.norm();
    if wn < crate::tol::TINY {
        return (0.0, 0.0);
    }
    let t = wn.atan2(x.dot(y));
    let v = w * (t / wn);
    (b1.dot(&v), b2.dot(&v))
}

fn v3(s: &[f64]) -> Vec3 {
    Vec3::new(s[0], s[1], s[2])
}

fn quat(s: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(s[0], s[1], s[2], s[3]))
}

impl Manifold {
    /// One manifold of each kind, for the axiom suites: a new manifold is
    /// tested by adding it here.
    pub const ALL: [Manifold; 5] =
        [Manifold::Euclidean(1), Manifold::Euclidean(3), Manifold::UnitVector3, Manifold::Line, Manifold::Rotation];

    /// Size of the stored vector.
    pub fn ambient_size(&self) -> usize {
        match self {
            Manifold::Euclidean(n) => *n,
            Manifold::UnitVector3 => 3,
            Manifold::Line => 6,
            Manifold::Rotation => 4,
        }
    }

    /// Degrees of freedom.
    pub fn tangent_size(&self) -> usize {
        match self {
            Manifold::Euclidean(n) => *n,
            Manifold::UnitVector3 => 2,
            Manifold::Line => 4,
            Manifold::Rotation => 3,
        }
    }

    /// `out = x ⊞ δ`.
    ///
    /// ```
    /// use axcal::nlls::Manifold;
    /// let mut out = [0.0; 3];
    /// Manifold::UnitVector3.plus(&[0.0, 0.0, 1.0], &[0.1, 0.0], &mut out);
    /// assert!(((out[0] * out[0] + out[1] * out[1] + out[2] * out[2]) - 1.0).abs() < 1e-15);
    /// ```
    pub fn plus(&self, x: &[f64], delta: &[f64], out: &mut [f64]) {
        match self {
            Manifold::Euclidean(n) => (0..*n).for_each(|i| out[i] = x[i] + delta[i]),
            Manifold::UnitVector3 => out.copy_from_slice(sphere_plus(&v3(x), delta[0], delta[1]).as_slice()),
            Manifold::Line => {
                let n = v3(&x[3..]);
                let (b1, b2) = tangent_basis(&n);
                let p = v3(x) + b1 * delta[2] + b2 * delta[3];
                out[..3].copy_from_slice(p.as_slice());
                out[3..].copy_from_slice(sphere_plus(&n, delta[0], delta[1]).as_slice());
            }
            Manifold::Rotation => {
                let q = quat(x) * UnitQuaternion::from_scaled_axis(v3(delta));
                let c = q.quaternion().coords; // (x, y, z, w)
                out.copy_from_slice(&[c[3], c[0], c[1], c[2]]);
            }
        }
    }

    /// `out = y ⊟ x`, the δ with `x ⊞ δ = y`.
    pub fn minus(&self, y: &[f64], x: &[f64], out: &mut [f64]) {
        match self {
            Manifold::Euclidean(n) => (0..*n).for_each(|i| out[i] = y[i] - x[i]),
            Manifold::UnitVector3 => {
                let (a, b) = sphere_minus(&v3(y), &v3(x));
                out[0] = a;
                out[1] = b;
            }
            Manifold::Line => {
                let n = v3(&x[3..]);
                let (a, b) = sphere_minus(&v3(&y[3..]), &n);
                let (b1, b2) = tangent_basis(&n);
                let dp = v3(y) - v3(x);
                out.copy_from_slice(&[a, b, b1.dot(&dp), b2.dot(&dp)]);
            }
            Manifold::Rotation => {
                let d = (quat(x).inverse() * quat(y)).scaled_axis();
                out.copy_from_slice(d.as_slice());
            }
        }
    }

    /// `out = ja · ∂(x ⊞ δ)/∂δ|₀ · scale` for an m × ambient Jacobian `ja`
    /// (row-major), without forming the plus-Jacobian: for S² and lines it is
    /// a product with the two tangent basis vectors, for ℝⁿ a copy.
    pub fn project_jacobian(&self, x: &[f64], ja: &[f64], m: usize, scale: f64, out: &mut [f64]) {
        match self {
            Manifold::Euclidean(_) => out.iter_mut().zip(ja).for_each(|(o, a)| *o = a * scale),
            Manifold::UnitVector3 => {
                let (b1, b2) = tangent_basis(&v3(x));
                for r in 0..m {
                    let row = &ja[r * 3..r * 3 + 3];
                    out[r * 2] = (row[0] * b1.x + row[1] * b1.y + row[2] * b1.z) * scale;
                    out[r * 2 + 1] = (row[0] * b2.x + row[1] * b2.y + row[2] * b2.z) * scale;
                }
            }
            Manifold::Line => {
                let (b1, b2) = tangent_basis(&v3(&x[3..]));
                for r in 0..m {
                    let row = &ja[r * 6..r * 6 + 6];
                    out[r * 4] = (row[3] * b1.x + row[4] * b1.y + row[5] * b1.z) * scale;
                    out[r * 4 + 1] = (row[3] * b2.x + row[4] * b2.y + row[5] * b2.z) * scale;
                    out[r * 4 + 2] = (row[0] * b1.x + row[1] * b1.y + row[2] * b1.z) * scale;
                    out[r * 4 + 3] = (row[0] * b2.x + row[1] * b2.y + row[2] * b2.z) * scale;
                }
            }
            Manifold::Rotation => {
                let mut pj = [0.0; 12];
                self.plus_jacobian(x, &mut pj);
                for r in 0..m {
                    for c in 0..3 {
                        out[r * 3 + c] = (0..4).map(|k| ja[r * 4 + k] * pj[k * 3 + c]).sum::<f64>() * scale;
                    }
                }
            }
        }
    }

    /// `∂(x ⊞ δ)/∂δ` at δ = 0, ambient × tangent, row-major.
    pub fn plus_jacobian(&self, x: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        match self {
            Manifold::Euclidean(n) => (0..*n).for_each(|i| out[i * n + i] = 1.0),
            Manifold::UnitVector3 => {
                let (b1, b2) = tangent_basis(&v3(x));
                for r in 0..3 {
                    out[r * 2] = b1[r];
                    out[r * 2 + 1] = b2[r];
                }
            }
            Manifold::Line => {
                let (b1, b2) = tangent_basis(&v3(&x[3..]));
                for r in 0..3 {
                    out[r * 4 + 2] = b1[r];
                    out[r * 4 + 3] = b2[r];
                    out[(r + 3) * 4] = b1[r];
                    out[(r + 3) * 4 + 1] = b2[r];
                }
            }
            Manifold::Rotation => {
                let q = quat(x);
                let (w, v) = (q.w, Vec3::new(q.i, q.j, q.k));
                // q ⊗ (1, δ/2): w' = −v·δ/2, v' = (w δ + v × δ)/2
                for c in 0..3 {
                    out[c] = -0.5 * v[c];
                }
                let m = crate::geom::skew(&v);
                for r in 0..3 {
                    for c in 0..3 {
                        out[(r + 1) * 3 + c] = 0.5 * (if r == c { w } else { 0.0 } + m[(r, c)]);
                    }
                }
            }
        }
    }
}
