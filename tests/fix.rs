//! `identify --fix` and `[[fix]]` through the binary: held coordinates are
//! listed as held with σ 0 and not counted as parameters, the held axis
//! keeps the seed's value, and bad entries are refused (exit 2, one line).

mod common;
use common::{axcal, fixture};

fn run(robot: &str, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let meas = fixture("example-readings/measurements.csv");
    let mut args = vec!["identify", "--robot", robot, "--measurements", meas.as_str(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    axcal(&args)
}

fn json(p: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn fix_holds_and_reports_held_coordinates() {
    let d = common::TempDir::new(&format!("axcal-fix-{}", std::process::id()));
    let robot = fixture("example-readings/robot.toml");
    let free = d.join("free.json");
    assert!(run(&robot, &free, &[]).status.success());
    let held = d.join("held.json");
    let o = run(&robot, &held, &["--fix", "axis 3,target S1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (f, h) = (json(&free), json(&held));
    let (fi, hi) = (&f["identifiability"], &h["identifiability"]);
    let names: Vec<&str> = hi["held"].as_array().unwrap().iter().map(|x| x["parameter"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "axis 3 direction (tilt 1)",
            "axis 3 direction (tilt 2)",
            "axis 3 position (across 1)",
            "axis 3 position (across 2)",
            "target S1 x",
            "target S1 y",
            "target S1 z"
        ]
    );
    assert!(hi["held"].as_array().unwrap().iter().all(|x| x["from"] == "seed" && x["by"].as_str().unwrap().ends_with("(--fix)")));
    assert_eq!(hi["parameters"].as_u64().unwrap() + 7, fi["parameters"].as_u64().unwrap());
    for (n, s) in hi["parameter_names"].as_array().unwrap().iter().zip(hi["parameter_std"].as_array().unwrap()) {
        assert_eq!(s.as_f64().unwrap() == 0.0, names.contains(&n.as_str().unwrap()), "{n}: {s}");
    }
    assert_eq!(h["axes"][2]["direction_std_urad"].as_f64(), Some(0.0));
    assert!(f["identifiability"].get("held").is_none());
    // the same from the robot file, and refusals
    let text = std::fs::read_to_string(&robot).unwrap();
    let r2 = d.join("robot.toml");
    std::fs::write(&r2, format!("{text}\n[[fix]]\nname = \"axis 3\"\n\n[[fix]]\nname = \"target S1\"\nfrom = \"seed\"\n")).unwrap();
    let held2 = d.join("held2.json");
    assert!(run(r2.to_str().unwrap(), &held2, &[]).status.success());
    assert_eq!(json(&held2)["axes"], h["axes"]);
    assert_eq!(json(&held2)["targets"], h["targets"]);
    for (extra, want) in [
        (vec!["--fix", "axis 9"], "names no parameter of this fit"),
        (vec!["--fix", "axis 2 position (across 1)"], "hold \"axis 2 position\" whole"),
        (vec!["--fix", "targets", "--fix-from", "nominal"], "has no nominal value"),
        (vec!["--fix", "axis 1", "--method", "circle"], "needs --method chain"),
    ] {
        let o = run(&robot, &d.join("bad.json"), &extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(want) && err.trim().lines().count() == 1, "{extra:?}: {err}");
    }
    // a result whose held coordinate came "from" a word no HoldFrom has: refused
    // where the file is read, at that line (the report printed the word as given)
    let mut bad = h.clone();
    bad["identifiability"]["held"][0]["from"] = serde_json::json!("later");
    let bad_text = serde_json::to_string_pretty(&bad).unwrap();
    let bad_file = d.join("held-from.json");
    std::fs::write(&bad_file, &bad_text).unwrap();
    let line = bad_text.lines().position(|l| l.contains("\"later\"")).unwrap() + 1;
    let c = d.join("c.md");
    let o = axcal(&[
        "convert",
        "--from",
        bad_file.to_str().unwrap(),
        "--to",
        "dh",
        "--frame",
        "base",
        "--robot",
        &robot,
        "--out",
        c.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let at = format!("{}:{line}: ", bad_file.display());
    assert!(err.starts_with(&at) && err.contains("held from 'later': use seed or nominal") && err.trim().lines().count() == 1, "{err}");
    assert!(!c.exists());
    std::fs::write(&r2, format!("{text}\n[[fix]]\nname = \"axis 3\"\nfrom = \"sed\"\n")).unwrap();
    let o = run(r2.to_str().unwrap(), &d.join("bad.json"), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("robot.toml:") && err.contains("use \"seed\" or \"nominal\""), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `[[prior]]` through the binary: a prior on a target coordinate is listed
/// in `identifiability.priors` with its prior and posterior (posterior σ
/// below the prior's and below the data-only fit's σ); bad entries are
/// refused at their robot file line (exit 2, one line).
#[test]
fn priors_from_the_robot_file() {
    let d = common::TempDir::new(&format!("axcal-prior-{}", std::process::id()));
    let robot = fixture("example-readings/robot.toml");
    let free = d.join("free.json");
    assert!(run(&robot, &free, &[]).status.success());
    let f = json(&free);
    let names = f["identifiability"]["parameter_names"].as_array().unwrap();
    let i = names.iter().position(|n| n == "target S1 x").unwrap();
    let sd_data = f["identifiability"]["parameter_std"][i].as_f64().unwrap();
    let x = f["targets"]["S1"][0].as_f64().unwrap();
    let text = std::fs::read_to_string(&robot).unwrap();
    let r2 = d.join("robot.toml");
    std::fs::write(&r2, format!("{text}\n[[prior]]\nparameter = \"target S1 x\"\nvalue = {x}\nsigma = {sd_data}\n")).unwrap();
    let out = d.join("prior.json");
    let o = run(r2.to_str().unwrap(), &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = &json(&out)["identifiability"]["priors"][0];
    assert_eq!(p["parameter"], "target S1 x");
    assert_eq!(p["prior_sigma"].as_f64(), Some(sd_data));
    // a prior as informative as the data: the posterior σ about 1/√2 of each
    let post = p["posterior_sigma"].as_f64().unwrap();
    assert!(post < 0.8 * sd_data && post > 0.6 * sd_data, "{post} vs {sd_data}");
    assert_eq!(p["prior_dominated"], false);
    // priors on the nominal: an axis' direction and position, DH entries
    // (joint 2-3 parallel: Hayati's a and beta; joint 4's standard d)
    let nominal_priors = "[[prior]]\nparameter = \"axis 6 direction\"\nsigma = 0.001\n\n[[prior]]\nparameter = \"axis 3 position\"\nsigma = 0.05\n\n[[prior]]\nparameter = \"joint 2 dh a\"\nvalue = 700\nsigma = 0.01\n\n[[prior]]\nparameter = \"joint 3 mdh beta\"\nvalue = 0\nsigma = 0.01\n\n[[prior]]\nparameter = \"joint 4 dh d\"\nvalue = 795\nsigma = 1\n";
    std::fs::write(&r2, format!("{text}\n{nominal_priors}")).unwrap();
    let o = run(r2.to_str().unwrap(), &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ps = json(&out)["identifiability"]["priors"].as_array().unwrap().clone();
    let want = [
        ("axis 6 direction", "deg", 0.001),
        ("axis 3 position", "mm", 0.05),
        ("joint 2 dh a", "mm", 0.01),
        ("joint 3 mdh beta", "deg", 0.01),
        ("joint 4 dh d", "mm", 1.0),
    ];
    assert_eq!(ps.len(), want.len());
    for (p, (name, unit, sd)) in ps.iter().zip(want) {
        assert_eq!((p["parameter"].as_str(), p["unit"].as_str(), p["prior_sigma"].as_f64()), (Some(name), Some(unit), Some(sd)));
        let post = p["posterior_sigma"].as_f64().unwrap();
        // a prior can only add information: the posterior σ at most the prior's
        assert!(post > 0.0 && post <= sd * (1.0 + 1e-9), "{name}: posterior σ {post} vs prior {sd}");
        assert!(p["posterior_value"].as_f64().unwrap().is_finite(), "{p}");
    }
    for (entry, want) in [
        ("parameter = \"axis 2 direction (tilt 1)\"\nsigma = 1e-4", "half a direction"),
        ("parameter = \"axis 2 direction\"\nvalue = 0\nsigma = 0.01", "centred on the nominal"),
        ("parameter = \"axis 9 position\"\nsigma = 0.01", "not one of 1..6"),
        ("parameter = \"joint 2 dh a\"\nvalue = 700\nsigma = -1", "must be > 0"),
        ("parameter = \"joint 2 dh a\"\nvalue = 700\nsigma = inf", "must be > 0"),
        ("parameter = \"joint 2 dh q\"\nvalue = 700\nsigma = 1", "no DH entry"),
        ("parameter = \"joint 6 dh a\"\nvalue = 0\nsigma = 1", "flange convention"),
        ("parameter = \"joint 1 dh d\"\nvalue = 445\nsigma = 1", "base frame"),
        ("parameter = \"joint 1 dh beta\"\nvalue = 0\nsigma = 1", "has no beta"),
        ("parameter = \"joint 2 dh d\"\nvalue = 0\nsigma = 1", "it has no d"),
        ("parameter = \"joint 1 mdh a\"\nvalue = 0\nsigma = 1", "0 by the convention"),
        ("parameter = \"joint 3 dh a\"\nsigma = 1", "give its value"),
        ("parameter = \"target S1 x\"\nvalue = 1\nsigma = 0", "must be > 0"),
        ("parameter = \"target S9 x\"\nvalue = 1\nsigma = 0.1", "names no coordinate of this fit"),
    ] {
        std::fs::write(&r2, format!("{text}\n[[prior]]\n{entry}\n")).unwrap();
        let o = run(r2.to_str().unwrap(), &d.join("bad.json"), &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{entry}: {err}");
        assert!(err.contains(want) && err.trim().lines().count() == 1, "{entry}: {err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
