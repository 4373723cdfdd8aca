//! Count options are validated where they enter (issue #11 item 8): each
//! out-of-range value is refused with exit 2 and one line naming the option,
//! before any work starts (a budget of 1e8 poses or 1e9 validation samples
//! ran for minutes, then ran out of memory).

mod common;
use common::{axcal, fixture};

fn refused(args: &[&str], needle: &str) {
    let o = axcal(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains(needle), "names '{needle}': {err}");
}

#[test]
fn plan_counts_are_bounded() {
    let robot = fixture("plan/robot.toml");
    let d = common::TempDir::new(&format!("axcal-options-plan-{}", std::process::id()));
    let out = d.join("plan.csv");
    let out = out.to_str().unwrap();
    for (flag, value) in [
        ("--budget", "100000000"),
        ("--budget", "0"),
        ("--validation-poses", "1000000000"),
        ("--validation-poses", "0"),
        ("--iterations", "100000000000"),
        ("--candidates", "0"),
        ("--candidates", "100000000000"),
    ] {
        refused(&["plan", "--robot", &robot, "--out", out, flag, value], flag);
    }
    assert!(!std::path::Path::new(out).exists(), "nothing written on refusal");
}

#[test]
fn cv_folds_are_bounded() {
    let robot = fixture("example-readings/robot.toml");
    let meas = fixture("example-readings/measurements.csv");
    let d = common::TempDir::new(&format!("axcal-options-cv-{}", std::process::id()));
    let out = d.join("r.json");
    for folds in ["0", "1", "101"] {
        refused(
            &[
                "identify",
                "--robot",
                &robot,
                "--measurements",
                &meas,
                "--out",
                out.to_str().unwrap(),
                "--terms",
                "auto",
                "--cv-folds",
                folds,
            ],
            "--cv-folds",
        );
    }
}
