//! From per-sweep axes to one model at the reference configuration
//! (INTERFACE.md "reference configuration" and "model").
//!
//! Without readings every sweep starts at home, which is the reference: the
//! sweep axes are the reference axes, targets are the home positions. With
//! readings each sweep is measured at its own configuration `q0`: axis j is
//! carried back through the joints before it, `l_ref = (E1(q0_1)···E_{j−1}(q0_{j−1}))⁻¹ l`,
//! and targets through the whole chain.

use super::closed_form::SweepFit;
use super::{AxisStd, Calibration, Dataset, Method, Residuals, Robot, SweepReport};
use crate::error::{Error, Result};
use crate::geom::{AxisLine, Vec3};
use crate::kin::{Chain, Joint};
use nalgebra::Point3;

/// Averages lines of one joint from several sweeps (same sense).
fn combine_lines(lines: &[AxisLine]) -> AxisLine {
    if lines.len() == 1 {
        return lines[0];
    }
    let dir = lines.iter().fold(Vec3::zeros(), |s, l| s + l.dir).normalize();
    let r = lines[0].point;
    let point = lines.iter().fold(Vec3::zeros(), |s, l| s + l.foot(&r)) / lines.len() as f64;
    AxisLine { point, dir }
}

/// Per pose θ relative to the reference, for a model built from sweep fits.
pub(crate) fn pose_thetas(ds: &Dataset, n: usize, reference_q: &[f64], fits: &[SweepFit]) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = ds
        .poses
        .iter()
        .map(|p| match &p.q {
            Some(q) => q.iter().zip(reference_q).map(|(a, b)| a - b).collect(),
            None => vec![0.0; n],
        })
        .collect();
    if !ds.has_readings {
        for f in fits {
            let sw = &ds.sweeps[f.sweep];
            for (k, &p) in sw.poses.iter().enumerate() {
                out[p][sw.joint - 1] = f.values[k];
            }
        }
    }
    out
}

/// Builds the calibration from sweep fits (one or more per joint).
pub fn assemble(robot: &Robot, ds: &Dataset, fits: &[SweepFit], method: Method) -> Result<Calibration> {
    assemble_with(robot, ds, fits, method, true, &[])
}

/// [`assemble`], optionally without the residual statistics (for a fit that
/// only seeds another), leaving out the points `excluded` (pose, target;
/// sorted) from the targets' averages and the residual statistics: one gross
/// error averaged into a target moved it for every sweep (issue #25 item 9).
pub(crate) fn assemble_with(
    robot: &Robot,
    ds: &Dataset,
    fits: &[SweepFit],
    method: Method,
    with_residuals: bool,
    excluded: &[(usize, usize)],
) -> Result<Calibration> {
    let n = robot.joints.len();
    let mut warnings = Vec::new();
    let reference_q = if ds.has_readings { vec![0.0; n] } else { robot.home_q.clone() };
    let mut joints: Vec<Joint> = Vec::with_capacity(n);
    for j in 1..=n {
        let mine: Vec<&SweepFit> = fits.iter().filter(|f| ds.sweeps[f.sweep].joint == j).collect();
        if mine.is_empty() {
            return Err(Error::Unidentifiable(if ds.has_readings {
                format!("joint {j} has no sweep: the {} estimator needs one per joint (free poses need --method chain)", method.name())
            } else {
                format!("joint {j} has no sweep and the data has no joint readings: nothing about joint {j} can be identified")
            }));
        }
        let mut lines = Vec::new();
        for f in &mine {
            let line = if ds.has_readings {
                let q0 = ds.poses[ds.sweeps[f.sweep].poses[0]].q.as_ref().expect("readings");
                let partial = Chain { joints: joints.clone() };
                let m = partial.forward_upto(q0, j - 1);
                f.line.transformed(&m.inverse())
            } else {
                f.line
            };
            lines.push(line);
        }
        joints.push(Joint { kind: robot.joints[j - 1], line: combine_lines(&lines) });
    }
    let chain = Chain { joints };
    let thetas = pose_thetas(ds, n, &reference_q, fits);

    // Targets at the reference: average over every sweep pose carried back.
    let mut targets = Vec::new();
    for (t, name) in ds.targets.iter().enumerate() {
        let mut sum = Vec3::zeros();
        let mut cnt = 0usize;
        for sw in &ds.sweeps {
            let poses: &[usize] = if ds.has_readings { &sw.poses } else { &sw.poses[..1] };
            for &p in poses {
                if excluded.binary_search(&(p, t)).is_ok() {
                    continue;
                }
                if let Some(pt) = ds.poses[p].points[t] {
                    let inv = chain.forward(&thetas[p]).inverse();
                    sum += (inv * Point3::from(pt.pos)).coords;
                    cnt += 1;
                }
            }
        }
        if cnt == 0 {
            // Located at the target's first row: without readings only a
            // sweep's first (home) pose places a target on the robot.
            let line = ds.poses.iter().find_map(|p| p.points[t].map(|x| x.line)).unwrap_or(ds.header_line);
            let place = if ds.has_readings { "in no sweep pose" } else { "at no sweep's first (home) pose" };
            return Err(Error::input(
                &ds.source,
                (line > 0).then_some(line),
                format!("target {} is seen {place}, so its position on the robot is unknown", crate::error::quote(name)),
            ));
        }
        targets.push((name.clone(), sum / cnt as f64));
    }
    if !ds.has_readings {
        home_check(ds, &targets, excluded, &mut warnings);
    }
    let t_ref: Vec<Vec3> = targets.iter().map(|(_, p)| *p).collect();
    let (residuals, sweeps) = if with_residuals { residual_stats(ds, &chain, &thetas, &t_ref, excluded, None) } else { Default::default() };
    Ok(Calibration {
        solver: vec![],
        method,
        axis_std: vec![AxisStd::default(); n],
        chain,
        reference_q,
        targets,
        joint_values: ds.poses.iter().zip(&thetas).map(|(p, th)| (p.id.clone(), th.clone())).collect(),
        residuals,
        sweeps: sweeps.into_iter().map(|(r, rms)| SweepReport { rms, ..r }).collect(),
        warnings,
        target_std: vec![None; ds.targets.len()],
        dh_std: vec![],
        identifiability: None,
        sigma_hat: None,
        nominal_rms: None,
        registration: None,
        terms: None,
        drift: None,
        curves: None,
        variance: None,
        joint_angles: None,
    })
}

