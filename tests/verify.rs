//! verify: before/after on held-out poses (simulated; the real WAM data in tests/terms.rs).

mod common;
use axcal::calib::{identify, verify, IdentifyOptions, Model};
use axcal::sim::{presets, simulate, Noise, SimOptions};

/// Simulated robot with known errors: after calibration the held-out RMS is
/// within 1.5× the noise-limited value (σ√3 per point, the measurement noise
/// of the validation point itself), and the nominal "before" figure is the
/// injected errors' effect (the truth's own prediction error from the
/// registered nominal, computed independently here).
#[test]
fn held_out_error_is_noise_limited_and_before_is_the_injected_error() {
    let sigma = 0.02;
    for name in ["industrial6", "ur-like"] {
        let robot = presets::by_name(name).unwrap();
        let s = simulate(
            &robot,
            &SimOptions { seed: 77, noise: Noise::Isotropic { sigma }, poses_per_sweep: 40, validation_poses: 60, ..Default::default() },
        );
        let cal = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
        let model = Model::geometric(&cal);
        let v = verify(&model, cal.registration.as_ref(), &s.validation).unwrap();
        let limit = sigma * 3f64.sqrt();
        println!("{name}: after rms {:.4} mm (noise-limited {limit:.4}), before {:.4} mm", v.after.rms, v.before.unwrap().rms);
        assert!(v.after.rms <= 1.5 * limit, "{name}: {} vs {}", v.after.rms, limit);
        // Before: the nominal model registered on the calibration data predicts the
        // validation points; compare with the noise-free truth to isolate the
        // injected errors' effect.
        let reg = cal.registration.as_ref().unwrap();
        let mut e2 = 0.0;
        let mut n = 0;
        for p in &s.validation.poses {
            let q = p.q.as_ref().unwrap();
            for (t, _) in p.points.iter().enumerate() {
                let truth = s.truth.chain_zero.predict(q, &s.truth.targets_zero[t]);
                e2 += (reg.predict(q, t).unwrap() - truth).norm_squared();
                n += 1;
            }
        }
        let injected = (e2 / n as f64).sqrt();
        let before = v.before.unwrap().rms;
        // the measured "before" adds the validation noise in quadrature
        let expected = (injected * injected + limit * limit).sqrt();
        assert!((before - expected).abs() <= 0.05 * expected, "{name}: before {before} vs injected {expected}");
        assert!(injected > 0.3, "the injected errors matter: {injected}");
    }
}

// The Barrett WAM real-data test moved to tests/terms.rs (`wam`), which
// converts the dataset from ../shared/datasets on the fly.

/// The verification file is one struct (formats::verify::VerifyFile) for the
/// writer and the reader: a file `axcal verify --out` streams is read back
/// and re-serialised byte for byte, its numbers are the ones an untyped JSON
/// parse sees, and the report refuses a file without `points` or in another
/// unit at FILE:LINE with exit 2.
#[test]
fn verify_file_round_trips_through_its_struct() {
    let d = common::TempDir::new(&format!("axcal-verifyfile-{}", std::process::id()));
    let (r, v) = (d.join("r.json"), d.join("v.json"));
    assert!(common::identify_example(&r, &["--quiet"]).status.success());
    let o = common::axcal(&[
        "verify",
        "--robot",
        &common::fixture("example/robot.toml"),
        "--result",
        r.to_str().unwrap(),
        "--measurements",
        &common::fixture("example/validation.csv"),
        "--out",
        v.to_str().unwrap(),
        "--worst",
        "3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&v).unwrap();
    let f = axcal::formats::verify::parse_verify(&text, &v).unwrap();
    assert_eq!(axcal::io::json::to_string(&f).unwrap() + "\n", text, "re-serialised bytes differ");
    // The typed read against an independent untyped parse.
    let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    let keys: Vec<&str> = raw.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(keys, ["length_unit", "after", "before", "per_target", "worst", "points"]);
    let pts = raw["points"].as_array().unwrap();
    assert_eq!(f.points.len(), pts.len());
    assert!(pts.len() > 10, "{} points", pts.len());
    for (p, q) in f.points.iter().zip(pts) {
        assert_eq!(Some(p.pose.as_str()), q["pose"].as_str());
        assert_eq!(Some(p.after), q["after"].as_f64());
        assert_eq!(p.before, q["before"].as_f64());
    }
    assert_eq!(f.worst.len(), 3);
    assert_eq!(Some(f.after.rms), raw["after"]["rms"].as_f64());
    assert_eq!(f.before.as_ref().map(|b| b.count as u64), raw["before"]["count"].as_u64());
    // Refusals: no points, another unit.
    let report = |file: &std::path::Path| {
        let out = d.join("rep");
        common::axcal(&["report", "--result", r.to_str().unwrap(), "--verify", file.to_str().unwrap(), "--out", out.to_str().unwrap()])
    };
    let mut cut = raw.clone();
    cut.as_object_mut().unwrap().shift_remove("points");
    let bad = d.join("nopoints.json");
    std::fs::write(&bad, serde_json::to_string_pretty(&cut).unwrap()).unwrap();
    let o = report(&bad);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:", bad.display())) && err.contains("missing field `points`"), "{err}");
    let mut other = raw.clone();
    other["length_unit"] = "m".into();
    let bad = d.join("unit.json");
    std::fs::write(&bad, serde_json::to_string(&other).unwrap()).unwrap();
    let o = report(&bad);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("verification is in \"m\", the result in mm"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}
