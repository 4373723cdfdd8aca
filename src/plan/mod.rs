//! Planning a calibration before the robot moves (`axcal plan`,
//! docs/guide.md "Plan").
//!
//! **The cell** ([`Setup`]): the nominal robot placed with the tracker at
//! `[tracker] position_in_base`, the joint limits, the tracker's noise
//! model and range, the targets' nominal positions on the flange and their
//! acceptance cones. A pose is admissible when it is within the limits and
//! the tracker sees every target (range, cone).
//!
//! **The design model**: the Fisher information of the chain fit at the
//! nominal model. Per pose, `A` stacks the whitened Jacobians of its points
//! with respect to the fit's tangent coordinates (per axis: tilt 1, tilt 2,
//! across 1, across 2 for R, tilts for P; per target x, y, z), in the
//! order the chain fit lays them out. Without readings the swept joint's
//! value is a nuisance the fit estimates per pose: its column `b` is
//! projected out, `Ã = (I − b bᵀ/bᵀb) A`; with readings `Ã = A`. The
//! information is `F = Σ ÃᵀÃ`, the predicted covariance `Σ = F⁻¹` (the
//! Cramér–Rao bound; the figures the plan reports come from the library's
//! own bound, [`crate::calib::refine::cramer_rao`], on the planned dataset,
//! and a test checks both agree). The predicted position error at a
//! validation point is `J Σ Jᵀ` with `J` the unwhitened Jacobian of its
//! predicted position; the I-criterion is the mean of its trace over the
//! validation region, `tr(Σ M)`, `M = mean JᵀJ`: the predicted RMS².
//! D-optimality (`−log det F / P`) is available.
//!
//! **The search** ([`search`]): greedy choice over seeded random candidates,
//! then Nelder–Mead (argmin) over the continuous design, then greedy pose
//! exchange (between sweeps, or against a candidate pool for free poses).

mod information;
mod predict;
pub mod search;

pub use information::{criterion_value, first_of_sweep, information, inverse, point_jacobian, pose_rows, validation_moment};
pub use predict::{coordinates, design_dataset, predict, report_point, validation_figures, ParamReport, Prediction};

use crate::calib::chain_jac::axis_tangent;
use crate::calib::{Dataset, Robot, TrackerModel};
use crate::error::{Error, Result};
use crate::geom::{angle_between, Motion, Vec3};
use crate::kin::{chain_from_dh, Chain, Joint};
use crate::tol;
use nalgebra::{Point3, Translation3};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use std::path::Path;

crate::choice! {
    /// What the plan's fit will estimate (`plan --mode`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Mode ("--mode", "sweeps, sweeps-readings or free") {
        /// Sweeps from one home without readings (controller-free, axis-invariant).
        Sweeps => ["sweeps"],
        /// Sweeps with controller readings.
        SweepsReadings => ["sweeps-readings"],
        /// Free poses with readings.
        Free => ["free"],
    }
}

impl Mode {
    /// Whether the fit uses controller readings.
    pub fn readings(self) -> bool {
        self != Mode::Sweeps
    }
}

crate::choice! {
    /// The design criterion (`plan --criterion`: `i` or `d`, either case).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Criterion ("--criterion", "i or d") {
        /// Mean predicted squared position error over the validation region.
        I => ["i", "I"],
        /// Determinant of the information.
        D => ["d", "D"],
    }
}

/// "Weak" parameters' variance inflation (the reason is at [`tol::WEAK_INFLATION`]).
pub use crate::tol::WEAK_INFLATION;

/// The cell, ready for planning: the nominal robot at zero reading in a
/// frame centred on the tracker (the tracker model's frame), base at
/// `−position_in_base`, no rotation (the noise model is rotation-invariant).
#[derive(Clone, Debug)]
pub struct Setup {
    pub robot: Robot,
    pub tracker: TrackerModel,
    pub tracker_in_base: Vec3,
    pub limits: Vec<(f64, f64)>,
    pub max_range: f64,
    pub chain_zero: Chain,
    pub targets_zero: Vec<Vec3>,
    pub normals_zero: Vec<Vec3>,
    pub cones: Vec<f64>,
    pub names: Vec<String>,
}

/// One planned pose: the sweep's joint (1-based, 0 free), the sweep's index,
/// physical joint values, and which targets it measures.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignPose {
    pub joint: usize,
    pub sweep: Option<usize>,
    pub q: Vec<f64>,
    pub visible: Vec<bool>,
}

