//! Files of simulations, in memory: `axcal simulate`'s options in the
//! robot's units, its injected terms and curves, the simulator's truth as
//! a result file, and a plan file as a design to simulate. The study's
//! files are [`super::study`]. `axcal simulate` and the Python module share
//! these.

use super::result::{result_file, ResultFile};
use crate::calib::{AxisStd, Calibration, Method, Residuals, Robot, TrackerModel};
use crate::error::{Error, Result};
use crate::kin::Chain;
use crate::sim::{Noise, SimOptions, Simulation};
use std::path::Path;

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
    /// The simulator's options for `robot` (internal units), or why not
    /// (messages name the CLI's flags).
    pub fn options(&self, robot: &Robot) -> Result<SimOptions> {
        self.options_named(robot, crate::sim::OptionNames::Cli)
    }

    /// [`Self::options`] with messages naming the options as `names` does.
    pub fn options_named(&self, robot: &Robot, names: crate::sim::OptionNames) -> Result<SimOptions> {
        let a = self;
        let s = robot.length_unit.to_mm();
        let noise = match a.tracker {
            Some((r, ang)) => Noise::Tracker(TrackerModel::at_origin(r * s, ang * 1e-6)),
            None => Noise::Isotropic { sigma: a.noise * s },
        };
        let o = SimOptions {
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
        };
        crate::sim::check_options(&o, s, names).map_err(|(_, m)| Error::Options(m))?;
        Ok(o)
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
        // (an injected table is a sinusoid, not a spline: it is not in the truth file)
        curves: None,
        variance: None,
        joint_angles: None,
        terms: t.terms.as_ref().map(|(set, c)| crate::calib::FittedTerms {
            set: set.clone(),
            coefficients: c.clone(),
            std: vec![None; c.len()],
            covariance: None,
            selection: None,
            source: "truth".into(),
            model: None,
        }),
        drift: None,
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
/// use axcal::formats::injected_terms;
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
    let items: Vec<&String> = items.iter().filter(|i| !is_curve_item(i)).collect();
    if items.is_empty() {
        return Ok(None);
    }
    let n = robot.joints.len();
    let s = robot.length_unit.to_mm();
    let bad = |item: &str, why: String| Error::Options(format!("--inject '{item}': {why}"));
    let mut given: Vec<(usize, TermKind, Vec<f64>)> = Vec::new();
    for item in items {
        let item = item.as_str();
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
            let max = kind.injected_limit();
            // the bound in degrees (R) or mm (P)
            let dimensionless = kind.phi_unit(j, &robot.joints) == terms::PhiUnit::Reading;
            let internal = if robot.joints[j] == crate::kin::JointKind::Prismatic && !dimensionless { x * s } else { x };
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

fn is_curve_item(item: &str) -> bool {
    item.split_once('=').and_then(|(l, _)| l.split_once(':')).is_some_and(|(_, k)| k.trim().eq_ignore_ascii_case("curve"))
}

/// The `simulate --inject J:curve=AMPLITUDE,PERIOD[,PHASE]` items: a smooth
/// table `A sin(360° q / P + φ)` on joint J, amplitude in degrees (R) or
/// length_unit (P), period in degrees or length_unit, phase in degrees.
///
/// ```
/// use axcal::formats::injected_curves;
/// let robot = axcal::sim::presets::industrial6();
/// let c = injected_curves(&["2:curve=0.02,30".to_string(), "2:scale=1e-4".to_string()], &robot).unwrap();
/// assert_eq!(c.len(), 1);
/// assert!((c[0].amplitude - 0.02f64.to_radians()).abs() < 1e-18 && c[0].joint == 1);
/// assert!(injected_curves(&["2:curve=0.02".to_string()], &robot).is_err());
/// ```
pub fn injected_curves(items: &[String], robot: &Robot) -> Result<Vec<crate::sim::SimCurve>> {
    let n = robot.joints.len();
    let s = robot.length_unit.to_mm();
    let bad = |item: &str, why: String| Error::Options(format!("--inject '{item}': {why}"));
    let mut out: Vec<crate::sim::SimCurve> = Vec::new();
    for item in items.iter().filter(|i| is_curve_item(i)) {
        let (lhs, values) = item.split_once('=').expect("a curve item");
        let j = match lhs.split_once(':').map(|x| x.0.trim().parse::<usize>()) {
            Some(Ok(j)) if (1..=n).contains(&j) => j - 1,
            _ => return Err(bad(item, format!("the joint is not in 1..{n}"))),
        };
        let v: Vec<f64> = values
            .split(',')
            .map(|x| x.trim().parse::<f64>().map_err(|_| bad(item, format!("'{}' is not a number", x.trim()))))
            .collect::<Result<_>>()?;
        if !(2..=3).contains(&v.len()) {
            return Err(bad(item, "write J:curve=AMPLITUDE,PERIOD[,PHASE] (degrees, or length_unit on a prismatic joint)".into()));
        }
        let unit = if robot.joints[j] == crate::kin::JointKind::Prismatic { s } else { 1f64.to_radians() };
        let max = crate::limits::MAX_INJECTED_CORRECTION;
        crate::limits::check_range(if unit == s { v[0] * s } else { v[0] }, (-max, max), "curve amplitude").map_err(|e| bad(item, e))?;
        if !(v[1].is_finite() && v[1] > 0.0) || v.iter().any(|x| !x.is_finite()) {
            return Err(bad(item, "the period must be positive and every value finite".into()));
        }
        if out.iter().any(|c| c.joint == j) {
            return Err(bad(item, format!("joint {}'s curve is injected twice", j + 1)));
        }
        out.push(crate::sim::SimCurve {
            joint: j,
            amplitude: v[0] * unit,
            period: v[1] * unit,
            phase: v.get(2).copied().unwrap_or(0.0).to_radians(),
        });
    }
    Ok(out)
}

/// A plan file (`plan.csv`, or any measurement file in its layout) as a
/// design to simulate with the cell of `robot`, read from `robot_path`
/// ([`crate::plan::design_of`]). A target the plan measures on more than
/// one pose that the robot file lacks is the robot file's fault (a plan is
/// made for a robot file's cell: its `[[target]]` renamed or removed since,
/// campaign seed 18), named whole, the plan's line quoted; a target on one
/// pose only is the plan's own (a row's typo), at its line.
pub fn load_plan(
    path: &Path,
    robot: &Robot,
    robot_path: &Path,
    readings: bool,
    validation: Vec<Vec<f64>>,
) -> Result<(crate::sim::SimDesign, Robot)> {
    let setup = crate::plan::Setup::new(robot, robot_path)?;
    let ds = super::read_measurements(path, robot)?;
    for (ti, t) in ds.targets.iter().enumerate().filter(|(_, t)| !setup.names.contains(t)) {
        let seen: Vec<usize> = ds.poses.iter().filter_map(|p| p.points.get(ti).copied().flatten().map(|x| x.line)).collect();
        if let (true, Some(&line)) = (seen.len() > 1, seen.first()) {
            let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
            let have = if setup.names.is_empty() { "none".to_string() } else { setup.names.join(", ") };
            return Err(Error::input(
                robot_path,
                None,
                format!(
                    "has no [[target]] {}, which the plan {} measures on {} poses (from line {line}); its [[target]]s: {have} (give the robot file the plan was made for)",
                    crate::error::quote(t),
                    crate::error::quote(&name),
                    seen.len()
                ),
            ));
        }
    }
    crate::plan::design_of(&setup, &ds, path, robot, readings, validation)
}
