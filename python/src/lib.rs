//! `axcal._axcal`: the native half of the Python module. Thin glue over the
//! library: every check, unit conversion and output format is the library's
//! (the same functions the CLI calls); this file converts plain Python
//! values (lists, strings, numbers) and releases the GIL around every
//! computation. The Python package `axcal` (python/axcal/__init__.py) adds
//! numpy arrays, pandas and the documented classes on top.

#[path = "../../src/cli/mod.rs"]
mod cli;
mod handover;

use axcal::calib::{self, IdentifyOptions, Method};
use axcal::choice::Choice;
use axcal::error::Error;
use axcal::formats::{self, ResultFile};
use axcal::io;
use axcal::sim::study::{self, Partials};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

mod dist;
mod iso;
mod models;
mod parity;
mod variance;

/// Raises the library's error as the Python exception of its kind
/// (`axcal._errors`): file, line and the message the CLI prints.
fn py_err(e: Error) -> PyErr {
    Python::attach(|py| {
        let (class, file, line, problem) = match &e {
            Error::Input { file, line, msg } => ("InputError", Some(file.display().to_string()), *line, msg.clone()),
            Error::Io { path, source } => ("FileError", Some(path.display().to_string()), None, source.to_string()),
            Error::Options(m) => ("OptionsError", None, None, m.clone()),
            other => ("CalibrationError", None, None, other.to_string()),
        };
        let made = py.import("axcal._errors").and_then(|m| m.getattr(class)).and_then(|c| c.call1((e.to_string(), file, line, problem)));
        match made {
            Ok(v) => PyErr::from_value(v),
            Err(err) => err,
        }
    })
}

type R<T> = PyResult<T>;

fn lib<T>(r: axcal::error::Result<T>) -> R<T> {
    r.map_err(py_err)
}

fn options_err(msg: String) -> PyErr {
    py_err(Error::Options(msg))
}

/// A robot (the robot file's content, checked).
#[pyclass(frozen, module = "axcal._axcal")]
pub struct Robot {
    inner: calib::Robot,
    /// Where the robot came from, named in errors (the file, or a label).
    source: PathBuf,
}

#[pymethods]
impl Robot {
    /// Reads a robot file (TOML).
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> R<Robot> {
        lib(py.detach(|| formats::read_robot(&path))).map(|inner| Robot { inner, source: path.clone() })
    }

    /// Parses robot-file text; `source` names it in errors.
    #[staticmethod]
    fn from_toml_str(text: &str, source: &str) -> R<Robot> {
        lib(formats::parse_robot(text, Path::new(source))).map(|inner| Robot { inner, source: PathBuf::from(source) })
    }

    /// A built-in robot: industrial6, ur-like, scara.
    #[staticmethod]
    fn preset(name: &str) -> R<Robot> {
        axcal::sim::presets::by_name(name)
            .map(|inner| Robot { inner, source: PathBuf::from(format!("preset {name}")) })
            .ok_or_else(|| options_err(format!("preset '{name}': use one of {}", axcal::sim::presets::NAMES.join(", "))))
    }

    /// The robot file text (`axcal simulate` writes this).
    fn to_toml(&self) -> String {
        formats::robot_to_toml(&self.inner)
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn length_unit(&self) -> &'static str {
        self.inner.length_unit.name()
    }

    #[getter]
    fn joints(&self) -> Vec<&'static str> {
        self.inner.joints.iter().map(|k| k.letter()).collect()
    }

    /// Controller readings at home (degrees / length unit; physical values).
    #[getter]
    fn home_q(&self) -> Vec<f64> {
        let s = self.inner.length_unit.to_mm();
        self.inner.home_q.iter().zip(&self.inner.joints).map(|(v, k)| k.value_to_file(*v, s)).collect()
    }

    /// Nominal DH rows [theta, d, a, alpha, beta or NaN] (degrees / length unit), or None.
    #[getter]
    fn nominal(&self) -> Option<Vec<[f64; 5]>> {
        let s = self.inner.length_unit.to_mm();
        self.inner.nominal.as_ref().map(|rows| {
            rows.iter()
                .map(|r| [r.theta.to_degrees(), r.d / s, r.a / s, r.alpha.to_degrees(), r.beta.map_or(f64::NAN, f64::to_degrees)])
                .collect()
        })
    }

    fn __repr__(&self) -> String {
        format!("Robot(name={:?}, joints={:?}, length_unit={:?})", self.inner.name, self.joints().join(""), self.length_unit())
    }
}

