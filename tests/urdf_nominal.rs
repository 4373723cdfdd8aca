//! The nominal model from a URDF (`[nominal_urdf]` in the robot file):
//! the shipped UR5-like URDF against Universal Robots' published DH table
//! (fixtures/ur5/robot.toml, typed independently of the URDF), the same
//! identify result from either description, and bad URDFs refused at their
//! file and line.

mod common;
use axcal::geom::{AxisLine, Motion, Vec3};
use axcal::kin::chain_from_dh;

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-urdf-nominal-{}-{name}", std::process::id()))
}

/// Lines equal: directions to `tol`, and each point on the other line to
/// `tol` relative to the point's size (mm).
fn assert_same_line(a: &AxisLine, b: &AxisLine, tol: f64, what: &str) {
    let dir = (a.dir - b.dir).norm();
    let scale = 1.0f64.max(a.point.norm());
    assert!(dir <= tol, "{what}: direction differs by {dir:e}");
    assert!(b.distance(&a.point) <= tol * scale, "{what}: lines {:e} mm apart", b.distance(&a.point));
}

/// The URDF's chain base_link_inertia → tool0 gives the nominal axes and
/// the flange frame of the published DH table to 1e-12, and its `<limit>`s
/// (±2π, elbow ±π) the table's [[limits]] (±360°, ±180°). With the URDF's
/// own root (turned half a turn about z) as the base, the axes are those of
/// the table turned by Rz(π).
#[test]
fn urdf_nominal_equals_the_published_dh_table() {
    let dh = axcal::formats::read_robot(std::path::Path::new(&common::fixture("ur5/robot.toml"))).unwrap();
    let ur = axcal::formats::read_robot(std::path::Path::new(&common::fixture("ur5/robot-urdf.toml"))).unwrap();
    assert!(dh.nominal_urdf.is_none());
    assert!(ur.nominal_urdf.as_ref().unwrap().ends_with("ur5.urdf"));
    let (c_dh, f_dh) = chain_from_dh(dh.nominal.as_ref().unwrap(), &dh.joints, &Motion::identity());
    let (c_ur, f_ur) = chain_from_dh(ur.nominal.as_ref().unwrap(), &ur.joints, &Motion::identity());
    for (j, (a, b)) in c_dh.joints.iter().zip(&c_ur.joints).enumerate() {
        assert_same_line(&a.line, &b.line, 1e-12, &format!("axis {}", j + 1));
    }
    let flange = (f_dh[6].to_homogeneous() - f_ur[6].to_homogeneous()).abs().max();
    assert!(flange < 1e-12 * 1000.0, "flange frame differs by {flange:e}");
    assert_eq!(ur.limits.len(), 6);
    for (j, (a, b)) in dh.limits.iter().zip(&ur.limits).enumerate() {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!((a.min - b.min).abs() < 1e-12 && (a.max - b.max).abs() < 1e-12, "joint {} limits {a:?} vs {b:?}", j + 1);
    }

    // The URDF's root as the base: Rz(π) from the DH base.
    let d = tmpdir("root");
    std::fs::copy(common::fixture("ur5/ur5.urdf"), d.join("ur5.urdf")).unwrap();
    let p = d.join("r.toml");
    std::fs::write(&p, "joints = [\"R\", \"R\", \"R\", \"R\", \"R\", \"R\"]\n[nominal_urdf]\nfile = \"ur5.urdf\"\n").unwrap();
    let root = axcal::formats::read_robot(&p).unwrap();
    let (c_root, _) = chain_from_dh(root.nominal.as_ref().unwrap(), &root.joints, &Motion::identity());
    let turn = Motion::rotation(Vec3::z() * std::f64::consts::PI);
    for (j, (a, b)) in c_dh.joints.iter().zip(&c_root.joints).enumerate() {
        assert_same_line(&a.line.transformed(&turn), &b.line, 1e-12, &format!("root frame, axis {}", j + 1));
    }
}

