//! Joint-angle terms downstream of identify: the outputs that cannot carry
//! them (URDF, DH/MDH tables, dh-deltas) say so on stderr and in the file,
//! and compensate inverts them (its IK runs on the terms model): the
//! simulator's true robot, terms included, puts each target at its desired
//! position to 1e-6 mm at the joint values compensate writes.

mod common;
use axcal::geom::Vec3;
use nalgebra::Point3;
use std::path::Path;

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-terms-export-{}-{name}", std::process::id()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// simulate (zero noise, readings, 60 free poses, scale on joint 2 and a
/// first harmonic on joint 3) → identify with those terms. Returns the folder.
fn terms_case(name: &str) -> common::TempDir {
    let d = tmpdir(name);
    let o = common::axcal(&[
        "simulate",
        "--preset",
        "industrial6",
        "--readings",
        "--free-poses",
        "60",
        "--targets",
        "3",
        "--inject",
        "2:scale=5e-3",
        "--inject",
        "3:harmonic1=0.3,-0.2",
        "--seed",
        "2",
        "--out-dir",
        s(&d),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (out, terms) in [("r.json", "2:scale,3:harmonic1"), ("geometric.json", "none")] {
        let o = common::axcal(&[
            "identify",
            "--robot",
            s(&d.join("robot.toml")),
            "--measurements",
            s(&d.join("measurements.csv")),
            "--terms",
            terms,
            "--out",
            s(&d.join(out)),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    d
}

/// Every `--to` but json warns, once on stderr and once in the file, naming
/// the terms; json keeps the `terms` section and does not warn; a result
/// without terms gives neither.
#[test]
fn outputs_without_terms_say_so() {
    let d = terms_case("warn");
    let robot = d.join("robot.toml");
    let cases: &[(&[&str], &str)] = &[
        (&["--to", "urdf"], "<!-- WARNING: the result has joint-angle terms (2:scale,3:harmonic1)"),
        (&["--to", "urdf", "--frame", "base"], "<!-- WARNING: the result has joint-angle terms"),
        (&["--to", "dh"], "**Warning:** the result has joint-angle terms (2:scale,3:harmonic1)"),
        (&["--to", "dh", "--format", "csv"], "# WARNING: the result has joint-angle terms"),
        (&["--to", "mdh", "--frame", "base"], "**Warning:** the result has joint-angle terms"),
        (&["--to", "dh", "--compare-nominal"], "**Warning:** the result has joint-angle terms"),
        (&["--to", "dh-deltas"], "# WARNING: the result has joint-angle terms"),
    ];
    for (args, want) in cases {
        for (file, has_terms) in [("r.json", true), ("geometric.json", false)] {
            let from = d.join(file);
            let mut all = vec!["convert", "--from", s(&from), "--robot", s(&robot)];
            all.extend_from_slice(args);
            let o = common::axcal(&all);
            assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
            let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
            let warned = err.contains("warning: the result has joint-angle terms");
            assert_eq!(warned, has_terms, "{file} {args:?}: stderr {err}");
            assert_eq!(out.contains(want), has_terms, "{file} {args:?}: {out}");
            if has_terms {
                assert!(out.contains("largest q-only correction"), "{args:?}: {out}");
            }
            if args[1] == "urdf" {
                // still well-formed XML, the comment right after the declaration
                assert!(out.starts_with("<?xml"), "{out}");
                assert!(roxmltree::Document::parse(&out).is_ok(), "{args:?}: not XML");
            }
        }
    }
    let o = common::axcal(&["convert", "--from", s(&d.join("r.json")), "--to", "json"]);
    assert!(o.status.success() && !String::from_utf8_lossy(&o.stderr).contains("joint-angle terms"));
    assert!(String::from_utf8_lossy(&o.stdout).contains("\"terms\""));
}

/// compensate on a terms result: each desired position (the validation
/// points, moved into the registered base frame) is reached by the
/// simulator's true robot — its own geometry and injected terms, read from
/// truth.json, not from the result — at the joint values written, to
/// 1e-6 mm; the same joint values without the terms miss by far more.
#[test]
fn compensate_inverts_the_terms() {
    let d = terms_case("comp");
    let robot_path = d.join("robot.toml");
    let robot = axcal::formats::read_robot(&robot_path).unwrap();
    let res = axcal::formats::read_result(&d.join("r.json")).unwrap();
    let reg = res.registration(&robot).expect("a nominal registration");
    let truth_file = axcal::formats::read_result(&d.join("truth.json")).unwrap();
    assert!(truth_file.terms.is_some(), "truth.json records the injected terms");
    let truth = truth_file.model_for(&robot).unwrap();
    assert!(truth.terms.is_some());
    let mut geometric = truth.clone();
    geometric.terms = None;
    // Desired positions: the validation points (zero noise), base frame.
    let val = axcal::formats::read_measurements(&d.join("validation.csv"), &robot).unwrap();
    let mut csv = String::from("id,target,x,y,z\n");
    let mut desired = Vec::new();
    for (k, pose) in val.poses.iter().enumerate().take(12) {
        let (ti, pt) = pose.points.iter().enumerate().find_map(|(i, p)| p.as_ref().map(|p| (i, p))).unwrap();
        let (name, p) = (&val.targets[ti], pt.pos);
        let b = (reg.tracker_from_base.inverse() * Point3::from(p)).coords;
        csv += &format!("p{k},{name},{:.9},{:.9},{:.9}\n", b.x, b.y, b.z);
        desired.push((format!("p{k}"), name.clone(), p));
    }
    let t = d.join("targets.csv");
    std::fs::write(&t, csv).unwrap();
    let o = common::axcal(&["compensate", "--robot", s(&robot_path), "--result", s(&d.join("r.json")), "--targets", s(&t)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let head: Vec<&str> = out.lines().next().unwrap().split(',').collect();
    let qcol = head.iter().position(|h| *h == "q1_deg").unwrap();
    let st = head.iter().position(|h| *h == "status").unwrap();
    let (mut worst, mut worst_geometric, mut ok) = (0.0f64, f64::INFINITY, 0);
    for (id, name, want) in &desired {
        let row: Vec<&str> = out.lines().find(|l| l.starts_with(&format!("{id},"))).unwrap().split(',').collect();
        if row[st] != "ok" {
            continue;
        }
        ok += 1;
        let q: Vec<f64> = row[qcol..qcol + 6].iter().map(|v| v.parse::<f64>().unwrap().to_radians()).collect();
        let got: Vec3 = truth.predict(&q, name).unwrap();
        worst = worst.max((got - want).norm());
        worst_geometric = worst_geometric.min((geometric.predict(&q, name).unwrap() - want).norm());
    }
    assert!(ok >= 10, "{ok} of 12 rows ok: {out}");
    // 1e-6 mm: compensate's solve runs to convergence (machine precision);
    // the desired positions are written to 1e-9 mm, q to 1e-9° (1.7e-8 mm at 1 m).
    assert!(worst < 1e-6, "the true robot misses a compensated target by {worst:e} mm");
    assert!(worst_geometric > 1e-3, "without the terms the robot should miss (it missed by only {worst_geometric:e} mm)");
    eprintln!(
        "compensate with terms: worst {worst:e} mm under the true terms model, ≥ {worst_geometric:.4} mm without the terms ({ok} rows)"
    );
}
