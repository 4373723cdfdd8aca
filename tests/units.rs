//! Units at the boundary: a robot file in metres gives the millimetre
//! result scaled (angles unchanged); controller coupling makes readings
//! physical joint values.

mod common;
use common::axcal;

use std::path::Path;

#[test]
fn metres_give_the_millimetre_result_scaled() {
    let fix = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/example-readings");
    let d = common::TempDir::new(&format!("axcal-units-{}", std::process::id()));
    // The same data in metres: robot file and coordinates divided by 1000.
    let robot = std::fs::read_to_string(fix.join("robot.toml")).unwrap().replace("length_unit = \"mm\"", "length_unit = \"m\"");
    let robot: String = robot
        .lines()
        .map(|l| match l.split_once(" = ") {
            Some((k, v)) if k == "d" || k == "a" => format!("{k} = {}", v.parse::<f64>().unwrap() / 1000.0),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d.join("robot_m.toml"), robot).unwrap();
    let meas = std::fs::read_to_string(fix.join("measurements.csv")).unwrap();
    let mut out = String::new();
    for l in meas.lines() {
        if l.starts_with('#') || l.starts_with("pose") {
            out.push_str(l);
        } else {
            let f: Vec<&str> = l.split(',').collect();
            let xyz: Vec<String> = f[3..6].iter().map(|v| format!("{}", v.parse::<f64>().unwrap() / 1000.0)).collect();
            out.push_str(&[f[..3].join(","), xyz.join(","), f[6..].join(",")].join(","));
        }
        out.push('\n');
    }
    std::fs::write(d.join("m_m.csv"), out).unwrap();
    let (rmm, rm) = (d.join("mm.json"), d.join("m.json"));
    let o = axcal(&[
        "identify",
        "--robot",
        fix.join("robot.toml").to_str().unwrap(),
        "--measurements",
        fix.join("measurements.csv").to_str().unwrap(),
        "--out",
        rmm.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = axcal(&[
        "identify",
        "--robot",
        d.join("robot_m.toml").to_str().unwrap(),
        "--measurements",
        d.join("m_m.csv").to_str().unwrap(),
        "--out",
        rm.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rmm).unwrap()).unwrap();
    let b: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rm).unwrap()).unwrap();
    assert_eq!(b["length_unit"], "m");
    let close = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * x.abs().max(1e-3);
    for (ax, bx) in a["axes"].as_array().unwrap().iter().zip(b["axes"].as_array().unwrap()) {
        for k in 0..3 {
            assert!(close(ax["point"][k].as_f64().unwrap() / 1000.0, bx["point"][k].as_f64().unwrap(), 1e-6), "{ax} {bx}");
            assert!(close(ax["direction"][k].as_f64().unwrap(), bx["direction"][k].as_f64().unwrap(), 1e-6));
        }
        assert!(close(ax["point_std"].as_f64().unwrap() / 1000.0, bx["point_std"].as_f64().unwrap(), 1e-3));
        assert!(close(ax["direction_std_urad"].as_f64().unwrap(), bx["direction_std_urad"].as_f64().unwrap(), 1e-3));
    }
    for (x, y) in a["dh"].as_array().unwrap().iter().zip(b["dh"].as_array().unwrap()) {
        assert!(close(x["theta"].as_f64().unwrap(), y["theta"].as_f64().unwrap(), 1e-6));
        assert!(close(x["d"].as_f64().unwrap() / 1000.0, y["d"].as_f64().unwrap(), 1e-6));
        assert!(close(x["a"].as_f64().unwrap() / 1000.0, y["a"].as_f64().unwrap(), 1e-6));
    }
    assert!(close(a["residuals"]["rms"].as_f64().unwrap() / 1000.0, b["residuals"]["rms"].as_f64().unwrap(), 1e-4));
    assert!(close(a["sigma_hat"].as_f64().unwrap() / 1000.0, b["sigma_hat"].as_f64().unwrap(), 1e-3));
}

#[test]
fn coupling_turns_readings_into_joint_values() {
    let d = common::TempDir::new(&format!("axcal-coupling-{}", std::process::id()));
    std::fs::write(
        d.join("r.toml"),
        "joints = [\"R\", \"R\", \"R\"]\nhome_q = [0, 10, 5]\n[[coupling]]\njoint = 3\nwith = 2\nfactor = -1.0\n",
    )
    .unwrap();
    std::fs::write(d.join("m.csv"), "pose,joint,target,x,y,z,q1,q2,q3\np,1,S,1,2,3,10,20,50\n").unwrap();
    let robot = axcal::formats::read_robot(&d.join("r.toml")).unwrap();
    // home_q is physical too: q3 = 5 − 10
    assert!((robot.home_q[2].to_degrees() + 5.0).abs() < 1e-12);
    let err = axcal::formats::read_measurements(&d.join("m.csv"), &robot).unwrap_err();
    assert!(err.to_string().contains("at least 3"), "one pose is not a sweep: {err}");
    std::fs::write(
        d.join("m.csv"),
        "pose,joint,target,x,y,z,q1,q2,q3\np0,1,S,1,2,3,10,20,50\np1,1,S,1,2,4,11,20,50\np2,1,S,1,2,5,12,20,50\n",
    )
    .unwrap();
    let ds = axcal::formats::read_measurements(&d.join("m.csv"), &robot).unwrap();
    let q = ds.poses[0].q.as_ref().unwrap();
    assert!((q[2].to_degrees() - 30.0).abs() < 1e-12, "physical q3 = 50 − 20 = 30, got {}", q[2].to_degrees());
    assert!((q[1].to_degrees() - 20.0).abs() < 1e-12);
}