/// identify on the same simulated free poses (seeded from the nominal, so
/// the nominal matters) with the [[nominal]] robot file and with the
/// [nominal_urdf] one: the same axes and targets to 1e-12 relative, the same
/// registered nominal RMS; the URDF is listed among the inputs with its hash.
#[test]
fn identify_with_a_urdf_nominal_matches_the_dh_nominal() {
    let d = tmpdir("identify");
    let out = common::axcal(&[
        "simulate",
        "--robot",
        &common::fixture("ur5/robot.toml"),
        "--seed",
        "3",
        "--noise",
        "0.01",
        "--readings",
        "--validation",
        "40",
        "--out-dir",
        d.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meas = d.join("validation.csv");
    let mut results = Vec::new();
    for r in ["ur5/robot.toml", "ur5/robot-urdf.toml"] {
        let res = d.join(format!("{}.json", r.replace('/', "_")));
        let o = common::axcal(&[
            "identify",
            "--robot",
            &common::fixture(r),
            "--measurements",
            meas.to_str().unwrap(),
            "--out",
            res.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{r}: {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
        results.push(v);
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * 1.0f64.max(a.abs());
    let nums = |v: &serde_json::Value| -> Vec<f64> { v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
    let (a, b) = (&results[0], &results[1]);
    for (x, y) in a["axes"].as_array().unwrap().iter().zip(b["axes"].as_array().unwrap()) {
        for k in ["point", "direction"] {
            for (p, q) in nums(&x[k]).into_iter().zip(nums(&y[k])) {
                assert!(close(p, q), "axis {} {k}: {p} vs {q}", x["joint"]);
            }
        }
    }
    for (name, t) in a["targets"].as_object().unwrap() {
        for (p, q) in nums(t).into_iter().zip(nums(&b["targets"][name])) {
            assert!(close(p, q), "target {name}: {p} vs {q}");
        }
    }
    let (ra, rb) = (a["nominal_rms"].as_f64().unwrap(), b["nominal_rms"].as_f64().unwrap());
    assert!(ra > 0.1 && (ra - rb).abs() < 1e-9 * ra, "registered nominal RMS {ra} vs {rb}");
    let inputs = b["provenance"]["inputs"].as_array().unwrap();
    let urdf = inputs.iter().find(|i| i["role"] == "nominal URDF").expect("the URDF among the inputs");
    assert_eq!(urdf["sha256"].as_str().unwrap(), axcal::io::hash::sha256_hex(&std::fs::read(common::fixture("ur5/ur5.urdf")).unwrap()));
}

/// Bad URDFs and bad [nominal_urdf] tables: exit 2, one line naming the
/// file and line at fault (the URDF's for what is wrong in it, the robot
/// file's for names and choices made there).
#[test]
fn bad_urdf_nominal_is_refused_with_file_and_line() {
    let d = tmpdir("bad");
    let good = std::fs::read_to_string(common::fixture("ur5/ur5.urdf")).unwrap();
    let line_of = |text: &str, needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
    let elbow = line_of(&good, "<joint name=\"elbow_joint\"");
    let pan = line_of(&good, "<joint name=\"shoulder_pan_joint\"");
    let cases: Vec<(&str, String, &str, String)> = vec![
        // (what, URDF text, robot-file table, expected "FILE:LINE:")
        ("bad origin", good.replace("<origin xyz=\"-0.425 0 0\"", "<origin xyz=\"-0.425 0 zero\""), "", format!("bad.urdf:{elbow}:")),
        (
            "a planar joint",
            good.replacen(
                "type=\"revolute\">\n    <parent link=\"upper_arm_link\"",
                "type=\"planar\">\n    <parent link=\"upper_arm_link\"",
                1,
            ),
            "",
            format!("bad.urdf:{elbow}:"),
        ),
        (
            "broken XML",
            good.replace("</joint>\n  <joint name=\"wrist_1_joint\"", "\n  <joint name=\"wrist_1_joint\""),
            "",
            "bad.urdf:".into(),
        ),
        ("unknown tip", good.clone(), "tip_link = \"tool9\"\n", "r.toml:8:".into()),
        ("base off the chain", good.clone(), "base_link = \"base\"\n", "r.toml:8:".into()),
        ("joint 1 not base z", good.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 1 0\"/>", 1), "", format!("bad.urdf:{pan}:")),
        ("a joint before the base", good.clone(), "base_link = \"shoulder_link\"\n", format!("bad.urdf:{pan}:")),
    ];
    for (what, urdf, table, want) in cases {
        std::fs::write(d.join("bad.urdf"), &urdf).unwrap();
        let joints = if what == "a joint before the base" {
            "[\"R\", \"R\", \"R\", \"R\", \"R\"]"
        } else {
            "[\"R\", \"R\", \"R\", \"R\", \"R\", \"R\"]"
        };
        let robot = d.join("r.toml");
        std::fs::write(
            &robot,
            format!("# robot\nname = \"x\"\njoints = {joints}\n\n[nominal_urdf]\n# the URDF\nfile = \"bad.urdf\"\n{table}"),
        )
        .unwrap();
        let o = common::axcal(&[
            "identify",
            "--robot",
            robot.to_str().unwrap(),
            "--measurements",
            &common::fixture("example/measurements.csv"),
            "--out",
            d.join("o.json").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(&want), "{what}: wanted {want} in {err}");
        assert_eq!(err.trim().lines().count(), 1, "{what}: one line: {err}");
    }
    // Both a [[nominal]] table and [nominal_urdf]: refused at the robot file.
    let robot = d.join("both.toml");
    std::fs::write(&robot, "joints = [\"R\"]\n\n[nominal_urdf]\nfile = \"bad.urdf\"\n\n[[nominal]]\ntheta = 0\nd = 0\na = 0\nalpha = 0\n")
        .unwrap();
    let e = axcal::formats::read_robot(&robot).unwrap_err().to_string();
    assert!(e.contains("both.toml:3:") && e.contains("not both"), "{e}");
    // A missing URDF file: its path.
    std::fs::write(&robot, "joints = [\"R\"]\n[nominal_urdf]\nfile = \"nowhere.urdf\"\n").unwrap();
    let e = axcal::formats::read_robot(&robot).unwrap_err().to_string();
    assert!(e.contains("nowhere.urdf"), "{e}");
}