/// A checked measurement dataset.
#[pyclass(frozen, module = "axcal._axcal")]
pub struct Dataset {
    inner: calib::Dataset,
    robot: calib::Robot,
}

/// Row-major columns of a dataset, in file order (file units).
type Rows = (Vec<String>, Vec<usize>, Vec<String>, Vec<String>, Vec<f64>, Option<Vec<f64>>, Vec<f64>, Vec<usize>);

#[pymethods]
impl Dataset {
    /// Reads a measurement file (CSV) against a robot.
    #[staticmethod]
    fn from_csv(py: Python<'_>, path: PathBuf, robot: &Robot) -> R<Dataset> {
        let r = robot.inner.clone();
        lib(py.detach(|| formats::read_measurements(&path, &r))).map(|inner| Dataset { inner, robot: r })
    }

    /// Reads a points file through the importers, as `identify`/`verify`
    /// with `--format`, `--columns`, `--delimiter`, `--decimal-comma`,
    /// `--length-unit`, `--angle-unit`, `--poses`, `--sa-pose`, `--sa-target`, `--sa-split` (the same
    /// words and checks: `formats::import::import_options_words`).
    #[staticmethod]
    #[pyo3(signature = (path, robot, format=None, columns=None, delimiter=None, decimal_comma=false, length_unit=None, angle_unit="deg", poses=None, sa_pose="group", sa_target=None, sa_split=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_file(
        py: Python<'_>,
        path: PathBuf,
        robot: &Robot,
        format: Option<&str>,
        columns: Option<&str>,
        delimiter: Option<&str>,
        decimal_comma: bool,
        length_unit: Option<&str>,
        angle_unit: &str,
        poses: Option<PathBuf>,
        sa_pose: &str,
        sa_target: Option<&str>,
        sa_split: Option<char>,
    ) -> R<Dataset> {
        let o = lib(formats::import::import_options_words(
            format,
            columns,
            delimiter,
            decimal_comma,
            length_unit,
            angle_unit,
            poses,
            sa_pose,
            sa_target,
            sa_split,
        ))?;
        let r = robot.inner.clone();
        lib(py.detach(|| formats::import::read_points(&path, &r, &o))).map(|inner| Dataset { inner, robot: r })
    }

    /// Parses measurement-file text; `source` names it in errors.
    #[staticmethod]
    fn from_csv_str(py: Python<'_>, text: &str, source: &str, robot: &Robot) -> R<Dataset> {
        let r = robot.inner.clone();
        lib(py.detach(|| formats::parse_measurements(text, Path::new(source), &r))).map(|inner| Dataset { inner, robot: r })
    }

    /// A dataset from columns (the measurement file's columns, one entry per
    /// row, file units). They are written as the file's rows (header on line
    /// 1, row i on line i + 2, numbers in shortest round-trip form) and read
    /// by the file reader, so every check is the file's.
    #[staticmethod]
    #[pyo3(signature = (robot, pose, joint, target, points, readings=None, sigma=None, sweep=None, source="<arrays>"))]
    #[allow(clippy::too_many_arguments)]
    fn from_columns(
        py: Python<'_>,
        robot: &Robot,
        pose: Vec<String>,
        joint: Vec<i64>,
        target: Vec<String>,
        points: Vec<[f64; 3]>,
        readings: Option<Vec<Vec<f64>>>,
        sigma: Option<Vec<f64>>,
        sweep: Option<Vec<String>>,
        source: &str,
    ) -> R<Dataset> {
        let n = points.len();
        let bad_len = |what: &str, k: usize| options_err(format!("{what} has {k} entries for {n} points"));
        for (what, k) in [("pose", pose.len()), ("joint", joint.len()), ("target", target.len())] {
            if k != n {
                return Err(bad_len(what, k));
            }
        }
        if let Some(s) = &sigma {
            if s.len() != n {
                return Err(bad_len("sigma", s.len()));
            }
        }
        if let Some(s) = &sweep {
            if s.len() != n {
                return Err(bad_len("sweep", s.len()));
            }
        }
        let nj = robot.inner.joints.len();
        if let Some(q) = &readings {
            if q.len() != n {
                return Err(bad_len("readings", q.len()));
            }
            if let Some(i) = q.iter().position(|r| r.len() != nj) {
                return Err(options_err(format!("readings row {i} has {} values for {nj} joints", q[i].len())));
            }
        }
        let text = py.detach(|| -> Result<String, csv::Error> {
            let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
            let mut head: Vec<String> = ["pose", "joint", "target", "x", "y", "z"].iter().map(|s| s.to_string()).collect();
            if readings.is_some() {
                head.extend((1..=nj).map(|k| format!("q{k}")));
            }
            if sigma.is_some() {
                head.push("sigma".into());
            }
            if sweep.is_some() {
                head.push("sweep".into());
            }
            w.write_record(&head)?;
            for i in 0..n {
                let mut rec = vec![pose[i].clone(), joint[i].to_string(), target[i].clone()];
                rec.extend(points[i].iter().map(|v| v.to_string()));
                if let Some(q) = &readings {
                    rec.extend(q[i].iter().map(|v| v.to_string()));
                }
                if let Some(s) = &sigma {
                    rec.push(if s[i].is_nan() { String::new() } else { s[i].to_string() });
                }
                if let Some(s) = &sweep {
                    rec.push(s[i].clone());
                }
                w.write_record(&rec)?;
            }
            let bytes = w.into_inner().map_err(|e| csv::Error::from(e.into_error()))?;
            Ok(String::from_utf8(bytes).expect("UTF-8 in, UTF-8 out"))
        });
        let text = text.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let r = robot.inner.clone();
        lib(py.detach(|| formats::parse_measurements(&text, Path::new(source), &r))).map(|inner| Dataset { inner, robot: r })
    }

    /// The measurement file text (`axcal simulate` writes this).
    fn to_csv(&self) -> String {
        formats::write_measurements(&self.inner, &self.robot, "")
    }

    /// Columns in file order: pose, joint, sweep, target, points (flat x,y,z),
    /// readings (flat, physical values) or None, sigma (NaN where none), line.
    fn rows(&self) -> Rows {
        let s = self.robot.length_unit.to_mm();
        let mut idx: Vec<(usize, usize, usize)> = Vec::new();
        for (pi, p) in self.inner.poses.iter().enumerate() {
            for (t, pt) in p.points.iter().enumerate() {
                if let Some(pt) = pt {
                    idx.push((pt.line, pi, t));
                }
            }
        }
        idx.sort_unstable();
        let ds = &self.inner;
        let mut out: Rows = (vec![], vec![], vec![], vec![], vec![], ds.has_readings.then(Vec::new), vec![], vec![]);
        for &(line, pi, t) in &idx {
            let p = &ds.poses[pi];
            let pt = p.points[t].as_ref().expect("indexed");
            out.0.push(p.id.clone());
            out.1.push(p.joint);
            out.2.push(p.sweep.map(|w| ds.sweeps[w].label.clone()).unwrap_or_default());
            out.3.push(ds.targets[t].clone());
            out.4.extend([pt.pos.x / s, pt.pos.y / s, pt.pos.z / s]);
            if let (Some(q), Some(r)) = (&p.q, out.5.as_mut()) {
                r.extend(q.iter().zip(&self.robot.joints).map(|(v, k)| k.value_to_file(*v, s)));
            }
            out.6.push(pt.sigma.map_or(f64::NAN, |v| v / s));
            out.7.push(line);
        }
        out
    }

    #[getter]
    fn targets(&self) -> Vec<String> {
        self.inner.targets.clone()
    }

    #[getter]
    fn has_readings(&self) -> bool {
        self.inner.has_readings
    }

    #[getter]
    fn source(&self) -> String {
        self.inner.source.display().to_string()
    }

    #[getter]
    fn pose_count(&self) -> usize {
        self.inner.poses.len()
    }

    fn __len__(&self) -> usize {
        self.inner.point_count()
    }
}

