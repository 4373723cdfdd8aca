//! The report's "What the data decided and what came from you" section
//! (issue #24) on a case whose answer is known by construction: the
//! example with readings, axis 2's direction held at the seed, and
//! three priors on target coordinates centred on the fit without them, so
//! the posterior mode is that fit and the posterior of the three is the
//! closed form `(Σ⁻¹ + diag(1/σ₀²))⁻¹`, Σ their data-only covariance (the
//! result file's σ and correlation, read here with serde_json): a tight
//! prior (σ₀ = σ_d/100: prior-dominated), one of the data's own size
//! (σ₀ = σ_d: both decided, ratio ≈ 0.7) and a loose one (σ₀ = 100 σ_d:
//! the data decided). The section must name the held value with its
//! source, every prior against its posterior, and flag the tight one.
mod common;
use common::report::{json, run, tmp};
use common::{fixture, html_table};
use nalgebra::{Matrix3, Vector3};

fn num(s: &str) -> f64 {
    s.trim().parse().unwrap_or_else(|_| panic!("a number: {s:?}"))
}

fn close(got: f64, want: f64, rel: f64, what: &str) {
    assert!((got - want).abs() <= rel * want.abs(), "{what}: {got} vs {want}");
}

#[test]
fn decided_section_states_held_values_priors_and_who_decided() {
    let d = tmp("report-decided", "run");
    let base = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let meas = fixture("example-readings/measurements.csv");
    let fix = "\n[[fix]]\nname = \"axis 2 direction\"\nfrom = \"seed\"\n";
    let identify = |robot: &str, out: &str| {
        let (r, o) = (d.join(format!("{out}.toml")), d.join(format!("{out}.json")));
        std::fs::write(&r, robot).unwrap();
        run(&["identify", "--robot", r.to_str().unwrap(), "--measurements", &meas, "--out", o.to_str().unwrap(), "--quiet"]);
        (r, json(&o), o)
    };
    // the data alone (with the same coordinate held)
    let (_, plain, _) = identify(&(base.clone() + fix), "plain");
    let id = &plain["identifiability"];
    let names: Vec<&str> = id["parameter_names"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    let coords = [("S1", 0usize, "x"), ("S1", 2, "z"), ("S2", 1, "y")];
    let at: Vec<usize> =
        coords.iter().map(|(t, _, k)| names.iter().position(|n| *n == format!("target {t} {k}")).expect("a fitted target")).collect();
    let sd: Vec<f64> = at.iter().map(|&i| id["parameter_std"][i].as_f64().unwrap()).collect();
    let value: Vec<f64> = coords.iter().map(|(t, c, _)| plain["targets"][t][c].as_f64().unwrap()).collect();
    let factor = [0.01, 1.0, 100.0];
    let sigma0: Vec<f64> = sd.iter().zip(factor).map(|(s, f)| s * f).collect();
    // the posterior of the three in closed form
    let sigma = Matrix3::from_fn(|a, b| sd[a] * sd[b] * id["correlation"][at[a]][at[b]].as_f64().unwrap());
    let info0 = Vector3::from_iterator(sigma0.iter().map(|s| 1.0 / (s * s)));
    let post = (sigma.try_inverse().unwrap() + Matrix3::from_diagonal(&info0)).try_inverse().unwrap();
    let want_sd: Vec<f64> = (0..3).map(|k| post[(k, k)].sqrt()).collect();
    let mut robot = base + fix;
    for ((t, _, k), (v, s)) in coords.iter().zip(value.iter().zip(&sigma0)) {
        robot += &format!("\n[[prior]]\nparameter = \"target {t} {k}\"\nvalue = {v:?}\nsigma = {s:?}\n");
    }
    let (robot_path, r, res) = identify(&robot, "priors");
    // the result file: each prior against its closed-form posterior (the
    // two fits' modes agree to the solvers' stopping, ~1e-5 of the data's σ: 1e-4)
    let priors = r["identifiability"]["priors"].as_array().unwrap();
    assert_eq!(priors.len(), 3);
    for (k, p) in priors.iter().enumerate() {
        close(p["posterior_sigma"].as_f64().unwrap(), want_sd[k], 1e-6, &format!("prior {k} posterior σ"));
        let m = (p["posterior_value"].as_f64().unwrap() - value[k]).abs() / sd[k];
        eprintln!("prior {k}: mode off the fit without it by {m:.2e} of the data-only σ");
        assert!(m <= 1e-4, "prior {k} mode");
        assert_eq!(p["prior_dominated"].as_bool().unwrap(), k == 0, "prior {k} flag");
    }
    // the ratios by construction: ≥ 0.99 (σ₀ = σ_d/100), ≈ 1/√2 (σ₀ = σ_d, less the correlations), ≤ 0.01
    let ratio: Vec<f64> = (0..3).map(|k| want_sd[k] / sigma0[k]).collect();
    assert!(ratio[0] > 0.99 && (0.5..0.9).contains(&ratio[1]) && ratio[2] < 0.011, "{ratio:?}");
    let out = d.join("report");
    run(&["report", "--result", res.to_str().unwrap(), "--robot", robot_path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let s = &html[html.find("<section id=\"decided\">").expect("the section")..];
    let s = &s[..s.find("</section>").unwrap()];
    assert!(s.contains("<h2>What the data decided and what came from you</h2>"));
    let n_fit = r["identifiability"]["parameters"].as_u64().unwrap();
    assert!(
        s.contains(&format!(
            "The data determined {n_fit} parameters. 1 coordinate (or axis pair) was held at a value you chose, 0 held by the gauge because these data cannot determine them, and 3 parameters were fitted with a prior you gave."
        )),
        "the counts: {s}"
    );
    // the held row: the whole axis pair, at the result's direction, from the seed, by the user
    let held = html_table(s, "held");
    assert_eq!(held.len(), 1, "{held:?}");
    assert_eq!(held[0][0], "axis 2 direction");
    // the seed, formed independently: chain starts from the circle fits, so
    // `--method circle` on the same file gives the held direction (the two
    // agree to ~1e-11 here; the report prints 7 significant digits: 1e-6)
    let circle = d.join("circle.json");
    let plain_robot = fixture("example-readings/robot.toml");
    run(&[
        "identify",
        "--method",
        "circle",
        "--robot",
        &plain_robot,
        "--measurements",
        &meas,
        "--out",
        circle.to_str().unwrap(),
        "--quiet",
    ]);
    let circle = json(&circle);
    let dir: Vec<f64> = held[0][1].trim_matches(|c| c == '(' || c == ')').split(", ").map(num).collect();
    for (c, v) in dir.iter().enumerate() {
        let seed = circle["axes"][1]["direction"][c].as_f64().unwrap();
        assert!((v - seed).abs() <= 1e-6, "held direction {c}: {v} vs the seed {seed}");
        let fitted = r["axes"][1]["direction"][c].as_f64().unwrap();
        assert!((fitted - seed).abs() <= 1e-9, "the result's held direction {c}: {fitted} vs the seed {seed}");
    }
    assert_eq!(held[0][2], "the seed (where the fit started)");
    assert!(held[0][3].starts_with("you: "), "{:?}", held[0][3]);
    // the priors' rows: prior as given, posterior as computed above (the
    // report's 7 and 3 significant digits), ratio, who decided
    let rows = html_table(s, "priors");
    assert_eq!(rows.len(), 3);
    let who = [
        "PRIOR-DOMINATED: the data add little to the data sheet",
        "both: the data sharpened the data sheet",
        "the data (the prior hardly mattered)",
    ];
    for (k, row) in rows.iter().enumerate() {
        let (t, _, c) = coords[k];
        assert_eq!((row[0].as_str(), row[1].as_str()), (format!("target {t} {c}").as_str(), "mm"));
        close(num(&row[2]), value[k], 1e-6, "prior value");
        close(num(&row[3]), sigma0[k], 5e-3, "prior σ");
        close(num(&row[4]), value[k], 1e-6, "posterior value");
        close(num(&row[5]), want_sd[k], 5e-3, "posterior σ");
        close(num(&row[6]), ratio[k], 5e-3, "ratio");
        assert_eq!(row[7], who[k], "row {k}");
    }
    assert!(s.contains("<p><b>Prior-dominated:</b> target S1 x. "), "the flag in words");
    // without a fix or a prior the section is absent
    let plain_out = d.join("plain-report");
    let (_, _, plain_res) = identify(&std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap(), "bare");
    run(&["report", "--result", plain_res.to_str().unwrap(), "--out", plain_out.to_str().unwrap()]);
    let bare = std::fs::read_to_string(plain_out.join("report.html")).unwrap();
    assert!(!bare.contains("<section id=\"decided\">"), "no section without held coordinates or priors");
}
