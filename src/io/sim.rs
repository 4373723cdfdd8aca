//! Files of simulations and studies, in memory: the study file (TOML or
//! the same fields as JSON), shard partials and their merge, simulation
//! options in the robot's units, the simulator's truth as a result file.
//! `axcal simulate`, `axcal study` and the Python module share these.

use super::result::{result_file, ResultFile};
use super::robot::read_robot;
use super::text::{line_of_offset, read_text};
use crate::calib::{AxisStd, Calibration, Method, Residuals, Robot, TrackerModel};
use crate::error::{Error, Result};
use crate::kin::Chain;
use crate::sim::study::{merge, to_csv, to_markdown, Agg, Partials, StudyConfig};
use crate::sim::{Noise, SimOptions, Simulation};
use std::path::Path;

/// Reads a study file; `robot_file` is read relative to the study file's folder.
pub fn read_study_config(path: &Path) -> Result<(StudyConfig, Option<Robot>)> {
    let text = read_text(path)?;
    let cfg: StudyConfig = toml::from_str(&text)
        .map_err(|e| Error::input(path, e.span().map(|s| line_of_offset(&text, s.start)), e.message().trim().to_string()))?;
    study_robot(cfg, path, path.parent().unwrap_or(Path::new(".")))
}

/// A study configuration given as JSON (the study file's fields; the Python
/// module passes a dict this way); `robot_file` is read relative to `base`,
/// `source` names the configuration in errors.
pub fn parse_study_config_json(text: &str, source: &Path, base: &Path) -> Result<(StudyConfig, Option<Robot>)> {
    let cfg: StudyConfig = serde_json::from_str(text).map_err(|e| Error::input(source, None, format!("study configuration: {e}")))?;
    study_robot(cfg, source, base)
}

fn study_robot(mut cfg: StudyConfig, source: &Path, base: &Path) -> Result<(StudyConfig, Option<Robot>)> {
    let mut robot = match &cfg.robot_file {
        Some(f) => Some(read_robot(&base.join(f))?),
        None => None,
    };
    cfg.validate().map_err(|e| Error::input(source, None, e.to_string()))?;
    // A plan as the design (`axcal plan`'s CSV): the robot file holds its cell.
    if let Some(plan) = &cfg.plan {
        let r = robot.as_ref().ok_or_else(|| Error::input(source, None, "a study of a plan needs robot_file (the plan's cell)"))?;
        let readings = match cfg.grid.readings.as_slice() {
            [] => false,
            [r] => *r,
            _ => return Err(Error::input(source, None, "a study of a plan takes one grid.readings value (the plan's mode)")),
        };
        let rf = base.join(cfg.robot_file.as_deref().unwrap_or_default());
        let setup = crate::plan::Setup::new(r, &rf)?;
        let region = crate::plan::Region { bounds: setup.limits.clone(), poses: cfg.validation_poses, seed: cfg.seed }.sample();
        let (design, r2) = crate::plan::load_plan(&base.join(plan), r, readings, region)?;
        cfg.design = Some(design);
        robot = Some(r2);
    }
    Ok((cfg, robot))
}

/// Parses one shard's partials (`partials*.json` as `axcal study` writes it).
pub fn parse_partials(text: &str, path: &Path) -> Result<Partials> {
    serde_json::from_str(text).map_err(|e| Error::input(path, Some(e.line()), format!("partials: {e}")))
}

/// The partials as `axcal study` writes them (`io::json` layout, final newline).
pub fn partials_json(parts: &Partials) -> Result<String> {
    super::json::to_string(parts).map(|s| s + "\n").map_err(|e| Error::Options(format!("partials: {e}")))
}

/// A study's table: the folded sums per grid point and estimator.
pub struct StudyTable {
    pub config: StudyConfig,
    pub aggs: Vec<Vec<Agg>>,
    pub n_axes: usize,
}

impl StudyTable {
    /// `study.csv`.
    pub fn csv(&self) -> String {
        to_csv(&self.config, &self.aggs, self.n_axes)
    }
    /// `study.md`.
    pub fn markdown(&self) -> String {
        to_markdown(&self.config, &self.aggs, self.n_axes)
    }
}

/// Merges the partials of one study (one unsharded run, or every shard in
/// any order) into its table; refuses shards of different studies and
/// missing or repeated blocks. The same bits as one unsharded run.
pub fn merge_partials(parts: &[Partials]) -> Result<StudyTable> {
    let cfg = parts.first().and_then(|p| p.config.clone()).ok_or_else(|| Error::Options("no partials to merge".into()))?;
    let same = |c: &StudyConfig| toml::to_string(c).ok() == toml::to_string(&cfg).ok();
    if let Some(bad) = parts.iter().find(|p| p.config.as_ref().is_none_or(|c| !same(c))) {
        return Err(Error::Options(format!("shard {}/{} belongs to another study (its configuration differs)", bad.shard.0, bad.shard.1)));
    }
    let aggs = merge(&cfg, parts)?;
    let n_axes = aggs.iter().flatten().map(|a| a.dir2.len()).max().unwrap_or(0);
    Ok(StudyTable { config: cfg, aggs, n_axes })
}

