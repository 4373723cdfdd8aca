//! What a calibration works on: the robot description and the measured
//! dataset, in internal units (mm, radians). `io` fills these from files.

use super::terms::{LinkMass, TermSet};
use crate::geom::Vec3;
use crate::kin::{DhRow, JointKind};
use std::path::PathBuf;

/// Length unit of a robot file; internal computations are in mm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LengthUnit {
    #[default]
    Mm,
    M,
}

impl LengthUnit {
    /// Millimetres per unit.
    pub fn to_mm(self) -> f64 {
        match self {
            LengthUnit::Mm => 1.0,
            LengthUnit::M => 1000.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            LengthUnit::Mm => "mm",
            LengthUnit::M => "m",
        }
    }
}

/// Laser-tracker noise model (INTERFACE.md `[tracker]`): 1σ along the beam
/// (mm) and 1σ of each angle (rad); across the beam σ = angle × distance.
/// The beam runs from `position`, the tracker's origin in the data's frame
/// (zero for data in the tracker frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerModel {
    pub sigma_range: f64,
    pub sigma_angle: f64,
    pub position: Vec3,
}

impl TrackerModel {
    /// A tracker at the data frame's origin (data in the tracker frame).
    pub fn at_origin(sigma_range: f64, sigma_angle: f64) -> TrackerModel {
        TrackerModel { sigma_range, sigma_angle, position: Vec3::zeros() }
    }

    /// `Σ^{-1/2}` of a point at `p`, row-major: `(1/σ_r) e eᵀ + (1/(σ_θ r))(I − e eᵀ)`
    /// with `r e = p − position` (the symmetric inverse square root of
    /// [`TrackerModel::covariance`]).
    pub fn sqrt_information(&self, p: &Vec3) -> [f64; 9] {
        let d = p - self.position;
        let r = d.norm().max(1e-9);
        let e = d / r;
        let (a, b) = (1.0 / self.sigma_range, 1.0 / (self.sigma_angle * r));
        let mut w = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                let radial = e[i] * e[j];
                w[i * 3 + j] = a * radial + b * (if i == j { 1.0 } else { 0.0 } - radial);
            }
        }
        w
    }

    /// The 3×3 covariance (mm²) of a point at `p` in the data's frame.
    pub fn covariance(&self, p: &Vec3) -> nalgebra::Matrix3<f64> {
        let d = p - self.position;
        let r = d.norm().max(1e-9);
        let e = d / r;
        let s_across = self.sigma_angle * r;
        let radial = e * e.transpose();
        radial * self.sigma_range.powi(2) + (nalgebra::Matrix3::identity() - radial) * s_across.powi(2)
    }
}

/// Controller coupling (0-based joints): physical q[joint] = reading q[joint] + factor · reading q[with].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coupling {
    pub joint: usize,
    pub with: usize,
    pub factor: f64,
}

impl JointLimit {
    pub fn contains(&self, q: f64) -> bool {
        (self.min..=self.max).contains(&q)
    }
}

/// A target (SMR) as mounted on the flange, for planning: its nominal
/// position and the normal of its acceptance cone in the flange frame (the
/// last frame of the nominal DH model at zero reading), mm.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetSpec {
    pub name: String,
    pub position: Vec3,
    /// Unit vector the SMR faces.
    pub normal: Vec3,
    /// Half-angle of the acceptance cone (rad).
    pub cone: f64,
}

/// Default SMR acceptance half-angle (deg): a standard 1.5" SMR accepts ±30°.
pub const DEFAULT_CONE_DEG: f64 = 30.0;

/// The measuring cell as planning sees it (INTERFACE.md `[tracker]`
/// `max_range`, `position_in_base` and `[[target]]`; docs/formats.md).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cell {
    /// The tracker's origin in the robot's nominal base frame (DH frame 0), mm.
    pub tracker_in_base: Option<Vec3>,
    /// The tracker's maximum range, mm.
    pub max_range: Option<f64>,
    pub targets: Vec<TargetSpec>,
}

/// A robot description.
#[derive(Clone, Debug, Default)]
pub struct Robot {
    pub name: String,
    pub length_unit: LengthUnit,
    pub joints: Vec<JointKind>,
    /// Controller readings at home, physical (coupling applied), rad / mm.
    pub home_q: Vec<f64>,
    pub tracker: Option<TrackerModel>,
    pub couplings: Vec<Coupling>,
    /// Nominal standard DH (offsets at zero reading), rad / mm.
    pub nominal: Option<Vec<DhRow>>,
    /// Joint limits (`[[limits]]`), physical values, rad / mm; indexed by
    /// 0-based joint (empty, or one entry per joint). See [`Robot::limit`].
    pub limits: Vec<Option<JointLimit>>,
    /// Tracker placement and targets for planning.
    pub cell: Cell,
    /// Joint-angle error terms named in the file (`[[terms]]`; empty: none).
    pub terms: TermSet,
    /// Link masses for the gravity term (`[[mass]]`).
    pub masses: Vec<LinkMass>,
    /// Unit direction of gravity in the nominal base frame (`gravity`; None: −z).
    pub gravity: Option<Vec3>,
}

