//! The ISO 9283 pose and distance characteristics as pure functions of the
//! attained positions (docs/iso9283.md states each formula and where the
//! standard gives it). Lengths in whatever unit the points carry; angles in
//! radians. No I/O, no model: [`super::evaluate`] feeds these.

use crate::geom::{Mat3, Vec3};

/// The barycentre x̄ = (1/n) Σ x_j of the attained positions (n ≥ 1).
pub fn barycentre(points: &[Vec3]) -> Vec3 {
    points.iter().sum::<Vec3>() / points.len() as f64
}

/// Pose accuracy of one commanded pose: AP_p = ‖x̄ − x_c‖ and its
/// components (AP_x, AP_y, AP_z) = x̄ − x_c, in the frame the points are given in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionAccuracy {
    pub ap: f64,
    pub components: Vec3,
}

/// [`PositionAccuracy`] of the attained positions `points` about the commanded position `commanded`.
pub fn position_accuracy(points: &[Vec3], commanded: &Vec3) -> PositionAccuracy {
    let d = barycentre(points) - commanded;
    PositionAccuracy { ap: d.norm(), components: d }
}

/// Pose repeatability (position): l_j = ‖x_j − x̄‖, l̄ their mean, S_l their
/// sample standard deviation (n − 1), RP_l = l̄ + 3 S_l.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionRepeatability {
    pub l_mean: f64,
    pub s_l: f64,
    pub rp: f64,
}

/// [`PositionRepeatability`] of `points`; None for fewer than two points.
pub fn position_repeatability(points: &[Vec3]) -> Option<PositionRepeatability> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let c = barycentre(points);
    let l: Vec<f64> = points.iter().map(|p| (p - c).norm()).collect();
    let l_mean = l.iter().sum::<f64>() / n as f64;
    let s_l = (l.iter().map(|v| (v - l_mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    Some(PositionRepeatability { l_mean, s_l, rp: l_mean + 3.0 * s_l })
}

/// Mean and sample standard deviation (n − 1) of a sequence (n ≥ 2 for the deviation; 0 for n = 1).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = if v.len() > 1 { (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    (m, s)
}

/// Orientation accuracy and repeatability from the per-cycle orientation
/// deviations (a_j, b_j, c_j) of the attained frame from the commanded one
/// (rotations about x, y, z, radians): AP_a = ā (likewise b, c) and
/// RP_a = 3 S_a (the standard's ±3 S_a, quoted as its half-width).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    pub ap: [f64; 3],
    pub rp: [f64; 3],
}

/// [`Orientation`] of the deviations `angles` (each `[a, b, c]`); None for fewer than two.
pub fn orientation(angles: &[[f64; 3]]) -> Option<Orientation> {
    if angles.len() < 2 {
        return None;
    }
    let mut ap = [0.0; 3];
    let mut rp = [0.0; 3];
    for k in 0..3 {
        let v: Vec<f64> = angles.iter().map(|a| a[k]).collect();
        let (m, s) = mean_std(&v);
        ap[k] = m;
        rp[k] = 3.0 * s;
    }
    Some(Orientation { ap, rp })
}

/// The rotation R (det +1) that best maps the centred points `from` onto the
/// centred points `to` (Kabsch, least squares); None when the points do not
/// fix a rotation (fewer than three, or all on one line: the smallest two
/// singular values of the cross-covariance below `rel` of the largest).
pub fn best_rotation(from: &[Vec3], to: &[Vec3], rel: f64) -> Option<Mat3> {
    if from.len() < 3 || from.len() != to.len() {
        return None;
    }
    let ca = barycentre(from);
    let cb = barycentre(to);
    let h: Mat3 = from.iter().zip(to).map(|(x, y)| (x - ca) * (y - cb).transpose()).sum();
    let svd = h.svd(true, true);
    let mut s: Vec<f64> = svd.singular_values.iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    if s[0].is_nan() || s[0] <= 0.0 || s[1] < rel * s[0] {
        return None;
    }
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Mat3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    Some(vt.transpose() * d * u.transpose())
}

/// The angles (a, b, c) of a rotation R = Rz(c) · Ry(b) · Rx(a) (roll, pitch, yaw about the fixed x, y, z axes), radians.
pub fn rpy(r: &Mat3) -> [f64; 3] {
    let b = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let a = r[(2, 1)].atan2(r[(2, 2)]);
    let c = r[(1, 0)].atan2(r[(0, 0)]);
    [a, b, c]
}

/// Distance accuracy and repeatability between two commanded poses 1 and 2
/// over the same cycles: D_c = ‖x_c1 − x_c2‖, D_j = ‖x_1j − x_2j‖,
/// D̄ = (1/n) Σ D_j, AD = D̄ − D_c (signed), with components
/// AD_x = mean_j(x_1j − x_2j)_x − (x_c1 − x_c2)_x (likewise y, z), and
/// RD = 3 S_D (the standard's ±3 S_D as its half-width).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Distance {
    pub commanded: f64,
    pub mean: f64,
    pub ad: f64,
    pub components: Vec3,
    pub rd: f64,
}

/// [`Distance`] of paired attained positions `p1[j]`, `p2[j]` (same cycle j)
/// and commanded positions `c1`, `c2`; None for fewer than two pairs or unequal lengths.
pub fn distance(p1: &[Vec3], p2: &[Vec3], c1: &Vec3, c2: &Vec3) -> Option<Distance> {
    if p1.len() != p2.len() || p1.len() < 2 {
        return None;
    }
    let d: Vec<f64> = p1.iter().zip(p2).map(|(a, b)| (a - b).norm()).collect();
    let (mean, s) = mean_std(&d);
    let dc = c1 - c2;
    let dv = p1.iter().zip(p2).map(|(a, b)| a - b).sum::<Vec3>() / p1.len() as f64;
    Some(Distance { commanded: dc.norm(), mean, ad: mean - dc.norm(), components: dv - dc, rd: 3.0 * s })
}

/// Drift of the pose characteristics between an early and a late group of
/// cycles: dAP = |AP_late − AP_early|, dRP = |RP_late − RP_early|.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drift {
    pub dap: f64,
    pub drp: f64,
}

/// [`Drift`] of early and late attained positions about `commanded`; None when a group has fewer than two points.
pub fn drift(early: &[Vec3], late: &[Vec3], commanded: &Vec3) -> Option<Drift> {
    let re = position_repeatability(early)?;
    let rl = position_repeatability(late)?;
    let ae = position_accuracy(early, commanded).ap;
    let al = position_accuracy(late, commanded).ap;
    Some(Drift { dap: (al - ae).abs(), drp: (rl.rp - re.rp).abs() })
}