/// `axcal simulate`'s options, in the robot's length unit (as on the
/// command line); [`SimulateArgs::options`] checks them and converts.
#[derive(Clone, Debug)]
pub struct SimulateArgs {
    pub seed: u64,
    /// Isotropic noise, 1σ per coordinate.
    pub noise: f64,
    /// Laser-tracker noise instead: (1σ along the beam, 1σ angle µrad).
    pub tracker: Option<(f64, f64)>,
    pub outliers: f64,
    pub targets: usize,
    pub target_distance: f64,
    pub poses: usize,
    pub range_deg: f64,
    /// Sweep range of prismatic joints.
    pub range_p: f64,
    pub readings: bool,
    pub validation: usize,
}

impl Default for SimulateArgs {
    fn default() -> Self {
        SimulateArgs {
            seed: 1,
            noise: 0.0,
            tracker: None,
            outliers: 0.0,
            targets: 2,
            target_distance: 100.0,
            poses: 20,
            range_deg: 90.0,
            range_p: 100.0,
            readings: false,
            validation: 20,
        }
    }
}

impl SimulateArgs {
    /// The simulator's options for `robot` (internal units), or why not.
    pub fn options(&self, robot: &Robot) -> Result<SimOptions> {
        let a = self;
        // Every option within axcal::limits (lengths in the robot's unit, in mm there).
        let max_poses = crate::limits::MAX_SIM_POSES;
        let finite = [a.noise, a.outliers, a.target_distance, a.range_deg, a.range_p].iter().all(|v| v.is_finite());
        if !finite
            || !(3..=max_poses).contains(&a.poses)
            || !(1..=3).contains(&a.targets)
            || !(0.0..1.0).contains(&a.outliers)
            || a.validation > max_poses
            || a.noise < 0.0
        {
            return Err(Error::Options(format!(
                "need finite options, 3 <= --poses <= {max_poses}, --targets 1..3, 0 <= --outliers < 1, --validation <= {max_poses}, --noise >= 0"
            )));
        }
        if !(a.range_deg > 0.0 && a.range_deg <= 360.0) {
            return Err(Error::Options(format!("--range-deg {}: a sweep turns more than 0 and at most 360 degrees", a.range_deg)));
        }
        let s = robot.length_unit.to_mm();
        let opt = |v: f64, name: &str| crate::limits::check_length(v * s, v, name).map_err(Error::Options);
        opt(a.noise, "--noise")?;
        opt(a.target_distance, "--target-distance")?;
        if a.target_distance < 0.0 {
            return Err(Error::Options("--target-distance must be >= 0".into()));
        }
        if a.range_p <= 0.0 {
            return Err(Error::Options("--range-p must be > 0".into()));
        }
        opt(a.range_p, "--range-p")?;
        if let Some((r, ang)) = a.tracker {
            crate::limits::check_sigma(r * s, r, "--tracker-range").map_err(Error::Options)?;
            let (lo, hi) = (crate::limits::MIN_SIGMA_ANGLE_RAD * 1e6, crate::limits::MAX_SIGMA_ANGLE_RAD * 1e6);
            crate::limits::check_range(ang, (lo, hi), "--tracker-angle-urad").map_err(Error::Options)?;
        }
        if a.noise > 0.0 {
            crate::limits::check_sigma(a.noise * s, a.noise, "--noise").map_err(Error::Options)?;
        }
        let s = robot.length_unit.to_mm();
        let noise = match a.tracker {
            Some((r, ang)) => Noise::Tracker(TrackerModel::at_origin(r * s, ang * 1e-6)),
            None => Noise::Isotropic { sigma: a.noise * s },
        };
        Ok(SimOptions {
            seed: a.seed,
            noise,
            outlier_fraction: a.outliers,
            targets: a.targets,
            target_distance: a.target_distance * s,
            poses_per_sweep: a.poses,
            range_deg: a.range_deg,
            range_mm: a.range_p * s,
            readings: a.readings,
            validation_poses: a.validation,
            ..Default::default()
        })
    }
}

