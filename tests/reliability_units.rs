//! #25 review: a result in mm checked against the same robot's file in m.
//! Until af2698d verify's parameter covariance read the result's lengths in
//! the robot file's unit, so its σs were 1000 times off in exactly this
//! case, which no test ran. Here the mm result is verified against the
//! robot and validation points in metres (the same numbers / 1000): every
//! point's error and the error/σ ratio with the parameter covariance must
//! be the all-mm run's to 1e-9 relative. The same for `iso9283 evaluate
//! --result`: every length, σ and prediction of both models' pose entries.

mod common;
use common::fixture;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-rel-units-{}-{name}", std::process::id()))
}

fn run_ok(args: &[&str]) {
    let o = common::axcal(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The example robot in metres: `length_unit` and every `d`, `a` / 1000.
fn robot_in_m(d: &Path) -> PathBuf {
    let text = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    assert!(text.contains("length_unit = \"mm\""));
    let mut lengths = 0;
    let out: Vec<String> = text
        .lines()
        .map(|l| match l.split_once(" = ") {
            Some((k, v)) if k == "d" || k == "a" => {
                lengths += 1;
                format!("{k} = {}", v.parse::<f64>().unwrap() / 1000.0)
            }
            Some(("length_unit", _)) => "length_unit = \"m\"".into(),
            _ => l.to_string(),
        })
        .collect();
    assert_eq!(lengths, 12, "every d and a of the six joints");
    let p = d.join("robot_m.toml");
    std::fs::write(&p, out.join("\n") + "\n").unwrap();
    p
}

/// A measurement file in metres: x, y, z / 1000 (joint readings in degrees unchanged).
fn points_in_m(src: &str, d: &Path, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(src).unwrap();
    let mut out = String::new();
    let mut cols = None;
    for l in text.lines() {
        if l.starts_with('#') || l.trim().is_empty() {
        } else if cols.is_none() {
            let h: Vec<&str> = l.split(',').collect();
            cols = Some(["x", "y", "z"].map(|c| h.iter().position(|x| *x == c).unwrap()));
        } else {
            let mut f: Vec<String> = l.split(',').map(str::to_owned).collect();
            for c in cols.unwrap() {
                f[c] = format!("{}", f[c].parse::<f64>().unwrap() / 1000.0);
            }
            out.push_str(&f.join(","));
            out.push('\n');
            continue;
        }
        out.push_str(l);
        out.push('\n');
    }
    let p = d.join(name);
    std::fs::write(&p, out).unwrap();
    p
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn a_result_in_mm_verifies_against_the_robot_in_m_as_in_mm() {
    let d = tmp("verify");
    let (robot, meas, val) =
        (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"), fixture("example-readings/validation.csv"));
    let res = d.join("r.json");
    // variance components: verify's error/σ ratio with the parameter covariance
    run_ok(&[
        "identify",
        "--robot",
        &robot,
        "--measurements",
        &meas,
        "--out",
        res.to_str().unwrap(),
        "--quiet",
        "--variance-components",
        "auto",
    ]);
    assert_eq!(json(&res)["length_unit"], "mm");
    let (rm, vm) = (robot_in_m(&d), points_in_m(&val, &d, "validation_m.csv"));
    let (a, b) = (d.join("v_mm.json"), d.join("v_m.json"));
    run_ok(&["verify", "--robot", &robot, "--result", res.to_str().unwrap(), "--measurements", &val, "--out", a.to_str().unwrap()]);
    run_ok(&[
        "verify",
        "--robot",
        rm.to_str().unwrap(),
        "--result",
        res.to_str().unwrap(),
        "--measurements",
        vm.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]);
    let (a, b) = (json(&a), json(&b));
    assert_eq!((a["length_unit"].as_str(), b["length_unit"].as_str()), (Some("mm"), Some("m")));
    let (na, nb) = (&a["noise_ratio"], &b["noise_ratio"]);
    assert_eq!(na["with_parameter_covariance"], true, "{na}");
    assert_eq!(nb["with_parameter_covariance"], true, "{nb}");
    for k in ["rms_error_over_sigma", "noise_only"] {
        let (x, y) = (na[k].as_f64().unwrap(), nb[k].as_f64().unwrap());
        assert!(rel(x, y) <= 1e-9, "{k}: {x} (all mm) vs {y} (robot in m)");
    }
    // the ratio with the parameter covariance differs from the noise alone:
    // the σs are in it (1000 times off they were not: ratio = noise only)
    let (with, alone) = (na["rms_error_over_sigma"].as_f64().unwrap(), na["noise_only"].as_f64().unwrap());
    assert!(rel(with, alone) > 0.01, "{with} vs {alone}");
    let (pa, pb) = (a["points"].as_array().unwrap(), b["points"].as_array().unwrap());
    assert_eq!(pa.len(), pb.len());
    assert!(!pa.is_empty());
    for (p, q) in pa.iter().zip(pb) {
        assert_eq!((&p["pose"], &p["target"]), (&q["pose"], &q["target"]));
        for k in ["after", "before"] {
            let (x, y) = (p[k].as_f64().unwrap(), q[k].as_f64().unwrap() * 1000.0);
            assert!(rel(x, y) <= 1e-9, "{} {}: {k} {x} mm vs {y} mm", p["pose"], p["target"]);
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Every length of an iso9283 evaluation's pose entry that scales with the unit,
/// by name: each quoted value and its u and U, the RP's parts, the commanded
/// position (the calibrated model's prediction) and the barycentre; and the
/// model variance of the AP budget (a length squared).
fn iso_lengths(p: &serde_json::Value) -> Vec<(String, f64, i32)> {
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"));
    let mut out = Vec::new();
    for k in ["value", "u", "U"] {
        out.push((format!("ap.{k}"), f(&p["ap"][k]), 1));
        for (i, c) in p["ap_xyz"].as_array().unwrap().iter().enumerate() {
            out.push((format!("ap_xyz[{i}].{k}"), f(&c[k]), 1));
        }
    }
    for k in ["value", "l_mean", "s_l", "u", "U"] {
        out.push((format!("rp.{k}"), f(&p["rp"][k]), 1));
    }
    for (i, x) in p["rp"]["interval95"].as_array().unwrap().iter().enumerate() {
        out.push((format!("rp.interval95[{i}]"), f(x), 1));
    }
    for k in ["commanded", "barycentre"] {
        for (i, x) in p[k].as_array().unwrap().iter().enumerate() {
            out.push((format!("{k}[{i}]"), f(x), 1));
        }
    }
    if let Some(v) = p["ap_budget"]["model_variance"].as_f64() {
        out.push(("ap_budget.model_variance".into(), v, 2));
    }
    out
}

#[test]
fn iso9283_evaluate_with_a_result_in_mm_against_the_robot_in_m_is_the_all_mm_run() {
    let d = tmp("iso");
    let robot = fixture("example-readings/robot.toml");
    let s = |n: &str| d.join(n).to_str().unwrap().to_owned();
    run_ok(&["iso9283", "plan", "--robot", &robot, "--cube", "400", "--out", &s("test.csv")]);
    run_ok(&["simulate", "--robot", &robot, "--seed", "3", "--iso", &s("test.csv"), "--repeatability", "0.02", "--out-dir", &s("sim")]);
    // the result identified on the same simulated cell (its tracker frame is the ISO run's)
    let res = s("r.json");
    run_ok(&[
        "identify",
        "--robot",
        &robot,
        "--measurements",
        &s("sim/measurements.csv"),
        "--out",
        &res,
        "--quiet",
        "--variance-components",
        "auto",
    ]);
    assert_eq!(json(Path::new(&res))["length_unit"], "mm");
    let (rm, im) = (robot_in_m(&d), points_in_m(&s("sim/iso.csv"), &d, "iso_m.csv"));
    let (a, b) = (d.join("iso_mm.json"), d.join("iso_m.json"));
    run_ok(&[
        "iso9283",
        "evaluate",
        "--robot",
        &robot,
        "--measurements",
        &s("sim/iso.csv"),
        "--result",
        &res,
        "--out",
        a.to_str().unwrap(),
    ]);
    run_ok(&[
        "iso9283",
        "evaluate",
        "--robot",
        rm.to_str().unwrap(),
        "--measurements",
        im.to_str().unwrap(),
        "--result",
        &res,
        "--out",
        b.to_str().unwrap(),
    ]);
    let (a, b) = (json(&a), json(&b));
    assert_eq!((a["length_unit"].as_str(), b["length_unit"].as_str()), (Some("mm"), Some("m")));
    let (ma, mb) = (a["models"].as_array().unwrap(), b["models"].as_array().unwrap());
    let names = |m: &[serde_json::Value]| m.iter().map(|x| x["model"].as_str().unwrap().to_owned()).collect::<Vec<_>>();
    assert_eq!(names(ma), ["nominal", "calibrated"]);
    assert_eq!(names(ma), names(mb));
    let (mut checked, mut worst) = (0, 0.0f64);
    for (x, y) in ma.iter().zip(mb) {
        let (pa, pb) = (x["poses"].as_array().unwrap(), y["poses"].as_array().unwrap());
        assert_eq!(pa.len(), pb.len());
        assert!(!pa.is_empty());
        for (p, q) in pa.iter().zip(pb) {
            assert_eq!((&p["pose"], &p["target"]), (&q["pose"], &q["target"]));
            // a length near zero (one AP component) is compared on the scale of its pose's AP
            let scale = p["ap"]["value"].as_f64().unwrap();
            for ((k, u, e), (_, v, _)) in iso_lengths(p).into_iter().zip(iso_lengths(q)) {
                let (v, s) = (v * 1000f64.powi(e), scale.powi(e));
                let dev = (u - v).abs() / u.abs().max(v.abs()).max(s);
                assert!(dev <= 1e-9, "{} {} {} {k}: {u} (all mm) vs {v} (m run, in mm)", x["model"], p["pose"], p["target"]);
                (checked, worst) = (checked + 1, worst.max(dev));
            }
        }
    }
    // the calibrated model's AP is about its own residual (the result fits this cell),
    // the nominal's about the injected model error: the result was used
    let ap = |m: &serde_json::Value| m["poses"].as_array().unwrap().iter().map(|p| p["ap"]["value"].as_f64().unwrap()).fold(0.0, f64::max);
    assert!(ap(&ma[1]) < ap(&ma[0]), "calibrated AP {} vs nominal {}", ap(&ma[1]), ap(&ma[0]));
    println!("{checked} lengths of {} models compared, largest relative deviation {worst:.1e}", ma.len());
    let _ = std::fs::remove_dir_all(&d);
}

/// The m-file branch of reliability_s9's `parameter_std` bound (review: only
/// a result in mm was tried). The bound is 1 km for a length, so in a result
/// whose length_unit is m a position σ of 1000 is the limit and 1000.1 is
/// refused, quoted in m; an angle's bound (1e6) does not scale with the unit.
/// A reader that took the file's lengths as mm would take 1000.1 (below its
/// 1e6), so the first case fails it.
#[test]
fn parameter_std_bound_is_in_the_result_files_unit() {
    let d = tmp("pstd-m");
    let (rm, mm) = (robot_in_m(&d), points_in_m(&fixture("example-readings/measurements.csv"), &d, "measurements_m.csv"));
    let vm = points_in_m(&fixture("example-readings/validation.csv"), &d, "validation_m.csv");
    let res = d.join("r.json");
    run_ok(&[
        "identify",
        "--robot",
        rm.to_str().unwrap(),
        "--measurements",
        mm.to_str().unwrap(),
        "--out",
        res.to_str().unwrap(),
        "--quiet",
    ]);
    let v = json(&res);
    assert_eq!(v["length_unit"], "m");
    let names: Vec<String> =
        v["identifiability"]["parameter_names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap().to_owned()).collect();
    let length = names.iter().position(|n| n == "axis 2 position (across 1)").expect("a length coordinate");
    let angle = names.iter().position(|n| n == "axis 2 direction (tilt 1)").expect("an angle coordinate");
    for (k, value, refused) in [(length, 1000.1, true), (length, 1000.0, false), (angle, 2e6, true), (angle, 1e6, false)] {
        let mut e = v.clone();
        e["identifiability"]["parameter_std"][k] = serde_json::json!(value);
        let text = serde_json::to_string_pretty(&e).unwrap();
        let edited = d.join("edited.json");
        std::fs::write(&edited, &text).unwrap();
        let line = text[..text.find("\"parameter_std\"").unwrap()].lines().count();
        let out = d.join("v.json");
        let _ = std::fs::remove_file(&out);
        let o = common::axcal(&[
            "verify",
            "--robot",
            rm.to_str().unwrap(),
            "--result",
            edited.to_str().unwrap(),
            "--measurements",
            vm.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        if refused {
            assert_eq!(o.status.code(), Some(2), "{} = {value}: {err}", names[k]);
            let (limit, unit) = if k == length { (1000.0, " m") } else { (1e6, "") };
            let want = format!(
                "{}:{line}: parameter_std of '{}' is {}{unit}: a σ is at most {}{unit}",
                edited.display(),
                names[k],
                axcal::limits::show(value),
                axcal::limits::show(limit)
            );
            assert!(err.starts_with(&want), "{err}\nwant {want}");
            assert_eq!(err.trim_end().lines().count(), 1, "{err}");
            assert!(!out.exists());
        } else {
            assert!(o.status.success(), "{} = {value} (the limit) is taken: {err}", names[k]);
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}
