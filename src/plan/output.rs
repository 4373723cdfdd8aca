//! A plan's files: `plan.csv` (the measurement file's layout, x/y/z
//! predicted) and the summary (JSON, and the text printed).

use super::{Design, Prediction, Setup};
use crate::kin::JointKind;
use serde_json::{json, Value};
use std::fmt::Write as _;

/// `plan.csv`: one row per pose and visible target, poses in measuring
/// order; x/y/z predicted at the nominal model in the robot's base frame;
/// q1..qN the joint values to command (degrees / length unit).
pub fn plan_csv(setup: &Setup, d: &Design, comment: &str) -> String {
    let s = setup.robot.length_unit.to_mm();
    let n = setup.joints();
    let mut out = String::new();
    for l in comment.lines() {
        let _ = writeln!(out, "# {l}");
    }
    let qs: Vec<String> = (1..=n).map(|j| format!("q{j}")).collect();
    let _ = writeln!(out, "pose,joint,sweep,target,x,y,z,{}", qs.join(","));
    for (i, p) in d.poses.iter().enumerate() {
        let pts = setup.predict(&p.q);
        let q: Vec<String> = p.q.iter().zip(&setup.robot.joints).map(|(v, k)| format!("{:.6}", k.value_to_file(*v, s))).collect();
        for (t, pt) in pts.iter().enumerate() {
            if !p.visible[t] {
                continue;
            }
            let b = (pt + setup.tracker_in_base) / s;
            let sweep = p.sweep.map_or(String::new(), |w| format!("s{}", w + 1));
            let _ =
                writeln!(out, "p{:04},{},{},{},{:.6},{:.6},{:.6},{}", i + 1, p.joint, sweep, setup.names[t], b.x, b.y, b.z, q.join(","));
        }
    }
    out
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
                   "inflation": num(q.inflation), "status": if !q.sigma.is_finite() { "unidentifiable" } else if q.inflation > super::WEAK_INFLATION { "weak" } else { "identifiable" }})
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
    let weak: Vec<String> = p.params.iter().filter(|q| q.inflation > super::WEAK_INFLATION).map(|q| q.coord.to_string()).collect();
    let _ = writeln!(
        t,
        "  identifiability: every parameter identifiable (condition number {:.3e}){}",
        p.condition_number,
        if weak.is_empty() { String::new() } else { format!("; weak (σ inflated > 10× by correlation): {}", weak.join(", ")) }
    );
    t
}