/// An identified model: the result file, the robot it was identified for,
/// and the covariance of the fitted coordinates.
#[pyclass(frozen, module = "axcal._axcal")]
pub struct Calibration {
    file: ResultFile,
    robot: calib::Robot,
    cov: Option<Covariance>,
}

/// The fitted coordinates' 1σ and correlation in file units
/// ([`formats::parameter_to_file`]), `identifiability.parameter_names` order.
struct Covariance {
    /// Typed: from identify or a result file as they are, from a pickle
    /// through [`calib::params::Coord::parse`] (`dist.rs`).
    names: Vec<calib::params::Coord>,
    std: Vec<f64>,
    correlation: Vec<Vec<f64>>,
}

impl Covariance {
    /// At full precision, from identify's own output.
    fn of(id: &calib::Identifiability, mm_per_unit: f64) -> Covariance {
        let std = id.coordinates.iter().zip(&id.parameter_std).map(|(c, v)| formats::parameter_to_file(c, *v, mm_per_unit)).collect();
        Covariance { names: id.coordinates.clone(), std, correlation: id.correlation.clone() }
    }

    /// From a result file (its correlations carry 6 decimals).
    fn of_file(f: &ResultFile) -> Option<Covariance> {
        let id = f.identifiability.as_ref()?;
        Some(Covariance { names: id.parameter_names.clone(), std: id.parameter_std.clone(), correlation: id.correlation.clone() })
    }
}

