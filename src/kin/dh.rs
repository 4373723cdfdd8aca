//! Axis invariants → standard (distal) DH in the layout of the seed paper's
//! Table II (section V with the ERRATA's corrections), Hayati's β for
//! near-parallel consecutive axes, and modified DH (Craig) by re-indexing.
//!
//! Frame 0: z along axis 1, x along the common normal to axis 2, origin at
//! axis 1's point. Frame i (1 ≤ i < n): z along axis i+1, x along
//! `u_i = n_i × n_{i+1} / ‖·‖` (eq. 33), origin at the foot on axis i+1 of the
//! common normal (eqs. 36-40 corrected). Row i: `θ_i = atan2(n_iᵀ(x_{i−1} × x_i),
//! x_{i−1}ᵀx_i)` (eq. 44 corrected), `d_i` the offset along `n_i` from frame
//! i−1's origin to the common-normal foot (eq. 41 corrected), `a_i` signed
//! along `u_i` (eq. 43), `α_i = atan2(‖n_i × n_{i+1}‖, n_iᵀn_{i+1})` (eq. 34
//! corrected). Near-parallel pair (Hayati): frame i's origin is where axis i+1
//! crosses the plane through frame i−1's origin ⊥ `n_i`, `d_i = 0`, and
//! `A_i = Rz(θ) Tx(a) Rx(α) Ry(β)`. The last row is the paper's placeholder:
//! frame n = frame n−1 moved to nothing (z_n = n_n, x_n = x_{n−1}).
//!
//! A prismatic axis has a direction but no position (sliding along any
//! parallel line is the same motion), so before conversion it is placed, by
//! convention, through the foot of its common normal on the next axis, or,
//! when the two are parallel, through the point where the next axis crosses
//! the plane ⊥ the prismatic direction through frame 0's origin (a choice
//! that depends on nothing but identifiable lines).

use super::{Chain, Joint, JointKind};
use crate::error::{Error, Result};
use crate::geom::{any_perpendicular, common_normal, signed_angle, wrap_pi, AxisLine, Motion, Vec3};
use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};

/// A standard DH row (radians, internal length unit). `beta` is Hayati's
/// rotation about y, present only for a near-parallel pair (then `d` is 0).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DhRow {
    pub theta: f64,
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    pub beta: Option<f64>,
}

/// A modified (Craig) DH row: `Rx(α_{i−1}) Tx(a_{i−1}) Ry(β_{i−1}) Rz(θ_i) Tz(d_i)`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MdhRow {
    pub alpha: f64,
    pub a: f64,
    pub beta: Option<f64>,
    pub theta: f64,
    pub d: f64,
}

/// DH rows and the frames they produce.
#[derive(Clone, Debug)]
pub struct DhTable {
    pub rows: Vec<DhRow>,
    /// `tracker_from_frame[i]`, i = 0..=n.
    pub frames: Vec<Motion>,
}

/// `A = Rz(θ) Tz(d) Tx(a) Rx(α) [Ry(β)]`.
pub fn dh_transform(r: &DhRow) -> Motion {
    let rz = Motion::from_parts(Translation3::new(0.0, 0.0, r.d), UnitQuaternion::from_axis_angle(&Vec3::z_axis(), r.theta));
    let tx = Motion::from_parts(Translation3::new(r.a, 0.0, 0.0), UnitQuaternion::from_axis_angle(&Vec3::x_axis(), r.alpha));
    let ry = Motion::rotation(Vec3::y() * r.beta.unwrap_or(0.0));
    rz * tx * ry
}

/// `Rx(α) Tx(a) Ry(β) Rz(θ) Tz(d)`.
pub fn mdh_transform(r: &MdhRow) -> Motion {
    let rx = Motion::from_parts(Translation3::new(r.a, 0.0, 0.0), UnitQuaternion::from_axis_angle(&Vec3::x_axis(), r.alpha));
    let ry = Motion::rotation(Vec3::y() * r.beta.unwrap_or(0.0));
    let rz = Motion::from_parts(Translation3::new(0.0, 0.0, r.d), UnitQuaternion::from_axis_angle(&Vec3::z_axis(), r.theta));
    rx * ry * rz
}

fn frame(origin: Vec3, x: Vec3, z: Vec3) -> Motion {
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Motion::from_parts(Translation3::from(origin), UnitQuaternion::from_rotation_matrix(&r))
}

