//! ISO 9283 acceptance (#26 item 5): `iso9283_plan` and `iso9283_evaluate`
//! call axcal::formats::iso::run_plan / run_evaluate, the functions
//! `axcal iso9283 plan|evaluate` call (src/cli/iso9283.rs), with the same
//! argument parsing and result checks; the figures also handed back as
//! plain lists that the Python package turns into numpy arrays, and
//! `iso9283_write` writes an output as the CLI does (never an input).

use super::{lib, options_err, Calibration, Dataset, Robot, R};
use axcal::calib;
use axcal::formats;
use axcal::formats::iso::{calibrated, parse_centre, parse_cube, parse_orientation, run_evaluate, run_plan, CalibratedResult};
use axcal::io;
use axcal::iso9283::evaluate::{EvalOptions, McOptions};
use axcal::iso9283::plan::{CubeSpec, PlanOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The result for `robot`: a path (read and checked as the CLI's `--result`) or a `Calibration`.
fn result_for(py: Python<'_>, robot: &Robot, result: Option<&Bound<'_, PyAny>>) -> R<Option<CalibratedResult>> {
    let Some(r) = result else { return Ok(None) };
    if let Ok(c) = r.cast::<Calibration>() {
        return lib(calibrated(&c.get().file, &robot.inner, None, &robot.source)).map(Some);
    }
    let p: PathBuf = r.extract().map_err(|_| options_err("result: give a result file path or a Calibration".into()))?;
    lib(py.detach(|| formats::read_result(&p).and_then(|f| calibrated(&f, &robot.inner, Some(&p), &robot.source)))).map(Some)
}

/// The input files an output must not overwrite: the robot file, its URDF, and the others given.
fn inputs(robot: &Robot, more: &[Option<PathBuf>]) -> Vec<String> {
    let mut v = vec![robot.source.display().to_string()];
    v.extend(robot.inner.nominal_urdf.iter().map(|u| u.display().to_string()));
    v.extend(more.iter().flatten().map(|p| p.display().to_string()));
    v
}

/// `iso9283 plan`, as `axcal iso9283 plan`. `cube`: "auto", an edge string
/// or number (length unit); `centre`: "x,y,z" or three numbers (base
/// frame). A dict: the test file text (`csv`), the cube, per pose the
/// commanded TCP position, the joint values to command and the nominal
/// IK's (file units), with a result the filtered target and the
/// calibrated IK's residual, and `inputs` (the files `.write` refuses).
#[pyfunction]
#[pyo3(signature = (robot, result=None, cube=None, centre=None, cycles=30, tcp=None, orientation=None, tool=None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of axcal.iso9283_plan, one each
fn iso9283_plan<'py>(
    py: Python<'py>,
    robot: &Robot,
    result: Option<&Bound<'py, PyAny>>,
    cube: Option<&Bound<'py, PyAny>>,
    centre: Option<&Bound<'py, PyAny>>,
    cycles: i64,
    tcp: Option<String>,
    orientation: Option<String>,
    tool: Option<String>,
) -> R<Bound<'py, PyDict>> {
    let r = &robot.inner;
    let k = r.length_unit.to_mm();
    let cube = match cube {
        None => CubeSpec::Auto,
        Some(c) => match c.extract::<String>() {
            Ok(s) => lib(parse_cube(&s, k))?,
            Err(_) => match c.extract::<f64>() {
                Ok(v) => lib(parse_cube(&format!("{v}"), k))?,
                Err(_) => return Err(options_err("cube: give an edge length or 'auto'".into())),
            },
        },
    };
    let centre = match centre {
        None => None,
        Some(c) => Some(match c.extract::<String>() {
            Ok(s) => lib(parse_centre(&s, k))?,
            Err(_) => {
                let v: Vec<f64> = c.extract().map_err(|_| options_err("centre: give x, y, z (three finite numbers)".into()))?;
                let s: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
                lib(parse_centre(&s.join(","), k))?
            }
        }),
    };
    if cycles < 2 {
        return Err(options_err(format!("cycles={cycles}: repeatability needs at least 2 (the standard's 30)")));
    }
    if cycles as u64 > axcal::limits::MAX_ISO_CYCLES as u64 {
        return Err(options_err(format!(
            "cycles={cycles}: at most {} (five poses a cycle, the most poses simulate takes; the standard's 30)",
            axcal::limits::MAX_ISO_CYCLES
        )));
    }
    let res = result_for(py, robot, result)?;
    if tool.is_some() && orientation.is_none() {
        return Err(options_err("tool= is given without orientation=".into()));
    }
    let orientation = orientation.as_deref().map(|s| lib(parse_orientation(s, tool.as_deref(), r))).transpose()?;
    let o = PlanOptions { cube, centre, cycles: cycles as usize, tcp, orientation };
    let run = lib(py.detach(|| run_plan(r, &robot.source, res.as_ref(), &o)))?;
    let p = &run.plan;
    let xyz = |v: &axcal::geom::Vec3| [v.x / k, v.y / k, v.z / k];
    let d = PyDict::new(py);
    d.set_item("csv", run.csv.clone())?;
    d.set_item("edge", p.cube.edge / k)?;
    d.set_item("centre", xyz(&p.cube.centre))?;
    d.set_item("cycles", p.cycles)?;
    d.set_item("tcp", p.targets[p.tcp].0.clone())?;
    d.set_item("checks", p.checks.clone())?;
    d.set_item("not_checked", p.not_checked.clone())?;
    d.set_item("in_tracker_frame", p.in_tracker_frame)?;
    d.set_item("positions", p.poses.iter().map(|q| xyz(&q.position)).collect::<Vec<_>>())?;
    d.set_item("q", run.q.clone())?;
    d.set_item("q_nominal", run.q_nominal.clone())?;
    let cal: Option<Vec<_>> = p.poses.iter().map(|q| q.calibrated.as_ref().map(|c| (xyz(&c.1), c.2 / k))).collect();
    d.set_item("filtered", cal.as_ref().map(|v| v.iter().map(|c| c.0).collect::<Vec<_>>()))?;
    d.set_item("ik_residual", cal.as_ref().map(|v| v.iter().map(|c| c.1).collect::<Vec<_>>()))?;
    d.set_item("length_unit", r.length_unit.name())?;
    d.set_item("inputs", inputs(robot, &[res.as_ref().and_then(|x| x.path.clone())]))?;
    Ok(d)
}