#[pymethods]
impl Calibration {
    /// The result file exactly as `axcal identify --out` writes it.
    fn to_json(&self) -> R<String> {
        io::json::to_string(&self.file).map(|s| s + "\n").map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Reads a result file (JSON) for `robot`.
    #[staticmethod]
    fn from_json_file(py: Python<'_>, path: PathBuf, robot: &Robot) -> R<Calibration> {
        let mut file = lib(py.detach(|| formats::read_result(&path)))?;
        lib(file.fill_derived(axcal::tol::PARALLEL_AXES_DEG))?;
        let cov = Covariance::of_file(&file);
        Ok(Calibration { file, robot: robot.inner.clone(), cov })
    }

    /// The covariance of the fitted coordinates: (names, rows), Σᵢⱼ = σᵢ σⱼ ρᵢⱼ
    /// in file units (axis and target positions in the length unit,
    /// directions in rad, term coefficients in rad or mm per unit of φ);
    /// None for closed-form results, truths and a file whose matrix does not
    /// match its names. Full precision after `identify`; from a result file,
    /// its correlations' 6 decimals.
    fn covariance(&self) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
        let c = self.cov.as_ref()?;
        let n = c.names.len();
        if c.std.len() != n || c.correlation.len() != n || c.correlation.iter().any(|r| r.len() != n) {
            return None;
        }
        // ρ from the upper triangle both ways: exactly symmetric
        let rows = (0..n).map(|i| (0..n).map(|j| c.std[i] * c.std[j] * c.correlation[i.min(j)][i.max(j)]).collect()).collect();
        Some((c.names.iter().map(ToString::to_string).collect(), rows))
    }

