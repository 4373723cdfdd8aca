//! A plan's files: `plan.csv` (the measurement file's layout, x/y/z
//! predicted, written by the one measurement writer) and the summary (JSON,
//! and the text printed).

use crate::formats::measurements::{write_measurements_styled, Style};
use crate::kin::JointKind;
use crate::plan::{design_dataset, Design, Prediction, Setup, WEAK_INFLATION};
use serde_json::{json, Value};
use std::fmt::Write as _;

/// `plan.csv`: one row per pose and visible target, poses in measuring
/// order; x/y/z predicted at the nominal model in the robot's base frame;
/// q1..qN the joint values to command (degrees / length unit), in every
/// mode (without readings too: they say where to move); the sweep column
/// always (empty for free poses). 6 decimals.
pub fn plan_csv(setup: &Setup, d: &Design, comment: &str) -> String {
    // the design's own dataset (tracker-centred), moved to the base frame, every pose with its q
    let (mut ds, _) = design_dataset(setup, d);
    for (pose, dp) in ds.poses.iter_mut().zip(&d.poses) {
        pose.q = Some(dp.q.clone());
        for pt in pose.points.iter_mut().flatten() {
            pt.pos += setup.tracker_in_base;
        }
    }
    ds.has_readings = true;
    write_measurements_styled(&ds, &setup.robot, comment, Style { decimals: Some((6, 6)), sweep_column: true })
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The predicted figures as JSON (lengths in the robot's unit, angles µrad
/// for axis directions, degrees for DH angles).
pub fn prediction_json(setup: &Setup, p: &Prediction) -> Value {
    let s = setup.robot.length_unit.to_mm();
    let axes: Vec<Value> = p
        .axes
        .iter()
        .enumerate()
        .map(|(j, a)| {
            json!({"joint": j + 1, "kind": setup.robot.joints[j].letter(),
                   "direction_std_urad": a.direction.map(|v| v * 1e6), "point_std": a.point.map(|v| v / s)})
        })
        .collect();
    let targets: serde_json::Map<String, Value> =
        setup.names.iter().zip(&p.targets).map(|(n, t)| (n.clone(), json!([t.x / s, t.y / s, t.z / s]))).collect();
    let dh: Vec<Value> = p
        .dh
        .iter()
        .enumerate()
        .map(|(j, r)| {
            let mut v = json!({"joint": j + 1, "theta": r.theta.to_degrees(), "d": r.d / s, "a": r.a / s, "alpha": r.alpha.to_degrees()});
            if let Some(b) = r.beta {
                v["beta"] = json!(b.to_degrees());
            }
            v
        })
        .collect();
    let params: Vec<Value> = p
        .params
        .iter()
        .map(|q| {
            // plan's coordinates are lengths (mm) or axis tilts (rad)
            let (unit_scale, unit) = if q.coord.is_length() { (1.0 / s, setup.robot.length_unit.name()) } else { (1e6, "urad") };
            json!({"name": q.coord.to_string(), "sigma": num(q.sigma * unit_scale), "unit": unit,
                   "inflation": num(q.inflation), "status": if !q.sigma.is_finite() { "unidentifiable" } else if q.inflation > WEAK_INFLATION { "weak" } else { "identifiable" }})
        })
        .collect();
    json!({
        "identifiable": p.identifiable,
        "unidentifiable": p.unidentifiable,
        "poses": p.poses,
        "points": p.points,
        "validation_rms": num(p.validation_rms / s),
        "validation_p95": num(p.validation_p95 / s),
        "axes": axes,
        "targets_std": targets,
        "dh_std": dh,
        "condition_number": num(p.condition_number),
        "parameters": params,
    })
}

/// The printed summary of one prediction.
pub fn prediction_text(setup: &Setup, title: &str, p: &Prediction) -> String {
    let s = setup.robot.length_unit.to_mm();
    let u = setup.robot.length_unit.name();
    let mut t = String::new();
    let _ = writeln!(t, "{title}: {} poses, {} points", p.poses, p.points);
    if !p.identifiable {
        let _ = writeln!(t, "  cannot identify: {}", p.unidentifiable.join("; "));
        return t;
    }
    let _ = writeln!(
        t,
        "  predicted position error over the validation region: RMS {:.4} {u}, p95 {:.4} {u}",
        p.validation_rms / s,
        p.validation_p95 / s
    );
    let _ = writeln!(t, "  axis   1σ direction (µrad)   1σ position ({u})");
    for (j, a) in p.axes.iter().enumerate() {
        let pos = match (setup.robot.joints[j], a.point) {
            (JointKind::Revolute, Some(v)) => format!("{:.5}", v / s),
            _ => "-".into(),
        };
        let _ = writeln!(t, "  {:>4}   {:>20.3}   {:>16}", j + 1, a.direction.unwrap_or(f64::NAN) * 1e6, pos);
    }
    for (n, v) in setup.names.iter().zip(&p.targets) {
        let _ = writeln!(t, "  target {n}: 1σ x {:.5}, y {:.5}, z {:.5} {u}", v.x / s, v.y / s, v.z / s);
    }
    let weak: Vec<String> = p.params.iter().filter(|q| q.inflation > WEAK_INFLATION).map(|q| q.coord.to_string()).collect();
    let _ = writeln!(
        t,
        "  identifiability: every parameter identifiable (condition number {:.3e}){}",
        p.condition_number,
        if weak.is_empty() { String::new() } else { format!("; weak (σ inflated > 10× by correlation): {}", weak.join(", ")) }
    );
    t
}