/// A joint's range of physical values (rad / mm), `min < max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    pub min: f64,
    pub max: f64,
}

impl Robot {
    /// The limit of 0-based joint `j`, if the robot file gives one.
    pub fn limit(&self, j: usize) -> Option<JointLimit> {
        self.limits.get(j).copied().flatten()
    }

    /// Physical joint values from controller readings in internal units.
    pub fn apply_coupling(&self, reading: &[f64]) -> Vec<f64> {
        let mut q = reading.to_vec();
        for c in &self.couplings {
            q[c.joint] = reading[c.joint] + c.factor * reading[c.with];
        }
        q
    }

    /// The direction of gravity in the nominal base frame (unit).
    pub fn gravity_dir(&self) -> Vec3 {
        self.gravity.unwrap_or(-Vec3::z())
    }
}

/// One measured point.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub pos: Vec3,
    /// Isotropic 1σ per coordinate (mm), if the row gave one.
    pub sigma: Option<f64>,
    /// 1-based line of the file it came from.
    pub line: usize,
}

/// One robot configuration.
#[derive(Clone, Debug, Default)]
pub struct Pose {
    pub id: String,
    /// 1-based joint its sweep moves, or 0 for a free pose.
    pub joint: usize,
    /// Index into `Dataset::sweeps` (None for free poses).
    pub sweep: Option<usize>,
    /// Physical joint values (coupling applied), rad / mm.
    pub q: Option<Vec<f64>>,
    /// Indexed by target; None where the target was not seen.
    pub points: Vec<Option<Point>>,
    pub line: usize,
    /// The row's `time` or `order` value, where the file has such a column
    /// (measurement order; otherwise the file's row order).
    pub time: Option<f64>,
}

/// A run of poses moving one joint, in file order.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub label: String,
    /// 1-based joint.
    pub joint: usize,
    pub poses: Vec<usize>,
    pub line: usize,
}

/// A measurement file, parsed and checked.
#[derive(Clone, Debug, Default)]
pub struct Dataset {
    pub source: PathBuf,
    pub targets: Vec<String>,
    pub poses: Vec<Pose>,
    pub sweeps: Vec<Sweep>,
    pub has_readings: bool,
}

impl Dataset {
    /// Number of measured points.
    pub fn point_count(&self) -> usize {
        self.poses.iter().map(|p| p.points.iter().flatten().count()).sum()
    }

    /// Whether the points carry a noise model: a row σ, or the robot's tracker model.
    pub fn has_noise_model(&self, robot: &Robot) -> bool {
        robot.tracker.is_some() || self.poses.iter().any(|p| p.points.iter().flatten().any(|pt| pt.sigma.is_some()))
    }

    /// The same data with every point's isotropic σ set (mm).
    pub fn with_sigma(&self, sigma: f64) -> Dataset {
        let mut ds = self.clone();
        for p in ds.poses.iter_mut() {
            for pt in p.points.iter_mut().flatten() {
                pt.sigma = Some(sigma);
            }
        }
        ds
    }

    /// Sweeps of joint `j` (1-based).
    pub fn sweeps_of(&self, j: usize) -> impl Iterator<Item = &Sweep> {
        self.sweeps.iter().filter(move |s| s.joint == j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed-form whitening of the tracker model: W Σ Wᵀ = I.
    #[test]
    fn tracker_sqrt_information_whitens_its_covariance() {
        for position in [Vec3::zeros(), Vec3::new(-3000.0, 500.0, 200.0)] {
            let t = TrackerModel { sigma_range: 0.004, sigma_angle: 3e-6, position };
            let p = Vec3::new(1800.0, -2400.0, 700.0);
            let w = nalgebra::Matrix3::from_row_slice(&t.sqrt_information(&p));
            let i = w * t.covariance(&p) * w.transpose();
            assert!((i - nalgebra::Matrix3::identity()).norm() < 1e-12, "{i}");
            // the range σ lies along the line from the tracker's position
            let e = (p - position).normalize();
            let along = e.dot(&(t.covariance(&p) * e));
            assert!((along - 0.004f64.powi(2)).abs() < 1e-15, "{along}");
        }
    }
}
