//! Regression tests of session 12 (issue #25): the typed ISO 9283
//! evaluation reader (formats::iso_file) and what fresh fuzz seeds found,
//! through the real binary; each failed on the binary before its fix (said
//! in each test's doc).

mod common;
use common::{fixture, TempDir};
use std::path::Path;

/// The binary: this build's, or `AXCAL_S12_BIN` (to show by hand that a
/// test fails on an older binary).
fn run(args: &[&str]) -> (i32, String, String) {
    let bin = std::env::var("AXCAL_S12_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_axcal").to_string());
    let o = std::process::Command::new(bin).args(args).output().expect("run axcal");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(args: &[&str]) {
    let (code, _, err) = run(args);
    assert_eq!(code, 0, "{args:?}: {err}");
}

/// Exit 2, one stderr line beginning `FILE:LINE:`, the message whole (not
/// ending cut, '…') and saying `needle`.
fn refused_at(args: &[&str], file: &Path, line: usize, needle: &str) {
    let (code, _, err) = run(args);
    assert_eq!(code, 2, "{args:?}: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("axcal: warning:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with(&format!("{}:{line}: ", file.display())), "at line {line}: {err}");
    assert!(lines[0].contains(needle) && !lines[0].ends_with('…'), "'{needle}' in: {err}");
}

/// An ISO run of three targets (orientation figures too), 6 cycles, its
/// result and evaluation (calibrated and nominal models) in `d`.
fn iso_run(d: &TempDir) -> (String, String, String) {
    let robot = fixture("example-readings/robot.toml");
    let f = |n: &str| d.join(n).to_str().unwrap().to_owned();
    ok(&["iso9283", "plan", "--robot", &robot, "--cube", "400", "--cycles", "6", "--out", &f("test.csv")]);
    ok(&[
        "simulate",
        "--robot",
        &robot,
        "--seed",
        "3",
        "--targets",
        "3",
        "--iso",
        &f("test.csv"),
        "--repeatability",
        "0.02",
        "--out-dir",
        &f("sim"),
    ]);
    ok(&["identify", "--robot", &robot, "--measurements", &f("sim/measurements.csv"), "--out", &f("r.json"), "--quiet"]);
    let args =
        ["--robot", &robot, "--measurements", &f("sim/iso.csv"), "--result", &f("r.json"), "--drift-cycles", "2", "--out", &f("iso.json")];
    ok(&[&["iso9283", "evaluate"][..], &args].concat());
    (robot, f("r.json"), f("iso.json"))
}

/// The reader reads back every field the writer writes: the document
/// parsed by `formats::iso_file` and written again is the file, byte for
/// byte (orientation, distances and drift present, both models).
#[test]
fn the_iso_reader_reads_back_what_evaluate_writes() {
    let d = TempDir::new(&format!("axcal-rel-s12-{}-iso-round", std::process::id()));
    let (_, _, iso) = iso_run(&d);
    let text = std::fs::read_to_string(&iso).unwrap();
    let doc = axcal::formats::iso_file::parse_evaluation(&text, Path::new(&iso), Some("mm")).unwrap();
    assert_eq!(doc.models.len(), 2);
    for m in &doc.models {
        assert!(!m.orientation.is_empty() && !m.distances.is_empty() && !m.drift.is_empty(), "{}: every section filled", m.model);
    }
    assert!(doc.attained_base.is_some() && doc.commanded_base.is_some());
    assert_eq!(axcal::io::json::to_string(&doc).unwrap() + "\n", text);
}

