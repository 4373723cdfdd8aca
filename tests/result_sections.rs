//! A result's model sections are checked where the file is read, so a bad
//! one is refused at its line (`FILE:LINE: problem`, exit 2) and not later as
//! an "invalid option" without a place (found by the session-10 fuzz and
//! review): a terms coefficient that does not match its model, a table
//! coefficient's σ beyond [`axcal::limits::MAX_PARAMETER_STD`]; and
//! `--drift-stiffness` bounded like any σ.
mod common;
use common::{axcal, fixture};
use std::path::Path;

fn refused(args: &[&str], file: &Path, words: &[&str]) {
    let o = axcal(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    let at = format!("{}:", file.display());
    let line: Option<usize> = err.strip_prefix(&at).and_then(|r| r.split(':').next()).and_then(|n| n.parse().ok());
    assert!(line.is_some_and(|l| l > 1), "FILE:LINE: {err}");
    for w in words {
        assert!(err.contains(w), "{w:?} in {err}");
    }
}

#[test]
fn model_sections_are_refused_at_their_line() {
    let d = common::TempDir::new(&format!("axcal-result-sections-{}", std::process::id()));
    let (robot, meas) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    let res = d.join("r.json");
    let identify = |extra: &[&str], out: &Path| {
        let mut a = vec!["identify", "--robot", &robot, "--measurements", &meas, "--out", out.to_str().unwrap()];
        a.extend(extra);
        axcal(&a)
    };
    let o = identify(&["--terms", "2:scale,curve:10deg:30arcsec", "--quiet"], &res);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let good: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    let verify = |r: &Path| {
        let out = d.join("v.json");
        let a = ["verify", "--robot", &robot, "--result", r.to_str().unwrap(), "--measurements", &meas, "--out", out.to_str().unwrap()];
        a.map(str::to_string)
    };
    // the terms coefficient's joint moved: the model says joint 2
    let mut r = good.clone();
    r["terms"]["coefficients"][0]["joint"] = serde_json::json!(3);
    let bad = d.join("terms.json");
    std::fs::write(&bad, serde_json::to_string_pretty(&r).unwrap()).unwrap();
    let a = verify(&bad);
    refused(&a.iter().map(String::as_str).collect::<Vec<_>>(), &bad, &["terms: coefficient", "does not match the model"]);
    // a table coefficient's σ of 1e300 (it was read and Σ_p silently lost)
    let mut r = good.clone();
    r["joint_tables"]["covariance"]["std"][0] = serde_json::json!(1e300);
    let bad = d.join("table.json");
    std::fs::write(&bad, serde_json::to_string_pretty(&r).unwrap()).unwrap();
    let a = verify(&bad);
    refused(&a.iter().map(String::as_str).collect::<Vec<_>>(), &bad, &["joint_tables.covariance", "1e300"]);
    // an axis σ of −1e308 (convert printed it as `± inf`)
    for (field, v) in [("direction_std_urad", -1e308), ("point_std", 1e300), ("direction_std_urad", -1.0)] {
        let mut r = good.clone();
        r["axes"][0][field] = serde_json::json!(v);
        let bad = d.join("axis.json");
        std::fs::write(&bad, serde_json::to_string_pretty(&r).unwrap()).unwrap();
        let c = d.join("c.md");
        refused(
            &["convert", "--from", bad.to_str().unwrap(), "--to", "dh", "--frame", "base", "--robot", &robot, "--out", c.to_str().unwrap()],
            &bad,
            &["axis 1", field],
        );
        assert!(!c.exists());
    }
    // a coordinate name no coordinate displays as: refused where the name
    // is read (Coord::parse), at the name's own line; once units were
    // guessed from such names' words
    let last = good["identifiability"]["parameter_names"].as_array().unwrap().len() - 1;
    assert_eq!(good["identifiability"]["parameter_names"][last], "joint 2 gear-ratio scale");
    for (k, name) in [(3, "axis 1 position (across 3)"), (last, "joint 2 gear-ratio scal"), (0, "target S1 w")] {
        let mut r = good.clone();
        r["identifiability"]["parameter_names"][k] = serde_json::json!(name);
        let bad = d.join("names.json");
        let text = serde_json::to_string_pretty(&r).unwrap();
        std::fs::write(&bad, &text).unwrap();
        let line = text.lines().position(|l| l.contains(&format!("\"{name}\""))).unwrap() + 1;
        let a = verify(&bad);
        refused(
            &a.iter().map(String::as_str).collect::<Vec<_>>(),
            &bad,
            &[&format!("{}:{line}: ", bad.display()), name, "is not a coordinate's name"],
        );
    }
    // a name of a coordinate the result's robot does not have: refused at its line
    for (k, name, why) in [
        (last, "joint 9 gear-ratio scale", "names joint 9: the robot has joints 1..6"),
        (0, "axis 7 direction (tilt 1)", "names joint 7: the robot has joints 1..6"),
        (last, "joint 2 compliance to joint 8's gravity torque", "names joint 8"),
        (last, "joint 2 compliance to joint 2's gravity torque", "joint 2's own gravity term"),
        (0, "target S9 x", "names target 'S9': the result has no such target"),
    ] {
        let mut r = good.clone();
        r["identifiability"]["parameter_names"][k] = serde_json::json!(name);
        let bad = d.join("robot-names.json");
        let text = serde_json::to_string_pretty(&r).unwrap();
        std::fs::write(&bad, &text).unwrap();
        let line = text.lines().position(|l| l.contains(&format!("\"{name}\""))).unwrap() + 1;
        let a = verify(&bad);
        refused(&a.iter().map(String::as_str).collect::<Vec<_>>(), &bad, &[&format!("{}:{line}: ", bad.display()), why]);
    }
    // a table coefficient's name in the curve covariance is a coordinate
    // too: one no coordinate displays as is refused at its line
    let first = good["joint_tables"]["covariance"]["names"][0].as_str().unwrap().to_string();
    let (head, k) = first.rsplit_once(' ').unwrap();
    assert!(head.ends_with(" curve coefficient") && k.parse::<usize>().is_ok(), "{first}");
    let name = format!("{head} x");
    let mut r = good.clone();
    r["joint_tables"]["covariance"]["names"][0] = serde_json::json!(name);
    let bad = d.join("curve-names.json");
    let text = serde_json::to_string_pretty(&r).unwrap();
    std::fs::write(&bad, &text).unwrap();
    let line = text.lines().position(|l| l.contains(&format!("\"{name}\""))).unwrap() + 1;
    let a = verify(&bad);
    refused(
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
        &bad,
        &[&format!("{}:{line}: ", bad.display()), "is not a coordinate's name"],
    );
    // the unedited file still verifies
    let a = verify(&res);
    let o = axcal(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // --drift-stiffness 1e-300 reached the LM as a zero held direction
    for k in ["1e-300", "1e-10", "2e6"] {
        let o = identify(&["--drift", "2", "--drift-stiffness", k], &d.join("x.json"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{k}: {err}");
        assert!(err.trim_end().lines().count() == 1 && err.contains("--drift-stiffness") && err.contains("within [1e-9"), "{k}: {err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The identifiability section's names are refused at their own entry, and
/// its `held` and `priors` names are checked against the result's robot too
/// (review, session 13): the line was found by searching for the name's
/// text, so an earlier occurrence of that text (a `held` entry written
/// before `parameter_names`: a JSON object's keys may come in any order)
/// was blamed instead; a held or prior name that is no coordinate of the
/// robot was read without a word. The gauge's descriptions keep their form.
#[test]
fn names_are_refused_at_their_own_entry_held_and_priors_included() {
    let d = common::TempDir::new(&format!("axcal-result-names-{}", std::process::id()));
    let meas = fixture("example-readings/measurements.csv");
    let robot = d.join("robot.toml");
    let mut toml = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    toml.push_str("\n[[prior]]\nparameter = \"axis 6 direction\"\nsigma = 0.01\n\n[[prior]]\nparameter = \"joint 2 dh a\"\nvalue = 700\nsigma = 0.1\n");
    std::fs::write(&robot, toml).unwrap();
    let robot = robot.to_str().unwrap().to_string();
    let res = d.join("r.json");
    let o =
        axcal(&["identify", "--robot", &robot, "--measurements", &meas, "--out", res.to_str().unwrap(), "--fix", "target S1", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let good: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    let id = &good["identifiability"];
    assert_eq!(id["held"][0]["parameter"], "target S1 x", "{}", id["held"]);
    assert_eq!(id["priors"][0]["parameter"], "axis 6 direction", "{}", id["priors"]);
    assert_eq!(id["priors"][1]["parameter"], "joint 2 dh a", "{}", id["priors"]);
    let names = id["parameter_names"].as_array().unwrap();
    let s1x = names.iter().position(|n| n == "target S1 x").unwrap();
    let verify = |r: &Path| {
        let out = d.join("v.json");
        let a = ["verify", "--robot", &robot, "--result", r.to_str().unwrap(), "--measurements", &meas, "--out", out.to_str().unwrap()];
        axcal(&a)
    };
    // the line of the k-th entry of the array `"KEY": [` (written one entry,
    // or an object's first line, a line two spaces in)
    let expect_line = |text: &str, key: &str, k: usize| -> usize {
        let lines: Vec<&str> = text.lines().collect();
        let indent = |l: &str| l.len() - l.trim_start().len();
        let head = lines.iter().position(|l| l.trim_start().starts_with(&format!("\"{key}\": ["))).unwrap();
        let entries: Vec<usize> = (head + 1..lines.len())
            .take_while(|&i| indent(lines[i]) > indent(lines[head]))
            .filter(|&i| indent(lines[i]) == indent(lines[head]) + 2 && !lines[i].trim_start().starts_with(['}', ']']))
            .collect();
        entries[k] + 1
    };
    let check = |r: &serde_json::Value, key: &str, k: usize, why: &str| {
        let bad = d.join("names.json");
        let text = serde_json::to_string_pretty(r).unwrap();
        std::fs::write(&bad, &text).unwrap();
        let line = expect_line(&text, key, k);
        let o = verify(&bad);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}[{k}] {why}: {err}");
        assert!(err.starts_with(&format!("{}:{line}: identifiability.{key}: ", bad.display())), "{key}[{k}] at line {line}: {err}");
        assert!(err.contains(why), "{why:?} in {err}");
    };
    // held written before parameter_names, holding the same bad text: the name's own line is blamed
    let mut r = good.clone();
    let mut reordered = serde_json::Map::new();
    reordered.insert("held".into(), id["held"].clone());
    for (k, v) in id.as_object().unwrap() {
        reordered.entry(k.clone()).or_insert_with(|| v.clone());
    }
    reordered["held"][0]["parameter"] = serde_json::json!("target S9 x");
    reordered["parameter_names"][s1x] = serde_json::json!("target S9 x");
    r["identifiability"] = serde_json::Value::Object(reordered);
    check(&r, "parameter_names", s1x, "names target 'S9': the result has no such target");
    // held names: coordinates of the robot, at their line
    for (bad, why) in [
        ("target S9 x", "names target 'S9': the result has no such target"),
        ("axis 7 direction (tilt 1)", "names joint 7: the robot has joints 1..6"),
        ("target S1 w", "is not a coordinate's name"),
    ] {
        let mut r = good.clone();
        r["identifiability"]["held"][2]["parameter"] = serde_json::json!(bad);
        check(&r, "held", 2, why);
    }
    // prior names: a coordinate's, an axis' or a DH entry's, of this robot
    for (k, bad, why) in [
        (0, "axis 7 direction", "joint \"7\" is not one of 1..6"),
        (1, "joint 9 dh a", "joint \"9\" is not one of 1..6"),
        (1, "joint 6 dh a", "the last DH row"),
        (0, "target S9 x", "names target 'S9'"),
        (0, "target S1 w", "is not a coordinate's name"),
    ] {
        let mut r = good.clone();
        r["identifiability"]["priors"][k]["parameter"] = serde_json::json!(bad);
        check(&r, "priors", k, why);
    }
    // the gauge's descriptions are read as they are written (docs/formats.md), and the file verifies
    let mut r = good.clone();
    r["identifiability"]["held"].as_array_mut().unwrap().push(serde_json::json!({
        "parameter": "combination: axis 6 direction (tilt 1) (74%), axis 6 direction (tilt 2) (26%)",
        "from": "seed",
        "by": "the gauge: not determined by these data (identify --free-unidentifiable fits it)"
    }));
    let ok = d.join("gauge.json");
    std::fs::write(&ok, serde_json::to_string_pretty(&r).unwrap()).unwrap();
    let o = verify(&ok);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&d);
}
