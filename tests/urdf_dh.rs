//! DH in the robot's base frame, `--compare-nominal` and the `dh-deltas`
//! table (convert), checked with the test's own DH products.

mod common;
use axcal::formats::{read_result, robot_to_toml, write_measurements};
use axcal::geom::{Motion, Vec3};
use axcal::kin::{dh_in_base, Chain, Joint};
use axcal::sim::{presets, simulate, Noise, SimOptions};
use nalgebra::{Matrix4, Quaternion, Translation3, UnitQuaternion};
use std::path::Path;

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-dh-{}-{name}", std::process::id()))
}

fn run_ok(args: &[&str]) -> String {
    let o = common::axcal(args);
    assert!(o.status.success(), "axcal {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// A DH link written out by hand: Rz(θ) Tz(d) Tx(a) Rx(α) Ry(β).
fn a_matrix(theta: f64, d: f64, a: f64, alpha: f64, beta: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let rz = Matrix4::new(ct, -st, 0.0, 0.0, st, ct, 0.0, 0.0, 0.0, 0.0, 1.0, d, 0.0, 0.0, 0.0, 1.0);
    let tx = Matrix4::new(1.0, 0.0, 0.0, a, 0.0, ca, -sa, 0.0, 0.0, sa, ca, 0.0, 0.0, 0.0, 0.0, 1.0);
    let ry = Matrix4::new(cb, 0.0, sb, 0.0, 0.0, 1.0, 0.0, 0.0, -sb, 0.0, cb, 0.0, 0.0, 0.0, 0.0, 1.0);
    rz * tx * ry
}

/// x, y, z and roll, pitch, yaw (R = Rz(y) Ry(p) Rx(r)) by hand.
fn xyz_rpy(t: [f64; 3], rpy: [f64; 3]) -> Matrix4<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Matrix4::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        t[0],
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        t[1],
        -sp,
        cp * sr,
        cp * cr,
        t[2],
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// A simulated robot with readings written out, identified by the CLI.
struct Case {
    dir: common::TempDir,
    sim: axcal::sim::Simulation,
}

fn case(name: &str, noise: f64) -> Case {
    let robot = presets::by_name(name).unwrap();
    let sim = simulate(&robot, &SimOptions { seed: 11, noise: Noise::Isotropic { sigma: noise }, readings: true, ..Default::default() });
    let dir = tmpdir(&format!("{name}-{noise}"));
    std::fs::write(dir.join("robot.toml"), robot_to_toml(&sim.robot)).unwrap();
    std::fs::write(dir.join("m.csv"), write_measurements(&sim.dataset, &sim.robot, "test")).unwrap();
    run_ok(&[
        "identify",
        "--robot",
        dir.join("robot.toml").to_str().unwrap(),
        "--measurements",
        dir.join("m.csv").to_str().unwrap(),
        "--out",
        dir.join("r.json").to_str().unwrap(),
        "--quiet",
    ]);
    Case { dir, sim }
}

impl Case {
    fn p(&self, f: &str) -> String {
        self.dir.join(f).to_str().unwrap().to_string()
    }
    /// tracker_from_base as the result file stores it (read here from the JSON).
    fn tracker_from_base(&self) -> Motion {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(self.dir.join("r.json")).unwrap()).unwrap();
        let r = &v["nominal_registration"];
        let q: Vec<f64> = r["rotation_wxyz"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let t: Vec<f64> = r["translation"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        Motion::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3])))
    }
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

/// At zero noise the base-frame DH of `convert --to json --frame base`
/// (a) rebuilt by hand, puts every z axis on the true axis (in the
/// registered nominal base) and every frame where the truth's DH in that
/// base puts it, to 1e-9; (b) equals the truth's base-frame DH row by row.
#[test]
fn base_frame_dh_equals_the_truths_at_zero_noise() {
    for name in ["industrial6", "ur-like"] {
        let c = case(name, 0.0);
        let out = run_ok(&["convert", "--from", &c.p("r.json"), "--to", "json", "--frame", "base", "--robot", &c.p("robot.toml")]);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let b = &v["base_frame"];
        let m = &b["mounting"];
        let xyz = [f(&m["xyz"][0]), f(&m["xyz"][1]), f(&m["xyz"][2])];
        let rpy = [f(&m["rpy_deg"][0]).to_radians(), f(&m["rpy_deg"][1]).to_radians(), f(&m["rpy_deg"][2]).to_radians()];
        let rows: Vec<[f64; 5]> = b["dh"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                [
                    f(&r["theta"]).to_radians(),
                    f(&r["d"]),
                    f(&r["a"]),
                    f(&r["alpha"]).to_radians(),
                    r.get("beta").map_or(0.0, |x| f(x).to_radians()),
                ]
            })
            .collect();
        // The truth at zero reading, in the registered nominal base.
        let base_from_tracker = c.tracker_from_base().inverse();
        let truth = Chain {
            joints: c
                .sim
                .truth
                .chain_zero
                .joints
                .iter()
                .map(|j| Joint { kind: j.kind, line: j.line.transformed(&base_from_tracker) })
                .collect(),
        };
        let scale = 3000.0;
        let mut fr = xyz_rpy(xyz, rpy);
        for (i, j) in truth.joints.iter().enumerate() {
            let z = Vec3::new(fr[(0, 2)], fr[(1, 2)], fr[(2, 2)]);
            let o = Vec3::new(fr[(0, 3)], fr[(1, 3)], fr[(2, 3)]);
            assert!((z - j.line.dir).norm() < 1e-9, "{name} axis {}: z {z} vs {}", i + 1, j.line.dir);
            assert!(j.line.distance(&o) < 1e-9 * scale, "{name} axis {}: frame origin {} mm off", i + 1, j.line.distance(&o));
            let r = rows[i];
            fr *= a_matrix(r[0], r[1], r[2], r[3], r[4]);
        }
        // (b) the truth's DH in the same base, row by row.
        let nominal = c.sim.robot.nominal.clone().unwrap();
        let (_, tt) = dh_in_base(&truth, &nominal, axcal::tol::PARALLEL_AXES_DEG).unwrap();
        for (i, (r, t)) in rows.iter().zip(&tt.rows).enumerate() {
            let want = [t.theta, t.d, t.a, t.alpha, t.beta.unwrap_or(0.0)];
            for k in 0..5 {
                let tol = if k == 1 || k == 2 { 1e-9 * scale } else { 1e-9 };
                assert!((r[k] - want[k]).abs() < tol, "{name} row {} param {k}: {} vs {}", i + 1, r[k], want[k]);
            }
        }
        // Compared with the nominal: θ within a degree (the sign convention follows the nominal's).
        for (r, n) in rows.iter().zip(&nominal) {
            assert!(axcal::geom::wrap_pi(r[0] - n.theta).abs() < 1f64.to_radians(), "{name}: θ {} vs nominal {}", r[0], n.theta);
            assert!((r[2] - n.a).abs() < 20.0, "{name}: a {} vs nominal {}", r[2], n.a);
        }
    }
}

