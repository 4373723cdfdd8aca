//! URDF round trip and the CLI of verify / compensate / convert.

mod common;
use common::{axcal, fixture, identify_example};

use axcal::calib::{identify, IdentifyOptions};
use axcal::formats::{to_urdf, UrdfSpec};
use axcal::geom::{rotation_about_line, Motion, Vec3};
use axcal::sim::{presets, simulate, Noise, SimOptions};
use nalgebra::{Point3, Translation3};

struct UJoint {
    kind: String,
    origin: Vec3,
    axis: Vec3,
}

fn attr<'a>(s: &'a str, key: &str) -> &'a str {
    let i = s.find(&format!("{key}=\"")).unwrap() + key.len() + 2;
    &s[i..i + s[i..].find('"').unwrap()]
}

fn v3(s: &str) -> Vec3 {
    let v: Vec<f64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
    Vec3::new(v[0], v[1], v[2])
}

/// A small URDF reader: joints in file order (a serial chain), with origin
/// and axis; rpy must be zero (axcal writes it so).
fn parse(urdf: &str) -> Vec<UJoint> {
    urdf.split("<joint ")
        .skip(1)
        .map(|j| {
            let kind = attr(j, "type").to_string();
            let o = &j[j.find("<origin").unwrap()..];
            assert_eq!(attr(o, "rpy"), "0 0 0");
            let axis = j.find("<axis").map(|k| v3(attr(&j[k..], "xyz"))).unwrap_or_default();
            UJoint { kind, origin: v3(attr(o, "xyz")), axis }
        })
        .collect()
}

/// URDF semantics: T_i = T_{i−1} · Trans(origin_i) · Rot(axis_i, θ_i).
fn urdf_fk(joints: &[UJoint], theta: &[f64], target: usize) -> Vec3 {
    let mut t = Motion::identity();
    let movable: Vec<&UJoint> = joints.iter().filter(|j| j.kind != "fixed").collect();
    for (k, j) in movable.iter().enumerate() {
        t *= Motion::from_parts(Translation3::from(j.origin), nalgebra::UnitQuaternion::identity());
        t *= match j.kind.as_str() {
            // URDF prismatic values are metres; the model's are mm.
            "prismatic" => Motion::from_parts(Translation3::from(j.axis * (theta[k] * 1e-3)), nalgebra::UnitQuaternion::identity()),
            _ => rotation_about_line(&Vec3::zeros(), &j.axis, theta[k]),
        };
    }
    let fixed: Vec<&UJoint> = joints.iter().filter(|j| j.kind == "fixed").collect();
    (t * Point3::from(fixed[target].origin)).coords
}

/// The exported URDF reproduces the result's predictions to 1e-9 mm, with a
/// prismatic joint too, in the tracker frame and in another frame.
#[test]
fn urdf_round_trip() {
    for name in ["industrial6", "scara"] {
        let robot = presets::by_name(name).unwrap();
        let s = simulate(&robot, &SimOptions { seed: 8, noise: Noise::Isotropic { sigma: 0.01 }, ..Default::default() });
        let cal = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
        let frame =
            Motion::from_parts(Translation3::new(-2000.0, 300.0, 100.0), nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7));
        for export in [Motion::identity(), frame] {
            let moved = axcal::kin::Chain {
                joints: cal.chain.joints.iter().map(|j| axcal::kin::Joint { kind: j.kind, line: j.line.transformed(&export) }).collect(),
            };
            let targets: Vec<(String, Vec3)> = cal.targets.iter().map(|(n, t)| (n.clone(), (export * Point3::from(*t)).coords)).collect();
            let limits = vec![Some(axcal::calib::JointLimit { min: -1000.0, max: 1000.0 }); robot.joints.len()];
            let spec = UrdfSpec { name: "r", chain: &moved, targets: &targets, limits: &limits, tracker: None, frame_note: "test" };
            let u = to_urdf(&spec).unwrap();
            let joints = parse(&u);
            for k in 0..20 {
                let theta: Vec<f64> = (0..robot.joints.len()).map(|j| ((k * 7 + j * 3) % 11) as f64 * 0.13 - 0.6).collect();
                for (t, (_, tref)) in cal.targets.iter().enumerate() {
                    let want = (export * Point3::from(cal.chain.predict(&theta, tref))).coords;
                    let got = urdf_fk(&joints, &theta, t) * 1000.0;
                    assert!((want - got).norm() < 1e-9, "{name}: {} mm", (want - got).norm());
                }
            }
        }
    }
}

