//! The simulator's options and their checks: the noise model, the true
//! robot's error ranges, the tracker's drift and the joint tables injected
//! into the truth ([`SimCurve`]), a planned design to simulate instead of
//! sweeps ([`SimDesign`]), and the validation of every option with the
//! command line's (or the Python module's) names for its messages.

use crate::calib::TrackerModel;
use crate::geom::Vec3;

/// Measurement noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Noise {
    /// 1σ per coordinate, mm.
    Isotropic { sigma: f64 },
    /// The laser tracker's range/angle model.
    Tracker(TrackerModel),
}

/// What to simulate. Lengths in mm, angles in degrees where named `_deg`.
#[derive(Clone, Debug)]
pub struct SimOptions {
    pub seed: u64,
    pub noise: Noise,
    /// Fraction of points replaced by gross outliers.
    pub outlier_fraction: f64,
    pub outlier_mm: (f64, f64),
    pub targets: usize,
    /// Distance of the targets from the flange origin.
    pub target_distance: f64,
    pub poses_per_sweep: usize,
    /// Sweep range of revolute joints (deg) and prismatic joints (mm).
    pub range_deg: f64,
    pub range_mm: f64,
    pub readings: bool,
    pub validation_poses: usize,
    pub tilt_deg: (f64, f64),
    pub shift_mm: (f64, f64),
    pub tracker_distance: (f64, f64),
    /// Inject no geometric error (truth = nominal), for tests of the conversions.
    pub perfect: bool,
    /// Joint-angle terms of the true robot: the set and its coefficients
    /// (calib::terms; the robot's masses and nominal model give gravity).
    pub terms: Option<(crate::calib::TermSet, Vec<f64>)>,
    /// Smooth per-joint correction tables of the true robot (`--inject J:curve=…`).
    pub curves: Vec<SimCurve>,
    /// With readings: this many random free poses (joint 0, every joint
    /// within ±range/2 of home) instead of the sweeps.
    pub free_poses: usize,
    /// Measure a planned design instead of the regular sweeps (`simulate --plan`, a study of a plan).
    pub design: Option<SimDesign>,
    /// With readings: 1σ (rad) of the revolute joints' reading noise the
    /// pose does not follow (prismatic joints read exactly). Above zero every
    /// pose (and validation pose) gets commanded values `c` (the planned
    /// configuration) beside readings `q = c + noise`, and the true joint
    /// value is `q + w (c − q)`: w = 1 (the pose follows the command) unless
    /// a `commanded` term is injected.
    pub reading_noise: f64,
    /// The tracker's drift over the run (every pose then carries its time:
    /// its index in measuring order; validation poses spread over the run).
    pub drift: Option<SimDrift>,
    /// The robot's repeatability: a random offset per pose, `N(0, σ² I₃)`
    /// (mm), shared by the pose's points (calibration and validation poses;
    /// `calib::variance`'s repeatability component). 0: none (no draw).
    pub repeatability: f64,
}

/// A simulated drift of the tracker: the measured point is
/// `c + R(ρ(t)) (y − c) + p(t)` (the model of [`crate::calib::drift`]),
/// `(p, ρ)(t) = warmup · g(t) + Σ steps at or before t`, about `centre`
/// (the tracker's origin: zero).
#[derive(Clone, Debug, PartialEq)]
pub struct SimDrift {
    pub centre: Vec3,
    /// Translation (mm) and rotation (rad, Rz Ry Rx) the warm-up reaches.
    pub warmup: [f64; 6],
    pub shape: DriftShape,
    /// At time t (poses), a step of (mm, rad).
    pub steps: Vec<(f64, [f64; 6])>,
}

/// How the warm-up approaches its size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DriftShape {
    /// `g = 1 − exp(−t/τ)`, τ in poses.
    Exponential { tau: f64 },
    /// `g = 3s² − 2s³`, `s = t/(N−1)` over the run's N poses (a cubic:
    /// exactly what the model's spline can carry).
    Cubic,
}