/// Without readings every sweep's first pose is home: report sweeps whose
/// home differs from the others' (the robot or tracker may have moved).
fn home_check(ds: &Dataset, targets: &[(String, Vec3)], excluded: &[(usize, usize)], warnings: &mut Vec<String>) {
    for sw in &ds.sweeps {
        let pi = sw.poses[0];
        let p = &ds.poses[pi];
        let worst = (p.points.iter().zip(targets).enumerate())
            .filter(|(t, _)| excluded.binary_search(&(pi, *t)).is_err())
            .filter_map(|(_, (pt, (_, t)))| pt.map(|pt| (pt.pos - t).norm()))
            .fold(0.0f64, f64::max);
        if ds.sweeps.len() > 1 && worst > crate::tol::HOME_MOVED_MM {
            warnings.push(format!(
                "sweep '{}' starts {:.3} mm from the mean home position (pose '{}'): was the robot or the tracker moved?",
                sw.label, worst, p.id
            ));
        }
    }
}

/// Residual statistics and per-sweep RMS; `outliers` lists (pose, target) to leave out.
pub(crate) fn residual_stats(
    ds: &Dataset,
    chain: &Chain,
    thetas: &[Vec<f64>],
    t_ref: &[Vec3],
    outliers: &[(usize, usize)],
    drift: Option<&super::drift::FittedDrift>,
) -> (Residuals, Vec<(SweepReport, f64)>) {
    let times = drift.map(|_| super::drift::pose_times(ds));
    debug_assert!(outliers.windows(2).all(|w| w[0] < w[1]), "outliers sorted");
    let mut sum2 = 0.0;
    let mut max: f64 = 0.0;
    let mut count = 0;
    let mut per_pose = vec![(0.0, 0usize); ds.poses.len()];
    let mut points = Vec::with_capacity(ds.point_count());
    for (pi, p) in ds.poses.iter().enumerate() {
        let m = chain.forward(&thetas[pi]);
        for (t, pt) in p.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let y = (m * Point3::from(t_ref[t])).coords;
            let y = match (drift, &times) {
                (Some(d), Some(ts)) => d.apply(Some(ts[pi]), &y),
                _ => y,
            };
            let e = y - pt.pos;
            let rejected = outliers.binary_search(&(pi, t)).is_ok();
            points.push((pi, t, e, rejected));
            if rejected {
                continue;
            }
            let e2 = e.norm_squared();
            sum2 += e2;
            max = max.max(e2.sqrt());
            count += 1;
            per_pose[pi].0 += e2;
            per_pose[pi].1 += 1;
        }
    }
    let sweeps = ds
        .sweeps
        .iter()
        .map(|sw| {
            let (s2, c) = sw.poses.iter().fold((0.0, 0), |(s, c), &p| (s + per_pose[p].0, c + per_pose[p].1));
            let (first, last) = (sw.poses[0], *sw.poses.last().expect("poses"));
            let j = sw.joint - 1;
            let range = thetas[last][j] - thetas[first][j];
            (
                SweepReport {
                    label: sw.label.clone(),
                    joint: sw.joint,
                    poses: sw.poses.len(),
                    range,
                    rms: 0.0,
                    pose_ids: sw.poses.iter().map(|&p| ds.poses[p].id.clone()).collect(),
                },
                if c > 0 { (s2 / c as f64).sqrt() } else { 0.0 },
            )
        })
        .collect();
    let outlier_points = outliers.iter().map(|&(p, t)| (ds.poses[p].id.clone(), ds.targets[t].clone())).collect();
    (Residuals { count, rms: if count > 0 { (sum2 / count as f64).sqrt() } else { 0.0 }, max, outlier_points, points }, sweeps)
}
