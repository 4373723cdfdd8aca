//! The study file: its keys, the grid and its points, and the check of
//! every count and range against what a trial (a `simulate`) accepts.

use super::adaptive::{Tolerance, Trials, MAX_AUTO_TRIALS, MIN_RUNS, RUN_BLOCKS};
use super::BLOCK;
use crate::calib::{Method, TrackerModel};
use crate::choice::Choice;
use crate::error::{Error, Result};
use crate::sim::{presets, Noise, SimOptions};
use serde::{Deserialize, Serialize};

/// The study file (TOML).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    #[serde(default = "one")]
    pub seed: u64,
    /// Trials per grid point, or "auto" (with `tolerance`): JCGM 101 §7.9's adaptive procedure.
    pub trials: Trials,
    /// With `trials = "auto"`: how stable every reported figure must be.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<Tolerance>,
    /// With `trials = "auto"`: the most trials per grid point (default [`MAX_AUTO_TRIALS`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_trials: Option<usize>,
    #[serde(default = "default_estimators")]
    pub estimators: Vec<String>,
    /// A built-in robot (industrial6, ur-like, scara); `robot_file` overrides.
    #[serde(default = "default_robot")]
    pub robot: String,
    #[serde(default)]
    pub robot_file: Option<String>,
    #[serde(default)]
    pub grid: Grid,
    #[serde(default = "default_validation")]
    pub validation_poses: usize,
    /// A plan (`axcal plan`'s CSV, relative to the study file) as the
    /// design: every trial measures its poses (the grid's range and poses
    /// then do not apply); needs `robot_file` with the plan's cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<String>,
    /// The plan, loaded (by `formats::read_study_config`).
    #[serde(skip)]
    pub design: Option<crate::sim::SimDesign>,
}

fn one() -> u64 {
    1
}
fn default_estimators() -> Vec<String> {
    vec!["closed-form".into(), "circle".into(), "chain".into()]
}
fn default_robot() -> String {
    "industrial6".into()
}
fn default_validation() -> usize {
    20
}

/// Lists to take the Cartesian product of (each defaults to one value).
#[derive(Clone, Debug, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// Isotropic σ per coordinate (mm).
    #[serde(default)]
    pub sigma: Vec<f64>,
    /// Laser-tracker noise instead: pairs [σ along the beam mm, σ angle µrad].
    #[serde(default)]
    pub tracker: Vec<[f64; 2]>,
    #[serde(default)]
    pub range_deg: Vec<f64>,
    #[serde(default)]
    pub poses: Vec<usize>,
    #[serde(default)]
    pub targets: Vec<usize>,
    #[serde(default)]
    pub target_distance: Vec<f64>,
    #[serde(default)]
    pub outlier_fraction: Vec<f64>,
    /// Outlier sizes: pairs [min mm, max mm] (default [0.5, 5]).
    #[serde(default)]
    pub outlier_mm: Vec<[f64; 2]>,
    #[serde(default)]
    pub readings: Vec<bool>,
}

/// One grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub noise: Noise,
    pub range_deg: f64,
    pub poses: usize,
    pub targets: usize,
    pub target_distance: f64,
    pub outlier_fraction: f64,
    pub outlier_mm: [f64; 2],
    pub readings: bool,
}

impl Point {
    pub fn noise_label(&self) -> String {
        match self.noise {
            Noise::Isotropic { sigma } => format!("iso:{sigma}"),
            Noise::Tracker(t) => format!("tracker:{}/{}", t.sigma_range, t.sigma_angle * 1e6),
        }
    }

    /// A representative σ (mm) for plots: isotropic σ, or the tracker's range σ.
    pub fn sigma(&self) -> f64 {
        match self.noise {
            Noise::Isotropic { sigma } => sigma,
            Noise::Tracker(t) => t.sigma_range,
        }
    }
}

impl StudyConfig {
    pub fn methods(&self) -> Result<Vec<Method>> {
        self.estimators
            .iter()
            .map(|e| Method::parse(e).ok_or_else(|| Error::Options(format!("estimator '{e}': use {}", <Method as Choice>::USE))))
            .collect()
    }

