//! The one boundary rule of the variance components (issue #21, shortcoming
//! 2 of items 3/6): a component the data drive to zero is held at its
//! boundary (calib::variance::VC_BOUNDARY of its start), not estimated,
//! named in a warning and marked `at_boundary` (its `std` null), whether it
//! is a latent joint's σ or a measurement component, through the binary.
//! Before the rule reached the measurement components, `--variance-components
//! isotropic,repeatability` on data without repeatability crept for 60
//! rounds (NOT settled, repeatability 0.0011 ± 0.0111 mm on case 1's data),
//! and a latent fit whose points are exact dropped the `variance_components`
//! section it was asked for.
mod common;
use common::axcal;
use std::path::Path;

fn run(args: &[&str]) -> std::process::Output {
    let o = axcal(args);
    assert!(o.status.success(), "axcal {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn component<'a>(r: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    r["variance_components"]["components"]
        .as_array()
        .expect("a variance_components section")
        .iter()
        .find(|c| c["component"] == name)
        .unwrap()
}

/// Case 1: 40 free poses of 3 targets, 0.02 mm isotropic noise and no pose
/// repeatability (its true σ 0): the repeatability is held at its
/// boundary, the isotropic σ estimated within 4 of its quoted 1σ of 0.02
/// (4σ: 1 in 16,000), the rounds settle well before 60, and verify reads
/// the result and gives its ratio.
#[test]
fn a_measurement_component_of_true_value_zero_is_held_at_its_boundary() {
    let d = common::TempDir::new(&format!("axcal-latent-boundary-rep-{}", std::process::id()));
    let p = |f: &str| d.join(f).to_str().unwrap().to_string();
    run(&[
        "simulate",
        "--preset",
        "industrial6",
        "--seed",
        "3",
        "--noise",
        "0.02",
        "--readings",
        "--free-poses",
        "40",
        "--targets",
        "3",
        "--validation",
        "15",
        "--out-dir",
        &p(""),
    ]);
    let o = run(&[
        "identify",
        "--robot",
        &p("robot.toml"),
        "--measurements",
        &p("measurements.csv"),
        "--variance-components",
        "isotropic,repeatability",
        "--out",
        &p("r.json"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    let r = json(Path::new(&p("r.json")));
    let v = &r["variance_components"];
    assert_eq!(v["converged"], true, "{v}");
    assert!(v["iterations"].as_u64().unwrap() < 30, "{v}");
    let rep = component(&r, "repeatability");
    assert_eq!(rep["at_boundary"], true, "{rep}");
    assert!(rep["std"].is_null(), "{rep}");
    assert!(rep["sigma"].as_f64().unwrap() < 1e-3 * 0.02, "{rep}");
    assert!(err.contains("--variance-components: the repeatability σ") && err.contains("at its boundary"), "{err}");
    let iso = component(&r, "isotropic");
    assert!(iso.get("at_boundary").is_none(), "written only when true: {iso}");
    let (s, sd) = (iso["sigma"].as_f64().unwrap(), iso["std"].as_f64().unwrap());
    assert!((s - 0.02).abs() <= 4.0 * sd, "isotropic {s} ± {sd} vs 0.02");
    println!("isotropic {s:.5} ± {sd:.5} mm, repeatability held at {}, {} rounds", rep["sigma"], v["iterations"]);
    let o = run(&[
        "verify",
        "--robot",
        &p("robot.toml"),
        "--result",
        &p("r.json"),
        "--measurements",
        &p("validation.csv"),
        "--out",
        &p("v.json"),
    ]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ratio"), "{}", String::from_utf8_lossy(&o.stdout));
    // a std null without at_boundary (or a std with it) is refused at read
    let mut bad = r.clone();
    bad["variance_components"]["components"][1]["at_boundary"] = false.into();
    std::fs::write(p("bad.json"), serde_json::to_string_pretty(&bad).unwrap()).unwrap();
    let o = axcal(&[
        "verify",
        "--robot",
        &p("robot.toml"),
        "--result",
        &p("bad.json"),
        "--measurements",
        &p("validation.csv"),
        "--out",
        &p("v2.json"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("at_boundary"), "{}", String::from_utf8_lossy(&o.stderr));
    // ... at the component's own line, for either disagreement, by any reader of the result
    for (k, at_boundary) in [(1usize, false), (0usize, true)] {
        let mut bad = r.clone();
        bad["variance_components"]["components"][k]["at_boundary"] = at_boundary.into();
        let text = serde_json::to_string_pretty(&bad).unwrap();
        std::fs::write(p("bad.json"), &text).unwrap();
        let name = bad["variance_components"]["components"][k]["component"].as_str().unwrap().to_string();
        let needle = format!("\"component\": \"{name}\"");
        let line = text[..text.find(&needle).unwrap()].lines().count() + usize::from(text[..text.find(&needle).unwrap()].ends_with('\n'));
        let o = axcal(&["convert", "--from", &p("bad.json"), "--to", "dh", "--out", &p("dh.csv")]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("bad.json:{line}: variance_components: {name}'s std is null exactly when it is at_boundary")),
            "line {line}: {err}"
        );
    }
}

/// Case 2: the latent angles with exact points (simulate --noise 0, 20″
/// reading noise, exact commands, 60 poses of one target): the isotropic σ
/// asked for (true 0) is held at its boundary and still reported in
/// `variance_components`, as the joints' command σs (true 0) are in
/// `joint_angles`.
#[test]
fn a_latent_fit_reports_a_measurement_component_at_its_boundary() {
    let d = common::TempDir::new(&format!("axcal-latent-boundary-iso-{}", std::process::id()));
    let p = |f: &str| d.join(f).to_str().unwrap().to_string();
    run(&[
        "simulate",
        "--preset",
        "ur-like",
        "--seed",
        "7",
        "--noise",
        "0",
        "--readings",
        "--free-poses",
        "60",
        "--targets",
        "1",
        "--reading-noise-arcsec",
        "20",
        "--out-dir",
        &p(""),
    ]);
    let o = run(&[
        "identify",
        "--robot",
        &p("robot.toml"),
        "--measurements",
        &p("measurements.csv"),
        "--joint-angles",
        "latent",
        "--variance-components",
        "isotropic",
        "--out",
        &p("r.json"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    let r = json(Path::new(&p("r.json")));
    let iso = component(&r, "isotropic");
    assert_eq!(iso["at_boundary"], true, "{iso}");
    assert!(iso["std"].is_null(), "{iso}");
    assert!(err.contains("--joint-angles latent: the measurement's isotropic σ") && err.contains("at its boundary"), "{err}");
    let joints = r["joint_angles"]["joints"].as_array().unwrap();
    assert!(joints.iter().all(|j| j["command_at_boundary"] == true), "exact commands: every command σ at its boundary");
    // verify names the held σs: the angle's predicted σ uses each one's upper bound, written in the result
    let o = run(&[
        "verify",
        "--robot",
        &p("robot.toml"),
        "--result",
        &p("r.json"),
        "--measurements",
        &p("measurements.csv"),
        "--out",
        &p("v.json"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("joint 1's command σ (upper bound ")
            && err.contains("held at the boundary in the fit")
            && err.contains("the predicted σ uses its one-sided 95 % upper bound")
            && !err.contains("lower bound"),
        "{err}"
    );
    for j in joints {
        let (held, upper) = (j["sigma_command"].as_f64().unwrap(), j["sigma_command_upper"].as_f64());
        // (the points exact here, the angles are pinned: a bound may equal the held value)
        assert!(upper.is_some_and(|u| u >= held), "a held command σ has its upper bound: {j}");
    }
}

/// `path`'s measurement file without its commanded columns `c1..cN`, written to `out`.
fn without_commands(path: &str, out: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut keep: Vec<bool> = Vec::new();
    let mut lines = Vec::new();
    for l in text.lines() {
        if l.starts_with('#') {
            lines.push(l.to_string());
            continue;
        }
        let f: Vec<&str> = l.split(',').collect();
        if keep.is_empty() {
            keep = f.iter().map(|h| !(h.starts_with('c') && h.len() > 1 && h[1..].chars().all(|c| c.is_ascii_digit()))).collect();
            assert!(keep.iter().any(|k| !k), "the file has commanded columns");
        }
        lines.push(f.iter().zip(&keep).filter(|(_, k)| **k).map(|(v, _)| *v).collect::<Vec<_>>().join(","));
    }
    std::fs::write(out, lines.join("\n") + "\n").unwrap();
}

/// The degenerate case named before the rounds (shortcoming 3): one target
/// per pose and no commanded columns (UR-like, 60 poses, 20″ reading noise,
/// 0.005 mm points, the file's c columns cut): the warning says what is
/// weakly told apart (the readings' noise from the points') and why (3
/// coordinates a pose for 6 angles), once; the rounds still settle and the
/// measurement σ is reported. With the commands kept, or with three
/// targets, that warning is absent.
#[test]
fn one_target_without_commands_is_named_before_the_rounds() {
    let d = common::TempDir::new(&format!("axcal-latent-boundary-one-{}", std::process::id()));
    let p = |f: &str| d.join(f).to_str().unwrap().to_string();
    let sim = |dir: &str, targets: &str| {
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
            "60",
            "--targets",
            targets,
            "--reading-noise-arcsec",
            "20",
            "--out-dir",
            &p(dir),
        ]);
        without_commands(&p(&format!("{dir}/measurements.csv")), &p(&format!("{dir}/nocmd.csv")));
    };
    sim("one", "1");
    sim("three", "3");
    let fit = |dir: &str, file: &str| {
        let out = p(&format!("{dir}/{file}.json"));
        let o = run(&[
            "identify",
            "--robot",
            &p(&format!("{dir}/robot.toml")),
            "--measurements",
            &p(&format!("{dir}/{file}.csv")),
            "--joint-angles",
            "latent",
            "--out",
            &out,
        ]);
        (String::from_utf8_lossy(&o.stderr).to_string(), json(Path::new(&out)))
    };
    const NAMED: &str = "one target per pose and no commanded columns (c1..cN): each pose gives 3 coordinates for 6 joint angles";
    let (err, r) = fit("one", "nocmd");
    assert_eq!(err.matches(NAMED).count(), 1, "{err}");
    assert!(err.contains("measure two or more targets per pose, or give the commanded columns"), "{err}");
    assert!(!err.contains("each joint angle is tied to its reading alone"), "the specific warning replaces the general one: {err}");
    let ja = &r["joint_angles"];
    assert_eq!(ja["converged"], true, "{ja}");
    assert!(ja["iterations"].as_u64().unwrap() < 60, "{ja}");
    assert!(r["variance_components"]["components"][0]["sigma"].as_f64().is_some(), "the measurement σ is reported: {r}");
    let (err, _) = fit("one", "measurements");
    assert!(!err.contains("one target per pose"), "with commands: {err}");
    let (err, _) = fit("three", "nocmd");
    assert!(!err.contains("one target per pose"), "three targets: {err}");
    assert!(err.contains("each joint angle is tied to its reading alone"), "{err}");
}