/// Converts axis invariants to standard DH (module doc). Pairs within
/// `parallel_deg` of (anti-)parallel get Hayati's β.
///
/// ```
/// use axcal::kin::{dh_from_chain, Chain, Joint, JointKind};
/// use axcal::geom::{AxisLine, Vec3};
/// let r = JointKind::Revolute;
/// let chain = Chain { joints: vec![
///     Joint { kind: r, line: AxisLine::new(Vec3::zeros(), Vec3::z()) },
///     Joint { kind: r, line: AxisLine::new(Vec3::new(0.0, -208.0, 1300.0), -Vec3::y()) },
/// ]};
/// let t = dh_from_chain(&chain, 1.0).unwrap();
/// assert!((t.rows[0].d - 1300.0).abs() < 1e-9);
/// assert!((t.rows[0].alpha.to_degrees() - 90.0).abs() < 1e-9);
/// ```
pub fn dh_from_chain(chain: &Chain, parallel_deg: f64) -> Result<DhTable> {
    dh_rows(chain, parallel_deg, false)
}

/// Standard DH of a chain given in a base frame (at zero joint values), the
/// table anchored to that frame and laid out like `nominal` so the two
/// compare row by row: frame 0 has z along axis 1, its origin at the foot of
/// the base origin on axis 1 and x along the base x made perpendicular to
/// axis 1 (base y where x is parallel to the axis), so θ₁ and d₁ are
/// measured from the base frame as a nominal table's are; each later x is
/// the common normal's (or Hayati's) direction with the sign that keeps θ
/// within 90° of the nominal θ (the DH sign freedom: x_i → −x_i is
/// θ_i + π, −a_i, −α_i, −β_i and θ_{i+1} − π); the last row is the nominal's
/// (the flange is not identified by target points: its convention comes
/// from the nominal model). Returns `base_from_frame0` (the mounting
/// correction that makes the table exact: identity when axis 1 is the base
/// z through its origin) and the table (frames in base coordinates).
pub fn dh_in_base(chain: &Chain, nominal: &[DhRow], parallel_deg: f64) -> Result<(Motion, DhTable)> {
    let n = chain.len();
    if nominal.len() != n {
        return Err(Error::Degenerate(format!("{} nominal rows for {n} axes", nominal.len())));
    }
    let mut t = dh_rows(chain, parallel_deg, true)?;
    let flip = Motion::rotation(Vec3::z() * std::f64::consts::PI);
    for i in 0..n.saturating_sub(1) {
        if wrap_pi(t.rows[i].theta - nominal[i].theta).abs() > std::f64::consts::FRAC_PI_2 {
            let r = &mut t.rows[i];
            (r.theta, r.a, r.alpha, r.beta) = (wrap_pi(r.theta + std::f64::consts::PI), -r.a, -r.alpha, r.beta.map(|b| -b));
            t.rows[i + 1].theta = wrap_pi(t.rows[i + 1].theta - std::f64::consts::PI);
            t.frames[i + 1] *= flip;
        }
    }
    t.rows[n - 1] = nominal[n - 1];
    t.frames[n] = t.frames[n - 1] * dh_transform(&nominal[n - 1]);
    Ok((t.frames[0], t))
}

/// Standard DH of a chain given in a base frame, anchored to that frame as
/// [`dh_in_base`] anchors it, but with no nominal table to follow: each x is
/// the common normal's (or Hayati's) own direction and the last row is the
/// placeholder (frame n = frame n−1). `frames[0]` is `base_from_frame0`
/// (identity when axis 1 is the base z through its origin). Used to read a
/// nominal model from a URDF.
///
/// ```
/// use axcal::kin::{chain_from_dh, dh_in_own_base, Chain, Joint, JointKind};
/// use axcal::geom::{AxisLine, Motion, Vec3};
/// let r = JointKind::Revolute;
/// let chain = Chain { joints: vec![
///     Joint { kind: r, line: AxisLine::new(Vec3::zeros(), Vec3::z()) },
///     Joint { kind: r, line: AxisLine::new(Vec3::new(0.0, 0.0, 400.0), Vec3::y()) },
/// ]};
/// let t = dh_in_own_base(&chain, 1.0).unwrap();
/// assert!((t.rows[0].d - 400.0).abs() < 1e-12);
/// let (back, _) = chain_from_dh(&t.rows, &[r, r], &Motion::identity());
/// assert!((back.joints[1].line.dir - Vec3::y()).norm() < 1e-12);
/// ```
pub fn dh_in_own_base(chain: &Chain, parallel_deg: f64) -> Result<DhTable> {
    dh_rows(chain, parallel_deg, true)
}