#[test]
fn verify_compensate_and_urdf_from_the_cli() {
    let d = common::TempDir::new(&format!("axcal-export-{}", std::process::id()));
    let res = d.join("r.json");
    let r = res.to_str().unwrap();
    let o = identify_example(std::path::Path::new(r), &["--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // verify
    let vj = d.join("v.json");
    let o = axcal(&[
        "verify",
        "--robot",
        &fixture("example/robot.toml"),
        "--result",
        r,
        "--measurements",
        &fixture("example/validation.csv"),
        "--out",
        vj.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&vj).unwrap()).unwrap();
    assert!(v["after"]["rms"].as_f64().unwrap() < 0.06 && v["before"]["rms"].as_f64().unwrap() > 1.0);
    assert_eq!(v["points"].as_array().unwrap().len(), 40);
    // verify: a target the result does not know, named with its line
    let bad = d.join("bad.csv");
    std::fs::write(&bad, "pose,joint,target,x,y,z,q1,q2,q3,q4,q5,q6\nv0,0,S9,1,2,3,0,0,0,0,0,0\n").unwrap();
    let o = axcal(&["verify", "--robot", &fixture("example/robot.toml"), "--result", r, "--measurements", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.csv:2:"));
    // compensate: desired positions from the validation set's nominal prediction
    let t = d.join("t.csv");
    std::fs::write(&t, "id,target,x,y,z\nA,S1,700,100,900\nB,S2,650,-50,1000\n").unwrap();
    let o = axcal(&["compensate", "--robot", &fixture("example/robot.toml"), "--result", r, "--targets", t.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(out.lines().count(), 3, "{out}");
    assert!(out.lines().next().unwrap().starts_with("id,target,q1_deg"));
    // unreachable rows: tests/compensate_rows.rs
    // bad number with its line
    std::fs::write(&t, "id,target,x,y,z\nA,S1,700,x,900\n").unwrap();
    let o = axcal(&["compensate", "--robot", &fixture("example/robot.toml"), "--result", r, "--targets", t.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("t.csv:2:"));
    // urdf in both frames, dh with uncertainties
    for frame in ["tracker", "base"] {
        let o = axcal(&["convert", "--from", r, "--to", "urdf", "--frame", frame, "--robot", &fixture("example/robot.toml")]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(String::from_utf8_lossy(&o.stdout).matches("type=\"continuous\"").count(), 6);
        // (tests/urdf.rs checks these exports against verify)
    }
    let o = axcal(&["convert", "--from", r, "--to", "dh", "--format", "csv"]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.lines().next().unwrap().contains("theta_std_deg"));
    let o = axcal(&["convert", "--from", r, "--to", "urdf", "--frame", "base"]);
    assert_eq!(o.status.code(), Some(2), "--frame base without --robot is a usage error");
}

/// A SCARA's axes 1-4 are near-parallel: DH rows 1-3 are Hayati frames
/// placed from frame 0, which the base frame moves, so their base-frame
/// entries are not the tracker-frame table's (formats::base_frame::
/// carried_rows) and `convert --frame base` gives them no 1σ, with a
/// warning naming them; the tracker-frame table keeps its σ.
#[test]
fn scara_base_frame_rows_without_a_sigma_are_named() {
    let d = common::TempDir::new(&format!("axcal-export-scara-{}", std::process::id()));
    let p = |f: &str| d.join(f).to_str().unwrap().to_string();
    let o = axcal(&["simulate", "--preset", "scara", "--seed", "3", "--noise", "0.02", "--out-dir", &p("s")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (robot, meas, res) = (p("s/robot.toml"), p("s/measurements.csv"), p("r.json"));
    let o = axcal(&["identify", "--quiet", "--robot", &robot, "--measurements", &meas, "--out", &res]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let row =
        |s: &str, j: usize| s.lines().find(|l| l.starts_with(&format!("| {j} |"))).unwrap_or_else(|| panic!("row {j}: {s}")).to_string();
    let o = axcal(&["convert", "--from", &res, "--to", "dh"]);
    let tracker = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(!tracker.contains("Warning"), "{tracker}");
    let o = axcal(&["convert", "--from", &res, "--to", "dh", "--frame", "base", "--robot", &robot]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let base = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(base.contains("**Warning:** DH rows 1, 2, 3: no 1σ in the base frame"), "{base}");
    for j in 1..=3 {
        assert!(row(&tracker, j).contains('±'), "tracker row {j} has its σ: {tracker}");
        assert!(!row(&base, j).contains('±'), "base row {j} has no σ: {base}");
    }
    let o = axcal(&["convert", "--from", &res, "--to", "dh", "--compare-nominal", "--robot", &robot, "--format", "csv"]);
    let cmp = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(cmp.contains("# WARNING: DH rows 1, 2, 3"), "{cmp}");
    assert!(cmp.lines().filter(|l| l.starts_with("3,a,")).all(|l| l.ends_with(',')), "no σ for row 3's a: {cmp}");
    let o = axcal(&["convert", "--from", &res, "--to", "json", "--frame", "base", "--robot", &robot]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let dh = v["base_frame"]["dh"].as_array().unwrap();
    assert!(dh[..3].iter().all(|r| r["std"].is_null()), "{dh:?}");
    assert!(v["base_frame"]["note"].as_str().unwrap().contains("DH rows 1, 2, 3"));
    let _ = std::fs::remove_dir_all(&d);
}
