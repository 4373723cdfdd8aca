//! `identify --joint-angles latent` end to end through the binary (issue #21
//! item 3, the general form): simulate 120 free poses of the UR-like preset
//! with 20″ reading noise and exact commanded angles, identify with the
//! latent angles, check the result's σs against the simulated truth, verify
//! on 100 fresh poses against the fitted blend (`--terms commanded`) and the
//! readings alone, and the refusals. The model's own numerics (Jacobian
//! against differences, the eliminated system against a dense inverse, zero
//! noise, the σ_q Monte Carlo) are in src/calib/latent_tests.rs.
mod common;
use common::{axcal, fixture};
use std::path::Path;

fn run(args: &[&str]) -> std::process::Output {
    let o = axcal(args);
    assert!(o.status.success(), "axcal {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn dir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-latent-{name}-{}", std::process::id()))
}

/// An edit of a result file's JSON.
type Edit = fn(&mut serde_json::Value);

/// The simulated reading noise (simulate --reading-noise-arcsec), ″.
const READING_ARCSEC: f64 = 20.0;

#[test]
fn latent_angles_recover_the_reading_noise_and_predict_as_the_blend() {
    let d = dir("fit");
    let p = |f: &str| d.join(f).to_str().unwrap().to_string();
    let noise = READING_ARCSEC.to_string();
    run(&[
        "simulate",
        "--preset",
        "ur-like",
        "--seed",
        "7",
        "--noise",
        "0.005",
        "--readings",
        "--free-poses",
        "120",
        "--targets",
        "1",
        "--reading-noise-arcsec",
        &noise,
        "--validation",
        "100",
        "--out-dir",
        &p(""),
    ]);
    let (robot, meas, val) = (p("robot.toml"), p("measurements.csv"), p("validation.csv"));
    let identify = |extra: &[&str], out: &str| {
        let mut a = vec!["identify", "--robot", &robot, "--measurements", &meas, "--out", out, "--quiet"];
        a.extend(extra);
        run(&a)
    };
    let (latent, blend, plain) = (p("latent.json"), p("blend.json"), p("plain.json"));
    identify(&["--joint-angles", "latent"], &latent);
    identify(&["--terms", "commanded"], &blend);
    identify(&[], &plain);
    let r = json(Path::new(&latent));
    let ja = &r["joint_angles"];
    assert_eq!(ja["model"], "latent");
    let joints = ja["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 6, "every joint's command differs from its reading");
    for j in joints {
        assert_eq!(j["unit"], "arcsec");
        let (s, sd) = (j["sigma_reading"].as_f64().unwrap(), j["sigma_reading_std"].as_f64().expect("σ_q estimated"));
        // 120 poses: σ_q's own 1σ ≈ 20″/√(2·120) ≈ 1.3″; 4σ is ~1 in 16,000 per joint
        assert!((s - READING_ARCSEC).abs() <= 4.0 * sd, "joint {}: σ_q {s}″ ± {sd}″ vs {READING_ARCSEC}″", j["joint"]);
        // the simulated angle is the command exactly: the prediction must follow it
        let w = j["weight"].as_f64().unwrap();
        assert!(w >= 0.99, "joint {}: weight {w}", j["joint"]);
    }
    let verify = |res: &str, out: &str| {
        run(&["verify", "--robot", &robot, "--result", res, "--measurements", &val, "--out", out]);
        json(Path::new(out))
    };
    let (vl, vb, vp) = (verify(&latent, &p("vl.json")), verify(&blend, &p("vb.json")), verify(&plain, &p("vp.json")));
    let rms = |v: &serde_json::Value| v["after"]["rms"].as_f64().unwrap();
    eprintln!("held-out RMS: latent {:.5}, blend {:.5}, readings {:.5} mm", rms(&vl), rms(&vb), rms(&vp));
    // the two models of the same truth predict alike (measured 0.00872 vs 0.00880 mm); readings alone carry the 20″
    assert!(rms(&vl) <= 1.02 * rms(&vb), "latent {} vs blend {}", rms(&vl), rms(&vb));
    assert!(rms(&vl) <= 0.2 * rms(&vp), "latent {} vs readings alone {}", rms(&vl), rms(&vp));
    // verify's error/σ ratio with the latent σs and the parameter covariance. The commands are
    // exact: every command σ (true 0) is held at its boundary, and the predicted σ takes its
    // one-sided 95 % upper bound (the data cannot tell 0 from a few ″: one target per pose), so
    // the ratio is at most its band's top (measured 0.690 with the bound at the hold's threshold). At the held values (the upper
    // bounds cut from the file, as results were written before them: the true σ here) it is
    // in its χ² band (measured 0.955).
    let nr = &vl["noise_ratio"];
    let (ratio, band) = (nr["rms_error_over_sigma"].as_f64().unwrap(), nr["band_95"].as_array().unwrap());
    let band = [band[0].as_f64().unwrap(), band[1].as_f64().unwrap()];
    assert!(joints.iter().all(|j| j["command_at_boundary"] == true && j["sigma_command_upper"].as_f64().is_some()), "{joints:?}");
    assert!(ratio <= band[1], "ratio {ratio} above {band:?}");
    // and the file says so, so that the report judges it by the band's top only (before,
    // the report called this 'outside, the held-out errors are not described by the quoted σs')
    assert_eq!(nr["upper_bounds"], true, "{nr}");
    run(&["report", "--result", &latent, "--verify", &p("vl.json"), "--out", &p("rep")]);
    let html = std::fs::read_to_string(d.join("rep/report.html")).unwrap();
    assert!(
        html.contains("below the band, as expected where some σs are the upper bounds") && !html.contains("outside, the held-out errors"),
        "the report's judgement of ratio {ratio}"
    );
    let mut cut = r.clone();
    for j in cut["joint_angles"]["joints"].as_array_mut().unwrap() {
        j.as_object_mut().unwrap().remove("sigma_command_upper");
    }
    let held_file = d.join("held.json");
    std::fs::write(&held_file, serde_json::to_string_pretty(&cut).unwrap()).unwrap();
    let o = run(&["verify", "--robot", &robot, "--result", held_file.to_str().unwrap(), "--measurements", &val, "--out", &p("vh.json")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("has no upper bound of it") && err.contains("a lower bound"), "{err}");
    let at_held = json(Path::new(&p("vh.json")))["noise_ratio"]["rms_error_over_sigma"].as_f64().unwrap();
    assert!(json(Path::new(&p("vh.json")))["noise_ratio"].get("upper_bounds").is_none(), "no bound in the file: none used");
    eprintln!("error/σ ratio: {ratio:.4} (held command σs by their upper bounds), {at_held:.4} at the held values, band {band:?}");
    assert!(at_held >= band[0] && at_held <= band[1] && ratio <= at_held, "ratio {at_held} at the held values outside {band:?}");
    // the same poses without their commanded columns: predicted at the
    // readings, whose 20″ the predicted σ must now carry (σ_q per latent
    // joint through the pose's J_θ). Before, V held the points' noise alone:
    // ratio 11.8 (measured; the reviewer's 7.0 on another draw).
    let noc = d.join("val_noc.csv");
    let text = std::fs::read_to_string(&val).unwrap();
    let mut cut = String::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split(',').collect();
        cut.push_str(&if line.starts_with('#') { line.to_string() } else { f[..12].join(",") });
        cut.push('\n');
    }
    assert!(text.contains(",c1,") && !cut.contains(",c1,"), "the commanded columns cut");
    std::fs::write(&noc, cut).unwrap();
    let vn = {
        let out = p("vn.json");
        run(&["verify", "--robot", &robot, "--result", &latent, "--measurements", noc.to_str().unwrap(), "--out", &out]);
        json(Path::new(&out))
    };
    let nn = &vn["noise_ratio"];
    let (ratio_n, points) = (nn["rms_error_over_sigma"].as_f64().unwrap(), nn["points"].as_f64().unwrap());
    eprintln!("error/σ ratio: with commands {ratio:.4}, without {ratio_n:.4} (held-out RMS {:.5} mm)", rms(&vn));
    // The errors are now the readings' noise (0.106 mm against 0.009), so the
    // ratio is (σ_q true / σ_q fitted) · √(χ²(3N)/3N): its relative spread
    // is √(1/(2·3N) + s²), s the fitted σ_q's own relative 1σ (the largest
    // of the joints', from the file); 4 of those is ~1 in 16,000.
    let s = joints.iter().map(|j| j["sigma_reading_std"].as_f64().unwrap() / j["sigma_reading"].as_f64().unwrap()).fold(0.0f64, f64::max);
    let spread = (1.0 / (6.0 * points) + s * s).sqrt();
    assert!((ratio_n - 1.0).abs() <= 4.0 * spread, "ratio without commands {ratio_n}: 1 ± {}", 4.0 * spread);
    // an edited section is refused at its line (a joint listed twice was
    // accepted and its blend applied twice; a negative σ was accepted)
    let good = r.clone();
    let edits: [(&str, Edit); 4] = [
        ("listed twice", |r| {
            let j = r["joint_angles"]["joints"][0].clone();
            r["joint_angles"]["joints"].as_array_mut().unwrap().push(j);
        }),
        ("sigma_reading -5 is not a positive number", |r| r["joint_angles"]["joints"][1]["sigma_reading"] = serde_json::json!(-5.0)),
        ("is not σ_q²/(σ_q² + σ_c²)", |r| r["joint_angles"]["joints"][2]["weight"] = serde_json::json!(0.5)),
        ("weight 1.5 is not within 0..1", |r| r["joint_angles"]["joints"][0]["weight"] = serde_json::json!(1.5)),
    ];
    for (words, edit) in edits {
        let mut r = good.clone();
        edit(&mut r);
        let bad = d.join("edited.json");
        std::fs::write(&bad, serde_json::to_string_pretty(&r).unwrap()).unwrap();
        let o = axcal(&["verify", "--robot", &robot, "--result", bad.to_str().unwrap(), "--measurements", &val, "--out", &p("ve.json")]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{words}: {err}");
        assert!(err.starts_with(&format!("{}:", bad.display())) && err.contains(words), "{words}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn latent_angles_are_refused_where_they_cannot_apply() {
    let d = dir("refused");
    let out = d.join("x.json");
    let o = out.to_str().unwrap();
    let p = |f: &str| d.join(f).to_str().unwrap().to_string();
    run(&[
        "simulate",
        "--preset",
        "ur-like",
        "--seed",
        "8",
        "--noise",
        "0.005",
        "--readings",
        "--free-poses",
        "30",
        "--targets",
        "1",
        "--reading-noise-arcsec",
        "20",
        "--out-dir",
        &p(""),
    ]);
    let (rr, rm) = (p("robot.toml"), p("measurements.csv"));
    let (er, em) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    let cases: [(&[&str], &str); 3] = [
        (&["--robot", &rr, "--measurements", &rm, "--method", "circle"], "chain"),
        (&["--robot", &rr, "--measurements", &rm, "--terms", "commanded"], "commanded"),
        (&["--robot", &er, "--measurements", &em], "readings"),
    ];
    for (args, word) in cases {
        let mut a = vec!["identify", "--joint-angles", "latent", "--out", o];
        a.extend(args);
        let r = axcal(&a);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains("--joint-angles") && err.contains(word), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}: no output");
    }
    let _ = std::fs::remove_dir_all(&d);
}
