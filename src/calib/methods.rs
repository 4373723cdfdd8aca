//! The circle and closed-form estimators (`identify --method circle|closed-form`),
//! and the per-sweep circle fit that also seeds the chain ([`super::method_chain`]).

use super::assemble::{assemble_with, residual_stats};
use super::closed_form::{closed_form_sweep, pos, SweepFit};
use super::params::{Family, Sigma};
use super::refine::{refine, Estimate, RefineOptions, Refined, Scope};
use super::uncertainty::relocate;
use super::SolverStage;
use super::{AxisStd, Calibration, Dataset, IdentifyOptions, Method, Robot, SweepReport};
use crate::error::{Error, Result};
use crate::geom::{rotation_about_line, translation_along, Vec3};
use crate::kin::JointKind;
use nalgebra::Point3;

pub(super) fn centroid(v: &[Vec3]) -> Vec3 {
    v.iter().sum::<Vec3>() / v.len().max(1) as f64
}

/// Circle fit of one sweep, seeded by its closed form: returns the refined
/// sweep fit, the axis' 1σ at its (relocated) point, the refinement (with
/// its outliers), and a note when the sign check turned the fit's sense.
pub fn circle_sweep(ds: &Dataset, robot: &Robot, si: usize, opts: &RefineOptions) -> Result<(SweepFit, AxisStd, Refined, Option<String>)> {
    let cf = closed_form_sweep(ds, robot, si)?;
    let sw = &ds.sweeps[si];
    let j = sw.joint - 1;
    let n = robot.joints.len();
    // Values for this sweep's poses only (a sweep's fit reads no others; an
    // empty Vec allocates nothing).
    let mut thetas = vec![Vec::new(); ds.poses.len()];
    for (k, &p) in sw.poses.iter().enumerate() {
        thetas[p] = vec![0.0; n];
        thetas[p][j] = cf.values[k];
    }
    // Targets at the sweep's first pose: measured there, or moved back from their first sighting.
    let targets: Vec<Vec3> = (0..ds.targets.len())
        .map(|t| {
            sw.poses
                .iter()
                .enumerate()
                .find_map(|(k, &p)| {
                    let x = pos(ds, p, t)?;
                    let back = match cf.kind {
                        JointKind::Revolute => rotation_about_line(&cf.line.point, &cf.line.dir, -cf.values[k]),
                        JointKind::Prismatic => translation_along(&cf.line.dir, -cf.values[k]),
                    };
                    Some((back * Point3::from(x)).coords)
                })
                .unwrap_or_default()
        })
        .collect();
    let seed = Estimate { lines: vec![cf.line; n], targets, thetas, ..Default::default() };
    let r = refine(ds, robot, &seed, Scope::Sweep(si), opts)?;
    let seen: Vec<Vec3> =
        r.blocks.of(Family::Target).iter().zip(&r.estimate.targets).filter(|(b, _)| b.is_some()).map(|(_, t)| *t).collect();
    let at = centroid(&seen);
    let mut fitted = r.estimate.lines[j];
    let mut values: Vec<f64> = sw.poses.iter().map(|&p| r.estimate.thetas[p][j]).collect();
    let mut outl = r.outliers.clone();
    outl.sort_unstable();
    // A fit that only seeds another (no covariance) leaves the refusal to that fit's own check.
    let note = match sense_check(ds, si, cf.kind, (&mut fitted, &mut values), &r.estimate.targets, &outl, "circle") {
        Err(e) if opts.covariance => return Err(e),
        Err(_) => None,
        Ok(note) => note,
    };
    let (line, _) = relocate(&fitted, &at);
    let std = r.sigma(robot, Family::Axis, j, &at).and_then(Sigma::axis).unwrap_or_default();
    Ok((SweepFit { sweep: si, kind: cf.kind, line, values, conditioning: cf.conditioning }, std, r, note))
}

