//! Synthetic robots, sweeps and tracker noise with known truth.
//!
//! A true robot is a nominal DH model ([`presets`] or a robot file) with
//! random geometric errors: every axis tilted by 0.05-0.3° and shifted by
//! 0.1-1 mm across itself (ranges in [`SimOptions`]), the base placed 2-4 m
//! from the tracker. Targets sit on the flange. Sweeps move one joint at a
//! time from home. Noise: isotropic Gaussian, the laser-tracker model
//! (range along the beam, angles across it), and gross outliers.

mod options;
pub mod presets;
pub mod study;

pub use options::{
    check_options, check_options_planned, DriftShape, Noise, OptionNames, PlannedPose, SimCurve, SimDesign, SimDrift, SimOptions,
};

use crate::calib::{Dataset, Point, Pose, Robot, Sweep};
use crate::geom::{rotation_about_line, tangent_basis, AxisLine, Motion, Vec3};
use crate::kin::{chain_from_dh, Chain, Joint, JointKind};
use nalgebra::{Point3, Translation3, UnitQuaternion};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use std::path::PathBuf;

/// The truth behind a simulated dataset, at the dataset's reference
/// configuration (home without readings, the controller's zero with).
#[derive(Clone, Debug)]
pub struct Truth {
    pub chain: Chain,
    pub targets: Vec<Vec3>,
    pub reference_q: Vec<f64>,
    /// Per pose of the dataset, θ relative to the reference.
    pub thetas: Vec<Vec<f64>>,
    /// The true robot at zero reading, and targets there (for validation).
    pub chain_zero: Chain,
    pub targets_zero: Vec<Vec3>,
    pub tracker_from_base: Motion,
    /// Indices (pose, target) of injected outliers.
    pub outliers: Vec<(usize, usize)>,
    /// The injected joint-angle terms and their coefficients ([`SimOptions::terms`]).
    pub terms: Option<(crate::calib::TermSet, Vec<f64>)>,
}

/// A simulated calibration.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// The robot file to write: nominal model, home, tracker model if used.
    pub robot: Robot,
    pub dataset: Dataset,
    pub validation: Dataset,
    pub truth: Truth,
}

