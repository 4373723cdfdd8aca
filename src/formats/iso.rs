//! The ISO 9283 runs that `axcal iso9283 plan|evaluate` and Python's
//! `axcal.iso9283_plan|iso9283_evaluate` both make (docs/iso9283.md): the
//! cube and centre arguments, the result checked against the robot with
//! its registration, and the output text (the test file, the evaluation
//! document with the writer's finite guard), so the two callers are glue.

use super::result::{NoBaseFrame, ResultFile};
use crate::calib::{Dataset, Model, Registration, Robot};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::iso9283::evaluate::{commanded_from_plan, evaluate_all, Calibrated, EvalOptions, ModelCovariance};
use crate::iso9283::plan::{plan, test_file, CubeSpec, Plan, PlanOptions, PoseOrientation};
use std::path::{Path, PathBuf};

/// The cube argument: `auto` or a positive finite edge in the length unit (`k` mm per unit).
pub fn parse_cube(s: &str, k: f64) -> Result<CubeSpec> {
    match s.trim() {
        "auto" => Ok(CubeSpec::Auto),
        t => match t.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(CubeSpec::Edge(v * k)),
            _ => Err(Error::Options(format!("cube '{}': give an edge length (a positive number) or auto", crate::error::cut(s, 40)))),
        },
    }
}

/// The centre argument: `x,y,z` in the base frame (length unit), three finite numbers.
pub fn parse_centre(s: &str, k: f64) -> Result<Vec3> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<Vec<_>>>()
        .filter(|v| v.len() == 3)
        .ok_or_else(|| Error::Options(format!("centre '{}': give x,y,z (three finite numbers)", crate::error::cut(s, 40))))?;
    Ok(Vec3::new(v[0], v[1], v[2]) * k)
}

/// A result for a robot: its calibrated model and the nominal registration
/// (the base frame) or why there is none ([`ResultFile::registration_for`]),
/// and where it came from.
pub struct CalibratedResult {
    pub model: Model,
    pub registration: std::result::Result<Registration, NoBaseFrame>,
    /// The result file (None: given in memory).
    pub path: Option<PathBuf>,
    /// The result's covariance of the model's coordinates (None: the result has none).
    pub covariance: Option<ModelCovariance>,
}

/// Checks `file` against `robot` (as every command's `--result`) and builds its model.
pub fn calibrated(file: &ResultFile, robot: &Robot, result_path: Option<&Path>, robot_path: &Path) -> Result<CalibratedResult> {
    file.check_robot(robot, result_path.unwrap_or(robot_path), robot_path)?;
    let model = file.model_for(robot)?;
    let covariance = file.identifiability.as_ref().and_then(|i| {
        // the file's σ of lengths is in its length unit; the covariance is formed in mm and rad
        let std = file.parameter_std_internal()?;
        ModelCovariance::from_parts(&model, &i.parameter_names, &std, &i.correlation)
    });
    Ok(CalibratedResult { model, registration: file.registration_for(robot), path: result_path.map(Path::to_path_buf), covariance })
}

/// The orientation argument: `rx,ry,rz` (degrees, fixed axes, R = Rz(rz)
/// Ry(ry) Rx(rx), as a pose file's; each within [−360, 360]) of the tool
/// `tool` (a `[[tool]]` of the robot file; None: the TCP target's point with
/// the flange's axes).
pub fn parse_orientation(s: &str, tool: Option<&str>, robot: &Robot) -> Result<PoseOrientation> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().ok().filter(|v| v.is_finite() && v.abs() <= 360.0))
        .collect::<Option<Vec<_>>>()
        .filter(|v| v.len() == 3)
        .ok_or_else(|| {
            Error::Options(format!(
                "orientation '{}': give rx,ry,rz in degrees (three finite numbers within ±360; R = Rz(rz) Ry(ry) Rx(rx), base frame)",
                crate::error::cut(s, 40)
            ))
        })?;
    let tool = match tool {
        None => None,
        Some(name) => Some(robot.tools.iter().find(|t| t.name == name).cloned().ok_or_else(|| {
            let known: Vec<&str> = robot.tools.iter().map(|t| t.name.as_str()).collect();
            Error::Options(format!(
                "tool '{}' is not a [[tool]] of the robot file ({})",
                crate::error::cut(name, 40),
                if known.is_empty() { "it has none".to_string() } else { known.join(", ") }
            ))
        })?),
    };
    let [rx, ry, rz] = [v[0], v[1], v[2]].map(f64::to_radians);
    Ok(PoseOrientation { tool, rotation: crate::calib::compensate_pose::rotation_from_rpy(rx, ry, rz) })
}

