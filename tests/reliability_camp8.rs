//! Regression tests of session 16's fresh campaign (issue #25, "a fresh
//! fuzzer, held back, will be run on every subcommand"): what
//! tests/fuzz/campaign.py found on seeds 17 and on (wrong file blamed,
//! ...). Each test failed on main's binary before its fix (35e9ccf), said
//! in its doc; `AXCAL_CAMP8_BIN` runs them on another binary (to show by
//! hand that a test fails on an older one).

mod common;
use common::{fixture, TempDir};
use std::path::Path;
use std::time::Duration;

/// A run that has not ended after this is killed and fails its test.
const WATCHDOG: Duration = Duration::from_secs(120);

/// Exit 2 with one stderr line (warnings aside) beginning `begins` and
/// holding every one of `needles`, the message whole: the line.
fn refused(args: &[&str], begins: &str, needles: &[&str]) -> String {
    common::run::assert_refused("AXCAL_CAMP8_BIN", WATCHDOG, args, begins, needles)
}

/// `fixtures/example-readings/robot.toml` without its `[[nominal]]` tables, at `at`.
fn robot_without_nominal(at: &Path) {
    let text = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let mut keep = String::new();
    let mut in_nominal = false;
    for l in text.lines() {
        if l.starts_with('[') {
            in_nominal = l.trim() == "[[nominal]]";
        }
        if !in_nominal {
            keep.push_str(l);
            keep.push('\n');
        }
    }
    assert!(!keep.contains("[[nominal]]") && keep.len() < text.len(), "the fixture's [[nominal]] tables");
    std::fs::write(at, keep).unwrap();
}