impl SimDrift {
    /// `(p mm, ρ rad)` at time `t` of a run of `poses` poses.
    pub fn at(&self, t: f64, poses: usize) -> [f64; 6] {
        let g = match self.shape {
            DriftShape::Exponential { tau } => 1.0 - (-t / tau).exp(),
            DriftShape::Cubic => {
                let s = (t / (poses.max(2) - 1) as f64).clamp(0.0, 1.0);
                3.0 * s * s - 2.0 * s * s * s
            }
        };
        let mut d = self.warmup.map(|w| w * g);
        for (at, step) in &self.steps {
            if t >= *at {
                for c in 0..6 {
                    d[c] += step[c];
                }
            }
        }
        d
    }
}

/// (joint 1-based or 0, sweep index, physical q, which targets are measured).
pub type PlannedPose = (usize, Option<usize>, Vec<f64>, Vec<bool>);

/// A planned design to simulate: the cell as planned and the poses. The
/// true base stands at `−tracker_in_base` from the tracker (no random
/// placement), the targets at their nominal flange positions. Without
/// readings the robot's `home_q` must be the design's home (its sweeps' first pose).
#[derive(Clone, Debug)]
pub struct SimDesign {
    pub tracker_in_base: Vec3,
    /// Flange-frame target positions, mm, and their names.
    pub targets: Vec<Vec3>,
    pub names: Vec<String>,
    /// In measuring order.
    pub poses: Vec<PlannedPose>,
    /// Validation configurations (physical q); empty: the random ones of [`SimOptions`].
    pub validation: Vec<Vec<f64>>,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            seed: 1,
            noise: Noise::Isotropic { sigma: 0.0 },
            outlier_fraction: 0.0,
            outlier_mm: (0.5, 5.0),
            targets: 2,
            target_distance: 100.0,
            poses_per_sweep: 20,
            range_deg: 90.0,
            range_mm: 100.0,
            readings: false,
            validation_poses: 20,
            tilt_deg: (0.05, 0.3),
            shift_mm: (0.1, 1.0),
            tracker_distance: (2000.0, 4000.0),
            perfect: false,
            design: None,
            terms: None,
            curves: Vec::new(),
            free_poses: 0,
            reading_noise: 0.0,
            drift: None,
            repeatability: 0.0,
        }
    }
}

/// How a caller names the simulator's options in its messages: the CLI's
/// flags (`--poses`), the study file's keys (`grid.poses`), the Python
/// module's keyword arguments (`poses`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OptionNames {
    Cli,
    Study,
    Python,
}

impl OptionNames {
    /// The name of option `key` (one of the keys of [`check_options`]).
    pub fn of(self, key: &str) -> String {
        let (cli, study, py) = match key {
            "noise" => ("--noise", "grid.sigma", "noise"),
            "tracker_range" => ("--tracker-range", "grid.tracker (along the beam)", "tracker[0]"),
            "tracker_angle" => ("--tracker-angle-urad", "grid.tracker (angle, µrad)", "tracker[1]"),
            "outliers" => ("--outliers", "grid.outlier_fraction", "outliers"),
            "outlier_mm" => ("outlier size", "grid.outlier_mm", "outlier size"),
            "targets" => ("--targets", "grid.targets", "targets"),
            "target_distance" => ("--target-distance", "grid.target_distance", "target_distance"),
            "poses" => ("--poses", "grid.poses", "poses"),
            "range_deg" => ("--range-deg", "grid.range_deg", "range_deg"),
            "range_p" => ("--range-p", "range_p", "range_p"),
            "validation" => ("--validation", "validation_poses", "validation"),
            "free_poses" => ("--free-poses", "free_poses", "free_poses"),
            "reading_noise" => ("--reading-noise-arcsec", "reading_noise", "reading_noise"),
            other => (other, other, other),
        };
        match self {
            OptionNames::Cli => cli,
            OptionNames::Study => study,
            OptionNames::Python => py,
        }
        .to_string()
    }
}

/// The one check of a simulation's counts and ranges (internal units: mm,
/// degrees), shared by `axcal simulate`, every trial of a study and the
/// Python module (limits in [`crate::limits`]). `mm_per_unit` shows lengths
/// in the caller's unit. Returns (option key, sentence) of the first refusal.
pub fn check_options(o: &SimOptions, mm_per_unit: f64, names: OptionNames) -> Result<(), (&'static str, String)> {
    check_options_planned(o, o.design.is_some(), mm_per_unit, names)
}