/// `iso9283 evaluate`, as `axcal iso9283 evaluate`: the document `--out`
/// writes (text, with its trailing newline), the input files, and per model
/// the per-pose figures taken from that same document.
#[pyfunction]
#[pyo3(signature = (robot, measurements, result=None, commanded=None, seed=9283, drift_cycles=10))]
fn iso9283_evaluate(
    py: Python<'_>,
    robot: &Robot,
    measurements: &Bound<'_, PyAny>,
    result: Option<&Bound<'_, PyAny>>,
    commanded: Option<PathBuf>,
    seed: u64,
    drift_cycles: usize,
) -> R<(String, Vec<String>)> {
    let r = &robot.inner;
    let (ds, mpath): (calib::Dataset, Option<PathBuf>) = match measurements.cast::<Dataset>() {
        Ok(d) => (d.get().inner.clone(), None),
        Err(_) => {
            let p: PathBuf =
                measurements.extract().map_err(|_| options_err("measurements: give a points file path or a Dataset".into()))?;
            let o = formats::import::ImportOptions::default();
            (lib(py.detach(|| formats::import::read_points(&p, r, &o)))?, Some(p))
        }
    };
    let cmd = match &commanded {
        Some(p) => Some(lib(py.detach(|| formats::read_measurements(p, r)))?),
        None => None,
    };
    let res = result_for(py, robot, result)?;
    let o = EvalOptions { mc: McOptions { seed, ..McOptions::default() }, drift_cycles };
    let (_, text) = lib(py.detach(|| run_evaluate(r, &ds, res.as_ref(), cmd.as_ref(), &o)))?;
    Ok((text, inputs(robot, &[mpath, res.and_then(|x| x.path), commanded])))
}

/// Writes `text` to `path` atomically, refusing an input (`inputs`), as the CLI's `--out`.
#[pyfunction]
fn iso9283_write(py: Python<'_>, path: PathBuf, text: String, inputs: Vec<PathBuf>) -> R<()> {
    let ins: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
    lib(py.detach(|| super::cli::check_not_input(&path, &ins).and_then(|_| io::write_atomic(&path, text.as_bytes()))))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(iso9283_plan, m)?)?;
    m.add_function(wrap_pyfunction!(iso9283_evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(iso9283_write, m)?)?;
    Ok(())
}
