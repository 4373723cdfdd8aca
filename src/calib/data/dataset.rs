//! The measured dataset ([`Dataset`]): poses, their points and readings,
//! sweeps, in internal units; the rules it obeys are in `validate.rs`.

use super::Robot;
use crate::geom::Vec3;
use std::path::PathBuf;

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

/// Where a dataset's sweeps were made when not by its own file: a
/// controller joint log joined to the points (`--poses`) gives each pose
/// its joint (and its sweep and readings, where the log has them), so a
/// refusal of a sweep names the log ([`Dataset::locate`]; campaign seed
/// 18: a shuffled column of the log was blamed on the points file).
#[derive(Clone, Debug)]
pub struct SweepsFrom {
    pub path: PathBuf,
    /// Per sweep (as `Dataset::sweeps`), the log's line of its first pose.
    pub lines: Vec<usize>,
    /// The log gives the readings too.
    pub readings: bool,
}

/// A measurement file, parsed and checked.
///
/// Every importer (the CSV reader, the tracker-software importers) fills
/// one of these, keeping each pose's and point's 1-based `line` in `source`,
/// and then calls [`Dataset::validate`]: the rules that make a dataset
/// usable live there, once, and report `FILE:LINE`. [`Dataset::validate_for_fit`]
/// adds what an identification needs, [`Dataset::validate_for_prediction`]
/// what `verify` needs; [`Dataset::locate`] places the pipeline's own errors
/// (a still sweep, parallel chords) at the sweep's line.
#[derive(Clone, Debug, Default)]
pub struct Dataset {
    pub source: PathBuf,
    /// 1-based line of the header row in `source` (0 when not from a file).
    pub header_line: usize,
    pub targets: Vec<String>,
    pub poses: Vec<Pose>,
    pub sweeps: Vec<Sweep>,
    pub has_readings: bool,
    /// Per pose, each joint's approach direction (−1, 0, +1) as the file's
    /// `dir1..dirN` columns give it; None: taken from the measuring order
    /// ([`crate::calib::last_motion_signs`]).
    pub approach: Option<Vec<Vec<f64>>>,
    /// Per pose, the commanded joint values as the file's `c1..cN` columns
    /// give them (physical: the robot's couplings applied, like `q`); None:
    /// the file has no commanded columns (a `commanded` term's blend is then
    /// not applied: θ = q).
    pub commanded: Option<Vec<Vec<f64>>>,
    /// The joint log that made the sweeps (None: this file made them).
    pub sweeps_from: Option<SweepsFrom>,
}

impl Dataset {
    /// Pose `p`'s commanded joint values, where the file gives them.
    pub fn commanded_of(&self, p: usize) -> Option<&[f64]> {
        self.commanded.as_ref().and_then(|c| c.get(p)).map(Vec::as_slice)
    }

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
