//! The result's provenance lists every nonlinear solve of a run, in order:
//! each sweep's circle fit (as the chain's seed, or as the circle method),
//! the nominal registration (as a seed for free poses, and for verify's
//! "before" figures), --terms auto's geometric fit and the chain's solves.
//! The reported final costs are checked against the residual statistics the
//! result reports independently (½ · count · rms² for a least-squares stage
//! with equal weights).

mod common;
use common::{axcal, fixture};
use serde_json::Value;

fn identify(args: &[&str], out: &std::path::Path) -> Value {
    let mut all = vec!["identify", "--out", out.to_str().unwrap(), "--quiet"];
    all.extend_from_slice(args);
    let o = axcal(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

fn stages(v: &Value) -> Vec<(String, f64)> {
    v["provenance"]["solver"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            assert!(s["iterations"].as_u64().unwrap() >= 1, "{s}");
            assert!(s["final_cost"].as_f64().unwrap() <= s["initial_cost"].as_f64().unwrap(), "{s}");
            assert!(s["seconds"].as_f64().unwrap() >= 0.0 && !s["termination"].as_str().unwrap().is_empty(), "{s}");
            (s["stage"].as_str().unwrap().to_string(), s["final_cost"].as_f64().unwrap())
        })
        .collect()
}

fn half_n_rms2(count: &Value, rms: &Value) -> f64 {
    0.5 * count.as_f64().unwrap() * rms.as_f64().unwrap().powi(2)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

#[test]
fn every_solve_is_listed_for_every_method() {
    let d = common::TempDir::new(&format!("axcal-prov-stages-{}", std::process::id()));
    let (robot, meas) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    let sweeps = ["1", "2", "3", "4", "5", "6"];
    for method in ["chain", "circle", "closed-form"] {
        let v = identify(&["--robot", &robot, "--measurements", &meas, "--method", method], &d.join(format!("{method}.json")));
        let st = stages(&v);
        let names: Vec<&str> = st.iter().map(|s| s.0.as_str()).collect();
        // The circle fits: one (or more) solve per sweep, in the sweeps' order.
        let circle: Vec<&&str> = names.iter().filter(|n| n.contains("circle fit, sweep")).collect();
        if method == "closed-form" {
            assert!(circle.is_empty() && !names.iter().any(|n| n.contains("chain LM")), "{names:?}");
        } else {
            let mut seen: Vec<&str> = Vec::new();
            for n in &circle {
                let label = n.split("sweep ").nth(1).unwrap().split(' ').next().unwrap();
                if seen.last() != Some(&label) {
                    seen.push(label);
                }
                assert_eq!(n.starts_with("chain seed: "), method == "chain", "{n}");
            }
            assert_eq!(seen, sweeps, "{method}: {names:?}");
        }
        // The chain's last solve is least squares with equal weights here
        // (no noise model, no outliers): its cost is ½ Σ r² of the result's residuals.
        if method == "chain" {
            let last_chain = st.iter().rfind(|s| s.0.starts_with("chain LM")).unwrap();
            let want = half_n_rms2(&v["residuals"]["count"], &v["residuals"]["rms"]);
            assert!(close(last_chain.1, want), "chain final cost {} vs ½ n rms² {want}", last_chain.1);
            let first_chain = names.iter().position(|n| n.starts_with("chain LM")).unwrap();
            let last_circle = names.iter().rposition(|n| n.contains("circle fit")).unwrap();
            assert!(last_circle < first_chain, "seed solves come first: {names:?}");
        }
        // verify's registration, after the fit, on every point kept: ½ n nominal_rms².
        let reg =
            st.iter().rfind(|s| s.0.starts_with("for verify: nominal registration (least squares), all poses")).expect("registration");
        let want = half_n_rms2(&v["residuals"]["count"], &v["nominal_rms"]);
        assert!(close(reg.1, want), "{method}: registration final cost {} vs ½ n rms² {want}", reg.1);
        assert!(names.last().unwrap().starts_with("for verify: "), "{names:?}");
    }

    // Free poses with readings: the chain is seeded by the robust nominal
    // registration, which is listed first; the result's registration is that one.
    let out = axcal(&[
        "simulate",
        "--robot",
        &fixture("ur5/robot.toml"),
        "--seed",
        "4",
        "--noise",
        "0.01",
        "--readings",
        "--validation",
        "30",
        "--out-dir",
        d.join("ur5").to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let v = identify(
        &["--robot", &fixture("ur5/robot.toml"), "--measurements", d.join("ur5/validation.csv").to_str().unwrap()],
        &d.join("free.json"),
    );
    let names: Vec<String> = stages(&v).into_iter().map(|s| s.0).collect();
    assert!(names[0].starts_with("chain seed: nominal registration (robust)"), "{names:?}");
    assert!(names.iter().any(|n| n.starts_with("chain LM")), "{names:?}");
    assert!(!names.iter().any(|n| n.starts_with("for verify")), "the seed's registration is kept: {names:?}");

    // --terms auto: its geometric fit is listed before the final chain fit.
    let v = identify(
        &["--robot", &fixture("ur5/robot.toml"), "--measurements", d.join("ur5/validation.csv").to_str().unwrap(), "--terms", "auto"],
        &d.join("auto.json"),
    );
    let names: Vec<String> = stages(&v).into_iter().map(|s| s.0).collect();
    let geo = names.iter().position(|n| n.contains("geometric (for --terms auto)")).expect("auto's geometric fit");
    assert!(names[geo + 1..].iter().any(|n| n.starts_with("chain LM 1/")), "{names:?}");
}