fn parse_list(text: &str, key: &str) -> Vec<f64> {
    let line = text.lines().find(|l| l.starts_with(&format!("{key} ="))).unwrap_or_else(|| panic!("no {key}"));
    let inner = &line[line.find('[').unwrap() + 1..line.find(']').unwrap()];
    inner.split(',').map(|x| x.trim().parse().unwrap()).collect()
}

/// `dh-deltas`: the nominal rows plus the written deltas, the mounting and
/// the targets on the flange, multiplied out by hand, reproduce the
/// calibrated model's predictions (verify's model) at random readings to
/// 1e-9 relative; the Markdown comparison has every row; both refuse a
/// missing --robot.
#[test]
fn dh_deltas_round_trip_and_compare_nominal() {
    for name in ["industrial6", "ur-like", "scara"] {
        let c = case(name, 0.01);
        let text = run_ok(&["convert", "--from", &c.p("r.json"), "--to", "dh-deltas", "--robot", &c.p("robot.toml")]);
        assert!(text.contains("[mounting]"));
        let (dt, da, dd, dal) = (
            parse_list(&text, "delta_theta"),
            parse_list(&text, "delta_a"),
            parse_list(&text, "delta_d"),
            parse_list(&text, "delta_alpha"),
        );
        let db = if text.contains("delta_beta") { parse_list(&text, "delta_beta") } else { vec![0.0; dt.len()] };
        let (mx, mr) = (parse_list(&text, "mounting_xyz"), parse_list(&text, "mounting_rpy"));
        let nominal = c.sim.robot.nominal.clone().unwrap();
        let kinds = &c.sim.robot.joints;
        let res = read_result(Path::new(&c.p("r.json"))).unwrap();
        let model = res.model();
        let tb = c.tracker_from_base().to_homogeneous();
        let mount = xyz_rpy([mx[0] * 1e3, mx[1] * 1e3, mx[2] * 1e3], [mr[0], mr[1], mr[2]]);
        let scale = 3000.0;
        for k in 0..25 {
            let q: Vec<f64> = (0..kinds.len())
                .map(|j| {
                    let u = (((k * 13 + j * 7) % 17) as f64 / 16.0 - 0.5) * 2.0;
                    if kinds[j] == axcal::kin::JointKind::Revolute {
                        u * 2.5
                    } else {
                        u * 150.0
                    }
                })
                .collect();
            let mut fr = tb * mount;
            for (i, n) in nominal.iter().enumerate() {
                let (qt, qd) = if kinds[i] == axcal::kin::JointKind::Revolute { (q[i], 0.0) } else { (0.0, q[i]) };
                fr *= a_matrix(
                    n.theta + dt[i] + qt,
                    n.d + dd[i] * 1e3 + qd,
                    n.a + da[i] * 1e3,
                    n.alpha + dal[i],
                    n.beta.unwrap_or(0.0) + db[i],
                );
            }
            for (tn, _) in &model.targets {
                let tf = parse_list(&text, &format!("target.{tn}"));
                let p = fr * nalgebra::Vector4::new(tf[0] * 1e3, tf[1] * 1e3, tf[2] * 1e3, 1.0);
                let got = Vec3::new(p.x, p.y, p.z);
                let want = model.predict(&q, tn).unwrap();
                assert!((got - want).norm() < 1e-9 * scale, "{name} q#{k} {tn}: {} mm", (got - want).norm());
            }
        }
        let md = run_ok(&["convert", "--from", &c.p("r.json"), "--to", "dh", "--compare-nominal", "--robot", &c.p("robot.toml")]);
        for j in 1..=kinds.len() {
            for p in ["theta", "d", "a", "alpha"] {
                assert!(md.contains(&format!("| {j} | {p} |")), "{name}: row {j} {p} in\n{md}");
            }
        }
        assert!(md.contains("| mounting | x |"));
        let csv = run_ok(&[
            "convert",
            "--from",
            &c.p("r.json"),
            "--to",
            "dh",
            "--compare-nominal",
            "--format",
            "csv",
            "--robot",
            &c.p("robot.toml"),
        ]);
        assert!(csv.lines().any(|l| l == "joint,parameter,unit,nominal,calibrated,difference,std"));
        for to in ["dh-deltas", "mdh"] {
            let o = common::axcal(&["convert", "--from", &c.p("r.json"), "--to", to, "--frame", "base"]);
            assert_eq!(o.status.code(), Some(2), "{to} without --robot");
        }
    }
}