/// The truth of a simulation as a result file (`truth.json`, method "truth").
pub fn truth_file(sim: &Simulation) -> Result<ResultFile> {
    let t = &sim.truth;
    let truth = Calibration {
        solver: vec![],
        method: Method::Chain,
        chain: Chain { joints: t.chain.joints.clone() },
        reference_q: t.reference_q.clone(),
        targets: sim.dataset.targets.iter().cloned().zip(t.targets.iter().copied()).collect(),
        joint_values: sim.dataset.poses.iter().map(|p| p.id.clone()).zip(t.thetas.iter().cloned()).collect(),
        axis_std: vec![AxisStd::default(); t.chain.len()],
        residuals: Residuals::default(),
        sweeps: vec![],
        warnings: vec![],
        target_std: vec![],
        dh_std: vec![],
        identifiability: None,
        sigma_hat: None,
        nominal_rms: None,
        registration: None,
        terms: t.terms.as_ref().map(|(set, c)| crate::calib::FittedTerms {
            set: set.clone(),
            coefficients: c.clone(),
            std: vec![None; c.len()],
            covariance: None,
            selection: None,
            source: "truth".into(),
        }),
    };
    let mut file = result_file(&truth, sim.robot.length_unit, crate::tol::PARALLEL_AXES_DEG, false)?;
    file.method = "truth".into();
    Ok(file)
}

/// `simulate --inject` items, each `J:TERM=VALUE` (`J:harmonic1=SIN,COS`,
/// two values for a harmonic), in the result file's units (docs/formats.md
/// "Joint-angle terms": `scale` dimensionless; the others the joint's
/// correction in degrees for R, length_unit for P, per unit of φ; gravity per
/// N·m or N), into the true robot's term set and internal coefficients.
/// None when there are no items.
///
/// ```
/// use axcal::io::injected_terms;
/// use axcal::sim::presets;
/// let robot = presets::industrial6();
/// let items = ["2:scale=3e-4".to_string(), "3:harmonic1=0.01,-0.02".to_string()];
/// let (set, c) = injected_terms(&items, &robot).unwrap().unwrap();
/// assert_eq!(set.describe(), "2:scale,3:harmonic1");
/// assert!((c[0] - 3e-4).abs() < 1e-18 && (c[2] + 0.02f64.to_radians()).abs() < 1e-18);
/// assert!(injected_terms(&["2:scale=0.5".to_string()], &robot).is_err());
/// ```
pub fn injected_terms(items: &[String], robot: &Robot) -> Result<Option<(crate::calib::TermSet, Vec<f64>)>> {
    use crate::calib::{terms, TermKind, TermSet};
    if items.is_empty() {
        return Ok(None);
    }
    let n = robot.joints.len();
    let s = robot.length_unit.to_mm();
    let bad = |item: &str, why: String| Error::Options(format!("--inject '{item}': {why}"));
    let mut given: Vec<(usize, TermKind, Vec<f64>)> = Vec::new();
    for item in items {
        let (lhs, values) =
            item.split_once('=').ok_or_else(|| bad(item, "write J:TERM=VALUE (J:harmonic1=SIN,COS for a harmonic)".into()))?;
        let (j, kind) = lhs.split_once(':').ok_or_else(|| bad(item, "write J:TERM=VALUE with the joint J first".into()))?;
        let j = match j.trim().parse::<usize>() {
            Ok(j) if (1..=n).contains(&j) => j - 1,
            _ => return Err(bad(item, format!("joint '{}' is not in 1..{n}", j.trim()))),
        };
        let kind = TermKind::parse(kind, n).map_err(|e| bad(item, e))?;
        terms::check_term(j, kind, &robot.joints).map_err(|e| bad(item, e))?;
        if kind.needs_masses() && (robot.masses.is_empty() || robot.nominal.is_none()) {
            return Err(bad(item, "the gravity terms need a [[mass]] table and a [[nominal]] model in the robot file".into()));
        }
        if given.iter().any(|(gj, gk, _)| *gj == j && *gk == kind) {
            return Err(bad(item, format!("joint {}'s {} is injected twice", j + 1, kind.name())));
        }
        let mut v = Vec::new();
        for x in values.split(',') {
            let x: f64 = x.trim().parse().map_err(|_| bad(item, format!("'{}' is not a number", x.trim())))?;
            let max = if kind == TermKind::Scale { crate::limits::MAX_INJECTED_SCALE } else { crate::limits::MAX_INJECTED_CORRECTION };
            // the bound in degrees (R) or mm (P)
            let internal = if robot.joints[j] == crate::kin::JointKind::Prismatic && kind != TermKind::Scale { x * s } else { x };
            crate::limits::check_range(internal, (-max, max), kind.name().as_str()).map_err(|e| bad(item, e))?;
            v.push(x);
        }
        if v.len() != kind.width() {
            return Err(bad(item, format!("{} takes {} value(s), got {}", kind.name(), kind.width(), v.len())));
        }
        given.push((j, kind, v));
    }
    let mut set = TermSet::none(n);
    for (j, k, _) in &given {
        set.insert(*j, *k);
    }
    let c = terms::layout(&set)
        .iter()
        .map(|(j, k, m)| {
            let v = given.iter().find(|(gj, gk, _)| gj == j && gk == k).expect("every term of the set was given").2[*m];
            v / k.coefficient_unit(*j, &robot.joints, s).0
        })
        .collect();
    Ok(Some((set, c)))
}
