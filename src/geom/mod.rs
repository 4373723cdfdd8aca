//! 3-D geometry: skew matrices, rotations (Rodrigues, eqs. 10-11 of the seed
//! paper), axis lines, common normals, signed angles.
//!
//! Notation follows `docs/theory.md` §1: `n` a unit axis direction, `ñ`
//! ([`skew`]) its cross-product matrix, `φ` a rotation angle.

mod line;
pub use line::{common_normal, AxisLine, CommonNormal};

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

pub type Vec3 = Vector3<f64>;
pub type Mat3 = Matrix3<f64>;
/// A rigid motion; name variables `a_from_b` so products read right.
pub type Motion = Isometry3<f64>;

/// The skew (cross-product) matrix ñ of eq. 10: `skew(a) * b == a.cross(&b)`.
///
/// ```
/// use axcal::geom::{skew, Vec3};
/// let a = Vec3::new(1.0, 2.0, 3.0);
/// let b = Vec3::new(-1.0, 0.5, 4.0);
/// assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
/// ```
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rodrigues' formula (eq. 11): rotation by `phi` about unit `n`,
/// `R = I + sin φ ñ + (1 − cos φ) ñ²`.
///
/// ```
/// use axcal::geom::{rodrigues, Vec3};
/// let r = rodrigues(&Vec3::z(), std::f64::consts::FRAC_PI_2);
/// assert!((r * Vec3::x() - Vec3::y()).norm() < 1e-15);
/// ```
pub fn rodrigues(n: &Vec3, phi: f64) -> Mat3 {
    let k = skew(n);
    Mat3::identity() + k * phi.sin() + k * k * (1.0 - phi.cos())
}

/// Rotation by `phi` about the line through `p` with unit direction `n`:
/// `x ↦ R (x − p) + p`.
pub fn rotation_about_line(p: &Vec3, n: &Vec3, phi: f64) -> Motion {
    let q = UnitQuaternion::from_scaled_axis(n * phi);
    let t = p - q * p;
    Isometry3::from_parts(Translation3::from(t), q)
}

/// Translation by `s` along unit `n`.
pub fn translation_along(n: &Vec3, s: f64) -> Motion {
    Isometry3::from_parts(Translation3::from(n * s), UnitQuaternion::identity())
}

/// Signed angle from `a` to `b` about `n` (ERRATA eqs. 29-31, 44):
/// `atan2(nᵀ(a × b), aᵀb)`, in (−π, π]. Valid past 90° and with either sign.
///
/// ```
/// use axcal::geom::{signed_angle, Vec3};
/// let a = Vec3::x();
/// let b = Vec3::new(-1.0, -1.0, 0.0);
/// let ang = signed_angle(&a, &b, &Vec3::z());
/// assert!((ang.to_degrees() + 135.0).abs() < 1e-12);
/// ```
pub fn signed_angle(a: &Vec3, b: &Vec3, n: &Vec3) -> f64 {
    n.dot(&a.cross(b)).atan2(a.dot(b))
}

/// Unsigned angle between two directions, `atan2(‖a × b‖, aᵀb)` (ERRATA eq. 34):
/// accurate near 0 and π, unlike `acos`.
pub fn angle_between(a: &Vec3, b: &Vec3) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// A deterministic orthonormal basis `(b1, b2)` of the plane ⊥ unit `n`,
/// with `b1 × b2 = n`. Continuous except where `n` crosses the branch switch.
pub fn tangent_basis(n: &Vec3) -> (Vec3, Vec3) {
    // Branchless construction of Duff et al. (2017), "Building an orthonormal
    // basis, revisited".
    let s = if n.z >= 0.0 { 1.0 } else { -1.0 };
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    let b1 = Vec3::new(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    let b2 = Vec3::new(b, s + n.y * n.y * a, -n.y);
    (b1, b2)
}

/// Wraps an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a % two_pi;
    if r > std::f64::consts::PI {
        r -= two_pi;
    } else if r <= -std::f64::consts::PI {
        r += two_pi;
    }
    r
}

/// Mean of angles, wrap-safe: `atan2(Σ sin, Σ cos)` (ERRATA eqs. 29-31).
pub fn mean_angle(angles: &[f64]) -> f64 {
    let (s, c) = angles.iter().fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
    s.atan2(c)
}

/// Random-free unit vector perpendicular to `n`.
pub fn any_perpendicular(n: &Vec3) -> Vec3 {
    tangent_basis(n).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_basis_is_orthonormal_right_handed() {
        for n in [Vec3::z(), -Vec3::z(), Vec3::new(0.3, -0.4, 0.8).normalize(), Vec3::new(1.0, 1e-9, -1e-12).normalize()] {
            let (b1, b2) = tangent_basis(&n);
            assert!(b1.dot(&n).abs() < 1e-15 && b2.dot(&n).abs() < 1e-15 && b1.dot(&b2).abs() < 1e-15);
            assert!((b1.norm() - 1.0).abs() < 1e-15 && (b2.norm() - 1.0).abs() < 1e-15);
            assert!((b1.cross(&b2) - n).norm() < 1e-14);
        }
    }

    #[test]
    fn rodrigues_matches_quaternion() {
        let n = Vec3::new(0.2, -0.7, 0.4).normalize();
        for phi in [-3.0, -0.1, 0.0, 1.3, 3.1] {
            let q = UnitQuaternion::from_scaled_axis(n * phi);
            assert!((rodrigues(&n, phi) - q.to_rotation_matrix().into_inner()).norm() < 1e-14);
        }
    }

    #[test]
    fn rotation_about_line_fixes_the_line() {
        let p = Vec3::new(1.0, 2.0, 3.0);
        let n = Vec3::new(0.0, 0.6, 0.8);
        let m = rotation_about_line(&p, &n, 0.7);
        assert!((m * nalgebra::Point3::from(p + 5.0 * n) - nalgebra::Point3::from(p + 5.0 * n)).norm() < 1e-12);
    }

    #[test]
    fn wrap_and_mean_angle() {
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((mean_angle(&[3.1, -3.1]).abs() - std::f64::consts::PI).abs() < 1e-12);
    }
}
