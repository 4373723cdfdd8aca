//! The usual mistakes of a first run, each told its fix in one line
//! (`FILE:LINE: …` or `axcal: …`), exit 2, no result written: a missing
//! `--out`, a typo'd option, a file in metres, readings in radians, the SA
//! export's own `Units:` line, swapped robot and measurement files, and each
//! importer option left out (`--sa-split`, `--sa-pose`, `--decimal-comma`).

mod common;
use common::{axcal, fixture};

use std::path::Path;

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-messages-{name}-{}", std::process::id()))
}

/// Runs identify with `robot`, `meas` and `extra`; asserts exit 2, one
/// line of standard error holding every needle, no result file; returns it.
fn refused(name: &str, robot: &str, meas: &str, extra: &[&str], needles: &[&str]) -> String {
    let d = tmpdir(&format!("{name}-out"));
    let out = d.join("result.json");
    let mut args = vec!["identify", "--robot", robot, "--measurements", meas, "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = axcal(&args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{name}: exit code; stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{name}: one line: {err}");
    for n in needles {
        assert!(err.contains(n), "{name}: says {n:?}: {err}");
    }
    assert!(!out.exists(), "{name}: no result written");
    err
}

/// The native example with its coordinates (columns 4-6) or its readings
/// (columns 7..) mapped, written to `dir/name`.
fn mapped(dir: &Path, name: &str, src: &str, cols: std::ops::Range<usize>, f: fn(f64) -> f64) -> String {
    let mut t = String::new();
    for l in std::fs::read_to_string(fixture(src)).unwrap().lines() {
        if l.starts_with('#') || l.starts_with("pose,") {
            t += l;
        } else {
            let v: Vec<String> = l
                .split(',')
                .enumerate()
                .map(|(k, s)| if cols.contains(&k) { format!("{:?}", f(s.parse().unwrap())) } else { s.to_string() })
                .collect();
            t += &v.join(",");
        }
        t.push('\n');
    }
    let p = dir.join(name);
    std::fs::write(&p, t).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn parser_messages_name_the_argument_and_the_similar_one() {
    let (r, m) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    let o = axcal(&["identify", "--robot", &r, "--measurements", &m]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("not provided: --out <OUT>"), "names the missing argument: {err}");

    let o = axcal(&["identify", "--robot", &r, "--measurments", &m, "--out", "x.json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("'--measurments'") && err.contains("similar argument exists: '--measurements'"), "did you mean: {err}");

    let o = axcal(&["identfy"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("similar subcommand exists: 'identify'") && err.trim_end().lines().count() == 1, "{err}");
}

#[test]
fn a_file_in_metres_is_told_to_use_length_unit_m() {
    let d = tmpdir("metres");
    let robot = fixture("example/robot.toml");
    let m = mapped(&d, "m.csv", "example/measurements.csv", 3..6, |x| x / 1000.0);
    // The nominal reach of fixtures/example (sum of sqrt(a² + d²)) and the points' extent.
    let e = refused("metres", &robot, &m, &[], &["m.csv:2: ", "but the nominal reach is", "is the file in metres? use `--length-unit m`"]);
    assert!(!e.contains("two names"), "the unit, not the target separation: {e}");
    // The same file with the unit given identifies.
    let out = d.join("ok.json");
    let o = axcal(&["identify", "--robot", &robot, "--measurements", &m, "--length-unit", "m", "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Millimetres given as metres: the limits refuse the coordinates first
    // (1047 m); a robot file in metres with data in millimetres:
    let robot_m = d.join("robot_m.toml");
    let text = std::fs::read_to_string(&robot).unwrap().replace("length_unit = \"mm\"", "length_unit = \"m\"");
    let text = scale_nominal(&text, 1e-3);
    std::fs::write(&robot_m, text).unwrap();
    let mm = mapped(&d, "mm.csv", "example/measurements.csv", 3..6, |x| x / 10.0); // tens of metres read as m: in limits
    refused("millimetres", robot_m.to_str().unwrap(), &mm, &[], &["mm.csv:2: ", "is the file in millimetres? use `--length-unit mm`"]);
}

/// The `d = ` and `a = ` values of a robot file's [[nominal]] rows times `k`.
fn scale_nominal(text: &str, k: f64) -> String {
    text.lines()
        .map(|l| match l.split_once(" = ") {
            Some((key @ ("d" | "a"), v)) => format!("{key} = {:?}", v.trim().parse::<f64>().unwrap() * k),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn readings_in_radians_are_told_to_use_angle_unit_rad() {
    let d = tmpdir("radians");
    let robot = fixture("example-readings/robot.toml");
    let m = mapped(&d, "m.csv", "example-readings/measurements.csv", 6..usize::MAX, f64::to_radians);
    refused("radians", &robot, &m, &[], &["m.csv:", "are they radians? use `--angle-unit rad`"]);
    // Said to be degrees: taken as given (and then too short to determine an axis).
    let e = refused("degrees-said", &robot, &m, &["--angle-unit", "deg"], &["m.csv:"]);
    assert!(!e.contains("are they radians"), "{e}");
    // A joint log in radians with an SA export: the same message, at the
    // joint log that holds the readings (session 16; reliability_s16).
    let (sa, log) = (fixture("import/sa_export_m.txt"), fixture("import/joint_log_rad.csv"));
    refused("log-radians", &robot, &sa, &["--poses", &log], &["joint_log_rad.csv:", "use `--angle-unit rad`"]);
}

#[test]
fn the_sa_units_line_is_honoured() {
    let robot = fixture("example-readings/robot.toml");
    let (sa, log) = (fixture("import/sa_export_m.txt"), fixture("import/joint_log_rad.csv"));
    // "// Units: Meters" (line 3): no --length-unit needed ...
    let d = tmpdir("sa-units");
    let out = d.join("r.json");
    let o = axcal(&[
        "identify",
        "--robot",
        &robot,
        "--measurements",
        &sa,
        "--poses",
        &log,
        "--angle-unit",
        "rad",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // ... and a contradicting one is refused at that line.
    refused(
        "sa-units-contradicted",
        &robot,
        &sa,
        &["--poses", &log, "--angle-unit", "rad", "--length-unit", "mm"],
        &["sa_export_m.txt:3: ", "the export says its unit is m but --length-unit mm was given"],
    );
}

#[test]
fn swapped_robot_and_measurement_files_are_named() {
    let (r, m) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    refused("swapped", &m, &r, &[], &["measurements.csv:2: ", "not a robot TOML: are --robot and --measurements swapped?"]);
    // The points file given a robot TOML (robot correct).
    refused(
        "toml-as-points",
        &r,
        &r,
        &[],
        &["robot.toml:1: ", "is a TOML line, not tracker points: are --robot and --measurements swapped?"],
    );
    // An SA export given as the robot.
    refused(
        "sa-as-robot",
        &fixture("import/sa_export_m.txt"),
        &r,
        &[],
        &["sa_export_m.txt:1: ", "SpatialAnalyzer export, not a robot TOML"],
    );
}

#[test]
fn each_importer_option_left_out_is_named() {
    let robot = fixture("example-readings/robot.toml");
    let log = fixture("import/joint_log_rad.csv");
    let log_args = ["--poses", log.as_str(), "--angle-unit", "rad"];
    // One name per point, pose_target.
    refused("sa-split", &robot, &fixture("import/sa_one_name_unc.txt"), &log_args, &["sa_one_name_unc.txt:5: ", "give --sa-split '_'"]);
    // Group = SMR, Target = pose: with and without a joint log.
    let comma = fixture("import/sa_comma_extras.txt");
    refused("sa-pose", &robot, &comma, &log_args, &["sa_comma_extras.txt:4: ", "give --sa-pose target"]);
    refused("sa-pose-no-log", &robot, &comma, &[], &["sa_comma_extras.txt:4: ", "give --sa-pose target"]);
    // Semicolons and a decimal comma.
    let columns = "pose=Point,joint=Axis,target=SMR,x=X [in],y=Y [in],z=Z [in],q1=A1,q2=A2,q3=A3,q4=A4,q5=A5,q6=A6";
    refused(
        "decimal-comma",
        &robot,
        &fixture("import/tracker_semicolon_in.csv"),
        &["--format", "delimited", "--columns", columns, "--length-unit", "in"],
        &["tracker_semicolon_in.csv:2: ", "for a decimal comma give --decimal-comma"],
    );
}
