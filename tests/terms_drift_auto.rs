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

/// A simulation of the industrial arm (free poses, 2 targets, 0.01 mm,
/// validation poses with their times): `warmup` the tracker's cubic
/// warm-up over the run (mm and rad; zeros: no drift, and every pose still
/// carries its time, as a file with a `time` column).
fn sim_timed(seed: u64, poses: usize, warmup: [f64; 6], validation: usize) -> axcal::sim::Simulation {
    use axcal::sim::{presets, simulate, DriftShape, Noise, SimDrift, SimOptions};
    simulate(
        &presets::industrial6(),
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: 0.01 },
            readings: true,
            free_poses: poses,
            targets: 2,
            validation_poses: validation,
            drift: Some(SimDrift { centre: axcal::geom::Vec3::zeros(), warmup, shape: DriftShape::Cubic, steps: vec![] }),
            ..Default::default()
        },
    )
}

/// `--terms auto` as the CLI runs it without `--drift` (`weigh`), or with `--drift none`.
fn auto_opts(weigh: bool) -> axcal::calib::IdentifyOptions {
    use axcal::calib::terms_auto::AutoOptions;
    axcal::calib::IdentifyOptions { auto_terms: Some(AutoOptions { weigh_drift: weigh, ..AutoOptions::default() }), ..Default::default() }
}

/// Whether the selection weighed a drift (a `drift:N` row among its candidates).
fn weighed(cal: &axcal::calib::Calibration) -> bool {
    cal.terms.as_ref().and_then(|t| t.selection.as_ref()).is_some_and(|s| s.candidates.iter().any(|c| c.label.starts_with("drift:")))
}

/// Mean held-out point error of a calibration on the validation poses (their times: the drift at each).
fn validation_mean(s: &axcal::sim::Simulation, cal: &axcal::calib::Calibration) -> f64 {
    let file = axcal::formats::result_file(cal, s.robot.length_unit, 0.5, false).unwrap();
    axcal::calib::verify(&file.model_for(&s.robot).unwrap(), None, &s.validation).unwrap().after.mean
}

/// No true drift, a time on every pose: over 120 datasets (40 poses, 2
/// targets: the drift's candidates are 1 and 2 knot intervals, each
/// interval keeping 20 poses) `--terms auto` weighs the drift in every one
/// (checked: a test of a candidate never offered would pass vacuously) and
/// keeps it in at most 5 %. A rule that keeps a drift of no use with
/// probability 0.02 per trial fails this with probability
/// P(Bin(120, 0.02) ≥ 7) ≈ 1.1 %; one at 0.10 passes with
/// P(Bin(120, 0.10) ≤ 6) ≈ 3.8 %. The selection's own rule for a drift
/// is a fall of its CV error above 2 standard errors (one-sided 2.3 %
/// under normality), then the nested cross-validation's gain above 1 SE.
/// Failed on main's library (it has no `weigh_drift`: a drift was never
/// weighed without `--drift auto`).
#[test]
fn no_true_drift_is_kept_out() {
    use rayon::prelude::*;
    const TRIALS: u64 = 120;
    let res: Vec<(bool, bool)> = (0..TRIALS)
        .into_par_iter()
        .map(|k| {
            let s = sim_timed(16_000 + k, 40, [0.0; 6], 0);
            assert!(s.dataset.poses.iter().all(|p| p.time.is_some()), "every pose has its time");
            let cal = axcal::calib::identify(&s.robot, &s.dataset, &auto_opts(true)).unwrap();
            (weighed(&cal), cal.drift.is_some())
        })
        .collect();
    let (w, kept) = (res.iter().filter(|r| r.0).count(), res.iter().filter(|r| r.1).count());
    println!("no true drift: weighed in {w}/{TRIALS}, kept in {kept}/{TRIALS}");
    assert_eq!(w as u64, TRIALS, "the drift is weighed in every trial");
    assert!(kept as f64 <= 0.05 * TRIALS as f64, "a drift of no use kept in {kept}/{TRIALS}");
}

/// A true drift (a cubic warm-up of 0.1 mm and 30 µrad over the run, 80
/// poses, 2 targets, 0.01 mm): `--terms auto` without `--drift` keeps it
/// in each of 4 datasets, and the held-out error (100 validation poses,
/// their times spread over the run: the drift at each) falls to the noise:
/// at most 1.25 × 2√(2/π)·σ = 0.020 mm (the right model's held-out point
/// error is the noise's norm, 0.016, plus a few % of prediction error),
/// and at most half that of `--drift none` (which cannot follow the
/// warm-up: ~0.05 mm). Failed on main's library (no drift without
/// `--drift auto`).
#[test]
fn a_true_drift_is_chosen_and_the_held_out_error_falls() {
    use rayon::prelude::*;
    let res: Vec<(u64, bool, f64, f64)> = (0..4u64)
        .into_par_iter()
        .map(|k| {
            let s = sim_timed(16_500 + k, 80, [0.06, -0.05, 0.06, 20e-6, -10e-6, 20e-6], 100);
            let with = axcal::calib::identify(&s.robot, &s.dataset, &auto_opts(true)).unwrap();
            let without = axcal::calib::identify(&s.robot, &s.dataset, &auto_opts(false)).unwrap();
            assert!(!weighed(&without), "--drift none weighs no drift");
            (16_500 + k, with.drift.is_some(), validation_mean(&s, &with), validation_mean(&s, &without))
        })
        .collect();
    for (seed, kept, a, b) in &res {
        println!("seed {seed}: drift kept {kept}, held out {a:.4} mm, with --drift none {b:.4} mm");
        assert!(*kept, "seed {seed}: the true drift is kept");
        assert!(*a <= 1.25 * norm_mean(0.01), "seed {seed}: held out {a:.4} mm, above the noise's 1.25 × {:.4}", norm_mean(0.01));
        assert!(*a <= 0.5 * b, "seed {seed}: the drift halves the held-out error ({a:.4} vs {b:.4})");
    }
}

