//! The outlier tests of the robust refinement (docs/theory.md §5.2): whitened
//! residual norms, the robust scale σ̂, the cut each point is judged by
//! ([`Cut`]), each pose's value refitted to its inliers, and the two tests
//! that name outliers.

use super::{Estimate, Scope, Weights, CHI3_MEDIAN};
use crate::calib::params::{parameter_count, poses_in, uses_readings, Context};
use crate::calib::{Dataset, Robot};
use crate::geom::Vec3;
use crate::kin::{Chain, Joint, JointKind};
use crate::nlls::Whitening;
use crate::tol;

/// Whitened and raw (mm) residual norms of every point of the scope at
/// `est` (outliers included), and the degrees-of-freedom factor `√(m/(m−p))`
/// that makes the median of fitted residuals an unbiased scale.
pub(super) fn all_norms(cx: &Context, wt: &Weights, est: &Estimate) -> (Vec<(usize, usize, f64, f64)>, f64) {
    norms_of(cx, wt, est, None)
}

/// A point's (pose, target, whitened norm, norm in mm), as [`all_norms`] gives it.
type Norm = (usize, usize, f64, f64);

/// [`all_norms`] and, per point, its whitened residual's coordinate along
/// the line of sight where the tracker model whitens it (NaN elsewhere):
/// the model's square root information is symmetric with the line of sight
/// an eigenvector, so that coordinate is the range's alone and the rest of
/// the norm the two across-beam angles' ([`Cut`]).
pub(super) fn norms_along(cx: &Context, wt: &Weights, est: &Estimate) -> (Vec<Norm>, f64, Vec<f64>) {
    let mut radial = Vec::new();
    let (norms, dof) = norms_of(cx, wt, est, Some(&mut radial));
    (norms, dof, radial)
}

fn norms_of(cx: &Context, wt: &Weights, est: &Estimate, mut radial: Option<&mut Vec<f64>>) -> (Vec<(usize, usize, f64, f64)>, f64) {
    let (ds, robot, scope) = (cx.ds, cx.robot, cx.scope);
    // Straight from the model (no nlls problem is built): the same residuals
    // as `build`'s, prediction − measurement, whitened in place.
    let readings = uses_readings(ds, scope);
    let chain = Chain { joints: est.lines.iter().zip(&robot.joints).map(|(l, k)| Joint { kind: *k, line: *l }).collect() };
    let mut norms = Vec::with_capacity(ds.point_count());
    for &pi in cx.poses() {
        let pose = &ds.poses[pi];
        let first = pose.sweep.is_some_and(|s| ds.sweeps[s].poses[0] == pi);
        let j = pose.joint.saturating_sub(1);
        let m = readings.then(|| chain.forward(&est.thetas[pi]));
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let pred = match &m {
                Some(m) => est.drifted(pi, (m * nalgebra::Point3::from(est.targets[t])).coords),
                None => {
                    let th = if first { 0.0 } else { est.thetas[pi][j] };
                    let l = &est.lines[j];
                    match robot.joints[j] {
                        JointKind::Revolute => crate::geom::rodrigues(&l.dir, th) * (est.targets[t] - l.point) + l.point,
                        JointKind::Prismatic => est.targets[t] + l.dir * th,
                    }
                }
            };
            let e = pred - pt.pos;
            let mut w = [e.x, e.y, e.z];
            let wh = wt.at(pi, t);
            wh.apply_to(&mut w);
            norms.push((pi, t, (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt(), e.norm()));
            if let Some(r) = radial.as_deref_mut() {
                r.push(match (&wh, &robot.tracker) {
                    (Whitening::SqrtInformation3(_), Some(tr)) => {
                        // the line of sight as the model's whitening took it (tracker::sqrt_information)
                        let d = pt.pos - tr.position;
                        let u = if d.norm() > 0.0 { d / d.norm() } else { Vec3::x() };
                        u.x * w[0] + u.y * w[1] + u.z * w[2]
                    }
                    _ => f64::NAN,
                });
            }
        }
    }
    // the fit's parameters, as the family table declares them (eliminated values included)
    let p = parameter_count(cx) as f64;
    let m = 3.0 * norms.len() as f64;
    (norms, if m > p { (m / (m - p)).sqrt() } else { 1.0 })
}