/// [`check_options`] for options that will measure a planned design when
/// `planned` (the sweeps' poses and ranges then do not apply).
pub fn check_options_planned(o: &SimOptions, planned: bool, mm_per_unit: f64, names: OptionNames) -> Result<(), (&'static str, String)> {
    use crate::limits::{check_count, check_length, check_range, check_sigma, show, MAX_SIM_POSES};
    let n = |k: &str| names.of(k);
    let at = |k: &'static str| move |m: String| (k, m);
    let unit = |mm: f64| mm / mm_per_unit;
    let length = |k: &'static str, mm: f64| -> Result<(), (&'static str, String)> {
        check_length(mm, unit(mm), &n(k)).map_err(at(k))?;
        if mm < 0.0 {
            return Err((k, format!("{} is {}: must be >= 0", n(k), show(unit(mm)))));
        }
        Ok(())
    };
    match o.noise {
        Noise::Isotropic { sigma } => {
            length("noise", sigma)?;
            if sigma > 0.0 {
                check_sigma(sigma, unit(sigma), &n("noise")).map_err(at("noise"))?;
            }
        }
        Noise::Tracker(t) => {
            check_sigma(t.sigma_range, unit(t.sigma_range), &n("tracker_range")).map_err(at("tracker_range"))?;
            let (lo, hi) = (crate::limits::MIN_SIGMA_ANGLE_RAD * 1e6, crate::limits::MAX_SIGMA_ANGLE_RAD * 1e6);
            check_range(t.sigma_angle * 1e6, (lo, hi), &n("tracker_angle")).map_err(at("tracker_angle"))?;
        }
    }
    let f = o.outlier_fraction;
    if !(f.is_finite() && (0.0..1.0).contains(&f)) {
        return Err(("outliers", format!("{} is {}: a fraction in [0, 1)", n("outliers"), show(f))));
    }
    let (lo, hi) = o.outlier_mm;
    length("outlier_mm", lo)?;
    length("outlier_mm", hi)?;
    if lo > hi {
        return Err((
            "outlier_mm",
            format!("{} [{}, {}]: the smallest exceeds the largest", n("outlier_mm"), show(unit(lo)), show(unit(hi))),
        ));
    }
    check_count(o.targets, (1, 3), &n("targets")).map_err(at("targets"))?;
    length("target_distance", o.target_distance)?;
    if !planned {
        check_count(o.poses_per_sweep, (3, MAX_SIM_POSES), &n("poses")).map_err(at("poses"))?;
        let r = o.range_deg;
        if !(r.is_finite() && r > 0.0 && r <= 360.0) {
            return Err(("range_deg", format!("{} is {}: a sweep turns more than 0 and at most 360 degrees", n("range_deg"), show(r))));
        }
        length("range_p", o.range_mm)?;
        if o.range_mm <= 0.0 {
            return Err(("range_p", format!("{} is {}: must be > 0", n("range_p"), show(unit(o.range_mm)))));
        }
    }
    check_count(o.validation_poses, (0, MAX_SIM_POSES), &n("validation")).map_err(at("validation"))?;
    check_count(o.free_poses, (0, MAX_SIM_POSES), &n("free_poses")).map_err(at("free_poses"))?;
    let rn = o.reading_noise.to_degrees() * 3600.0;
    if !(rn.is_finite() && (0.0..=crate::limits::MAX_READING_NOISE_ARCSEC).contains(&rn)) {
        return Err((
            "reading_noise",
            format!("{} is {} arcsec: in [0, {}]", n("reading_noise"), show(rn), show(crate::limits::MAX_READING_NOISE_ARCSEC)),
        ));
    }
    Ok(())
}

/// A smooth correction table of one joint of the true robot: `θ_j += A sin(2π q_j / P + φ)`
/// (rad or mm), a structure of period P in the joint's own reading (issue #21: periods of 12-90°).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimCurve {
    /// 0-based joint.
    pub joint: usize,
    pub amplitude: f64,
    pub period: f64,
    pub phase: f64,
}

impl SimCurve {
    /// The correction at reading `q`.
    pub fn at(&self, q: f64) -> f64 {
        self.amplitude * (std::f64::consts::TAU * q / self.period + self.phase).sin()
    }
}