/// In `d`: `r.json`, the example-readings fit (with its nominal
/// registration), and `robot.toml`, that robot without its nominal model.
fn result_and_robot_without_nominal(d: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let (res, robot) = (d.join("r.json"), d.join("robot.toml"));
    let o = common::axcal(&[
        "identify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        &fixture("example-readings/measurements.csv"),
        "--out",
        res.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    robot_without_nominal(&robot);
    (res, robot)
}

/// Campaign seed 17, run #227 (`convert update`, the robot file's
/// `[nominal_urdf]` table removed): a robot file without a nominal model
/// under `convert --frame base` or `--update` was answered by blaming the
/// result ("the result holds no nominal registration"), whose registration
/// is there: the nominal model it is a registration to is what is missing.
/// The robot file is named now, as `convert --to dh --frame base` and
/// `compensate` name it. Failed on main's binary (the line began with the
/// result's path).
#[test]
fn a_robot_file_without_nominal_is_blamed_by_convert_to_urdf_in_the_base_frame() {
    let d = TempDir::new(&format!("axcal-camp8-urdf-{}", std::process::id()));
    let (res, robot) = result_and_robot_without_nominal(&d);
    let out = d.join("x.urdf");
    let args = ["convert", "--from", res.to_str().unwrap(), "--robot", robot.to_str().unwrap(), "--to", "urdf", "--frame", "base"];
    let mut a = args.to_vec();
    a.extend(["--out", out.to_str().unwrap()]);
    refused(&a, &format!("{}: ", robot.display()), &["has no [[nominal]] model"]);
    assert!(!out.exists());
}

/// Campaign seed 17: `iso9283 plan --result` with a robot file without
/// `[[nominal]]` rows blamed the result ("holds no nominal registration");
/// the robot file is named now, with the whole-file refusal every command
/// needing the base frame gives since session 18 ("has no [[nominal]]
/// model (nor a [nominal_urdf] table): iso9283 plan ...", docs/formats.md's
/// table; tests/reliability_s18.rs).
/// Failed on main's binary (the line began with the result's path).
#[test]
fn a_robot_file_without_nominal_is_blamed_by_iso_plan_with_a_result() {
    let d = TempDir::new(&format!("axcal-camp8-isoplan-{}", std::process::id()));
    let (res, robot) = result_and_robot_without_nominal(&d);
    let out = d.join("test.csv");
    refused(
        &[
            "iso9283",
            "plan",
            "--robot",
            robot.to_str().unwrap(),
            "--result",
            res.to_str().unwrap(),
            "--cycles",
            "8",
            "--out",
            out.to_str().unwrap(),
        ],
        &format!("{}: ", robot.display()),
        &["has no [[nominal]] model", "iso9283 plan"],
    );
    assert!(!out.exists());
}

/// Campaign seed 17, run #1001 (`study robot`, the robot file a link to
/// itself): a study's `robot_file` (and `plan`) that is there but is no
/// readable file (a folder, a link loop) was refused at the study file's
/// line as "no such file"; now a folder is "is a folder, not a file" at
/// that line, a link loop the reader's "cannot read the file: ..." naming
/// the file, and only a path with nothing at it is "no such file". Failed
/// on main's binary (`study.toml:3: robot_file 'robot.toml': no such file`).
#[test]
fn a_study_robot_file_that_is_a_folder_or_a_loop_is_named_as_it_is() {
    let d = TempDir::new(&format!("axcal-camp8-studyrobot-{}", std::process::id()));
    let study = d.join("study.toml");
    std::fs::write(&study, "seed = 3\ntrials = 1\nrobot_file = \"robot.toml\"\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.02]\nposes = [4]\nreadings = [true]\n").unwrap();
    let robot = d.join("robot.toml");
    let out = d.join("out");
    let args = ["study", "--config", study.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1"];
    // a folder: the study's line (the value names a folder); the fuzz test's
    // seed 11 #21224 had `robot_file = ""` named as the study's own folder
    std::fs::create_dir(&robot).unwrap();
    refused(&args, &format!("{}:3: ", study.display()), &["robot_file 'robot.toml': is a folder, not a file"]);
    std::fs::remove_dir(&robot).unwrap();
    let text = std::fs::read_to_string(&study).unwrap();
    std::fs::write(&study, text.replace("robot_file = \"robot.toml\"", "robot_file = \"\"")).unwrap();
    refused(&args, &format!("{}:3: ", study.display()), &["robot_file '': is a folder, not a file"]);
    std::fs::write(&study, text).unwrap();
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&robot, &robot).unwrap();
        refused(&args, &format!("{}: ", robot.display()), &["cannot read the file"]);
        std::fs::remove_file(&robot).unwrap();
    }
    // nothing there: the study file's line, as before
    refused(&args, &format!("{}:3: ", study.display()), &["robot_file 'robot.toml': no such file"]);
    assert!(!out.exists());
}

/// `iso9283 evaluate --mc-batch B --mc-max-batches M` (session 17: the
/// fuzz test's ISO runs were mostly this Monte Carlo): without them the
/// file is byte-identical to one asked for with the defaults (1000, 100);
/// with 50 and 4 the file states them (`mc`), every RP quotes at most
/// 50 × 4 trials and at least the two batches the stop rule compares, and
/// RP's value (the points' own, no Monte Carlo in it) is the default run's.
/// Out of range (a batch below one shape group, one batch, a product past
/// 1,000,000) is refused naming the option, before any input is read.
#[test]
fn iso_evaluate_takes_a_smaller_monte_carlo_and_states_it() {
    let d = TempDir::new(&format!("axcal-camp8-mc-{}", std::process::id()));
    let p = |n: &str| d.join(n).display().to_string();
    let pr = fixture("plan/robot.toml");
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    ok(common::axcal(&["iso9283", "plan", "--robot", &pr, "--cycles", "8", "--out", &p("test.csv")]));
    ok(common::axcal(&["simulate", "--robot", &pr, "--iso", &p("test.csv"), "--repeatability", "0.01", "--out-dir", &p("sim")]));
    let s = |n: &str| d.join("sim").join(n).display().to_string();
    let (robot, meas, test) = (s("robot.toml"), s("iso.csv"), p("test.csv"));
    let eval = |out: &str, extra: &[&str]| {
        let mut a = vec!["iso9283", "evaluate", "--robot", &robot, "--measurements", &meas, "--commanded", &test, "--out", out];
        a.extend_from_slice(extra);
        ok(common::axcal(&a));
        std::fs::read(out).unwrap()
    };
    let (a, b, c) = (p("a.json"), p("b.json"), p("c.json"));
    let default = eval(&a, &[]);
    assert_eq!(default, eval(&b, &["--mc-batch", "1000", "--mc-max-batches", "100"]), "the defaults asked for change the file");
    let small: serde_json::Value = serde_json::from_slice(&eval(&c, &["--mc-batch", "50", "--mc-max-batches", "4"])).unwrap();
    let full: serde_json::Value = serde_json::from_slice(&default).unwrap();
    let mc = &small["uncertainty"]["mc"];
    assert_eq!((mc["batch"].as_u64(), mc["max_batches"].as_u64()), (Some(50), Some(4)), "{mc}");
    let rps = |v: &serde_json::Value| -> Vec<(f64, u64)> {
        let mut out = Vec::new();
        for m in v["models"].as_array().unwrap() {
            for f in m["poses"].as_array().unwrap() {
                out.push((f["rp"]["value"].as_f64().unwrap(), f["rp"]["mc_trials"].as_u64().unwrap()));
            }
        }
        out
    };
    let (rs, rf) = (rps(&small), rps(&full));
    assert!(!rs.is_empty() && rs.len() == rf.len());
    for ((vs, ts), (vf, tf)) in rs.iter().zip(&rf) {
        assert_eq!(vs, vf, "RP's value depends on the points alone");
        assert!((100..=200).contains(ts), "{ts} trials at 50 x 4");
        assert!(*tf >= 2000, "{tf} trials at the default");
    }
    let args = |b: &'static str, m: &'static str| {
        vec![
            "iso9283",
            "evaluate",
            "--robot",
            "/nonexistent/r.toml",
            "--measurements",
            "/nonexistent/m.csv",
            "--out",
            "/nonexistent/o.json",
            "--mc-batch",
            b,
            "--mc-max-batches",
            m,
        ]
    };
    refused(&args("4", "100"), "axcal: ", &["--mc-batch 4"]);
    refused(&args("1000", "1"), "axcal: ", &["--mc-max-batches 1"]);
    refused(&args("10000", "101"), "axcal: ", &["--mc-batch 10000 x --mc-max-batches 101", "1000000"]);
}
