//! Variance components downstream (issue #21 item 6): `identify
//! --variance-components` together with `--terms auto` and a drift, the
//! report's "Noise from the data" section (its table against the result
//! file's numbers, its sentence against verify's ratio), and bad values
//! refused where they enter (one line, exit 2).
mod common;
use common::axcal;
use std::path::Path;

fn run(args: &[&str]) -> std::process::Output {
    let o = axcal(args);
    assert!(o.status.success(), "axcal {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// industrial6 with readings at free poses, 0.02 mm noise, into `dir`.
fn simulate(dir: &Path, seed: &str, poses: &str, targets: &str, extra: &[&str]) {
    let out = dir.to_str().unwrap();
    let mut args = vec!["simulate", "--preset", "industrial6", "--out-dir", out, "--seed", seed, "--noise", "0.02", "--readings"];
    args.extend(["--free-poses", poses, "--targets", targets]);
    args.extend(extra);
    run(&args);
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// With `--terms auto` and `--drift 1` the components are estimated (the
/// isotropic σ within 4 quoted 1σ of the simulated 0.02 mm), verify's
/// ratio carries the parameter covariance, and the report's section holds
/// each component's σ as the result has it (4 significant digits) and the
/// ratio as verify printed it (3 digits).
#[test]
fn components_with_auto_terms_and_drift_reach_the_report() {
    let dir = common::TempDir::new(&format!("axcal-report-vc-{}", std::process::id()));
    let d = |f: &str| dir.join(f).to_str().unwrap().to_string();
    simulate(&dir, "3", "40", "3", &["--pose-repeatability", "0.015", "--validation", "15"]);
    let (robot, meas, val) = (d("robot.toml"), d("measurements.csv"), d("validation.csv"));
    let id = run(&[
        "identify",
        "--robot",
        &robot,
        "--measurements",
        &meas,
        "--variance-components",
        "auto",
        "--terms",
        "auto",
        "--drift",
        "1",
        "--out",
        &d("r.json"),
    ]);
    assert!(String::from_utf8_lossy(&id.stdout).contains("noise from the data (variance components"));
    let r = json(&dir.join("r.json"));
    assert!(r["drift"].is_object() && r["terms"].is_object(), "drift and terms in the result");
    let comps = r["variance_components"]["components"].as_array().unwrap().clone();
    let iso = comps.iter().find(|c| c["component"] == "isotropic").unwrap();
    let (s, sd) = (iso["sigma"].as_f64().unwrap(), iso["std"].as_f64().unwrap());
    assert!((s - 0.02).abs() <= 4.0 * sd, "isotropic {s} ± {sd}");
    run(&["verify", "--robot", &robot, "--result", &d("r.json"), "--measurements", &val, "--out", &d("v.json")]);
    let v = json(&dir.join("v.json"));
    let nr = &v["noise_ratio"];
    assert_eq!(nr["with_parameter_covariance"], true);
    let ratio = nr["rms_error_over_sigma"].as_f64().unwrap();
    run(&["report", "--result", &d("r.json"), "--verify", &d("v.json"), "--out", &d("rep")]);
    let html = std::fs::read_to_string(dir.join("rep/report.html")).unwrap();
    let at = html.find("<section id=\"variance\">").expect("the section");
    let sec = &html[at..at + html[at..].find("</section>").unwrap()];
    let csv = std::fs::read_to_string(dir.join("rep/variance-components.csv")).expect("the section's table");
    let rows: Vec<Vec<String>> = csv.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect();
    assert_eq!(rows.len(), comps.len());
    for (row, c) in rows.iter().zip(&comps) {
        assert_eq!(row[0], c["component"].as_str().unwrap());
        let (got, want) = (row[1].parse::<f64>().unwrap(), c["sigma"].as_f64().unwrap());
        assert!((got - want).abs() <= 5e-4 * want, "{}: {got} vs {want}", row[0]);
        assert!(sec.contains(&row[0]));
    }
    let shown: f64 = sec.split("have RMS ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!((shown - ratio).abs() <= 5e-3 * ratio, "report {shown} vs verify {ratio}");
    assert!(sec.contains("the calibration's parameter covariance"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad `--variance-components` values: one line naming the option, exit 2.
#[test]
fn bad_component_lists_are_refused_in_one_line() {
    let dir = common::TempDir::new(&format!("axcal-vc-bad-{}", std::process::id()));
    let d = |f: &str| dir.join(f).to_str().unwrap().to_string();
    simulate(&dir, "1", "20", "1", &[]);
    for bad in ["foo", "isotropic,isotropic", "", "range", "range,angle", "repeatability", "isotropic,,repeatability"] {
        let o = axcal(&[
            "identify",
            "--robot",
            &d("robot.toml"),
            "--measurements",
            &d("measurements.csv"),
            "--variance-components",
            bad,
            "--out",
            &d("x.json"),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{bad:?}: {err}");
        assert!(err.contains("--variance-components"), "{bad:?}: {err}");
        assert!(!dir.join("x.json").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