fn uniform(rng: &mut ChaCha8Rng, (a, b): (f64, f64)) -> f64 {
    if b > a {
        rng.random_range(a..b)
    } else {
        a
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn random_unit_perp(rng: &mut ChaCha8Rng, n: &Vec3) -> Vec3 {
    let (b1, b2) = tangent_basis(n);
    let a = rng.random_range(0.0..std::f64::consts::TAU);
    b1 * a.cos() + b2 * a.sin()
}

/// Adds measurement noise to a point.
pub fn add_noise(rng: &mut ChaCha8Rng, noise: &Noise, p: &Vec3) -> Vec3 {
    match noise {
        Noise::Isotropic { sigma } => p + Vec3::new(gauss(rng), gauss(rng), gauss(rng)) * *sigma,
        Noise::Tracker(t) => {
            let r = p.norm();
            let e = p / r;
            let (b1, b2) = tangent_basis(&e);
            p + e * (t.sigma_range * gauss(rng)) + (b1 * gauss(rng) + b2 * gauss(rng)) * (t.sigma_angle * r)
        }
    }
}

/// Builds the true robot: nominal chain at zero reading with random axis
/// errors, placed in the tracker frame; returns (chain, flange frame at zero, base).
pub fn true_robot(robot: &Robot, opts: &SimOptions, rng: &mut ChaCha8Rng) -> (Chain, Motion, Motion) {
    let nominal = robot.nominal.as_ref().expect("simulation needs a [[nominal]] model");
    let dist = uniform(rng, opts.tracker_distance);
    let az = rng.random_range(0.0..std::f64::consts::TAU);
    let yaw = rng.random_range(0.0..std::f64::consts::TAU);
    let base = match &opts.design {
        Some(d) => Motion::from_parts(Translation3::from(-d.tracker_in_base), UnitQuaternion::identity()),
        None => Motion::from_parts(
            Translation3::new(dist * az.cos(), dist * az.sin(), uniform(rng, (-600.0, -200.0))),
            UnitQuaternion::from_axis_angle(&Vec3::z_axis(), yaw),
        ),
    };
    let (mut chain, frames) = chain_from_dh(nominal, &robot.joints, &base);
    if !opts.perfect {
        for j in chain.joints.iter_mut() {
            let tilt = uniform(rng, opts.tilt_deg).to_radians();
            let axis = random_unit_perp(rng, &j.line.dir);
            let dir = UnitQuaternion::from_scaled_axis(axis * tilt) * j.line.dir;
            let shift = random_unit_perp(rng, &j.line.dir) * uniform(rng, opts.shift_mm);
            j.line = AxisLine::new(j.line.point + shift, dir);
        }
    }
    (chain, *frames.last().expect("flange"), base)
}

/// Target positions in the flange frame: spread around the flange axis at
/// `target_distance`, raised along it, with a little random jitter.
pub fn flange_targets(opts: &SimOptions, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
    let d = opts.target_distance;
    let base = [Vec3::new(d, 0.0, 0.6 * d), Vec3::new(-0.3 * d, 0.95 * d, 0.4 * d), Vec3::new(-0.8 * d, -0.6 * d, 0.8 * d)];
    (0..opts.targets.clamp(1, 3)).map(|i| base[i] + Vec3::new(gauss(rng), gauss(rng), gauss(rng)) * (0.02 * d)).collect()
}

/// Simulates a calibration dataset, a validation set and their truth.
///
/// ```
/// use axcal::sim::{presets, simulate, SimOptions};
/// let s = simulate(&presets::industrial6(), &SimOptions { poses_per_sweep: 5, ..Default::default() });
/// assert_eq!(s.dataset.sweeps.len(), 6);
/// assert_eq!(s.dataset.poses.len(), 30);
/// ```
pub fn simulate(robot: &Robot, opts: &SimOptions) -> Simulation {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let n = robot.joints.len();
    let (chain_zero, flange, base) = true_robot(robot, opts, &mut rng);
    let flange_t = match &opts.design {
        Some(d) => d.targets.clone(),
        None => flange_targets(opts, &mut rng),
    };
    let targets_zero: Vec<Vec3> = flange_t.iter().map(|t| (flange * Point3::from(*t)).coords).collect();
    let home = robot.home_q.clone();
    let reference_q = if opts.readings { vec![0.0; n] } else { home.clone() };
    // Truth at the reference: move the zero-reading robot to the reference.
    let chain = Chain {
        joints: chain_zero
            .axes_at(&reference_q)
            .into_iter()
            .zip(&chain_zero.joints)
            .map(|(line, j)| Joint { kind: j.kind, line })
            .collect(),
    };
    let m_ref = chain_zero.forward(&reference_q);
    let targets: Vec<Vec3> = targets_zero.iter().map(|t| (m_ref * Point3::from(*t)).coords).collect();
    let names: Vec<String> = match &opts.design {
        Some(d) => d.names.clone(),
        None => (1..=targets.len()).map(|i| format!("S{i}")).collect(),
    };

    // the run's length (a cubic drift spans it; validation times spread over it)
    let run = match &opts.design {
        Some(d) => d.poses.len(),
        None if opts.readings && opts.free_poses > 0 => opts.free_poses,
        None => n * opts.poses_per_sweep,
    };
    let measure = |rng: &mut ChaCha8Rng,
                   time: Option<f64>,
                   q_phys: &[f64],
                   pose_line: usize,
                   outliers: Option<&mut Vec<(usize, usize)>>,
                   pose_index: usize,
                   seen: Option<&[bool]>|
     -> Vec<Option<Point>> {
        let mut outliers = outliers;
        let m = chain_zero.forward(q_phys);
        // the pose's repeatability offset (drawn only when asked: the streams of other data stay as they were)
        let offset =
            if opts.repeatability > 0.0 { Vec3::new(gauss(rng), gauss(rng), gauss(rng)) * opts.repeatability } else { Vec3::zeros() };
        targets_zero
            .iter()
            .enumerate()
            .map(|(t, tz)| {
                if seen.is_some_and(|v| !v[t]) {
                    return None;
                }
                let mut p = (m * Point3::from(*tz)).coords;
                if let (Some(d), Some(t)) = (&opts.drift, time) {
                    p = crate::calib::drift::apply(&d.at(t, run), &d.centre, &p);
                }
                let mut x = add_noise(rng, &opts.noise, &(p + offset));
                // Gross outliers only in the calibration data: validation poses stay clean.
                if outliers.is_some() && opts.outlier_fraction > 0.0 && rng.random::<f64>() < opts.outlier_fraction {
                    let dir = Vec3::new(gauss(rng), gauss(rng), gauss(rng)).normalize();
                    x += dir * uniform(rng, opts.outlier_mm);
                    if let Some(o) = outliers.as_deref_mut() {
                        o.push((pose_index, t));
                    }
                }
                Some(Point { pos: x, sigma: None, line: pose_line })
            })
            .collect()
    };

    // The true joint values: readings plus the injected terms, with each
    // joint's last-motion sign tracked in measurement order. With reading
    // noise every joint without an injected blend follows its command (w = 1).
    let ctx = crate::calib::TermContext::of(robot);
    let terms = effective_terms(robot, opts);
    // (readings, commanded) of a planned configuration: the command is the plan
    let read = |rng: &mut ChaCha8Rng, q: &[f64]| -> (Vec<f64>, Option<Vec<f64>>) {
        if opts.reading_noise > 0.0 && opts.readings {
            let noisy = q.iter().zip(&robot.joints).map(|(v, k)| match k {
                JointKind::Revolute => v + gauss(rng) * opts.reading_noise,
                JointKind::Prismatic => *v,
            });
            (noisy.collect(), Some(q.to_vec()))
        } else {
            (q.to_vec(), None)
        }
    };
    let mut motion = (None::<Vec<f64>>, vec![0.0; n]);
    let truly = |q: &[f64], cmd: Option<&[f64]>, motion: &mut (Option<Vec<f64>>, Vec<f64>)| -> Vec<f64> {
        if let Some(prev) = &motion.0 {
            for j in 0..n {
                if (q[j] - prev[j]).abs() > crate::calib::terms::MOVED_EPS {
                    motion.1[j] = (q[j] - prev[j]).signum();
                }
            }
        }
        motion.0 = Some(q.to_vec());
        let mut t: Vec<f64> = match &terms {
            Some((set, c)) => q.iter().zip(ctx.correction(set, c, q, &motion.1, cmd)).map(|(a, b)| a + b).collect(),
            None => q.to_vec(),
        };
        for c in &opts.curves {
            t[c.joint] += c.at(q[c.joint]);
        }
        t
    };
    let mut commanded: Vec<Vec<f64>> = Vec::new();
    let mut poses = Vec::new();
    let mut sweeps = Vec::new();
    let mut thetas = Vec::new();
    let mut outliers = Vec::new();
    let mut line = 2;
    if let Some(d) = &opts.design {
        let mut index: Vec<(usize, usize)> = Vec::new();
        for (k, (joint, sweep, q, seen)) in d.poses.iter().enumerate() {
            let idx = poses.len();
            let (q, cmd) = read(&mut rng, q);
            let q_true = truly(&q, cmd.as_deref(), &mut motion);
            commanded.extend(cmd);
            let time = opts.drift.as_ref().map(|_| idx as f64);
            let points = measure(&mut rng, time, &q_true, line, Some(&mut outliers), idx, Some(seen));
            thetas.push(q_true.iter().zip(&reference_q).map(|(a, b)| a - b).collect());
            let si = sweep.map(|s| match index.iter().find(|(w, _)| *w == s) {
                Some((_, i)) => *i,
                None => {
                    index.push((s, sweeps.len()));
                    sweeps.push(Sweep { label: format!("s{}", s + 1), joint: *joint, poses: vec![], line });
                    sweeps.len() - 1
                }
            });
            if let Some(i) = si {
                sweeps[i].poses.push(idx);
            }
            poses.push(Pose {
                id: format!("p{:04}", k + 1),
                joint: *joint,
                sweep: si,
                q: opts.readings.then(|| q.clone()),
                points,
                line,
                time,
            });
            line += targets.len();
        }
    }
    let range_of = |j: usize| match robot.joints[j] {
        JointKind::Revolute => opts.range_deg.to_radians(),
        JointKind::Prismatic => opts.range_mm,
    };
    let free = if opts.readings { opts.free_poses } else { 0 };
    for k in 0..free {
        let q: Vec<f64> = (0..n).map(|j| home[j] + rng.random_range(-0.5..0.5) * range_of(j)).collect();
        let (q, cmd) = read(&mut rng, &q);
        let q_true = truly(&q, cmd.as_deref(), &mut motion);
        commanded.extend(cmd);
        let idx = poses.len();
        let time = opts.drift.as_ref().map(|_| idx as f64);
        let points = measure(&mut rng, time, &q_true, line, Some(&mut outliers), idx, None);
        thetas.push(q_true.iter().zip(&reference_q).map(|(a, b)| a - b).collect());
        poses.push(Pose { id: format!("f{k:04}"), joint: 0, sweep: None, q: Some(q), points, line, time });
        line += targets.len();
    }
    for j in (0..n).filter(|_| opts.design.is_none() && free == 0) {
        let range = match robot.joints[j] {
            JointKind::Revolute => opts.range_deg.to_radians(),
            JointKind::Prismatic => opts.range_mm,
        };
        let mut sw = Sweep { label: (j + 1).to_string(), joint: j + 1, poses: vec![], line };
        for k in 0..opts.poses_per_sweep {
            let mut q = home.clone();
            q[j] += range * k as f64 / (opts.poses_per_sweep.max(2) - 1) as f64;
            let idx = poses.len();
            let (q, cmd) = read(&mut rng, &q);
            let q_true = truly(&q, cmd.as_deref(), &mut motion);
            commanded.extend(cmd);
            let time = opts.drift.as_ref().map(|_| idx as f64);
            let points = measure(&mut rng, time, &q_true, line, Some(&mut outliers), idx, None);
            thetas.push(q_true.iter().zip(&reference_q).map(|(a, b)| a - b).collect());
            poses.push(Pose {
                id: format!("j{}p{:03}", j + 1, k),
                joint: j + 1,
                sweep: Some(sweeps.len()),
                q: opts.readings.then(|| q.clone()),
                points,
                line,
                time,
            });
            sw.poses.push(idx);
            line += targets.len();
        }
        sweeps.push(sw);
    }
    let dataset = Dataset {
        source: PathBuf::from("measurements.csv"),
        header_line: 1,
        targets: names.clone(),
        poses,
        sweeps,
        has_readings: opts.readings,
        approach: None,
        commanded: (!commanded.is_empty()).then_some(commanded),
        sweeps_from: None,
    };

    // Validation: random configurations around home, with readings.
    let mut vposes = Vec::new();
    let mut vmotion = (None::<Vec<f64>>, vec![0.0; n]);
    let mut vline = 2;
    let planned = opts.design.as_ref().map_or(0, |d| d.validation.len());
    let mut vcommanded: Vec<Vec<f64>> = Vec::new();
    for k in 0..if planned > 0 { planned } else { opts.validation_poses } {
        let q: Vec<f64> = match &opts.design {
            Some(d) if planned > 0 => d.validation[k].clone(),
            _ => (0..n)
                .map(|j| {
                    let r = match robot.joints[j] {
                        JointKind::Revolute => opts.range_deg.to_radians(),
                        JointKind::Prismatic => opts.range_mm,
                    };
                    home[j] + rng.random_range(-0.5..0.5) * r
                })
                .collect(),
        };
        let (q, cmd) = read(&mut rng, &q);
        let q_true = truly(&q, cmd.as_deref(), &mut vmotion);
        vcommanded.extend(cmd);
        // validation poses spread over the run, between its poses
        let nv = if planned > 0 { planned } else { opts.validation_poses };
        let time = opts.drift.as_ref().map(|_| ((k as f64 + 0.5) * run as f64 / nv as f64 - 0.5).max(0.0));
        let points = measure(&mut rng, time, &q_true, vline, None, k, None);
        vposes.push(Pose { id: format!("v{k:03}"), joint: 0, sweep: None, q: Some(q), points, line: vline, time });
        vline += targets.len();
    }
    let validation = Dataset {
        source: PathBuf::from("validation.csv"),
        header_line: 1,
        targets: names,
        poses: vposes,
        sweeps: vec![],
        has_readings: true,
        approach: None,
        commanded: (!vcommanded.is_empty()).then_some(vcommanded),
        sweeps_from: None,
    };

    let mut robot_out = robot.clone();
    if let Noise::Tracker(t) = opts.noise {
        robot_out.tracker = Some(t);
    }
    Simulation {
        robot: robot_out,
        dataset,
        validation,
        truth: Truth { chain, targets, reference_q, thetas, chain_zero, targets_zero, tracker_from_base: base, outliers, terms },
    }
}

/// The true robot's joint-angle terms: the injected ones ([`SimOptions::terms`])
/// and, with reading noise, a blend w = 1 (`commanded`) on every joint
/// without an injected one.
pub fn effective_terms(robot: &Robot, opts: &SimOptions) -> Option<(crate::calib::TermSet, Vec<f64>)> {
    use crate::calib::{terms::layout, TermKind, TermSet};
    if !(opts.reading_noise > 0.0 && opts.readings) {
        return opts.terms.clone();
    }
    let n = robot.joints.len();
    let (given, values) = opts.terms.clone().unwrap_or_else(|| (TermSet::none(n), vec![]));
    let mut set = given.clone();
    for j in (0..n).filter(|&j| robot.joints[j] == JointKind::Revolute) {
        set.insert(j, TermKind::Commanded);
    }
    let old = layout(&given);
    let c = layout(&set).iter().map(|e| old.iter().position(|o| o == e).map_or(1.0, |i| values[i])).collect();
    Some((set, c))
}

/// Rotation about a line, re-exported for tests that build poses by hand.
pub fn rotate(p: &Vec3, line: &AxisLine, phi: f64) -> Vec3 {
    (rotation_about_line(&line.point, &line.dir, phi) * Point3::from(*p)).coords
}