    /// Errors on held-out poses (with readings), as `axcal verify`: per point
    /// (pose, target, after, before or NaN), in the length unit; and the
    /// summaries [count, mean, rms, p95, max] after and before (or None).
    #[allow(clippy::type_complexity)]
    fn verify(&self, py: Python<'_>, data: &Dataset) -> R<(Vec<String>, Vec<String>, Vec<f64>, Vec<f64>, [f64; 5], Option<[f64; 5]>)> {
        // the library's verify, as the CLI's: the result's joint-angle terms
        // included (before: the geometric model only)
        let v = lib(py.detach(|| axcal::formats::verify::verify_result(&self.file, &self.robot, &data.inner)))?.verification;
        let k = self.robot.length_unit.to_mm();
        let st = |s: &calib::ErrorStats| [s.count as f64, s.mean / k, s.rms / k, s.p95 / k, s.max / k];
        Ok((
            v.points.iter().map(|p| p.pose.clone()).collect(),
            v.points.iter().map(|p| p.target.clone()).collect(),
            v.points.iter().map(|p| p.after / k).collect(),
            v.points.iter().map(|p| p.before.map_or(f64::NAN, |b| b / k)).collect(),
            st(&v.after),
            v.before.as_ref().map(st),
        ))
    }

    /// Joint values reaching desired base-frame positions under the
    /// calibrated model (as `axcal compensate`, row by row the CLI's steps):
    /// per row the physical joint values (degrees / length unit; NaN when
    /// unreachable), the filtered Cartesian target for a nominal-model
    /// controller, the residual (µm), the position Jacobian's smallest
    /// singular value (length unit per rad) and the status (ok, unreachable,
    /// near-singularity, outside-limits). Seeds: readings per row, or None
    /// for the nominal inverse kinematics from home.
    #[pyo3(signature = (target, points, seeds=None, tol_um=1.0, singular=10.0))]
    #[allow(clippy::type_complexity)]
    fn compensate(
        &self,
        py: Python<'_>,
        target: Vec<String>,
        points: Vec<[f64; 3]>,
        seeds: Option<Vec<Vec<f64>>>,
        tol_um: f64,
        singular: f64,
    ) -> R<(Vec<Vec<f64>>, Vec<[f64; 3]>, Vec<f64>, Vec<f64>, Vec<&'static str>)> {
        let robot = &self.robot;
        let s = robot.length_unit.to_mm();
        let n = robot.joints.len();
        if target.len() != points.len() || seeds.as_ref().is_some_and(|q| q.len() != points.len() || q.iter().any(|r| r.len() != n)) {
            return Err(options_err(format!("compensate: target, points and seeds need one entry per row (seeds {n} values each)")));
        }
        if !(tol_um.is_finite() && tol_um > 0.0 && singular.is_finite() && singular >= 0.0) {
            return Err(options_err(format!("tol_um {tol_um} must be positive and singular {singular} not negative")));
        }
        if robot.nominal.is_none() {
            return Err(options_err("the robot has no [[nominal]] model: compensate needs the controller's nominal model".into()));
        }
        let reg = self.file.registration(robot).ok_or_else(|| {
            py_err(Error::Options("the result holds no nominal registration (identify with a robot that has [[nominal]] rows): compensate needs the base frame".into()))
        })?;
        // the model with the result's joint-angle terms, as the CLI predicts with
        let model = lib(self.file.model_for(robot))?;
        let nan = f64::NAN;
        lib(py.detach(|| {
            let mut out = (vec![], vec![], vec![], vec![], vec![]);
            for (i, (name, p)) in target.iter().zip(&points).enumerate() {
                let t =
                    reg.names.iter().position(|x| x == name).ok_or_else(|| {
                        Error::Options(format!("row {i}: target '{name}' is not in the result ({})", reg.names.join(", ")))
                    })?;
                if p.iter().any(|v| !v.is_finite()) {
                    return Err(Error::Options(format!("row {i}: the position is not finite")));
                }
                let goal = axcal::geom::Vec3::new(p[0], p[1], p[2]) * s;
                let seed = seeds.as_ref().map(|q| {
                    let internal: Vec<f64> = q[i].iter().zip(&robot.joints).map(|(v, k)| k.value_from_file(*v, s)).collect();
                    robot.apply_coupling(&internal)
                });
                let row = calib::compensate_row(&model, &reg, robot, t, name, &goal, seed.as_deref(), tol_um * 1e-3, singular * s);
                match (&row.solution, row.sigma_min) {
                    (Some(c), Some(smin)) => {
                        out.0.push(c.q.iter().zip(&robot.joints).map(|(v, k)| k.value_to_file(*v, s)).collect());
                        out.1.push([c.filtered.x / s, c.filtered.y / s, c.filtered.z / s]);
                        out.2.push(c.residual * 1e3);
                        out.3.push(smin / s);
                    }
                    _ => {
                        out.0.push(vec![nan; n]);
                        out.1.push([nan; 3]);
                        out.2.push(row.residual.map_or(nan, |r| r * 1e3));
                        out.3.push(nan);
                    }
                }
                out.4.push(row.status.name());
            }
            Ok(out)
        }))
    }