fn dh_rows(chain: &Chain, parallel_deg: f64, in_base: bool) -> Result<DhTable> {
    let n = chain.len();
    if n == 0 {
        return Err(Error::Degenerate("a DH table needs at least one axis".into()));
    }
    // 0 is allowed here (never Hayati: the UR calibration.conf convention);
    // the command line's --parallel-deg is (0, 90) (crate::tol).
    if !(parallel_deg.is_finite() && (0.0..crate::tol::PARALLEL_DEG_RANGE.1).contains(&parallel_deg)) {
        return Err(Error::Options(format!("parallel threshold {parallel_deg} deg: must lie in [0, 90)")));
    }
    let sin_par = parallel_deg.to_radians().sin();
    let mut lines: Vec<AxisLine> = chain.joints.iter().map(|j| j.line).collect();
    for i in 0..n.saturating_sub(1) {
        if chain.joints[i].kind == JointKind::Prismatic {
            let cn = common_normal(&lines[i], &lines[i + 1], sin_par);
            lines[i].point = if cn.sin_angle > sin_par {
                cn.foot2
            } else {
                lines[i + 1].intersect_plane(&lines[0].point, &lines[i].dir).unwrap_or(lines[i + 1].point)
            };
        }
    }
    for (i, l) in lines.iter().enumerate() {
        if !(l.point.iter().chain(l.dir.iter()).all(|v| v.is_finite())) || (l.dir.norm() - 1.0).abs() > crate::tol::UNIT_NORM_TOL {
            return Err(Error::Degenerate(format!("axis {} is not a finite line with a unit direction", i + 1)));
        }
    }
    // Frame 0.
    let z0 = lines[0].dir;
    let (o0, x0) = if in_base {
        let bx = Vec3::x() - z0 * z0.x;
        let x0 = if bx.norm() > crate::tol::PROJECTION_MIN { bx.normalize() } else { (Vec3::y() - z0 * z0.y).normalize() };
        (lines[0].foot(&Vec3::zeros()), x0)
    } else if n >= 2 {
        let cn = common_normal(&lines[0], &lines[1], sin_par);
        let x0 = if cn.sin_angle > sin_par {
            cn.u.expect("non-parallel")
        } else {
            hayati_x(&lines[0], &lines[1], &lines[0].point).unwrap_or_else(|| any_perpendicular(&z0))
        };
        (lines[0].point, x0)
    } else {
        (lines[0].point, any_perpendicular(&z0))
    };
    let mut frames = vec![frame(o0, x0, z0)];
    let mut rows = Vec::with_capacity(n);
    let (mut o_prev, mut x_prev) = (o0, x0);
    for i in 0..n.saturating_sub(1) {
        let (li, lj) = (&lines[i], &lines[i + 1]);
        let ni = li.dir;
        let cn = common_normal(li, lj, sin_par);
        if cn.sin_angle > sin_par {
            let u = cn.u.expect("non-parallel");
            rows.push(DhRow {
                theta: signed_angle(&x_prev, &u, &ni),
                d: ni.dot(&(cn.foot1 - o_prev)),
                a: u.dot(&(cn.foot2 - cn.foot1)),
                alpha: signed_angle(&ni, &lj.dir, &u),
                beta: None,
            });
            o_prev = cn.foot2;
            x_prev = u;
        } else {
            let oi = lj.intersect_plane(&o_prev, &ni).ok_or_else(|| {
                Error::Degenerate(format!(
                    "axes {} and {} are taken as parallel but axis {} does not cross the plane normal to axis {}",
                    i + 1,
                    i + 2,
                    i + 2,
                    i + 1
                ))
            })?;
            // In the plane ⊥ n_i by construction; projecting removes the
            // rounding along n_i, which for a near-coincident pair (|v| of
            // nm at a tracker offset of metres) would tilt x off ⊥ n_i and
            // the frame (and every later axis) by rounding/|v|.
            let v = oi - o_prev;
            let v = v - ni * ni.dot(&v);
            let a = v.norm();
            let xp = if a > crate::tol::COINCIDENT_MM { v / a } else { x_prev };
            let yp = ni.cross(&xp);
            let w = Vec3::new(xp.dot(&lj.dir), yp.dot(&lj.dir), ni.dot(&lj.dir));
            let beta = w.x.clamp(-1.0, 1.0).asin();
            let alpha = (-w.y).atan2(w.z);
            let (sa, ca, sb, cb) = (alpha.sin(), alpha.cos(), beta.sin(), beta.cos());
            let xi = xp * cb + yp * (sa * sb) - ni * (ca * sb);
            rows.push(DhRow { theta: signed_angle(&x_prev, &xp, &ni), d: 0.0, a, alpha, beta: Some(beta) });
            o_prev = oi;
            x_prev = xi;
        }
        frames.push(frame(o_prev, x_prev, lj.dir));
    }
    rows.push(DhRow::default());
    frames.push(*frames.last().expect("frame 0"));
    Ok(DhTable { rows, frames })
}