    /// The grid points, in a fixed order.
    pub fn points(&self) -> Vec<Point> {
        let g = &self.grid;
        let or = |v: &Vec<f64>, d: f64| if v.is_empty() { vec![d] } else { v.clone() };
        let mut noises: Vec<Noise> = g.sigma.iter().map(|&s| Noise::Isotropic { sigma: s }).collect();
        noises.extend(g.tracker.iter().map(|t| Noise::Tracker(TrackerModel::at_origin(t[0], t[1] * 1e-6))));
        if noises.is_empty() {
            noises.push(Noise::Isotropic { sigma: 0.02 });
        }
        let mut out = Vec::new();
        for &noise in &noises {
            for &range_deg in &or(&g.range_deg, 90.0) {
                for &poses in &(if g.poses.is_empty() { vec![20] } else { g.poses.clone() }) {
                    for &targets in &(if g.targets.is_empty() { vec![2] } else { g.targets.clone() }) {
                        for &target_distance in &or(&g.target_distance, 100.0) {
                            for &outlier_fraction in &or(&g.outlier_fraction, 0.0) {
                                for &outlier_mm in &(if g.outlier_mm.is_empty() { vec![[0.5, 5.0]] } else { g.outlier_mm.clone() }) {
                                    for &readings in &(if g.readings.is_empty() { vec![false] } else { g.readings.clone() }) {
                                        out.push(Point {
                                            noise,
                                            range_deg,
                                            poses,
                                            targets,
                                            target_distance,
                                            outlier_fraction,
                                            outlier_mm,
                                            readings,
                                        });
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// Grid points the lists give (their product), saturating; counted
    /// before [`Self::points`] forms them.
    pub fn grid_size(&self) -> usize {
        let g = &self.grid;
        let k = |n: usize| n.max(1);
        [
            k(g.sigma.len() + g.tracker.len()),
            k(g.range_deg.len()),
            k(g.poses.len()),
            k(g.targets.len()),
            k(g.target_distance.len()),
            k(g.outlier_fraction.len()),
            k(g.outlier_mm.len()),
            k(g.readings.len()),
        ]
        .iter()
        .fold(1usize, |a, &b| a.saturating_mul(b))
    }

    /// Refuses a study whose options a trial (a `simulate`) would refuse,
    /// or whose work exceeds [`crate::limits`]' study budget.
    pub fn validate(&self) -> Result<()> {
        self.check().map_err(|(_, m)| Error::Options(m))
    }

    /// [`Self::validate`] giving (the study file's key to blame, sentence),
    /// for a message at the key's line. Each grid point is checked as
    /// `simulate` checks its options ([`super::check_options`]); the
    /// robot's joint count enters the budget (`joints`, 6 when unknown).
    pub fn check_for(&self, joints: usize) -> std::result::Result<(), (&'static str, String)> {
        use crate::limits::{MAX_STUDY_GRID, MAX_STUDY_TRIALS, MAX_STUDY_WORK, STUDY_FIT_OVERHEAD_POSES};
        let methods = self.methods().map_err(|e| ("estimators", e.to_string()))?;
        if methods.is_empty() {
            return Err(("estimators", "estimators = []: name at least one (closed-form, circle, chain)".into()));
        }
        if let Some(m) = methods.iter().enumerate().find(|(i, m)| methods[..*i].contains(m)).map(|(_, m)| m) {
            return Err(("estimators", format!("estimator '{}' is listed twice", m.name())));
        }
        let trials = match (self.trials, &self.tolerance) {
            (Trials::Fixed(_), Some(_)) => return Err(("tolerance", "tolerance applies to trials = \"auto\" only".into())),
            (Trials::Auto, None) => {
                return Err(("trials", "trials = \"auto\" needs a tolerance (\"2 significant digits\", or { dir_urad, pos_mm })".into()))
            }
            (Trials::Fixed(n), None) => crate::limits::check_count(n, (1, MAX_STUDY_TRIALS), "trials").map_err(|m| ("trials", m))?,
            (Trials::Auto, Some(_)) => self.max_trials.unwrap_or(MAX_AUTO_TRIALS),
        };
        if let Some(m) = self.max_trials {
            let least = MIN_RUNS * RUN_BLOCKS * BLOCK;
            if self.trials != Trials::Auto || !(least..=MAX_STUDY_TRIALS).contains(&m) {
                return Err((
                    "max_trials",
                    format!("max_trials {m}: applies to trials = \"auto\", from {least} (the fewest runs) to {MAX_STUDY_TRIALS}"),
                ));
            }
        }
        let cells = self.grid_size();
        if cells > MAX_STUDY_GRID {
            return Err(("grid", format!("the grid has {cells} points (the product of its lists' lengths): at most {MAX_STUDY_GRID}")));
        }
        let joints = joints.max(1);
        let mut work = 0f64;
        for p in self.points() {
            let o = p.options(0, self.validation_poses, None);
            crate::sim::check_options_planned(&o, self.design.is_some(), 1.0, crate::sim::OptionNames::Study).map_err(|(k, m)| {
                let key = match k {
                    "noise" => "sigma",
                    "tracker_range" | "tracker_angle" => "tracker",
                    "outliers" => "outlier_fraction",
                    "validation" => "validation_poses",
                    other => other,
                };
                (key, m)
            })?;
            work += self.fit_work(p.poses, joints);
        }
        let work = work * trials as f64 * methods.len() as f64;
        if work > MAX_STUDY_WORK {
            // an adaptive study may run to its cap: the budget is of the most it may reach
            let (key, counted, fewer) = if self.trials == Trials::Auto {
                (
                    if self.max_trials.is_some() { "max_trials" } else { "trials" },
                    format!(
                        "trials = \"auto\" may reach {} trials per grid point (max_trials{})",
                        crate::limits::show(trials as f64),
                        if self.max_trials.is_some() { "" } else { ", by default" }
                    ),
                    "set a smaller max_trials, or use fewer grid points or poses",
                )
            } else {
                (
                    "trials",
                    format!("{} trials per grid point", crate::limits::show(trials as f64)),
                    "use fewer trials, grid points or poses",
                )
            };
            return Err((
                key,
                format!(
                    "{counted}: the study would fit {} poses (trials × estimators × the grid's poses per trial, {STUDY_FIT_OVERHEAD_POSES} more a fit for its fixed cost), at most {} (limits::MAX_STUDY_WORK, about two CPU-days); {fewer}",
                    crate::limits::show(work),
                    crate::limits::show(MAX_STUDY_WORK)
                ),
            ));
        }
        Ok(())
    }

    /// One fit's work at a grid point of `poses` a sweep, in fitted poses:
    /// its poses, validation poses and the fixed cost
    /// ([`crate::limits::STUDY_FIT_OVERHEAD_POSES`]).
    fn fit_work(&self, poses: usize, joints: usize) -> f64 {
        let poses = self.design.as_ref().map_or(poses.saturating_mul(joints.max(1)), |d| d.poses.len());
        poses as f64 + self.validation_poses as f64 + crate::limits::STUDY_FIT_OVERHEAD_POSES as f64
    }

    /// The most work the study may do, in fitted poses (what
    /// [`Self::check_for`] bounds: an adaptive study at its cap), for a
    /// study that check accepts.
    pub fn most_work(&self, joints: usize) -> f64 {
        let trials = match self.trials {
            Trials::Fixed(n) => n,
            Trials::Auto => self.max_trials.unwrap_or(MAX_AUTO_TRIALS),
        };
        let methods = self.methods().map_or(0, |m| m.len());
        self.points().iter().map(|p| self.fit_work(p.poses, joints)).sum::<f64>() * trials as f64 * methods as f64
    }

    /// [`Self::check_for`] with the robot the study names (6 joints when
    /// it is not a preset).
    pub fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        self.check_for(presets::by_name(&self.robot).map_or(6, |r| r.joints.len()))
    }
}

impl Point {
    /// The simulator's options of a trial at this grid point.
    pub fn options(&self, seed: u64, validation: usize, design: Option<&crate::sim::SimDesign>) -> SimOptions {
        SimOptions {
            design: design.cloned(),
            seed,
            noise: self.noise,
            outlier_fraction: self.outlier_fraction,
            outlier_mm: (self.outlier_mm[0], self.outlier_mm[1]),
            targets: self.targets,
            target_distance: self.target_distance,
            poses_per_sweep: self.poses,
            range_deg: self.range_deg,
            readings: self.readings,
            validation_poses: validation,
            ..Default::default()
        }
    }
}
