//! The real binary on fixture files: outputs, exit codes, and every bad
//! input of INTERFACE.md (exit 2, one line `FILE:LINE: problem`, inputs unchanged).

mod common;
use common::{axcal, fixture, identify_example};

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-cli-{name}-{}", std::process::id()))
}

const ROBOT: &str = "joints = [\"R\", \"R\"]\n";
const GOOD: &str = "pose,joint,target,x,y,z\n\
a0,1,S1,100,0,0\na0,1,S2,0,100,50\n\
a1,1,S1,0,100,0\na1,1,S2,-100,0,50\n\
a2,1,S1,-100,0,0\na2,1,S2,0,-100,50\n";

/// Runs identify on a measurement text; returns (exit code, stderr).
fn identify_text(name: &str, robot: &str, meas: &[u8]) -> (i32, String, common::TempDir) {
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
    // Also after a comment and a blank line between rows (line 8), and with
    // CR LF ends (line 6): the csv crate's record position named 6 and 5.
    let bad = GOOD.replace("a2,1,S1,-100,0,0", "a2,1,S1,-100,zz,0");
    let mid = bad.replace("a2,1,S1", "# a comment\n\na2,1,S1");
    for (name, text, line) in [("mid-comment", mid, 8), ("crlf-error", bad.replace('\n', "\r\n"), 6)] {
        let (code, err, _) = identify_text(name, "joints = [\"R\"]\n", text.as_bytes());
        assert_eq!(code, 2);
        assert!(err.contains(&format!("m.csv:{line}:")) && err.contains("'zz'"), "{name}: {err}");
    }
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
        a.join("r-cf.json").to_str().unwrap(),
        "--method",
        "closed-form",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The chain (least squares, the default) against the truth: the bounds
    // of compare_with_truth are those of an efficient estimator, which the
    // closed form (two-pose chords) is not.
    let o = axcal(&[
        "identify",
        "--robot",
        a.join("robot.toml").to_str().unwrap(),
        "--measurements",
        a.join("measurements.csv").to_str().unwrap(),
        "--out",
        a.join("r.json").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    compare_with_truth(&a, 0.01);
    let o = axcal(&["simulate", "--preset", "nope", "--out-dir", a.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let o = axcal(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}

/// identify's result (`r.json`) against simulate's `truth.json`, with bounds
/// formed here from σ and the data (not from the result's own σ): a sweep
/// of N points spread s (RMS about their centroid, along the direction ⊥
/// the axis they spread least) fixes its axis direction
/// to about σ/(s√N) and its position to about σ/√N·(1 + ρ/s) (ρ the points'
/// distance from the axis); carrying an axis from home to the reference
/// through joint k adds that joint's direction error times |q_k| (rad; the
/// joints' errors are independent: added in quadrature), and
/// a direction error shows at distance D (the data's extent) as D times it.
/// Each bound is 10 of those units (the estimates are Gaussian to first
/// order: 10σ is never reached by chance, a reversed axis (π) or a 30 mrad
/// error always exceeds it). Targets: 10σ/√(points) plus the largest axis
/// error carried over D.
fn compare_with_truth(dir: &std::path::Path, sigma: f64) {
    let json = |f: &str| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(dir.join(f)).unwrap()).unwrap() };
    let (est, truth) = (json("r.json"), json("truth.json"));
    let v3 = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap()];
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let norm = |a: [f64; 3]| dot(a, a).sqrt();
    // The measurements, read here: per joint its sweep's points; home readings.
    let text = std::fs::read_to_string(dir.join("measurements.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let n = truth["axes"].as_array().unwrap().len();
    let mut pts: Vec<Vec<[f64; 3]>> = vec![vec![]; n];
    let mut home = vec![0.0f64; n];
    let mut all = Vec::new();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let j: usize = f[col("joint")].parse().unwrap();
        let p = [f[col("x")].parse().unwrap(), f[col("y")].parse().unwrap(), f[col("z")].parse().unwrap()];
        for k in 0..n {
            if k + 1 != j {
                home[k] = f[col(&format!("q{}", k + 1))].parse::<f64>().unwrap().to_radians();
            }
        }
        pts[j - 1].push(p);
        all.push(p);
    }
    let centroid = |v: &[[f64; 3]]| {
        let mut c = [0.0; 3];
        for p in v {
            for i in 0..3 {
                c[i] += p[i] / v.len() as f64;
            }
        }
        c
    };
    let c_all = centroid(&all);
    let extent = all.iter().map(|p| norm(sub(*p, c_all))).fold(0.0, f64::max);
    let tgt: Vec<[f64; 3]> = truth["targets"].as_object().unwrap().values().map(v3).collect();
    let at = centroid(&tgt);
    let mut carried2: f64 = 0.0;
    let mut worst: f64 = 0.0;
    for j in 0..n {
        let (e, t) = (&est["axes"][j], &truth["axes"][j]);
        let (ed, td, ep, tp) = (v3(&e["direction"]), v3(&t["direction"]), v3(&e["point"]), v3(&t["point"]));
        let c = centroid(&pts[j]);
        let nj = pts[j].len() as f64;
        // The smaller in-plane spread (⊥ the true axis): the tilt about the
        // direction the points spread least is the worst-determined.
        let s = {
            let d = nalgebra::Vector3::from(td);
            let proj = nalgebra::Matrix3::identity() - d * d.transpose();
            let mut scatter = nalgebra::Matrix3::zeros();
            for p in &pts[j] {
                let w = proj * nalgebra::Vector3::from(sub(*p, c));
                scatter += w * w.transpose() / nj;
            }
            let mut ev: Vec<f64> = scatter.symmetric_eigenvalues().iter().copied().collect();
            ev.sort_by(f64::total_cmp);
            ev[1].max(0.0).sqrt()
        };
        let rho = pts[j].iter().map(|p| norm(sub(*p, c))).fold(0.0, f64::max);
        let dir_unit = sigma / (s * nj.sqrt()) + carried2.sqrt();
        let pos_unit = sigma / nj.sqrt() * (1.0 + rho / s) + dir_unit * extent;
        let dir_err = (1.0 - dot(ed, td).clamp(-1.0, 1.0)).max(0.0).sqrt() * std::f64::consts::SQRT_2;
        // distance of the estimated line from the true line's foot of `at`
        let foot = {
            let w = sub(at, tp);
            let k = dot(w, td);
            [tp[0] + k * td[0], tp[1] + k * td[1], tp[2] + k * td[2]]
        };
        let w = sub(foot, ep);
        let k = dot(w, ed);
        let pos_err = norm([w[0] - k * ed[0], w[1] - k * ed[1], w[2] - k * ed[2]]);
        println!(
            "joint {}: direction {dir_err:.2e} rad (bound {:.2e}), position {pos_err:.2e} mm (bound {:.2e})",
            j + 1,
            10.0 * dir_unit,
            10.0 * pos_unit
        );
        assert!(dir_err < 10.0 * dir_unit, "joint {}: direction off by {dir_err:e} rad, bound {:e}", j + 1, 10.0 * dir_unit);
        assert!(pos_err < 10.0 * pos_unit, "joint {}: position off by {pos_err:e} mm, bound {:e}", j + 1, 10.0 * pos_unit);
        carried2 += (sigma / (s * nj.sqrt()) * home[j]).powi(2);
        worst = worst.max(pos_unit);
    }
    let te: Vec<[f64; 3]> = est["targets"].as_object().unwrap().values().map(v3).collect();
    assert_eq!(te.len(), tgt.len());
    for (a, b) in te.iter().zip(&tgt) {
        let d = norm(sub(*a, *b));
        let bound = 10.0 * (sigma / (all.len() as f64).sqrt() + worst);
        println!("target: {d:.2e} mm (bound {bound:.2e})");
        assert!(d < bound, "target off by {d:e} mm, bound {bound:e}");
    }
}

/// Closed choices are clap value enums: a bad value is refused by the parser
/// in one line naming the option and the possible values, exit 2, before
/// any file is read (the files named here do not exist).
#[test]
fn closed_choices_refuse_a_bad_value_in_one_line() {
    let cases: [(&[&str], &str, &str); 3] = [
        (&["plan", "--robot", "no.toml", "--out", "p.csv", "--mode", "bogus"], "--mode", "sweeps, sweeps-readings, free"),
        (&["plan", "--robot", "no.toml", "--out", "p.csv", "--criterion", "x"], "--criterion", "i, d"),
        (
            &["identify", "--robot", "no.toml", "--measurements", "no.csv", "--out", "r.json", "--fix-from", "tool"],
            "--fix-from",
            "seed, nominal",
        ),
    ];
    for (args, option, values) in cases {
        let o = common::axcal(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: one line: {err}");
        assert!(err.contains("invalid value") && err.contains(option) && err.contains(values), "{args:?}: {err}");
    }
}
