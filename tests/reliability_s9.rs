//! Regression tests for issue #25 found by the fuzz and the mutation loops
//! of sessions 8 and 9, through the real binary; each failed on the binary
//! before its fix (said in each test's doc).

mod common;
use common::fixture;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("axcal-rel-s9-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = common::axcal(args);
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(args: &[&str]) -> String {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    out
}

/// A simulated ISO 9283 run of the plan fixture's cell (2 cycles): the
/// test file and the folder simulate wrote (robot.toml, iso.csv).
fn iso_run(d: &Path) -> (PathBuf, PathBuf) {
    let (test, sim) = (d.join("test.csv"), d.join("sim"));
    let pr = fixture("plan/robot.toml");
    ok(&["iso9283", "plan", "--robot", &pr, "--cycles", "2", "--centre", "850,150,1290", "--cube", "auto", "--out", s(&test)]);
    ok(&["simulate", "--robot", &pr, "--iso", s(&test), "--repeatability", "0.01", "--out-dir", s(&sim)]);
    (test, sim)
}

/// The fuzz at 2,000 runs a subcommand (session 9): `iso9283 evaluate` of a
/// robot file without `[[nominal]]` and no `--result` was refused as an
/// option (`axcal: error: invalid option: the robot file has no [[nominal]]
/// model …`), after reading every input; it is what the robot file lacks as
/// a whole: `ROBOT: has no [[nominal]] model …` (docs/formats.md).
#[test]
fn iso_evaluate_without_a_nominal_model_names_the_robot_file() {
    let d = tmp("iso-no-nominal");
    let (test, sim) = iso_run(&d);
    let text = std::fs::read_to_string(sim.join("robot.toml")).unwrap();
    let kept: Vec<&str> = text.split("\n\n").filter(|b| !b.trim_start().starts_with("[[nominal]]")).collect();
    assert!(kept.len() < text.split("\n\n").count(), "the simulated robot file has [[nominal]] rows");
    let robot = d.join("robot.toml");
    std::fs::write(&robot, kept.join("\n\n")).unwrap();
    let out = d.join("iso.json");
    let meas = sim.join("iso.csv");
    let (code, _, err) =
        run(&["iso9283", "evaluate", "--robot", s(&robot), "--measurements", s(&meas), "--commanded", s(&test), "--out", s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with(&format!("{}: has no [[nominal]] model", robot.display())), "{err}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}