/// Re-fits every estimated joint value (pose angle or displacement) to its
/// pose's points not in `excluded` (all of them if none is left), by
/// Gauss–Newton on that one value with the globals held: the outlier tests
/// then judge each pose at its own best angle, whatever the previous stage
/// left behind.
pub(super) fn refit_pose_values(ds: &Dataset, robot: &Robot, wt: &Weights, est: &mut Estimate, scope: Scope, excluded: &[(usize, usize)]) {
    if uses_readings(ds, scope) {
        return;
    }
    let mut pts: Vec<usize> = Vec::new();
    for pi in poses_in(ds, scope) {
        let pose = &ds.poses[pi];
        if pose.sweep.is_some_and(|s| ds.sweeps[s].poses[0] == pi) {
            continue;
        }
        let j = pose.joint - 1;
        let line = est.lines[j];
        let revolute = robot.joints[j] == JointKind::Revolute;
        pts.clear();
        pts.extend((0..pose.points.len()).filter(|&t| pose.points[t].is_some() && excluded.binary_search(&(pi, t)).is_err()));
        if pts.is_empty() {
            pts.extend((0..pose.points.len()).filter(|&t| pose.points[t].is_some()));
        }
        let mut th = est.thetas[pi][j];
        for _ in 0..tol::POSE_REFIT_ITERATIONS {
            let (mut jtj, mut jtr) = (0.0, 0.0);
            let (sn, cs) = th.sin_cos();
            let rot = crate::fit::residuals::rodrigues_sc(&line.dir, sn, cs);
            for &t in &pts {
                let m = pose.points[t].expect("point").pos;
                let (r, d) = if revolute {
                    let x = rot * (est.targets[t] - line.point) + line.point;
                    (x - m, line.dir.cross(&(x - line.point)))
                } else {
                    (est.targets[t] + line.dir * th - m, line.dir)
                };
                let w = wt.at(pi, t);
                let (mut r, mut d) = ([r.x, r.y, r.z], [d.x, d.y, d.z]);
                w.apply_to(&mut r);
                w.apply_to(&mut d);
                jtj += d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                jtr += d[0] * r[0] + d[1] * r[1] + d[2] * r[2];
            }
            if jtj <= tol::TINY {
                break;
            }
            let step = jtr / jtj;
            th -= step;
            if step.abs() < tol::POSE_REFIT_STEP_RAD {
                break;
            }
        }
        est.thetas[pi][j] = th;
    }
}

/// Robust σ̂ of a whitened residual from fitted residual norms.
pub(super) fn robust_sigma(norms: &[(usize, usize, f64, f64)], dof_factor: f64) -> f64 {
    (median(norms.iter().map(|x| x.2).collect()) / CHI3_MEDIAN * dof_factor).max(tol::TINY)
}

/// Median of |z| for z ~ N(0, 1): √(χ²₁ median) = Φ⁻¹(¾).
pub const CHI1_MEDIAN: f64 = 0.674_489_750_196;
/// Median of ‖z‖ for z ~ N(0, I₂): √(χ²₂ median) = √(2 ln 2).
pub const CHI2_MEDIAN: f64 = 1.177_410_022_515;

/// The whitened norm beyond which a point is an outlier, by how it is
/// whitened (docs/theory.md §5.2). The robot file's model need not be the
/// data's: where it whitens a point (the tracker model), the point's
/// whitened residual has the range coordinate and the two across-beam ones
/// of variances `f_r` and `f_a` (1 when the model is right), each estimated
/// robustly from its own coordinates (`f = (median / χ_d median · √(m/(m−p)))²`,
/// d = 1 and 2). Its squared norm is then `f_r χ²₁ + f_a χ²₂`, not
/// `σ̂² χ²₃`: with a tracker whose angle σ the data lack, ‖r_w‖ is ~χ₁ and
/// the χ₃ median took σ̂ as 0.44 of its value, cutting the range noise's
/// own tail (tests/variance.rs). The cut is that variable's quantile at the
/// tail probability `reject_sigma` means for a χ₃ norm
/// (`P(χ²₃ > 5²)` = 1.54e-5), so every point is judged at the same false
/// alarm rate whatever its residual's effective dimension. A point with a
/// row σ or without a model keeps σ̂ of a χ₃ norm over those points
/// (`reject_sigma · σ̂`, as before).
#[derive(Clone, Copy, Debug)]
pub(super) struct Cut {
    /// The cut of a point whitened by its row σ or not at all.
    single: f64,
    /// The cut of a point whitened by the tracker model.
    tracker: f64,
}

impl Cut {
    /// From the fitted norms and their radial coordinates ([`norms_along`]).
    pub(super) fn of(norms: &[(usize, usize, f64, f64)], radial: &[f64], dof_factor: f64, reject_sigma: f64) -> Cut {
        let single: Vec<(usize, usize, f64, f64)> = norms.iter().zip(radial).filter(|(_, r)| r.is_nan()).map(|(n, _)| *n).collect();
        let single = reject_sigma * robust_sigma(&single, dof_factor);
        let (range, across): (Vec<f64>, Vec<f64>) =
            norms.iter().zip(radial).filter(|(_, r)| !r.is_nan()).map(|(n, r)| (r.abs(), (n.2 * n.2 - r * r).max(0.0).sqrt())).unzip();
        let tracker = if range.is_empty() {
            f64::INFINITY
        } else {
            let f = |v: Vec<f64>, m: f64| (median(v) / m * dof_factor).powi(2).max(tol::TINY);
            let (fr, fa) = (f(range, CHI1_MEDIAN), f(across, CHI2_MEDIAN));
            let tail = crate::calib::chi2::gamma_q(1.5, 0.5 * reject_sigma * reject_sigma);
            crate::calib::chi2::range_angle_quantile_upper(tail, fr, fa).map_or(reject_sigma * (fr.max(fa) * 3.0).sqrt(), f64::sqrt)
        };
        Cut { single, tracker }
    }