/// x for a near-parallel pair: toward where `next` crosses the plane ⊥ `l` at `o`.
fn hayati_x(l: &AxisLine, next: &AxisLine, o: &Vec3) -> Option<Vec3> {
    let p = next.intersect_plane(o, &l.dir)?;
    let v = p - o;
    (v.norm() > crate::tol::COINCIDENT_MM).then(|| v.normalize())
}

/// Builds the chain a DH table describes, at joint values zero (the table's
/// θ and d are the offsets), from `tracker_from_base`. Returns the chain and
/// `tracker_from_frame[0..=n]` (the last is the flange).
pub fn chain_from_dh(rows: &[DhRow], kinds: &[JointKind], tracker_from_base: &Motion) -> (Chain, Vec<Motion>) {
    let mut f = *tracker_from_base;
    let mut frames = vec![f];
    let mut joints = Vec::with_capacity(rows.len());
    for (r, &kind) in rows.iter().zip(kinds) {
        let origin = (f * Point3::origin()).coords;
        let z = f.rotation * Vec3::z();
        joints.push(Joint { kind, line: AxisLine { point: origin, dir: z } });
        f *= dh_transform(r);
        frames.push(f);
    }
    (Chain { joints }, frames)
}

/// Modified DH (Craig) rows from standard rows: the same frames re-indexed,
/// MDH row i = (α_{i−1}, a_{i−1}, β_{i−1}, θ_i, d_i) with frame 0 shared.
pub fn mdh_from_dh(rows: &[DhRow]) -> Vec<MdhRow> {
    (0..rows.len())
        .map(|i| {
            let prev = if i == 0 { DhRow::default() } else { rows[i - 1] };
            MdhRow { alpha: prev.alpha, a: prev.a, beta: prev.beta, theta: rows[i].theta, d: rows[i].d }
        })
        .collect()
}

/// Test helper: the nominal rows each moved by a draw of `r(s)` (uniform in
/// ±s): θ and α by up to 0.5°, d and a by up to 2 (length unit), β none.
#[cfg(test)]
pub(crate) fn perturbed_rows(nominal: &[DhRow], r: &mut impl FnMut(f64) -> f64) -> Vec<DhRow> {
    nominal
        .iter()
        .map(|d| DhRow {
            theta: d.theta + r(0.5f64.to_radians()),
            d: d.d + r(2.0),
            a: d.a + r(2.0),
            alpha: d.alpha + r(0.5f64.to_radians()),
            beta: None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mdh_product_equals_dh_product() {
        let rows = vec![
            DhRow { theta: 0.3, d: 400.0, a: 25.0, alpha: 1.57, beta: None },
            DhRow { theta: -0.2, d: 0.0, a: 455.0, alpha: 0.001, beta: Some(0.002) },
            DhRow { theta: 0.1, d: 35.0, a: 20.0, alpha: -1.5, beta: None },
            DhRow::default(),
        ];
        let dh = rows.iter().fold(Motion::identity(), |m, r| m * dh_transform(r));
        let mdh = mdh_from_dh(&rows).iter().fold(Motion::identity(), |m, r| m * mdh_transform(r));
        // MDH ends at the last frame's "own axis" frame, which for the placeholder
        // last row is the std frame n-1 moved by θ_n, d_n (0 here), then the
        // std product has one extra Tx(a_{n-1}) Rx(α_{n-1}) — both zero here.
        assert!((dh.to_homogeneous() - mdh.to_homogeneous()).norm() < 1e-9);
    }
}
