//! Regression tests for issue #25 found by the fuzz and the mutation loops
//! of sessions 8 and 9, through the real binary; each failed on the binary
//! before its fix (said in each test's doc).

mod common;
use common::fixture;
#[path = "common/result_axes.rs"]
mod result_axes;
use result_axes::{assert_axes_near, axes_of, json, Axis};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-rel-s9-{}-{name}", std::process::id()))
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

/// The example's sweeps (no readings) with one coordinate of one row moved
/// by `delta` mm (`row`: 0-based among the data rows).
fn gross(d: &Path, row: usize, coord: &str, delta: f64) -> PathBuf {
    let text = std::fs::read_to_string(fixture("example/measurements.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let h = lines.iter().position(|l| l.starts_with("pose,")).unwrap();
    let k = lines[h].split(',').position(|c| c == coord).unwrap();
    let mut f: Vec<String> = lines[h + 1 + row].split(',').map(str::to_owned).collect();
    f[k] = format!("{}", f[k].parse::<f64>().unwrap() + delta);
    lines[h + 1 + row] = f.join(",");
    let p = d.join(format!("gross-{row}-{coord}.csv"));
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

/// Session 8's found-and-left (#25): one point of a sweep metres off made
/// `--method chain` refuse the file ("sweep '4' (joint 4)'s fit ended on the
/// reversed axis (8596 sigma ...): refused", or "the fit rejected 117 of its
/// 120 points as outliers") where `--method circle` drops the point: the
/// chain was seeded by least-squares circles, which the point pulls away.
/// Now the chain refits from robust circle seeds, says so, and drops the
/// point: its axes agree with the fit of the clean file within 5 quoted σ.
#[test]
fn a_gross_coordinate_error_in_one_sweep_point_is_dropped_by_chain() {
    let d = tmp("gross");
    let robot = fixture("example/robot.toml");
    let clean = d.join("clean.json");
    ok(&["identify", "--robot", &robot, "--measurements", &fixture("example/measurements.csv"), "--out", s(&clean), "--quiet"]);
    let axes = |p: &Path| -> Vec<Axis> { axes_of(&json(p)) };
    let want = axes(&clean);
    let text = std::fs::read_to_string(fixture("example/measurements.csv")).unwrap();
    let data: Vec<&str> = text.lines().skip_while(|l| !l.starts_with("pose,")).skip(1).collect();
    for (row, coord, delta) in [(448, "y", 2000.0), (137, "z", 5000.0)] {
        let m = gross(&d, row, coord, delta);
        let out = d.join(format!("r{row}.json"));
        let (code, _, err) = run(&["identify", "--robot", &robot, "--measurements", s(&m), "--out", s(&out), "--method", "chain"]);
        assert_eq!(code, 0, "row {row} {coord} + {delta}: {err}");
        assert!(err.contains("refitted from robust circle seeds"), "the refit is said: {err}");
        assert_axes_near(&axes(&out), &want, &format!("row {row}"));
        // the one point moved is the one dropped
        let f: Vec<&str> = data[row].split(',').collect();
        let res = &json(&out)["residuals"];
        assert_eq!(res["outliers"], 1, "row {row}: one point dropped: {res}", res = res["outlier_points"]);
        assert_eq!(res["outlier_points"], serde_json::json!([{ "pose": f[0], "target": f[2] }]), "row {row}");
        let (code, _, err) =
            run(&["identify", "--robot", &robot, "--measurements", s(&m), "--out", s(&d.join("c.json")), "--method", "circle"]);
        assert_eq!(code, 0, "circle drops it too: {err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Session 8's found-and-left (#25): `identify --drift 20` on the example
/// with readings warned "the data cannot identify this combination: : held
/// at the seed" (a direction of the drift spline no coordinate holds 5 % of:
/// an empty list). Every such warning now names coordinates.
#[test]
fn a_spread_gauge_direction_is_named() {
    let d = tmp("spread");
    let (r, m) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    let (code, _, err) = run(&["identify", "--robot", &r, "--measurements", &m, "--out", s(&d.join("r.json")), "--drift", "20"]);
    assert_eq!(code, 0, "{err}");
    let gauge: Vec<&str> = err.lines().filter(|l| l.contains("cannot identify this combination")).collect();
    assert!(!gauge.is_empty(), "the drift has gauge directions: {err}");
    for l in &gauge {
        let name = l.split("combination: ").nth(1).and_then(|x| x.split(": held").next()).unwrap_or("");
        assert!(name.chars().any(|c| c.is_ascii_digit()) && name.contains("drift"), "unnamed: {l}");
    }
    assert!(gauge.iter().any(|l| l.contains("spread over")), "the spread direction of --drift 20: {gauge:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The fuzz at 2,000 runs a subcommand, seed 20261224: a partials file
/// whose `seconds` (or a sum of squares) is 1e308, within the old check
/// (finite, not negative), was merged and printed as `inf` ms per trial
/// (exit 0). Sums are now at most limits::MAX_PARTIAL_SUM, refused at their
/// line.
#[test]
fn merge_refuses_sums_that_overflow_when_merged() {
    let d = tmp("merge-big");
    let cfg = d.join("study.toml");
    std::fs::write(&cfg, "seed = 5\ntrials = 12\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.01]\nposes = [4]\n")
        .unwrap();
    let shards = d.join("shards");
    for sh in ["0/2", "1/2"] {
        ok(&["study", "--config", s(&cfg), "--out", s(&shards), "--shard", sh]);
    }
    for field in ["seconds", "val2"] {
        let p = shards.join("partials-0-of-2.json");
        let text = std::fs::read_to_string(&p).unwrap();
        let key = format!("\"{field}\": ");
        let at = text.find(&key).unwrap_or_else(|| panic!("{field} in {text}")) + key.len();
        let end = at + text[at..].find([',', '\n', '}']).unwrap();
        let bad = d.join(format!("bad-{field}"));
        std::fs::create_dir_all(&bad).unwrap();
        std::fs::copy(shards.join("partials-1-of-2.json"), bad.join("partials-1-of-2.json")).unwrap();
        let edited = bad.join("partials-0-of-2.json");
        std::fs::write(&edited, format!("{}1e308{}", &text[..at], &text[end..])).unwrap();
        let line = text[..at].lines().count();
        let (code, out, err) = run(&["study", "merge", s(&bad), "--out", s(&d.join(format!("m-{field}")))]);
        assert_eq!(code, 2, "{field} = 1e308 merged: {out}{err}");
        assert!(err.starts_with(&format!("{}:{line}: ", edited.display())), "{err}");
        assert!(!out.contains("inf") && err.contains("at most 1e100"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Found by the hypothesis tests of the ISO functions (session 9): `iso9283
/// plan --cycles 100000000` was taken and ran past 20 s toward a test file of
/// gigabytes (no upper bound); the cycles are now at most
/// limits::MAX_ISO_CYCLES (five poses a cycle: the most poses simulate
/// takes), refused before any work.
#[test]
fn iso_plan_cycles_are_bounded() {
    let d = tmp("iso-cycles");
    let out = d.join("test.csv");
    let pr = fixture("plan/robot.toml");
    // (the refusal comes before any work; a test does not time it)
    let (code, _, err) =
        run(&["iso9283", "plan", "--robot", &pr, "--cycles", "100000000", "--centre", "850,150,1290", "--cube", "auto", "--out", s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.starts_with("axcal: error: invalid option: --cycles 100000000: at most 20000"), "{err}");
    assert!(!out.exists());
    let max = axcal::limits::MAX_ISO_CYCLES.to_string();
    ok(&["iso9283", "plan", "--robot", &pr, "--cycles", &max, "--centre", "850,150,1290", "--cube", "auto", "--out", s(&out)]);
    let rows = std::fs::read_to_string(&out).unwrap().lines().filter(|l| l.starts_with('P')).count();
    assert!(rows >= 5 * axcal::limits::MAX_ISO_CYCLES, "{rows} rows");
    let _ = std::fs::remove_dir_all(&d);
}

/// #25 review: a result's `identifiability.parameter_std` was only checked
/// finite and not negative when read, so a σ of 1e300 reached verify's
/// parameter covariance (squared to inf). Each σ is now at most
/// limits::MAX_PARAMETER_STD (1 km for a length, in the file's length unit;
/// 1e6 for an angle or a term), refused at the field's line; the limit
/// itself is accepted.
#[test]
fn parameter_std_is_bounded_when_a_result_is_read() {
    let d = tmp("pstd");
    let (robot, meas, val) =
        (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"), fixture("example-readings/validation.csv"));
    let res = d.join("r.json");
    ok(&["identify", "--robot", &robot, "--measurements", &meas, "--out", s(&res), "--quiet"]);
    let v = json(&res);
    let names: Vec<String> =
        v["identifiability"]["parameter_names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap().to_owned()).collect();
    let length = names.iter().position(|n| n == "axis 2 position (across 1)").expect("a length coordinate");
    let angle = names.iter().position(|n| n == "axis 2 direction (tilt 1)").expect("an angle coordinate");
    for (k, value, refused) in [(length, 1.0001e6, true), (angle, 2e6, true), (length, 1e6, false), (angle, 1e6, false)] {
        let mut e = v.clone();
        e["identifiability"]["parameter_std"][k] = serde_json::json!(value);
        let text = serde_json::to_string_pretty(&e).unwrap();
        let edited = d.join("edited.json");
        std::fs::write(&edited, &text).unwrap();
        let line = text[..text.find("\"parameter_std\"").unwrap()].lines().count(); // (the key's line counts: indented)
        let out = d.join("v.json");
        let _ = std::fs::remove_file(&out);
        let (code, _, err) = run(&["verify", "--robot", &robot, "--result", s(&edited), "--measurements", &val, "--out", s(&out)]);
        if refused {
            assert_eq!(code, 2, "{} = {value}: {err}", names[k]);
            let unit = if k == length { " mm" } else { "" };
            let want = format!(
                "{}:{line}: parameter_std of '{}' is {}{unit}: a σ is at most {}{unit}",
                edited.display(),
                names[k],
                axcal::limits::show(value),
                axcal::limits::show(1e6)
            );
            assert!(err.starts_with(&want), "{err}\nwant {want}");
            assert_eq!(err.trim_end().lines().count(), 1, "{err}");
            assert!(!out.exists());
        } else {
            assert_eq!(code, 0, "{} = {value} (the limit) is taken: {err}", names[k]);
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}