/// A design: its poses in measuring order and its reference configuration
/// (without readings the home, else zero).
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    pub mode: Mode,
    pub poses: Vec<DesignPose>,
    pub reference: Vec<f64>,
}

/// The fit's tangent coordinates: offset of each axis, each target, total.
#[derive(Clone, Debug)]
pub struct Layout {
    pub axis: Vec<(usize, usize)>,
    pub target: Vec<usize>,
    pub total: usize,
}

/// The validation region: a joint-space box (physical values), sampled
/// uniformly with a fixed seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub bounds: Vec<(f64, f64)>,
    pub poses: usize,
    pub seed: u64,
}

impl Region {
    /// Its sample configurations.
    pub fn sample(&self) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x005E_ED0F_0A11);
        (0..self.poses).map(|_| self.bounds.iter().map(|&(a, b)| if b > a { rng.random_range(a..b) } else { a }).collect()).collect()
    }
}

impl Setup {
    /// Checks that the robot file has what planning needs (`path` for the messages).
    pub fn new(robot: &Robot, path: &Path) -> Result<Setup> {
        let need = |msg: String| Error::input(path, None, msg);
        let nominal = robot.nominal.as_ref().ok_or_else(|| need("plan needs the nominal model: [[nominal]] DH rows".into()))?;
        if !robot.couplings.is_empty() {
            return Err(need("plan does not handle [[coupling]] yet: plan in physical joint values without it".into()));
        }
        let mut tracker =
            robot.tracker.ok_or_else(|| need("plan needs the tracker's noise model: [tracker] sigma_range, sigma_angle_urad".into()))?;
        // The plan's frame is centred on the tracker (`position` places it in measured data's frame, not here).
        tracker.position = Vec3::zeros();
        let tracker_in_base = robot
            .cell
            .tracker_in_base
            .ok_or_else(|| need("plan needs where the tracker stands: [tracker] position_in_base = [x, y, z] (robot base frame)".into()))?;
        let n = robot.joints.len();
        let mut limits = Vec::with_capacity(n);
        for j in 0..n {
            let l = robot.limit(j).ok_or_else(|| need(format!("plan needs every joint's travel: no [[limits]] for joint {}", j + 1)))?;
            limits.push((l.min, l.max));
        }
        if robot.cell.targets.is_empty() {
            return Err(need("plan needs the targets on the flange: [[target]] tables (or --targets FILE)".into()));
        }
        let base = Motion::from_parts(Translation3::from(-tracker_in_base), nalgebra::UnitQuaternion::identity());
        let (chain_zero, frames) = chain_from_dh(nominal, &robot.joints, &base);
        let flange = *frames.last().expect("flange frame");
        let t = &robot.cell.targets;
        Ok(Setup {
            robot: robot.clone(),
            tracker,
            tracker_in_base,
            limits,
            max_range: robot.cell.max_range.unwrap_or(f64::INFINITY),
            chain_zero,
            targets_zero: t.iter().map(|s| (flange * Point3::from(s.position)).coords).collect(),
            normals_zero: t.iter().map(|s| flange.rotation * s.normal).collect(),
            cones: t.iter().map(|s| s.cone).collect(),
            names: t.iter().map(|s| s.name.clone()).collect(),
        })
    }

