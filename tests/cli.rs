//! The real binary on fixture files: outputs, exit codes, and every bad
//! input of INTERFACE.md (exit 2, one line `FILE:LINE: problem`, inputs unchanged).

mod common;
use common::{axcal, fixture, identify_example};

use std::path::PathBuf;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("axcal-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const ROBOT: &str = "joints = [\"R\", \"R\"]\n";
const GOOD: &str = "pose,joint,target,x,y,z\n\
a0,1,S1,100,0,0\na0,1,S2,0,100,50\n\
a1,1,S1,0,100,0\na1,1,S2,-100,0,50\n\
a2,1,S1,-100,0,0\na2,1,S2,0,-100,50\n";

/// Runs identify on a measurement text; returns (exit code, stderr).
fn identify_text(name: &str, robot: &str, meas: &[u8]) -> (i32, String, PathBuf) {
    let d = tmpdir(name);
    let r = d.join("robot.toml");
    let m = d.join("m.csv");
    std::fs::write(&r, robot).unwrap();
    std::fs::write(&m, meas).unwrap();
    let out = axcal(&[
        "identify",
        "--robot",
        r.to_str().unwrap(),
        "--measurements",
        m.to_str().unwrap(),
        "--out",
        d.join("out.json").to_str().unwrap(),
        "--method",
        "closed-form",
    ]);
    assert_eq!(std::fs::read(&m).unwrap(), meas, "input was modified");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned(), d)
}

fn expect_bad(name: &str, robot: &str, meas: &str, line: usize, needle: &str) {
    let (code, err, d) = identify_text(name, robot, meas.as_bytes());
    assert_eq!(code, 2, "{name}: exit code, stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{name}: one line: {err}");
    assert!(err.contains(&format!("m.csv:{line}:")), "{name}: names file and line {line}: {err}");
    assert!(err.to_lowercase().contains(&needle.to_lowercase()), "{name}: says '{needle}': {err}");
    assert!(!d.join("out.json").exists(), "{name}: no result written");
}

#[test]
fn every_bad_input_is_refused_with_file_and_line() {
    expect_bad("missing-col", ROBOT, "pose,joint,target,x,y\na0,1,S1,1,2\n", 1, "missing column 'z'");
    expect_bad("not-number", ROBOT, &GOOD.replace("a1,1,S1,0,100,0", "a1,1,S1,0,abc,0"), 4, "column 'y': 'abc' is not a number");
    expect_bad("nan", ROBOT, &GOOD.replace("a1,1,S1,0,100,0", "a1,1,S1,NaN,100,0"), 4, "not a finite number");
    expect_bad("inf", ROBOT, &GOOD.replace("a1,1,S1,0,100,0", "a1,1,S1,0,100,inf"), 4, "not a finite number");
    expect_bad("target-twice", ROBOT, &GOOD.replace("a1,1,S2,", "a1,1,S1,"), 5, "target 'S1' twice");
    expect_bad("short-sweep", ROBOT, "pose,joint,target,x,y,z\na0,1,S1,1,0,0\na1,1,S1,0,1,0\n", 2, "at least 3");
    expect_bad("joint-disagree", ROBOT, &GOOD.replace("a1,1,S2", "a1,2,S2"), 5, "joint 2 here but joint 1 on line 4");
    expect_bad("sweep-disagree", ROBOT, "pose,joint,sweep,target,x,y,z\na0,1,s,S1,1,0,0\na0,1,t,S2,0,1,0\n", 3, "sweep 't' here");
    let q = "pose,joint,target,x,y,z,q1,q2\na0,1,S1,1,0,0,0,0\na0,1,S2,0,1,0,0,5\n";
    expect_bad("q-disagree", ROBOT, q, 3, "q2 = 5 here but 0 on line 2");
    expect_bad("empty-target", ROBOT, &GOOD.replace("a1,1,S2,", "a1,1,,"), 5, "column 'target' is empty");
    expect_bad("unknown-joint", ROBOT, &GOOD.replace("a1,1,S2", "a1,7,S2"), 5, "joint 7 does not exist");
    expect_bad("bad-joint", ROBOT, &GOOD.replace("a1,1,S2", "a1,x,S2"), 5, "'x' is not a joint number");
    expect_bad("empty", ROBOT, "", 1, "empty file");
    expect_bad("header-only", ROBOT, "pose,joint,target,x,y,z\n", 1, "no data rows");
    let free = "pose,joint,target,x,y,z,q1,q2\nf0,0,S1,1,0,0,0,0\nf1,0,S1,0,1,0,0,5\nf2,0,S1,0,1,1,3,5\n";
    expect_bad("free-no-seed", ROBOT, free, 2, "no [[nominal]] model");
    expect_bad("free-no-readings", ROBOT, &format!("{GOOD}f0,0,S1,1,2,3\n"), 8, "needs joint readings");
    expect_bad("partial-q", ROBOT, "pose,joint,target,x,y,z,q1\na0,1,S1,1,0,0,0\n", 1, "missing column 'q2'");
    expect_bad("extra-q", ROBOT, "pose,joint,target,x,y,z,q1,q2,q3\na0,1,S1,1,0,0,0,0,0\n", 1, "column 'q3'");
    expect_bad("fields", ROBOT, &GOOD.replace("a1,1,S1,0,100,0", "a1,1,S1,0,100"), 4, "5 fields");
    expect_bad("sigma", ROBOT, "pose,joint,target,x,y,z,sigma\na0,1,S1,1,0,0,-1\n", 2, "not positive");
}

#[test]
fn bad_robot_files_name_the_line() {
    for (robot, line, needle) in [
        ("joints = [\"R\", \"X\"]\n", 1, "\"X\""),
        ("name = \"r\"\njoints = [\"R\"]\nhome_q = [1.0, 2.0]\n", 3, "home_q has 2 values"),
        ("joints = [\"R\"]\nlenght_unit = \"mm\"\n", 2, "unknown field"),
        ("joints = [\"R\"]\n[tracker]\nsigma_range = -1\nsigma_angle_urad = 2\n", 3, "positive"),
    ] {
        let (code, err, _) = identify_text("robot", robot, GOOD.as_bytes());
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(&format!("robot.toml:{line}:")) && err.contains(needle), "{err}");
    }
}