/// A planned test: the plan, the test file's text (what `--out` writes), and
/// per pose the joint values to command and the nominal IK's, in file units.
pub struct PlanRun {
    pub plan: Plan,
    pub csv: String,
    pub q: Vec<Vec<f64>>,
    pub q_nominal: Vec<Vec<f64>>,
}

/// `iso9283 plan`: with a result, planning needs its registration (the base frame).
pub fn run_plan(robot: &Robot, robot_path: &Path, result: Option<&CalibratedResult>, o: &PlanOptions) -> Result<PlanRun> {
    let k = robot.length_unit.to_mm();
    let reg = match result {
        // the registration is to the nominal model: a robot file without one is blamed, not the result (campaign seed 17)
        Some(r) => Some(
            r.registration
                .as_ref()
                .map_err(|e| e.refusal(robot_path, r.path.as_deref(), "iso9283 plan with a result needs the base frame"))?,
        ),
        None => None,
    };
    let model = result.map(|r| &r.model);
    let p = plan(robot, robot_path, model.zip(reg), o)?;
    let csv = test_file(&p, robot, model, k);
    let to_file = |q: &[f64]| -> Vec<f64> {
        let r = robot.readings_from_physical(q).unwrap_or_else(|| q.to_vec());
        r.iter().zip(&robot.joints).map(|(v, kind)| kind.value_to_file(*v, k)).collect()
    };
    let q = p.poses.iter().map(|x| to_file(x.calibrated.as_ref().map_or(&x.q_nominal, |c| &c.0))).collect();
    let q_nominal = p.poses.iter().map(|x| to_file(&x.q_nominal)).collect();
    Ok(PlanRun { plan: p, csv, q, q_nominal })
}

/// `iso9283 evaluate`: the document and its text (what `--out` writes:
/// refused when a number is not finite, as every JSON output).
pub fn run_evaluate(
    robot: &Robot,
    ds: &Dataset,
    result: Option<&CalibratedResult>,
    commanded: Option<&Dataset>,
    o: &EvalOptions,
) -> Result<(serde_json::Value, String)> {
    if o.drift_cycles < 2 {
        return Err(Error::Options(format!("drift cycles {}: a group needs at least 2 cycles (RP)", o.drift_cycles)));
    }
    if o.drift_cycles > crate::limits::MAX_ISO_CYCLES {
        return Err(Error::Options(format!(
            "drift cycles {}: a group has at most {} cycles (the most of an ISO test)",
            o.drift_cycles,
            crate::limits::MAX_ISO_CYCLES
        )));
    }
    let commanded = commanded.map(commanded_from_plan).transpose()?;
    let cal = result.map(|r| Calibrated { model: &r.model, registration: r.registration.as_ref().ok(), covariance: r.covariance.as_ref() });
    let doc = evaluate_all(robot, ds, cal, commanded.as_deref(), o)?;
    if let Some(field) = crate::io::json::first_non_finite(&doc) {
        return Err(Error::Degenerate(format!(
            "refusing to write the evaluation: {field} is not a finite number (the data or the geometry is degenerate)"
        )));
    }
    let text = crate::io::json::to_string(&doc).map_err(|e| Error::Options(format!("iso9283 evaluation: {e}")))? + "\n";
    Ok((doc, text))
}
