//! Setup shared by the report tests (tests/report.rs, report_customer.rs,
//! report_tables.rs): a fresh folder, a JSON file read with serde_json (not
//! the engine), a command that must succeed, and the shipped example
//! identified, verified on its validation poses and reported.

use super::{axcal, fixture, identify_example};
use std::path::{Path, PathBuf};

/// An empty folder `axcal-PREFIX-NAME-PID` under the temporary directory,
/// removed when the test ends ([`super::TempDir`]).
pub fn tmp(prefix: &str, name: &str) -> super::TempDir {
    super::TempDir::new(&format!("axcal-{prefix}-{name}-{}", std::process::id()))
}

pub fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Runs axcal with `args`, asserts exit 0 and returns its standard output.
pub fn run(args: &[&str]) -> String {
    let o = axcal(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The example identified into `d/r.json` and verified on its validation
/// poses into `d/v.json`: (result, verify file).
pub fn example_verified(d: &Path) -> (PathBuf, PathBuf) {
    let (r, v) = (d.join("r.json"), d.join("v.json"));
    let o = identify_example(&r, &["--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let robot = fixture("example/robot.toml");
    let val = fixture("example/validation.csv");
    run(&["verify", "--robot", &robot, "--result", r.to_str().unwrap(), "--measurements", &val, "--out", v.to_str().unwrap()]);
    (r, v)
}

/// `axcal report --result R --verify V --out D/report EXTRA…`: (the HTML, the folder).
pub fn report(d: &Path, r: &Path, v: &Path, extra: &[&str]) -> (String, PathBuf) {
    let out = d.join("report");
    let mut args = vec!["report", "--result", r.to_str().unwrap(), "--verify", v.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    run(&args);
    (std::fs::read_to_string(out.join("report.html")).unwrap(), out)
}

/// identify with joint-angle terms (`2:scale+harmonic1,3:harmonic2`) on the
/// example with readings into `d/r.json`, and its report in `d/report`:
/// (result, HTML, report folder).
pub fn terms_report(d: &Path) -> (PathBuf, String, PathBuf) {
    std::fs::create_dir_all(d).unwrap();
    let (r, out) = (d.join("r.json"), d.join("report"));
    run(&[
        "identify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        &fixture("example-readings/measurements.csv"),
        "--terms",
        "2:scale+harmonic1,3:harmonic2",
        "--out",
        r.to_str().unwrap(),
        "--quiet",
    ]);
    run(&["report", "--result", r.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    (r, std::fs::read_to_string(out.join("report.html")).unwrap(), out)
}

/// simulate (300 free poses of the ur-like preset, a table on joint 2, a
/// warm-up drift with a step at pose 200) into `d`, and identify with a
/// table and a drift with that break: (robot file, result).
pub fn tables_and_drift(d: &Path) -> (PathBuf, PathBuf) {
    let s = d.to_str().unwrap();
    run(&[
        "simulate",
        "--preset",
        "ur-like",
        "--out-dir",
        s,
        "--readings",
        "--free-poses",
        "300",
        "--targets",
        "1",
        "--noise",
        "0.005",
        "--inject",
        "2:curve=0.02,40",
        "--drift-mm",
        "0.1",
        "--drift-poses",
        "60",
        "--drift-step-mm",
        "0.05",
        "--drift-step-at",
        "200",
    ]);
    let (robot, res) = (d.join("robot.toml"), d.join("r.json"));
    run(&[
        "identify",
        "--robot",
        robot.to_str().unwrap(),
        "--measurements",
        &format!("{s}/measurements.csv"),
        "--terms",
        "2:curve:5deg:300arcsec",
        "--drift",
        "2",
        "--drift-breaks",
        "200",
        "--out",
        res.to_str().unwrap(),
        "--quiet",
    ]);
    (robot, res)
}