/// Without a time or order column nothing changes: the same 40 poses with
/// their times taken away give the same result whether the drift may be
/// weighed or not (`--drift none`), byte for byte, and no drift is weighed;
/// with the times it is weighed (so the comparison is not vacuous).
#[test]
fn without_a_time_column_the_result_is_unchanged() {
    let mut s = sim_timed(16_900, 40, [0.0; 6], 0);
    let timed = axcal::calib::identify(&s.robot, &s.dataset, &auto_opts(true)).unwrap();
    assert!(weighed(&timed), "with times the drift is weighed");
    for p in s.dataset.poses.iter_mut() {
        p.time = None;
    }
    let text = |c: &axcal::calib::Calibration| {
        let mut f = axcal::formats::result_file(c, s.robot.length_unit, 0.5, false).unwrap();
        f.provenance = None;
        serde_json::to_string_pretty(&f).unwrap()
    };
    let (on, off) = (
        axcal::calib::identify(&s.robot, &s.dataset, &auto_opts(true)).unwrap(),
        axcal::calib::identify(&s.robot, &s.dataset, &auto_opts(false)).unwrap(),
    );
    assert!(!weighed(&on), "no time column: no drift weighed");
    assert_eq!(text(&on), text(&off), "no time column: the same result with or without the default drift");
}

/// The CLI: a file with a `time` column and no true drift: `--terms auto`
/// weighs a drift (its candidates in the result), keeps none and says so on
/// stdout, with no warning; `--drift none` weighs none and says nothing of
/// it; `--drift none` beside `--drift-breaks` or `--drift-stiffness` is
/// refused (exit 2, one line).
#[test]
fn cli_weighs_a_drift_by_default_and_drift_none_opts_out() {
    let dir = TempDir::new(&format!("axcal-s16-default-drift-{}", std::process::id()));
    let d = |p: &str| dir.join(p).to_string_lossy().into_owned();
    let s = sim_timed(16_000, 40, [0.0; 6], 0);
    std::fs::write(dir.join("robot.toml"), axcal::formats::robot_to_toml(&s.robot)).unwrap();
    let csv = axcal::formats::write_measurements_exact(&s.dataset, &s.robot).0;
    assert!(csv.lines().find(|l| !l.starts_with('#')).unwrap().split(',').any(|c| c == "time"), "a time column");
    std::fs::write(dir.join("m.csv"), csv).unwrap();
    let (robot, meas) = (d("robot.toml"), d("m.csv"));
    let drift_rows = |p: &str| {
        json(&dir.join(p))["terms"]["selection"]["candidates"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["term"].as_str().unwrap().starts_with("drift:"))
            .count()
    };
    let (code, out, err) = run(&["identify", "--robot", &robot, "--measurements", &meas, "--out", &d("a.json"), "--terms", "auto"]);
    assert_eq!(code, Some(0), "{err}");
    println!("{out}{err}");
    assert!(drift_rows("a.json") > 0, "the drift is weighed by default");
    assert!(json(&dir.join("a.json")).get("drift").is_none_or(|x| x.is_null()), "no true drift: none kept");
    assert!(out.contains("drift of the tracker: weighed by --terms auto"), "{out}");
    assert!(!err.contains("drift"), "a default drift not kept is no warning: {err}");
    let (code, out, err) =
        run(&["identify", "--robot", &robot, "--measurements", &meas, "--out", &d("n.json"), "--terms", "auto", "--drift", "none"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(drift_rows("n.json"), 0, "--drift none weighs no drift");
    assert!(!out.contains("drift of the tracker"), "{out}");
    let x = d("x.json");
    for extra in [["--drift-breaks", "20"], ["--drift-stiffness", "0.01"]] {
        let mut args = vec!["identify", "--robot", &robot, "--measurements", &meas, "--out", &x, "--terms", "auto", "--drift", "none"];
        args.extend_from_slice(&extra);
        common::run::assert_refused(
            "AXCAL_S16_TERMS_BIN",
            WATCHDOG,
            &args,
            "axcal: ",
            &["--drift none with --drift-breaks or --drift-stiffness"],
        );
        assert!(!dir.join("x.json").exists(), "nothing written");
    }
}
