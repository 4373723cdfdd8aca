//! Regression tests for issue #25 found by the fuzz on fresh seeds
//! (session 10: seeds 20261224, 5, 777), through the real binary; each
//! failed on the binary before its fix (said in each test's doc).

mod common;
use common::{fixture, TempDir};
use std::path::Path;

fn run(args: &[&str]) -> (i32, String, String) {
    let o = common::axcal(args);
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Exit 2, one stderr line beginning `FILE:LINE:`, the message whole (not
/// ending cut, '…') and saying `needle`.
fn refused_at(args: &[&str], file: &Path, line: usize, needle: &str) {
    let (code, _, err) = run(args);
    assert_eq!(code, 2, "{args:?}: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("axcal: warning:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with(&format!("{}:{line}: ", file.display())), "{err}");
    assert!(lines[0].contains(needle) && !lines[0].ends_with('…'), "{err}");
}

/// Seed 5, run #1874: a `"` opening a joint reading (q6 of line 222 of
/// example-readings) makes the CSV field run on over the next rows; the
/// refusal echoed the whole field (rows and newlines) and was cut at 400
/// characters, its end lost. Now the field is quoted short (40
/// characters) and the message ends whole.
#[test]
fn a_field_running_over_rows_is_echoed_short() {
    let d = TempDir::new(&format!("axcal-rel-s10-{}-quote", std::process::id()));
    let text = std::fs::read_to_string(fixture("example-readings/measurements.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let l = &mut lines[221];
    let at = l.rfind(',').unwrap() + 1;
    l.insert(at, '"');
    let meas = d.join("m.csv");
    std::fs::write(&meas, lines.join("\n") + "\n").unwrap();
    let robot = fixture("example-readings/robot.toml");
    let out = d.join("r.json");
    refused_at(&["identify", "--robot", &robot, "--measurements", s(&meas), "--out", s(&out)], &meas, 222, "is not a number");
    assert!(!out.exists());
}

/// Seed 5, run #4153: a result whose sweep names joint 0 panicked in
/// `report` (exit 101, report/plots.rs: `joint - 1` out of bounds); now
/// every sweep's joint (1..N) and its range and RMS are checked where the
/// result is read, refused at the sweep's line.
#[test]
fn a_result_sweep_of_joint_0_is_refused_at_its_line() {
    let d = TempDir::new(&format!("axcal-rel-s10-{}-sweep", std::process::id()));
    let res = d.join("r.json");
    let o = common::identify_example(&res, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    let sweeps = v["sweeps"].as_array_mut().expect("the result's sweeps");
    let k = sweeps.len() - 1;
    let name = sweeps[k]["sweep"].as_str().unwrap().to_owned();
    sweeps[k]["joint"] = 0.into();
    let text = serde_json::to_string_pretty(&v).unwrap();
    std::fs::write(&res, &text).unwrap();
    let line = 1 + text[..text.find(&format!("\"sweep\": \"{name}\"")).unwrap()].matches('\n').count();
    let out = d.join("report");
    refused_at(&["report", "--result", s(&res), "--out", s(&out)], &res, line, "has joint 0");
    // a range beyond any joint's, refused alike
    v["sweeps"][k]["joint"] = 1.into();
    v["sweeps"][k]["range"] = 1e300.into();
    std::fs::write(&res, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    refused_at(&["report", "--result", s(&res), "--out", s(&out)], &res, line, "range is 1e300");
}

/// Seed 20261225, run #23653: a curve table's row with `q = -1e308` drew
/// `inf` into report's joint_table_3.svg (exit 0); the rows of
/// `joint_tables` were not checked. Now each row's reading lies within
/// its table's range (one width either side) and its values are bounded,
/// refused at the section's line.
#[test]
fn a_curve_table_row_out_of_its_range_is_refused() {
    edited_table_refused("table", |v| v["table"][1]["q"] = (-1e308).into(), "q = -1e308 is out of range");
}

/// Review of e574029: the table's range itself was checked only finite and
/// increasing, so [-1e308, 1e308] made the rows' bound (one width either
/// side) infinite and report's axis ±inf. The range is now within ±36000°
/// (limits::MAX_ANGLE_DEG), refused at the section's line; on the binary
/// before this test's commit the same file ran on (exit 0).
#[test]
fn a_curve_table_range_beyond_any_reading_is_refused() {
    edited_table_refused(
        "range",
        |v| v["range"] = serde_json::json!([-1e308, 1e308]),
        "joint_tables: joint 3's range [-1e308, 1e308] is beyond ±36000 deg",
    );
}

/// example-readings identified with a table on joint 3, its table edited by
/// `edit`: report refuses the result at the `joint_tables` line, saying
/// `needle`, and writes nothing.
fn edited_table_refused(name: &str, edit: impl Fn(&mut serde_json::Value), needle: &str) {
    let d = TempDir::new(&format!("axcal-rel-s10-{}-{name}", std::process::id()));
    let (rr, rm) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    let res = d.join("r.json");
    let (code, _, err) =
        run(&["identify", "--robot", &rr, "--measurements", &rm, "--out", s(&res), "--terms", "2:scale,3:curve", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    edit(&mut v["joint_tables"]["tables"][0]);
    let text = serde_json::to_string_pretty(&v).unwrap();
    std::fs::write(&res, &text).unwrap();
    let line = 1 + text[..text.find("\"joint_tables\"").unwrap()].matches('\n').count();
    let out = d.join("report");
    refused_at(&["report", "--result", s(&res), "--robot", &rr, "--out", s(&out)], &res, line, needle);
    assert!(!out.exists());
}

/// Fuzz seed 20261225, run #25486 (re-run at the end of session 11): an
/// ISO 9283 evaluation whose `"kind"` key was mutated (`"kint"`) was
/// refused by report as `FILE: not an ISO 9283 evaluation`, without a line,
/// because the line was looked up at the key. Now at the key, or line 1
/// (the object's start) when the key is missing.
#[test]
fn an_iso_file_without_its_kind_key_is_refused_at_a_line() {
    let d = TempDir::new(&format!("axcal-rel-s10-{}-iso-kind", std::process::id()));
    let (rr, rm) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    let res = d.join("r.json");
    let (code, _, err) = run(&["identify", "--robot", &rr, "--measurements", &rm, "--out", s(&res), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let iso = d.join("iso.json");
    std::fs::write(&iso, "{\n  \"axcal_version\": \"0.1.0\",\n  \"kint\": \"iso9283\"\n}\n").unwrap();
    let out = d.join("report");
    let args = ["report", "--result", s(&res), "--robot", &rr, "--iso", s(&iso), "--out", s(&out)];
    refused_at(&args, &iso, 1, "not an ISO 9283 evaluation");
    // with the key, at its line
    std::fs::write(&iso, "{\n  \"axcal_version\": \"0.1.0\",\n  \"kind\": \"verify\"\n}\n").unwrap();
    refused_at(&args, &iso, 3, "not an ISO 9283 evaluation");
    assert!(!out.exists());
}

/// Fresh fuzz seed 424242, run #4894 (end of session 11): an ISO 9283
/// evaluation whose `commanded_base` x was -1e308 passed report's reading
/// (finite) and drew `inf` into iso9283_plane.svg (exit 0). The commanded
/// and attained positions are now lengths within ±limits::MAX_LENGTH_MM,
/// refused at their section's line, the number in short form. Main's
/// binary takes this test's file (exit 0; checked by hand), and drew `inf`
/// for the fuzz's own file. Since session 12 the typed reader
/// (formats::iso_file) refuses it at the number's line.
#[test]
fn an_iso_position_beyond_any_length_is_refused_at_its_section() {
    let d = TempDir::new(&format!("axcal-rel-s10-{}-iso-base", std::process::id()));
    let robot = fixture("example-readings/robot.toml");
    let f = |n: &str| d.join(n).to_str().unwrap().to_owned();
    let ok = |args: &[&str]| {
        let (code, _, err) = run(args);
        assert_eq!(code, 0, "{args:?}: {err}");
    };
    ok(&["iso9283", "plan", "--robot", &robot, "--cube", "400", "--out", &f("test.csv")]);
    ok(&["simulate", "--robot", &robot, "--seed", "3", "--iso", &f("test.csv"), "--repeatability", "0.02", "--out-dir", &f("sim")]);
    ok(&["identify", "--robot", &robot, "--measurements", &f("sim/measurements.csv"), "--out", &f("r.json"), "--quiet"]);
    ok(&["iso9283", "evaluate", "--robot", &robot, "--measurements", &f("sim/iso.csv"), "--result", &f("r.json"), "--out", &f("iso.json")]);
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(f("iso.json")).unwrap()).unwrap();
    assert!(v["commanded_base"].as_array().is_some_and(|a| !a.is_empty()), "the evaluation has commanded positions");
    // the plot's target's P4, as in the fuzz's case
    let first = v["targets"][0].as_str().unwrap().to_owned();
    let k = v["commanded_base"].as_array().unwrap().iter().position(|e| e["pose"] == "P4" && e["target"] == first.as_str()).unwrap();
    v["commanded_base"][k]["base"][0] = (-1e308).into();
    let text = serde_json::to_string_pretty(&v).unwrap();
    let iso = d.join("iso.json");
    std::fs::write(&iso, &text).unwrap();
    // (since session 12 at the number's own line, formats::iso_file)
    let line = 1 + text[..text.find("e+308").or(text.find("e308")).unwrap()].matches('\n').count();
    let out = d.join("report");
    refused_at(
        &["report", "--result", &f("r.json"), "--iso", s(&iso), "--out", s(&out)],
        &iso,
        line,
        "length -1e308: must lie in [-1000000, 1000000]",
    );
    assert!(!out.exists());
}