    #[getter]
    fn length_unit(&self) -> String {
        self.file.length_unit.clone()
    }
}

/// `identify`: as `axcal identify`, in memory.
/// `terms`: None (the robot file's [[terms]], else none), "none", "auto" or
/// a list as `--terms` takes it; `cv_folds`, `cv_seed` as `--cv-folds`, `--cv-seed`;
/// `drift`, `drift_breaks`, `drift_stiffness` as `--drift` (auto, none or N),
/// `--drift-breaks`, `--drift-stiffness` (the CLI's check: IdentifyOptions::set_drift).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (robot, data, method="chain", terms=None, parallel_deg=None, refuse_moved_home=false, cv_folds=5, cv_seed=1, variance_components=None, drift=None, drift_breaks=None, drift_stiffness=None))]
fn identify(
    py: Python<'_>,
    robot: &Robot,
    data: &Dataset,
    method: &str,
    terms: Option<&str>,
    parallel_deg: Option<f64>,
    refuse_moved_home: bool,
    cv_folds: usize,
    cv_seed: u64,
    variance_components: Option<&str>,
    drift: Option<&str>,
    drift_breaks: Option<&str>,
    drift_stiffness: Option<&str>,
) -> R<Calibration> {
    let method = lib(Method::from_word(method))?;
    let parallel_deg = parallel_deg.unwrap_or(axcal::tol::PARALLEL_AXES_DEG);
    let r = &robot.inner;
    let ds = &data.inner;
    let mut opts = IdentifyOptions { method, parallel_deg, refuse_moved_home, ..Default::default() };
    lib(opts.set_terms(r, terms, cv_folds, cv_seed))?;
    lib(opts.set_drift(drift, drift_breaks, drift_stiffness, r.length_unit.to_mm()))?;
    opts.refine.variance = variance::spec(variance_components, r, ds)?;
    let (file, cov) = lib(py.detach(|| {
        let cal = calib::identify(r, ds, &opts)?;
        let cov = cal.identifiability.as_ref().map(|id| Covariance::of(id, r.length_unit.to_mm()));
        Ok((formats::result_file(&cal, r.length_unit, parallel_deg, ds.has_noise_model(r))?, cov))
    }))?;
    Ok(Calibration { file, robot: r.clone(), cov })
}

/// `plan`: as `axcal plan`, in memory: (plan file text, summary JSON text,
/// the printed report). Options as the CLI's (file units, degrees).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (robot, mode="sweeps", budget=None, criterion="i", seed=1, validation_region="limits", validation_poses=200, iterations=150, candidates=32, plan_file=None))]
fn plan(
    py: Python<'_>,
    robot: &Robot,
    mode: &str,
    budget: Option<usize>,
    criterion: &str,
    seed: u64,
    validation_region: &str,
    validation_poses: usize,
    iterations: usize,
    candidates: usize,
    plan_file: Option<String>,
) -> R<(String, String, String)> {
    let req = axcal::formats::plan::PlanRequest {
        mode: lib(<axcal::plan::Mode as Choice>::from_word(mode))?,
        budget,
        criterion: lib(<axcal::plan::Criterion as Choice>::from_word(criterion))?,
        seed,
        validation_region: validation_region.into(),
        validation_poses,
        iterations,
        candidates,
        plan_file,
    };
    let run = lib(py.detach(|| axcal::formats::plan::run(&robot.inner, &robot.source, &req)))?;
    // The CLI's JSON layout and its finite guard, byte for byte.
    if let Some(field) = io::json::first_non_finite(&run.summary) {
        return Err(options_err(format!("plan summary: {field} is not a finite number")));
    }
    let summary = io::json::to_string(&run.summary).map_err(|e| options_err(format!("plan summary: {e}")))? + "\n";
    Ok((run.csv, summary, run.text))
}