/// Files from Windows tools: a UTF-8 byte-order mark and CRLF line ends.
#[test]
fn bom_and_crlf_are_accepted() {
    let mut bytes = b"\xEF\xBB\xBF".to_vec();
    bytes.extend(GOOD.replace('\n', "\r\n").bytes());
    let (code, err, d) = identify_text("bom", "joints = [\"R\"]\n", &bytes);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("out.json")).unwrap()).unwrap();
    let dir = &v["axes"][0]["direction"];
    assert!((dir[2].as_f64().unwrap() - 1.0).abs() < 1e-12, "{dir}");
    // Comments and blank lines are skipped; an error line number counts them.
    let text = format!("# exported by tracker\n\n{}", GOOD.replace("a2,1,S1,-100,0,0", "a2,1,S1,-100,zz,0"));
    let (code, err, _) = identify_text("comments", "joints = [\"R\"]\n", text.as_bytes());
    assert_eq!(code, 2);
    assert!(err.contains("m.csv:8:"), "{err}");
}

#[test]
fn identify_on_the_example_writes_a_schema_shaped_result() {
    let d = tmpdir("example");
    let out = d.join("r.json");
    let o = identify_example(&out, &["--method", "closed-form"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("720 points"), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    for key in ["axcal_version", "length_unit", "method", "axes", "reference_q", "targets", "joint_values", "residuals", "dh"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["method"], "closed-form");
    assert_eq!(v["axes"].as_array().unwrap().len(), 6);
    assert_eq!(v["joint_values"].as_object().unwrap().len(), 360);
    assert_eq!(v["dh"][1]["parallel"], true, "joints 2 ∥ 3: Hayati row");
    assert!(v["dh"][1]["beta"].is_number());
    for k in ["count", "rms", "max", "outliers"] {
        assert!(v["residuals"][k].is_number());
    }
    // No temporary file is left beside the result.
    let left: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 1, "{left:?}");
    // Refuses to overwrite an input.
    let o = identify_example(std::path::Path::new(&fixture("example/measurements.csv")), &[]);
    assert_eq!(o.status.code(), Some(2));
    // Also under another name for the same file (a hard link).
    let (m, link) = (d.join("m.csv"), d.join("link.json"));
    std::fs::copy(fixture("example/measurements.csv"), &m).unwrap();
    std::fs::hard_link(&m, &link).unwrap();
    let before = std::fs::read(&m).unwrap();
    let o = axcal(&[
        "identify",
        "--robot",
        &fixture("example/robot.toml"),
        "--measurements",
        m.to_str().unwrap(),
        "--out",
        link.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is an input file"));
    assert_eq!(std::fs::read(&m).unwrap(), before, "input unchanged");
}

#[test]
fn convert_prints_dh_and_mdh_from_axes_only() {
    let d = tmpdir("convert");
    let p = d.join("axes.json");
    std::fs::copy(fixture("seed-paper/table1.json"), &p).unwrap();
    let o = axcal(&["convert", "--from", p.to_str().unwrap(), "--to", "dh", "--format", "csv"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    let row2: Vec<f64> = s.lines().nth(2).unwrap().split(',').take(5).map(|x| x.parse().unwrap()).collect();
    assert!((row2[1] - 90.57297).abs() < 1e-4 && (row2[2] + 0.2079).abs() < 5e-5 && (row2[3] + 0.89995).abs() < 5e-5, "{row2:?}");
    let o = axcal(&["convert", "--from", p.to_str().unwrap(), "--to", "mdh"]);
    assert!(o.status.success());
    let o = axcal(&["convert", "--from", p.to_str().unwrap(), "--to", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["dh"].as_array().unwrap().len(), 6);
    assert_eq!(v["mdh"].as_array().unwrap().len(), 6);
    let o = axcal(&["convert", "--from", p.to_str().unwrap(), "--to", "xml"]);
    assert_eq!(o.status.code(), Some(2));
    std::fs::write(&p, "{\"axes\": [}").unwrap();
    let o = axcal(&["convert", "--from", p.to_str().unwrap(), "--to", "dh"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("axes.json:1:"));
}

#[test]
fn simulate_is_reproducible_and_round_trips() {
    let a = tmpdir("sim-a");
    let b = tmpdir("sim-b");
    for d in [&a, &b] {
        let o = axcal(&[
            "simulate",
            "--preset",
            "ur-like",
            "--out-dir",
            d.to_str().unwrap(),
            "--seed",
            "5",
            "--noise",
            "0.01",
            "--readings",
            "--poses",
            "5",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["robot.toml", "measurements.csv", "validation.csv", "truth.json"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    let o = axcal(&[
        "identify",
        "--robot",
        a.join("robot.toml").to_str().unwrap(),
        "--measurements",
        a.join("measurements.csv").to_str().unwrap(),
        "--out",
        a.join("r.json").to_str().unwrap(),
        "--method",
        "closed-form",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = axcal(&["simulate", "--preset", "nope", "--out-dir", a.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let o = axcal(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}