/// The sign check after every circle fit (issue #25 item 11). An iterative
/// fit can end on the reversed axis with angles that add whole turns: a
/// rotation by −θ about −d is one by θ about d, the same circle (one target
/// 0.3 mm from axis 6: axis 6 returned 3.1 rad off with a 1σ of 0.2 rad).
/// The fitted angles are unwrapped (consecutive poses turn less than 180°,
/// INTERFACE.md), and the rotation must turn the way the joint moved
/// (readings increase, or first → last pose): if it turns the other way by
/// more than [`MIN_SENSE_SIGMAS`] of its own σ the axis and the angles are
/// turned to the motion's sense (the same fit; a note says so); if the motion
/// is within that many σ of zero the sense cannot be told: refused (here, or
/// by short_sweep::check when the sweep is too short for its noise).
pub(super) fn sense_check(
    ds: &Dataset,
    si: usize,
    kind: JointKind,
    (line, values): (&mut crate::geom::AxisLine, &mut [f64]),
    targets: &[Vec3],
    outliers: &[(usize, usize)],
    who: &str,
) -> Result<Option<String>> {
    let sw = &ds.sweeps[si];
    let j = sw.joint - 1;
    if kind == JointKind::Revolute {
        let mut prev = values.first().copied().unwrap_or(0.0);
        for k in 1..values.len() {
            let raw = values[k];
            values[k] = values[k - 1] + crate::geom::wrap_pi(raw - prev);
            prev = raw;
        }
    }
    // σ of one pose's value: the residual σ per coordinate over the lever
    // arms (targets' distances from the axis; 1 for a prismatic joint)
    let (mut e2, mut m, mut lever2, mut poses) = (0.0, 0usize, 0.0, 0usize);
    for (k, &p) in sw.poses.iter().enumerate() {
        let motion = match kind {
            JointKind::Revolute => rotation_about_line(&line.point, &line.dir, values[k]),
            JointKind::Prismatic => translation_along(&line.dir, values[k]),
        };
        let mut any = false;
        for (t, target) in targets.iter().enumerate() {
            let Some(x) = pos(ds, p, t) else { continue };
            if outliers.binary_search(&(p, t)).is_ok() {
                continue;
            }
            e2 += ((motion * Point3::from(*target)).coords - x).norm_squared();
            m += 1;
            lever2 += match kind {
                JointKind::Revolute => (target - line.foot(target)).norm_squared(),
                JointKind::Prismatic => 1.0,
            };
            any = true;
        }
        poses += usize::from(any);
    }
    if m == 0 || poses == 0 {
        return Ok(None);
    }
    let sigma_value = (e2 / (3.0 * m as f64)).sqrt() / (lever2 / poses as f64).sqrt().max(crate::tol::TINY);
    // the motion: the readings' change from the first pose, or the last pose
    let w: Vec<f64> = match ds.poses[sw.poses[0]].q.as_ref() {
        Some(q0) => sw.poses.iter().map(|&p| ds.poses[p].q.as_ref().map_or(0.0, |q| q[j] - q0[j])).collect(),
        None => (0..sw.poses.len()).map(|k| f64::from(u8::from(k + 1 == sw.poses.len()))).collect(),
    };
    let ww: f64 = w.iter().map(|x| x * x).sum();
    if ww <= 0.0 {
        return Ok(None);
    }
    // projection of the values on the motion, in σ (each value relative to
    // the first pose's: √2 σ)
    let along: f64 = values.iter().zip(&w).map(|(v, w)| v * w).sum::<f64>();
    let z = along / (std::f64::consts::SQRT_2 * sigma_value * ww.sqrt()).max(crate::tol::TINY);
    if z.abs() < MIN_SENSE_SIGMAS {
        // A sweep whose targets move under MIN_CHORD_SIGMAS noise σ, or a
        // fit that rejected most of it, is refused after the fit by
        // short_sweep::check, in its own words; any other is refused here.
        let sigma = (e2 / (3.0 * m as f64)).sqrt();
        if ds.sweep_spread(sw) < crate::tol::MIN_CHORD_SIGMAS * sigma || 2 * outliers.len() > m {
            return Ok(None);
        }
        return Err(Error::Degenerate(format!(
            "sweep {} (joint {}): the fitted motion is {:.1} sigma from none, so the axis' sense cannot be told from the noise; sweep farther or move the targets off the axis",
            crate::error::quote(&sw.label),
            sw.joint,
            z.abs()
        )));
    }
    if z > 0.0 {
        return Ok(None);
    }
    line.dir = -line.dir;
    values.iter_mut().for_each(|v| *v = -*v);
    Ok(Some(format!(
        "{who}: sweep {} (joint {})'s fit ended on the reversed axis ({:.1} sigma against the motion's sense); its axis and angles were turned to the motion's sense (the same circle)",
        crate::error::quote(&sw.label),
        sw.joint,
        -z
    )))
}

/// Sigmas of motion along the joint's sense below which a sweep's fit
/// cannot tell the axis' sense (a normal variable beyond 5σ: 3e-7).
pub const MIN_SENSE_SIGMAS: f64 = 5.0;