/// `simulate`: as `axcal simulate`, in memory: (robot, data, validation, truth).
#[pyfunction]
#[pyo3(signature = (robot, seed=1, noise=0.0, tracker=None, outliers=0.0, targets=2, target_distance=100.0, poses=20, range_deg=90.0, range_p=100.0, readings=false, validation=20))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    robot: &Robot,
    seed: u64,
    noise: f64,
    tracker: Option<(f64, f64)>,
    outliers: f64,
    targets: usize,
    target_distance: f64,
    poses: usize,
    range_deg: f64,
    range_p: f64,
    readings: bool,
    validation: usize,
) -> R<(Robot, Dataset, Dataset, Calibration)> {
    let r = &robot.inner;
    if r.nominal.is_none() {
        return Err(options_err("simulate needs a robot with a [[nominal]] DH model".into()));
    }
    let args =
        formats::SimulateArgs { seed, noise, tracker, outliers, targets, target_distance, poses, range_deg, range_p, readings, validation };
    let opts = lib(args.options_named(r, axcal::sim::OptionNames::Python))?;
    // The robot and the data as the CLI's files hold them (coordinates to
    // 1e-9 of the length unit), read back by the file readers: identify on
    // these gives exactly what it gives on `axcal simulate`'s files.
    let (robot, data, validation, truth) = lib(py.detach(|| {
        let sim = axcal::sim::simulate(r, &opts);
        let truth = formats::truth_file(&sim)?;
        let robot = formats::parse_robot(&formats::robot_to_toml(&sim.robot), Path::new("robot.toml"))?;
        let reread = |ds: &calib::Dataset, name: &str| {
            formats::parse_measurements(&formats::write_measurements(ds, &sim.robot, ""), Path::new(name), &robot)
        };
        let data = reread(&sim.dataset, "measurements.csv")?;
        let validation = reread(&sim.validation, "validation.csv")?;
        Ok((robot, data, validation, truth))
    }))?;
    Ok((
        Robot { inner: robot.clone(), source: PathBuf::from("simulated robot") },
        Dataset { inner: data, robot: robot.clone() },
        Dataset { inner: validation, robot: robot.clone() },
        Calibration { file: truth, robot, cov: None },
    ))
}

/// One shard's block partials (`partials-I-of-N.json`).
#[pyclass(frozen, module = "axcal._axcal")]
pub struct StudyPart {
    inner: Partials,
}

#[pymethods]
impl StudyPart {
    /// The partials file text, exactly as `axcal study --shard` writes it.
    fn to_json(&self) -> R<String> {
        lib(formats::partials_json(&self.inner))
    }

    /// Parses partials text (`source` names it in errors).
    #[staticmethod]
    #[pyo3(signature = (text, source="<partials>"))]
    fn from_json(text: &str, source: &str) -> R<StudyPart> {
        lib(formats::parse_partials(text, Path::new(source))).map(|inner| StudyPart { inner })
    }

    #[getter]
    fn shard(&self) -> (usize, usize) {
        self.inner.shard
    }

    fn __reduce__(slf: &Bound<'_, Self>) -> R<(Py<PyAny>, (String,))> {
        let from = slf.get_type().getattr("from_json")?.unbind();
        Ok((from, (slf.get().to_json()?,)))
    }

    /// Equal partials files (the same shard, blocks, sums and timings).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> R<bool> {
        match other.cast::<StudyPart>() {
            Ok(o) => Ok(self.to_json()? == o.get().to_json()?),
            Err(_) => Ok(false),
        }
    }
}