/// Every kind of number of an ISO evaluation bounded at its own line
/// (`report --iso`). Main's binary (4ee27f9, before the typed reader)
/// wrote a report with exit 0 for every one of these files but the
/// `commanded_base` position (checked by hand): an RP's U of −1, a
/// pose's 1 cycle, 0 Monte Carlo trials, a pose P9 of a 5-pose file, a
/// target not in the file, an attained point's cycle 0, 1 cycle per drift
/// group, a reversed 95 % interval, an orientation AP of 720°, a
/// registration variance of 1e300, and the models listing their poses in
/// another order.
#[test]
fn every_number_of_an_iso_evaluation_is_refused_at_its_line() {
    let d = TempDir::new(&format!("axcal-rel-s12-{}-iso-bounds", std::process::id()));
    let (_, res, iso) = iso_run(&d);
    let text = std::fs::read_to_string(&iso).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    const MARK: f64 = 123456.78125;
    type Edit = (&'static str, fn(&mut serde_json::Value), &'static str, &'static str);
    let cases: [Edit; 10] = [
        ("rp U", |v| v["models"][0]["poses"][1]["rp"]["U"] = MARK.into(), "-1", "length -1: must lie in [0, "),
        ("cycles", |v| v["models"][1]["poses"][2]["cycles"] = MARK.into(), "1", "cycles 1: must lie in [2, 6]"),
        ("mc_trials", |v| v["models"][0]["poses"][0]["rp"]["mc_trials"] = MARK.into(), "0", "Monte Carlo trials 0"),
        ("pose", |v| v["models"][0]["distances"][0]["to"] = MARK.into(), "\"P9\"", "pose 'P9': not one of the file's poses P1..P5"),
        ("target", |v| v["commanded_base"][3]["target"] = MARK.into(), "\"S7\"", "target 'S7': not one of the file's targets"),
        ("cycle", |v| v["attained_base"][4]["cycle"] = MARK.into(), "0", "cycle number 0"),
        ("drift", |v| v["models"][1]["drift"][0]["group_cycles"] = MARK.into(), "1", "drift cycles 1"),
        ("interval", |v| v["models"][0]["poses"][0]["rp"]["interval95"][0] = MARK.into(), "1e3", "its low end is above its high end"),
        ("angle", |v| v["models"][0]["orientation"][0]["ap_abc_deg"][2]["value"] = MARK.into(), "720", "angle (degrees) 720"),
        ("variance", |v| v["models"][0]["poses"][0]["ap_budget"]["registration_variance"] = MARK.into(), "1e300", "variance 1e300"),
    ];
    let bad = d.join("bad.json");
    let out = d.join("report");
    for (label, edit, literal, needle) in cases {
        let mut w = v.clone();
        edit(&mut w);
        let t = serde_json::to_string_pretty(&w).unwrap();
        let at = t.find("123456.78125").unwrap_or_else(|| panic!("{label}: the mark"));
        let line = 1 + t[..at].matches('\n').count();
        // the interval's low end is checked against its high end: the error is at the array's end
        let line = if label == "interval" { line + 2 } else { line };
        std::fs::write(&bad, t.replacen("123456.78125", literal, 1)).unwrap();
        if std::env::var_os("AXCAL_S12_BIN").is_some() {
            // by hand on an older binary: say what it does with each file
            let (code, _, err) = run(&["report", "--result", &res, "--iso", s(&bad), "--out", s(&out)]);
            println!("{label}: exit {code} {}", err.trim_end());
            let _ = std::fs::remove_dir_all(&out);
            continue;
        }
        refused_at(&["report", "--result", &res, "--iso", s(&bad), "--out", s(&out)], &bad, line, needle);
        assert!(!out.exists(), "{label}");
    }
    // the models side by side: the calibrated one's poses in another order
    let mut w = v.clone();
    w["models"][1]["poses"].as_array_mut().unwrap().swap(0, 1);
    let t = serde_json::to_string_pretty(&w).unwrap();
    let second = t.match_indices("\"model\"").nth(1).unwrap().0;
    std::fs::write(&bad, &t).unwrap();
    let line = 1 + t[..second].matches('\n').count();
    refused_at(&["report", "--result", &res, "--iso", s(&bad), "--out", s(&out)], &bad, line, "lists other poses than model 'nominal'");
    // in metres a length's bound is 1,000 m: the file's first length beyond it
    // (positions of 2 m in mm read as m) refused at its own line (the lib's reader, no result to match)
    let t = text.replacen("\"length_unit\": \"mm\"", "\"length_unit\": \"m\"", 1);
    let e = axcal::formats::iso_file::parse_evaluation(&t, &bad, None).unwrap_err().to_string();
    let rest = e.strip_prefix(&format!("{}:", bad.display())).unwrap_or_else(|| panic!("{e}"));
    let (line, msg) = rest.split_once(": ").unwrap();
    let number = msg.strip_prefix("ISO 9283 evaluation: length ").and_then(|m| m.split_once(": must lie in [-1000, 1000]")).map(|x| x.0);
    let number = number.unwrap_or_else(|| panic!("{e}"));
    assert!(number.parse::<f64>().unwrap().abs() > 1000.0, "{e}");
    assert!(t.lines().nth(line.parse::<usize>().unwrap() - 1).unwrap().contains(number), "{e}");
    // and in mm the same numbers are read
    axcal::formats::iso_file::parse_evaluation(&text, &bad, None).unwrap();
}

/// Fresh fuzz seed 31337, run #12599: `identify --fix 'axis 2' --fix-from
/// nominal` with a robot file truncated before its `[[nominal]]` rows was
/// refused as an option (`axcal: error: invalid option: --fix-from nominal
/// needs ...`), not naming the file that lacks the model; now `ROBOT: has
/// no [[nominal]] model ...` (a whole-file refusal of docs/formats.md's
/// table). Main's binary (0415df8) printed the option refusal.
#[test]
fn fix_from_nominal_without_a_nominal_model_names_the_robot_file() {
    let d = TempDir::new(&format!("axcal-rel-s12-{}-fix-from", std::process::id()));
    let text = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let cut = text.find("[[nominal]]").unwrap();
    let robot = d.join("robot.toml");
    std::fs::write(&robot, &text[..cut]).unwrap();
    let out = d.join("r.json");
    let meas = fixture("example-readings/measurements.csv");
    let (code, _, err) =
        run(&["identify", "--robot", s(&robot), "--measurements", &meas, "--fix", "axis 2", "--fix-from", "nominal", "--out", s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.starts_with(&format!("{}: has no [[nominal]] model", robot.display())), "{err}");
    assert!(!out.exists());
}
