//! What `--terms auto` chooses, says and weighs (issue #21, session 16):
//! a model of curve tables (or a drift) alone is named as such in the
//! printed model line, the result's `terms.model` and the report, and
//! verify predicts with it; a label naming a table or a drift the result
//! does not hold is refused where the file is read. `AXCAL_S16_TERMS_BIN`
//! runs the CLI tests on another binary (to show by hand that a test fails
//! on an older one).

mod common;
use common::TempDir;
use std::path::Path;
use std::time::Duration;

/// A run that has not ended after this is killed and fails its test.
const WATCHDOG: Duration = Duration::from_secs(300);

/// The binary (this build's, or `AXCAL_S16_TERMS_BIN`): exit status, stdout, stderr.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    common::run::run_bin("AXCAL_S16_TERMS_BIN", WATCHDOG, args)
}

/// A run that must succeed: its standard output.
fn ok(args: &[&str]) -> String {
    let (code, out, err) = run(args);
    assert_eq!(code, Some(0), "{args:?}: {err}");
    out
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The mean held-out point error of a verify file, recomputed here from
/// each point's `after_xyz` (measured − predicted), never its summary; and
/// the count of points scored.
fn held_out(verify: &Path) -> (usize, f64) {
    let v = json(verify);
    let e: Vec<f64> = v["points"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["after_xyz"].as_array())
        .map(|x| x.iter().map(|c| c.as_f64().unwrap().powi(2)).sum::<f64>().sqrt())
        .collect();
    (e.len(), e.iter().sum::<f64>() / e.len().max(1) as f64)
}

/// Mean norm of an isotropic 3-D Gaussian error of σ per coordinate: 2√(2/π)·σ.
fn norm_mean(sigma: f64) -> f64 {
    2.0 * (2.0 / std::f64::consts::PI).sqrt() * sigma
}

/// A table on joint 2 (0.05° amplitude, period 30°: `simulate --inject
/// 2:curve=0.05,30`), 150 free poses of the industrial arm, 2 targets,
/// 0.01 mm noise, no other true term. `--terms auto` keeps a table (its
/// nested CV: 0.017 against the geometric 0.58 mm), and on main's binary
/// the summary printed "model: geometry only (joint-angle terms: none,
/// auto)" and the result wrote `terms.model` "none" (the set of
/// parametric terms was empty; the table itself was in `joint_tables`).
/// Now the model line, `terms.model` and the report name `2:curve:…`.
/// Verify applied the table on main too (the held-out error below): the
/// label was wrong, not the prediction. Bounds: a right model's held-out
/// point error is the noise's norm, 2√(2/π)·σ = 0.0160 mm, plus a
/// prediction error of a few % (about 40 parameters on 300 points): at
/// most 1.25× that; the geometric model, without the table, is ~0.58 mm
/// (the table's 0.05° at the arm's ~1 m lever), at least 10× auto.
/// Failed on main's binary (the model line).
#[test]
fn a_model_of_tables_alone_is_named_and_applied() {
    let dir = TempDir::new(&format!("axcal-s16-tables-{}", std::process::id()));
    let d = |p: &str| dir.join(p).to_string_lossy().into_owned();
    ok(&[
        "simulate",
        "--preset",
        "industrial6",
        "--seed",
        "3",
        "--targets",
        "2",
        "--readings",
        "--free-poses",
        "150",
        "--noise",
        "0.01",
        "--range-deg",
        "120",
        "--inject",
        "2:curve=0.05,30",
        "--validation",
        "100",
        "--out-dir",
        &d("s"),
    ]);
    let (robot, meas, val) = (d("s/robot.toml"), d("s/measurements.csv"), d("s/validation.csv"));
    let out = ok(&["identify", "--robot", &robot, "--measurements", &meas, "--out", &d("auto.json"), "--terms", "auto"]);
    ok(&["identify", "--robot", &robot, "--measurements", &meas, "--out", &d("geo.json"), "--terms", "none"]);
    let line = out.lines().find(|l| l.starts_with("model:")).expect("a model line");
    let r = json(&dir.join("auto.json"));
    let model = r["terms"]["model"].as_str().unwrap().to_string();
    let tables: Vec<u64> =
        r["joint_tables"]["tables"].as_array().map_or(vec![], |t| t.iter().map(|x| x["joint"].as_u64().unwrap()).collect());
    println!("{line}\nterms.model {model}, tables on {tables:?}");
    assert!(tables.contains(&2), "auto keeps the table on joint 2: {tables:?}");
    assert!(line.contains("curve tables 2:curve:") && !line.contains("geometry only"), "the model line names the table: {line}");
    assert!(model.split(',').any(|i| i.starts_with("2:curve:")), "terms.model names the table: {model}");
    for m in ["auto", "geo"] {
        ok(&[
            "verify",
            "--robot",
            &robot,
            "--result",
            &d(&format!("{m}.json")),
            "--measurements",
            &val,
            "--out",
            &d(&format!("{m}-v.json")),
        ]);
    }
    let ((na, a), (ng, g)) = (held_out(&dir.join("auto-v.json")), held_out(&dir.join("geo-v.json")));
    println!("held out: auto {a:.4} mm ({na} points), geometric {g:.4} mm ({ng})");
    assert_eq!((na, ng), (200, 200), "every validation point scored");
    assert!(a <= 1.25 * norm_mean(0.01), "verify predicts with the table: auto {a:.4} mm");
    assert!(g >= 10.0 * a, "the table is what the geometric model lacks: {g:.4} vs {a:.4}");
    // the report names the model as the result does
    ok(&["report", "--result", &d("auto.json"), "--out", &d("rep")]);
    let html = std::fs::read_to_string(dir.join("rep/report.html")).unwrap();
    assert!(html.contains(&format!("<code>{model}</code>")), "the report names {model}");
    // a label naming a table the result does not hold is refused where the file is read
    let mut bad = r.clone();
    bad.as_object_mut().unwrap().remove("joint_tables");
    std::fs::write(dir.join("bad.json"), serde_json::to_string_pretty(&bad).unwrap()).unwrap();
    let (code, _, err) = run(&["verify", "--robot", &robot, "--result", &d("bad.json"), "--measurements", &val]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("names a table on joint 2, and joint_tables has none"), "{err}");
}