/// Runs a study (or one shard of it): the configuration as a study file
/// path or as JSON of its fields (with `robot_file` relative to `base`).
/// `progress(done, total)` is called from worker threads (with the GIL),
/// at most about once per percent.
#[pyfunction]
#[pyo3(signature = (path=None, json=None, base=".", shard=(0, 1), threads=None, progress=None))]
fn study_run(
    py: Python<'_>,
    path: Option<PathBuf>,
    json: Option<String>,
    base: &str,
    shard: (usize, usize),
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> R<StudyPart> {
    let (cfg, robot) = match (path, json) {
        (Some(p), None) => lib(formats::read_study_config(&p))?,
        (None, Some(j)) => lib(formats::parse_study_config_json(&j, Path::new("<study config>"), Path::new(base)))?,
        _ => return Err(options_err("study: give a study file path or a configuration, not both".into())),
    };
    if shard.1 == 0 || shard.0 >= shard.1 {
        return Err(options_err(format!("--shard '{}/{}': use I/N with 0 ≤ I < N", shard.0, shard.1)));
    }
    if let Some(t) = threads {
        axcal::limits::check_count(t, (1, axcal::limits::MAX_THREADS), "threads").map_err(options_err)?;
    }
    let total = study::shard_trials(&cfg, shard);
    let step = (total / 100).max(1);
    // Every `step`-th trial is reported, in increasing order: one report at
    // a time (a callback may let the GIL go; a report that finds another in
    // progress is dropped rather than waited for), older ones dropped; the
    // last, (total, total), is made after the run if it was not.
    let reported: Mutex<usize> = Mutex::new(0);
    let failed: Mutex<Option<PyErr>> = Mutex::new(None);
    let report = |done: usize| {
        let Some(cb) = &progress else { return };
        if done % step != 0 && done != total {
            return;
        }
        Python::attach(|py| {
            let Ok(mut last) = reported.try_lock() else { return };
            if done <= *last {
                return;
            }
            *last = done;
            if let Err(e) = cb.call1(py, (done, total)) {
                failed.lock().expect("lock").get_or_insert(e);
            }
        });
    };
    let parts = py.detach(|| match threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build()
            .map_err(|e| Error::Options(e.to_string()))?
            .install(|| study::run(&cfg, robot.as_ref(), shard, &report)),
        None => study::run(&cfg, robot.as_ref(), shard, &report),
    });
    if let Some(e) = failed.into_inner().expect("lock") {
        return Err(e);
    }
    let parts = lib(parts)?;
    if let Some(cb) = &progress {
        if *reported.lock().expect("lock") < total {
            cb.call1(py, (total, total))?;
        }
    }
    Ok(StudyPart { inner: parts })
}

/// Merges the partials of one study into its table: (study.csv, study.md),
/// the same bytes as one unsharded `axcal study` run.
#[pyfunction]
fn study_merge(py: Python<'_>, parts: Vec<Py<StudyPart>>) -> R<(String, String)> {
    let inner: Vec<Partials> = parts.iter().map(|p| p.get().inner.clone()).collect();
    let table = lib(py.detach(|| formats::merge_partials(&inner)))?;
    Ok((table.csv(), table.markdown()))
}

/// Names of the built-in robots.
#[pyfunction]
fn presets() -> Vec<&'static str> {
    axcal::sim::presets::NAMES.to_vec()
}

#[pymodule]
fn _axcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Robot>()?;
    m.add_class::<Dataset>()?;
    m.add_class::<Calibration>()?;
    m.add_class::<StudyPart>()?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(study_run, m)?)?;
    m.add_function(wrap_pyfunction!(study_merge, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    dist::register(m)?;
    m.add_function(wrap_pyfunction!(handover::run_cli, m)?)?;
    iso::register(m)?;
    parity::register(m)?;
    models::register(m)?;
    variance::register(m)?;
    Ok(())
}
