//! Regression tests of session 13 (issue #25): what the long mutation
//! campaigns of tests/fuzz/campaign.py and options at and past their limits
//! found, through the real binary; each failed on the binary before its fix
//! (said in each test's doc). `AXCAL_S13_BIN` runs them on another binary
//! (to show by hand that a test fails on an older one).

mod common;
use common::{fixture, TempDir};
use std::time::Duration;

/// A run that has not ended after this is killed and fails its test (the
/// defects below ran for minutes to hours; the fixed runs end in well under
/// a second).
const WATCHDOG: Duration = Duration::from_secs(60);

/// Runs the binary (this build's, or `AXCAL_S13_BIN`): exit status (None
/// when the watchdog killed it), stdout, stderr.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    common::run::run_bin("AXCAL_S13_BIN", WATCHDOG, args)
}

/// Exit 2 with one stderr line (warnings aside) beginning `begins` and
/// holding every one of `needles`, the message whole.
fn refused(args: &[&str], begins: &str, needles: &[&str]) {
    common::run::assert_refused("AXCAL_S13_BIN", WATCHDOG, args, begins, needles);
}

/// `plan`'s search options were each bounded (`--candidates`,
/// `--iterations` up to 1e6, `--validation-poses` up to 1e5) but not their
/// product, the work: every random home is a design at a new reference whose
/// validation moment sums over every validation pose and target.
/// `--candidates 1000000` on the plan fixture (its default 200 validation
/// poses, 3 targets) ran for about half an hour (1e5 candidates with 10
/// validation poses: 26 s of CPU, measured), `--validation-poses 100000`
/// with the default 32 candidates and 150 iterations about as long. Now
/// refused before the search, naming the limit (limits::MAX_PLAN_WORK);
/// the defaults and the fuzz's small searches still plan. On the binary
/// before the fix: no exit within the watchdog's minute.
#[test]
fn plan_search_work_is_bounded_before_it_starts() {
    let d = TempDir::new(&format!("axcal-s13-plan-{}", std::process::id()));
    let robot = fixture("plan/robot.toml");
    let out = d.join("plan.csv");
    let out = out.to_str().unwrap();
    for extra in [&["--candidates", "1000000"][..], &["--validation-poses", "100000"]] {
        let mut a = vec!["plan", "--robot", &robot, "--out", out];
        a.extend_from_slice(extra);
        refused(&a, "axcal: error: invalid option: ", &["MAX_PLAN_WORK", "point evaluations"]);
        assert!(!d.join("plan.csv").exists(), "{extra:?}: a plan was written");
    }
    // a search within the bound still plans
    let (code, _, err) = run(&[
        "plan",
        "--robot",
        &robot,
        "--out",
        out,
        "--budget",
        "18",
        "--iterations",
        "2",
        "--candidates",
        "4",
        "--validation-poses",
        "10",
    ]);
    assert_eq!(code, Some(0), "{err}");
}

/// `convert --update URDF --tip LINK` with a link the URDF does not have
/// was blamed on the URDF without a line (`ur5.urdf: URDF: no link 'x'
/// reachable from the root 'base_link'`: neither `FILE:LINE:` nor a
/// documented whole-file refusal; campaign seed 3, `--tip` := '1e7'): it
/// is the option's word, now refused as the option. On the binary before
/// the fix: that URDF line.
#[test]
fn convert_update_tip_of_no_link_is_the_options_refusal() {
    let d = TempDir::new(&format!("axcal-s13-tip-{}", std::process::id()));
    let f = |n: &str| d.join(n).to_str().unwrap().to_owned();
    let (code, _, err) = run(&[
        "simulate",
        "--robot",
        &fixture("ur5/robot.toml"),
        "--readings",
        "--poses",
        "6",
        "--targets",
        "1",
        "--noise",
        "0.01",
        "--validation",
        "3",
        "--seed",
        "2",
        "--out-dir",
        &f("sim"),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let robot = fixture("ur5/robot-urdf.toml");
    let (code, _, err) =
        run(&["identify", "--robot", &robot, "--measurements", &f("sim/measurements.csv"), "--out", &f("r.json"), "--quiet"]);
    assert_eq!(code, Some(0), "{err}");
    let urdf = fixture("ur5/ur5.urdf");
    let convert = |tip: &str| {
        vec![
            "convert".to_owned(),
            "--from".into(),
            f("r.json"),
            "--robot".into(),
            robot.clone(),
            "--to".into(),
            "urdf".into(),
            "--update".into(),
            urdf.clone(),
            "--tip".into(),
            tip.into(),
            "--out".into(),
            f("out.urdf"),
        ]
    };
    let a = convert("1e7");
    refused(
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
        "axcal: error: invalid option: --tip '1e7': ",
        &["has no link of that name"],
    );
    assert!(!d.join("out.urdf").exists());
    let a = convert("tool0");
    let (code, _, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, Some(0), "--tip tool0: {err}");
}

/// A measurement file (or robot file) whose lines end in a carriage return
/// alone (classic Mac OS line endings) was refused as `FILE:1: empty file:
/// expected a header row` (its one "line" begins with the `#` comment), and
/// a longer one as a line too long: now said as what it is, at line 1, for
/// the CSV and the TOML alike. On the binary before the fix: "empty file".
#[test]
fn carriage_return_only_line_endings_are_named() {
    let d = TempDir::new(&format!("axcal-s13-cr-{}", std::process::id()));
    let cr = |from: &str, to: &str| {
        let text = std::fs::read_to_string(fixture(from)).unwrap().replace("\r\n", "\n").replace('\n', "\r");
        let p = d.join(to);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_owned()
    };
    let (meas, robot) = (cr("example/measurements.csv", "m.csv"), cr("example/robot.toml", "r.toml"));
    let out = d.join("res.json");
    let good_robot = fixture("example/robot.toml");
    for (r, bad) in [(good_robot.as_str(), &meas), (robot.as_str(), &robot)] {
        refused(
            &["identify", "--robot", r, "--measurements", &meas, "--out", out.to_str().unwrap()],
            &format!("{bad}:1: "),
            &["carriage return alone", "LF or CRLF"],
        );
    }
    assert!(!out.exists(), "no result written");
}
