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
    let out = d.join("x.urdf");
    let args = ["convert", "--from", res.to_str().unwrap(), "--robot", robot.to_str().unwrap(), "--to", "urdf", "--frame", "base"];
    let mut a = args.to_vec();
    a.extend(["--out", out.to_str().unwrap()]);
    refused(&a, &format!("{}: ", robot.display()), &["has no [[nominal]] model"]);
    assert!(!out.exists());
}

/// Campaign seed 17: `iso9283 plan --result` with a robot file without
/// `[[nominal]]` rows blamed the result ("holds no nominal registration");
/// the robot file is named now, with plan's own whole-file refusal
/// ("iso9283 plan needs the nominal model", docs/formats.md's table).
/// Failed on main's binary (the line began with the result's path).
#[test]
fn a_robot_file_without_nominal_is_blamed_by_iso_plan_with_a_result() {
    let d = TempDir::new(&format!("axcal-camp8-isoplan-{}", std::process::id()));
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
        &["plan needs the nominal model"],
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