    /// The cut of a point whitened by `w`.
    pub(super) fn at(&self, w: &Whitening) -> f64 {
        match w {
            Whitening::SqrtInformation3(_) => self.tracker,
            _ => self.single,
        }
    }
}

/// Outliers at `est`, in two tests (docs/theory.md §5.2):
///
/// (a) a point far from its own circle (its pose's angle profiled out for
///     that point alone: immune to the pull an outlier exerts on the angle
///     it shares with its partners), or, where the joint values are known
///     (readings, home poses), far from its prediction;
/// (b) in a pose with an estimated angle and no point caught by (a), the
///     worst point if the pose's fitted residuals exceed the threshold (a
///     purely tangential outlier, which its circle cannot show).
pub(super) fn select_outliers(
    ds: &Dataset,
    robot: &Robot,
    wt: &Weights,
    est: &Estimate,
    scope: Scope,
    full: &[(usize, usize, f64, f64)],
    cut: &Cut,
) -> Vec<(usize, usize)> {
    let readings = uses_readings(ds, scope);
    let mut out: Vec<(usize, usize)> = Vec::new();
    let free = |p: usize| !readings && ds.poses[p].sweep.is_none_or(|s| ds.sweeps[s].poses[0] != p);
    for &(p, t, w, mm) in full {
        let wh = wt.at(p, t);
        let (w, mm) = if free(p) { circle_distance(ds, robot, &wh, est, p, t) } else { (w, mm) };
        if w > cut.at(&wh) && mm >= tol::MIN_OUTLIER_MM {
            out.push((p, t));
        }
    }
    let mut worst: Vec<(usize, usize, f64)> = Vec::new();
    for &(p, t, w, mm) in full {
        if !free(p) || w <= cut.at(&wt.at(p, t)) || mm < tol::MIN_OUTLIER_MM || out.iter().any(|o| o.0 == p) {
            continue;
        }
        match worst.iter_mut().find(|o| o.0 == p) {
            Some(o) if w > o.2 => *o = (p, t, w),
            Some(_) => {}
            None => worst.push((p, t, w)),
        }
    }
    out.extend(worst.into_iter().map(|o| (o.0, o.1)));
    out.sort_unstable();
    out
}

/// Distance (whitened, mm) of a point from the circle (revolute) or line
/// (prismatic) its target traces about its sweep's axis, the position on the
/// circle chosen in the whitened metric (with an anisotropic tracker the
/// Euclidean foot would leak across-beam noise into the precise range).
fn circle_distance(ds: &Dataset, robot: &Robot, w: &Whitening, est: &Estimate, p: usize, t: usize) -> (f64, f64) {
    let pose = &ds.poses[p];
    let j = pose.joint - 1;
    let pt = pose.points[t].expect("point");
    let l = &est.lines[j];
    let tg = est.targets[t];
    // Isotropic weights: the Euclidean foot is the whitened one.
    let isotropic = matches!(w, Whitening::None | Whitening::Sigma(_));
    let wv = |v: Vec3| -> Vec3 {
        let mut a = [v.x, v.y, v.z];
        w.apply_to(&mut a);
        Vec3::new(a[0], a[1], a[2])
    };
    let closest = match robot.joints[j] {
        JointKind::Revolute => {
            let c0 = l.foot(&tg);
            let rho = (tg - c0).norm();
            let (u, v) = crate::geom::tangent_basis(&l.dir);
            let mp = pt.pos - c0;
            let mut th = mp.dot(&v).atan2(mp.dot(&u));
            // Gauss–Newton on the one angle in the whitened metric.
            for _ in 0..if isotropic { 0 } else { tol::CIRCLE_FOOT_ITERATIONS } {
                let c = c0 + (u * th.cos() + v * th.sin()) * rho;
                let dc = (v * th.cos() - u * th.sin()) * rho;
                let (r, jw) = (wv(pt.pos - c), wv(dc));
                let den = jw.norm_squared();
                if den < tol::TINY {
                    break;
                }
                let step = jw.dot(&r) / den;
                th += step;
                if step.abs() < tol::CIRCLE_FOOT_STEP_RAD {
                    break;
                }
            }
            c0 + (u * th.cos() + v * th.sin()) * rho
        }
        JointKind::Prismatic => {
            let wn = wv(l.dir);
            tg + l.dir * (wn.dot(&wv(pt.pos - tg)) / wn.norm_squared().max(tol::TINY))
        }
    };
    let e = pt.pos - closest;
    (wv(e).norm(), e.norm())
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    // The same elements as a full sort's middle ones, without its scratch
    // (a stable sort's buffer of n values, alive beside the fit's problem).
    let n = v.len();
    let m = n / 2;
    let (low, mid, _) = v.select_nth_unstable_by(m, f64::total_cmp);
    let mid = *mid;
    if n % 2 == 1 {
        mid
    } else {
        0.5 * (low.iter().copied().max_by(f64::total_cmp).expect("m > 0") + mid)
    }
}