/// `identify --method circle`: every sweep fitted on its own, then assembled.
pub fn identify_circle(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions) -> Result<Calibration> {
    let mut fits = Vec::new();
    let mut stds = vec![Vec::new(); robot.joints.len()];
    let mut outliers = Vec::new();
    let mut solver = Vec::new();
    let mut notes = Vec::new();
    for si in 0..ds.sweeps.len() {
        let (fit, std, r, note) = circle_sweep(ds, robot, si, &opts.refine)?;
        notes.extend(note);
        let sw = &ds.sweeps[si];
        let k = r.summaries.len();
        for (i, sum) in r.summaries.iter().enumerate() {
            solver.push(SolverStage::from_summary(format!("circle fit, sweep {} (joint {}) LM {}/{k}", sw.label, sw.joint, i + 1), sum));
        }
        stds[ds.sweeps[si].joint - 1].push(std);
        outliers.extend(r.outliers);
        fits.push(fit);
    }
    outliers.sort_unstable();
    outliers.dedup();
    // A circle fit that only seeds the chain needs no residual statistics.
    let for_output = opts.refine.covariance;
    let mut cal = assemble_with(robot, ds, &fits, Method::Circle, for_output, &outliers)?;
    cal.solver = solver;
    cal.warnings.extend(notes);
    // Several sweeps of one joint average: 1/σ² adds.
    cal.axis_std = stds
        .iter()
        .map(|v| {
            let comb = |f: fn(&AxisStd) -> Option<f64>| -> Option<f64> {
                let inv: Option<f64> = v.iter().map(|s| f(s).map(|x| 1.0 / (x * x))).sum();
                inv.map(|i| (1.0 / i).sqrt())
            };
            AxisStd { direction: comb(|s| s.direction), point: comb(|s| s.point) }
        })
        .collect();
    if ds.has_readings {
        cal.warnings.push("circle: axis uncertainties are each sweep's own; carrying axes back to the reference through the joints before them adds those joints' errors, which only --method chain accounts for".into());
    }
    Ok(cal)
}

/// `identify --method closed-form`: every sweep's closed form, assembled,
/// without the points the circle fits' robust stage rejects (the engine's
/// outlier tests, as chain's): one gross coordinate pulled its sweep's
/// closed form and, through the residuals' RMS, the noise estimate that
/// judges every sweep (issue #25 item 9). The outliers are listed in the
/// result as chain's are. When the closed form cannot be solved without
/// them (a pose left with no target shared with its neighbour), it is
/// solved on every point and the outliers are left out of the targets and
/// the residual statistics only.
pub fn identify_closed_form(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions) -> Result<Calibration> {
    let solve = |d: &Dataset| (0..d.sweeps.len()).map(|si| closed_form_sweep(d, robot, si)).collect::<Result<Vec<_>>>();
    let mut outliers: Vec<(usize, usize)> = Vec::new();
    if opts.refine.robust {
        let ropts = RefineOptions { covariance: false, ..opts.refine.clone() };
        for si in 0..ds.sweeps.len() {
            // a sweep the circle cannot fit keeps its points: its closed form says why
            if let Ok((_, _, r, _)) = circle_sweep(ds, robot, si, &ropts) {
                outliers.extend(r.outliers);
            }
        }
        outliers.sort_unstable();
        outliers.dedup();
    }
    if outliers.is_empty() {
        return assemble_with(robot, ds, &solve(ds)?, Method::ClosedForm, true, &[]);
    }
    let mut kept = ds.clone();
    for &(p, t) in &outliers {
        kept.poses[p].points[t] = None;
    }
    let fits = match solve(&kept) {
        Ok(f) => f,
        Err(_) => solve(ds)?,
    };
    assemble_with(robot, ds, &fits, Method::ClosedForm, true, &outliers)
}

pub(super) fn finish_residuals(ds: &Dataset, cal: &mut Calibration, outliers: &[(usize, usize)]) {
    let thetas: Vec<Vec<f64>> = cal.joint_values.iter().map(|(_, t)| t.clone()).collect();
    let t_ref: Vec<Vec3> = cal.targets.iter().map(|(_, p)| *p).collect();
    let (res, sweeps) = residual_stats(ds, &cal.chain, &thetas, &t_ref, outliers, cal.drift.as_ref());
    cal.residuals = res;
    cal.sweeps = sweeps.into_iter().map(|(r, rms)| SweepReport { rms, ..r }).collect();
}