    pub fn joints(&self) -> usize {
        self.robot.joints.len()
    }

    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.iter().zip(&self.limits).all(|(v, (a, b))| *v >= *a - tol::LIMIT_SLACK && *v <= *b + tol::LIMIT_SLACK)
    }

    /// Which targets the tracker sees at physical joint values `q`.
    pub fn visible(&self, q: &[f64]) -> Vec<bool> {
        let m = self.chain_zero.forward(q);
        (0..self.targets_zero.len())
            .map(|t| {
                let p = (m * Point3::from(self.targets_zero[t])).coords;
                let r = p.norm();
                let normal = m.rotation * self.normals_zero[t];
                r <= self.max_range && r > 0.0 && angle_between(&normal, &(-p)) <= self.cones[t]
            })
            .collect()
    }

    /// Within limits and every target seen.
    pub fn admissible(&self, q: &[f64]) -> bool {
        self.within_limits(q) && self.visible(q).iter().all(|v| *v)
    }

    /// The nominal axes and targets at a reference configuration (zero-based θ there).
    pub fn model_at(&self, reference: &[f64]) -> (Chain, Vec<Vec3>) {
        let chain = Chain {
            joints: self
                .chain_zero
                .axes_at(reference)
                .into_iter()
                .zip(&self.chain_zero.joints)
                .map(|(line, j)| Joint { kind: j.kind, line })
                .collect(),
        };
        let m = self.chain_zero.forward(reference);
        (chain, self.targets_zero.iter().map(|t| (m * Point3::from(*t)).coords).collect())
    }

    pub fn layout(&self) -> Layout {
        let mut off = 0;
        let axis = self
            .robot
            .joints
            .iter()
            .map(|k| {
                let t = axis_tangent(*k);
                off += t;
                (off - t, t)
            })
            .collect();
        let target = (0..self.targets_zero.len())
            .map(|_| {
                off += 3;
                off - 3
            })
            .collect();
        Layout { axis, target, total: off }
    }

    /// Predicted position of every target at physical `q` (tracker-centred frame).
    pub fn predict(&self, q: &[f64]) -> Vec<Vec3> {
        let m = self.chain_zero.forward(q);
        self.targets_zero.iter().map(|t| (m * Point3::from(*t)).coords).collect()
    }
}

/// A plan (`plan.csv`, or any measurement file in its layout, read as `ds`
/// from `path`: crate::formats::load_plan) as a design to simulate: poses,
/// their joint values and the targets each measures, with the cell of
/// `robot` (`setup`). Without readings (`readings` false) every sweep must
/// start at one home, which becomes the returned robot's `home_q`.
pub fn design_of(
    setup: &Setup,
    ds: &Dataset,
    path: &Path,
    robot: &Robot,
    readings: bool,
    validation: Vec<Vec<f64>>,
) -> Result<(crate::sim::SimDesign, Robot)> {
    if !ds.has_readings {
        return Err(Error::input(path, Some(ds.header_line.max(1)), "a plan needs the joint values q1..qN of every pose"));
    }
    let idx: Vec<usize> = ds
        .targets
        .iter()
        .enumerate()
        .map(|(ti, t)| {
            setup.names.iter().position(|n| n == t).ok_or_else(|| {
                // at the first point of that target
                let line = ds.poses.iter().find_map(|p| p.points.get(ti).and_then(|x| x.as_ref()).map(|x| x.line));
                Error::input(path, line, format!("target {t} is not a [[target]] of the robot file"))
            })
        })
        .collect::<Result<_>>()?;
    let nt = setup.names.len();
    let mut poses = Vec::new();
    for p in &ds.poses {
        let q = p.q.clone().expect("readings");
        let mut seen = vec![false; nt];
        for (t, pt) in p.points.iter().enumerate() {
            if pt.is_some() {
                seen[idx[t]] = true;
            }
        }
        poses.push((p.joint, p.sweep, q, seen));
    }
    let mut out = robot.clone();
    if !readings {
        if ds.sweeps.is_empty() || ds.poses.iter().any(|p| p.sweep.is_none()) {
            // at the first pose of no sweep (or the header: no sweep at all)
            let line = ds.poses.iter().find(|p| p.sweep.is_none()).map_or(ds.header_line.max(1), |p| p.line);
            return Err(Error::input(path, Some(line), "without readings a plan must be sweeps (joint ≥ 1 on every row)"));
        }
        let home = ds.poses[ds.sweeps[0].poses[0]].q.clone().expect("readings");
        for s in &ds.sweeps {
            let first = &ds.poses[s.poses[0]];
            let q = first.q.as_ref().expect("readings");
            if q.iter().zip(&home).any(|(a, b)| (a - b).abs() > tol::PLAN_HOME_MATCH) {
                return Err(Error::input(
                    path,
                    Some(first.line),
                    format!(
                        "sweep '{}' does not start at the first sweep's home: without readings every sweep starts at one home",
                        s.label
                    ),
                ));
            }
        }
        out.home_q = home;
    }
    // Simulated data are in the tracker frame: the tracker at its origin.
    if let Some(t) = out.tracker.as_mut() {
        t.position = Vec3::zeros();
    }
    let design = crate::sim::SimDesign {
        tracker_in_base: setup.tracker_in_base,
        targets: robot.cell.targets.iter().map(|t| t.position).collect(),
        names: setup.names.clone(),
        poses,
        validation,
    };
    Ok((design, out))
}
