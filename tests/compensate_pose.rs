//! compensate of whole poses (issue #23 item 6): a [[tool]] in the nominal
//! flange frame, desired poses with orientation; checked against forward
//! kinematics written here from plain DH matrices (the calibrated model as
//! `convert --frame base` writes it, the nominal as the robot file gives
//! it), with a joint-angle term (scale on joint 2) included.

mod common;
use common::axcal;
use nalgebra::{Matrix3, Matrix4, UnitQuaternion, Vector3};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn rz(t: f64) -> Matrix4<f64> {
    let (s, c) = t.sin_cos();
    Matrix4::new(c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
}
fn rx(t: f64) -> Matrix4<f64> {
    let (s, c) = t.sin_cos();
    Matrix4::new(1.0, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0)
}
fn ry(t: f64) -> Matrix4<f64> {
    let (s, c) = t.sin_cos();
    Matrix4::new(c, 0.0, s, 0.0, 0.0, 1.0, 0.0, 0.0, -s, 0.0, c, 0.0, 0.0, 0.0, 0.0, 1.0)
}
fn tr(x: f64, y: f64, z: f64) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m[(0, 3)] = x;
    m[(1, 3)] = y;
    m[(2, 3)] = z;
    m
}
/// R = Rz(c)·Ry(b)·Rx(a), the files' convention.
fn rpy(a: f64, b: f64, c: f64) -> Matrix4<f64> {
    rz(c) * ry(b) * rx(a)
}
fn rpy_of(m: &Matrix4<f64>) -> [f64; 3] {
    [m[(2, 1)].atan2(m[(2, 2)]), (-m[(2, 0)]).atan2((m[(2, 1)].powi(2) + m[(2, 2)].powi(2)).sqrt()), m[(1, 0)].atan2(m[(0, 0)])]
}

/// One DH row (rad, mm): θ, d, a, α, β.
type Dh = [f64; 5];
fn dh(r: &Dh, q: f64) -> Matrix4<f64> {
    rz(r[0] + q) * tr(0.0, 0.0, r[1]) * tr(r[2], 0.0, 0.0) * rx(r[3]) * ry(r[4])
}
fn fk(mount: &Matrix4<f64>, rows: &[Dh], q: &[f64]) -> Matrix4<f64> {
    rows.iter().zip(q).fold(*mount, |m, (r, q)| m * dh(r, *q))
}
/// Position (mm) and angle (rad, from the skew part: exact near 0) between two frames.
fn diff(a: &Matrix4<f64>, b: &Matrix4<f64>) -> (f64, f64) {
    let p = (a.fixed_view::<3, 1>(0, 3) - b.fixed_view::<3, 1>(0, 3)).norm();
    let r: Matrix3<f64> = a.fixed_view::<3, 3>(0, 0).transpose() * b.fixed_view::<3, 3>(0, 0);
    let w = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) / 2.0;
    let ang = w.norm().atan2((r.trace() - 1.0) / 2.0);
    (p, ang)
}

struct Setup {
    d: common::TempDir,
    robot: PathBuf,
    result: PathBuf,
    /// calibrated: mounting, base-frame DH rows, scale coefficient of joint 2
    mount: Matrix4<f64>,
    cal: Vec<Dh>,
    scale2: f64,
    nominal: Vec<Dh>,
    tool: Matrix4<f64>,
}

impl Setup {
    /// The calibrated tool at physical q (rad): θ₂ += c·q₂ (the scale term).
    fn cal_tool(&self, q: &[f64]) -> Matrix4<f64> {
        let mut qt = q.to_vec();
        qt[1] += self.scale2 * q[1];
        fk(&self.mount, &self.cal, &qt) * self.tool
    }
    fn nominal_tool(&self, q: &[f64]) -> Matrix4<f64> {
        fk(&Matrix4::identity(), &self.nominal, q) * self.tool
    }
}

const TOOLS: &str = "\n[[tool]]\nname = \"gripper\"\nxyz = [10.0, -20.0, 150.0]\nrpy_deg = [5.0, 80.0, -30.0]\n\n[[tool]]\nname = \"probe\"\nxyz = [0.0, 0.0, 60.0]\nquat = [0.9238795325112867, 0.0, 0.3826834323650898, 0.0]\n";

fn setup(tag: &str) -> Setup {
    let d = common::TempDir::new(&format!("axcal-pose-{tag}-{}", std::process::id()));
    let sim = d.join("sim");
    let o = axcal(&[
        "simulate",
        "--preset",
        "industrial6",
        "--noise",
        "0",
        "--seed",
        "22",
        "--readings",
        "--free-poses",
        "60",
        "--inject",
        "2:scale=0.002",
        "--validation",
        "0",
        "--out-dir",
        s(&sim),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let robot = d.join("robot.toml");
    std::fs::write(&robot, std::fs::read_to_string(sim.join("robot.toml")).unwrap() + TOOLS).unwrap();
    let result = d.join("r.json");
    let o = axcal(&[
        "identify",
        "--robot",
        s(&robot),
        "--measurements",
        s(&sim.join("measurements.csv")),
        "--out",
        s(&result),
        "--terms",
        "2:scale",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let base = d.join("base.json");
    let o = axcal(&["convert", "--from", s(&result), "--to", "json", "--frame", "base", "--robot", s(&robot), "--out", s(&base)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&base).unwrap()).unwrap();
    let bf = &b["base_frame"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    let (xyz, r) = (&bf["mounting"]["xyz"], &bf["mounting"]["rpy_deg"]);
    let mount = tr(f(&xyz[0]), f(&xyz[1]), f(&xyz[2])) * rpy(f(&r[0]).to_radians(), f(&r[1]).to_radians(), f(&r[2]).to_radians());
    let row = |v: &serde_json::Value| -> Dh {
        [f(&v["theta"]).to_radians(), f(&v["d"]), f(&v["a"]), f(&v["alpha"]).to_radians(), v["beta"].as_f64().unwrap_or(0.0).to_radians()]
    };
    let cal: Vec<Dh> = bf["dh"].as_array().unwrap().iter().map(row).collect();
    let res: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    let scale2 = f(&res["terms"]["coefficients"][0]["value"]);
    assert!((scale2 - 0.002).abs() < 1e-9, "the scale term is recovered: {scale2}");
    // the nominal rows of presets::industrial6 (the robot file's)
    let nominal: Vec<Dh> = [
        (0.0, 445.0, 150.0, -90.0),
        (-90.0, 0.0, 700.0, 0.0),
        (0.0, 0.0, 115.0, -90.0),
        (0.0, 795.0, 0.0, 90.0),
        (0.0, 0.0, 0.0, -90.0),
        (0.0, 85.0, 0.0, 0.0),
    ]
    .iter()
    .map(|&(t, d, a, al): &(f64, f64, f64, f64)| [t.to_radians(), d, a, al.to_radians(), 0.0])
    .collect();
    let tool = tr(10.0, -20.0, 150.0) * rpy(5f64.to_radians(), 80f64.to_radians(), (-30f64).to_radians());
    Setup { d, robot, result, mount, cal, scale2, nominal, tool }
}

fn run(st: &Setup, targets: &str, extra: &[&str]) -> std::process::Output {
    let t = st.d.join("poses.csv");
    std::fs::write(&t, targets).unwrap();
    let mut args = vec!["compensate", "--robot", s(&st.robot), "--result", s(&st.result), "--targets", s(&t)];
    args.extend_from_slice(extra);
    axcal(&args)
}

/// Zero noise: 30 desired poses of the gripper (the calibrated model's own
/// poses at random joint values, so each is reachable), in rx, ry, rz and
/// again as quaternions. The calibrated model at the returned joint values
/// (printed to 1e-9°: 2e-8 mm at 1.2 m) reaches every one within 1e-6 mm
/// and 1e-6°; the nominal model at them gives the printed filtered pose
/// (to its printed digits: 1e-6 mm, 1e-9°); and the nominal IK of the
/// filtered pose, from a seed 0.05 rad away, comes back to the same joint
/// values (within 1e-6 rad: the filtered pose's 1e-6 mm over a lever of
/// ≥ 10 mm/rad, the near-singularity threshold, as no row is flagged).
#[test]
fn poses_are_reached_and_filtered() {
    let st = setup("reach");
    let home = [10.0f64, -20.0, 15.0, 20.0, 40.0, 0.0].map(|v| v.to_radians());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut rpy_csv, mut quat_csv) = ("id,tool,x,y,z,rx,ry,rz\n".to_string(), "id,tool,x,y,z,qw,qx,qy,qz\n".to_string());
    let mut goals = Vec::new();
    for k in 0..30 {
        let q: Vec<f64> = home.iter().map(|h| h + rng.random_range(-0.5..0.5)).collect();
        let g = st.cal_tool(&q);
        let a = rpy_of(&g).map(f64::to_degrees);
        let uq = UnitQuaternion::from_matrix(&g.fixed_view::<3, 3>(0, 0).into_owned());
        rpy_csv += &format!("p{k},gripper,{:.12},{:.12},{:.12},{:.14},{:.14},{:.14}\n", g[(0, 3)], g[(1, 3)], g[(2, 3)], a[0], a[1], a[2]);
        quat_csv += &format!(
            "p{k},gripper,{:.12},{:.12},{:.12},{:.16},{:.16},{:.16},{:.16}\n",
            g[(0, 3)],
            g[(1, 3)],
            g[(2, 3)],
            uq.w,
            uq.i,
            uq.j,
            uq.k
        );
        goals.push(g);
    }
    let reg = {
        let robot = axcal::formats::read_robot(&st.robot).unwrap();
        let res = axcal::formats::read_result(&st.result).unwrap();
        (res.registration(&robot).unwrap(), robot)
    };
    let tool = reg.1.tools.iter().find(|t| t.name == "gripper").unwrap().clone();
    for (csv, quat) in [(&rpy_csv, false), (&quat_csv, true)] {
        let o = run(&st, csv, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("tool frame:") && err.contains("rotation about the axis"), "the note on what the data determine: {err}");
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        let head: Vec<&str> = out.lines().next().unwrap().split(',').collect();
        let want_rot = if quat { ["fqw", "fqx", "fqy", "fqz"].as_slice() } else { ["frx_deg", "fry_deg", "frz_deg"].as_slice() };
        assert_eq!(head[..8], ["id", "tool", "q1_deg", "q2_deg", "q3_deg", "q4_deg", "q5_deg", "q6_deg"]);
        assert_eq!(head[8..11], ["fx_mm", "fy_mm", "fz_mm"]);
        assert_eq!(&head[11..11 + want_rot.len()], want_rot);
        assert_eq!(head[11 + want_rot.len()..], ["residual_um", "residual_urad", "sigma_min_mm_per_rad", "status"]);
        let (mut worst_p, mut worst_r, mut worst_f, mut worst_back) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (k, line) in out.lines().skip(1).enumerate() {
            let c: Vec<&str> = line.split(',').collect();
            assert_eq!(*c.last().unwrap(), "ok", "{line}");
            let v = |i: usize| c[i].parse::<f64>().unwrap();
            let q: Vec<f64> = (2..8).map(|i| v(i).to_radians()).collect();
            let (p, r) = diff(&st.cal_tool(&q), &goals[k]);
            assert!(p <= 1e-6 && r.to_degrees() <= 1e-6, "row {k}: the calibrated model misses by {p:e} mm, {:e} deg", r.to_degrees());
            worst_p = worst_p.max(p);
            worst_r = worst_r.max(r.to_degrees());
            // the filtered pose: the nominal model at q
            let nom = st.nominal_tool(&q);
            let printed = if quat {
                let m = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v(11), v(12), v(13), v(14))).to_homogeneous();
                tr(v(8), v(9), v(10)) * m
            } else {
                tr(v(8), v(9), v(10)) * rpy(v(11).to_radians(), v(12).to_radians(), v(13).to_radians())
            };
            let (fp, fr) = diff(&nom, &printed);
            assert!(fp <= 1e-6 && fr <= 1e-9, "row {k}: filtered pose {fp:e} mm, {fr:e} rad from the nominal model at q");
            worst_f = worst_f.max(fp);
            // a nominal-model controller sent the filtered pose: the same joint values
            let goal = axcal::calib::compensate_pose::pose(
                nalgebra::Vector3::new(v(8), v(9), v(10)),
                UnitQuaternion::from_matrix(&printed.fixed_view::<3, 3>(0, 0).into_owned()),
            );
            let seed: Vec<f64> = q.iter().map(|x| x + 0.05).collect();
            let back = axcal::calib::compensate_pose::nominal_pose_ik(&reg.0, &tool, &goal, &seed).unwrap();
            let dq = back.q.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(dq <= 1e-6, "row {k}: the nominal IK of the filtered pose gives joint values {dq:e} rad away");
            worst_back = worst_back.max(dq);
        }
        println!("quat={quat}: calibrated model at q: ≤ {worst_p:e} mm, ≤ {worst_r:e} deg; filtered ≤ {worst_f:e} mm; nominal IK back ≤ {worst_back:e} rad");
    }
}

/// Unreachable, outside the limits, and the approach columns.
#[test]
fn statuses() {
    let st = setup("status");
    let q = [0.2, -0.3, 0.3, 0.4, 0.6, 0.1];
    let g = st.cal_tool(&q);
    let a = rpy_of(&g).map(f64::to_degrees);
    let row = |id: &str, x: f64| format!("{id},gripper,{x:.9},{:.9},{:.9},{:.12},{:.12},{:.12}\n", g[(1, 3)], g[(2, 3)], a[0], a[1], a[2]);
    let csv = format!("id,tool,x,y,z,rx,ry,rz\n{}{}", row("A", g[(0, 3)]), row("far", 5000.0));
    let o = run(&st, &csv, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let err = String::from_utf8_lossy(&o.stderr);
    let status = |id: &str| out.lines().find(|l| l.starts_with(&format!("{id},"))).unwrap().rsplit(',').next().unwrap().to_string();
    assert_eq!(status("A"), "ok");
    assert_eq!(status("far"), "unreachable", "{out}");
    assert!(err.contains("1 of 2 rows not ok") && err.contains("far (line 3): unreachable"), "{err}");
    let far: Vec<&str> = out.lines().find(|l| l.starts_with("far,")).unwrap().split(',').collect();
    assert!(far[2..14].iter().all(|v| v.is_empty()) && far[14].parse::<f64>().unwrap() > 1e6, "{far:?}");
    // joint 1 confined away from A's solution
    let a_q1: f64 = out.lines().find(|l| l.starts_with("A,")).unwrap().split(',').nth(2).unwrap().parse().unwrap();
    let (lo, hi) = if a_q1 > 0.0 { (-170.0, a_q1 - 5.0) } else { (a_q1 + 5.0, 170.0) };
    let lim = st.d.join("lim.toml");
    std::fs::write(&lim, format!("{}\n[[limits]]\njoint = 1\nmin = {lo}\nmax = {hi}\n", std::fs::read_to_string(&st.robot).unwrap()))
        .unwrap();
    let t = st.d.join("poses.csv");
    let o = axcal(&["compensate", "--robot", s(&lim), "--result", s(&st.result), "--targets", s(&t)]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(out.lines().find(|l| l.starts_with("A,")).unwrap().rsplit(',').next().unwrap(), "outside-limits", "{out}");
    // approach columns are read (and validated) though this model has no direction term
    let csv_dir = format!("id,tool,x,y,z,rx,ry,rz,dir1,dir2,dir3,dir4,dir5,dir6\n{},1,1,-1,0,1,1\n", row("A", g[(0, 3)]).trim_end());
    let o = run(&st, &csv_dir, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("row order"), "no direction term: no approach note");
}

/// Every new key and column validated where it enters: one line
/// FILE:LINE: problem, exit 2.
#[test]
fn bad_inputs_are_one_line_errors() {
    let st = setup("bad");
    let ok_row = "A,gripper,700,100,900,0,90,0";
    let cases: Vec<(String, &str, &str)> = vec![
        (format!("id,tool,x,y,z,rx,ry,rz,qw,qx,qy,qz\n{ok_row},1,0,0,0\n"), "poses.csv:1:", "not both"),
        ("id,tool,x,y,z,rx,ry\nA,gripper,700,100,900,0,90\n".into(), "poses.csv:1:", "missing column 'rz'"),
        ("id,tool,x,y,z,qw,qx,qy,qz\nA,gripper,700,100,900,0.5,0.5,0.5,0.6\n".into(), "poses.csv:2:", "norm"),
        ("id,tool,x,y,z,rx,ry,rz\nA,gripper,700,100,900,0,NaN,0\n".into(), "poses.csv:2:", "column 'ry'"),
        ("id,tool,x,y,z,rx,ry,rz\nA,gripper,700,100,900,0,900,0\n".into(), "poses.csv:2:", "column 'ry' 900"),
        ("id,tool,x,y,z,rx,ry,rz\nA,wrench,700,100,900,0,90,0\n".into(), "poses.csv:2:", "tool 'wrench' is not defined"),
        ("id,target,x,y,z,rx,ry,rz\nA,S1,700,100,900,0,90,0\n".into(), "poses.csv:1:", "names its tool"),
        ("id,tool,x,y,z\nA,gripper,700,100,900\n".into(), "poses.csv:1:", "needs an orientation"),
        (format!("id,tool,x,y,z,rx,ry,rz,dir1,dir2,dir3,dir4,dir5,dir6\n{ok_row},1,2,0,0,0,0\n"), "poses.csv:2:", "column 'dir2': 2"),
        (format!("id,tool,x,y,z,rx,ry,rz,dir1,dir2\n{ok_row},1,1\n"), "poses.csv:1:", "missing column 'dir3'"),
    ];
    for (csv, at, msg) in &cases {
        let o = run(&st, csv, &[]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{msg}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(err.contains(at) && err.contains(msg), "want {at} … {msg}: {err}");
    }
    // [[tool]] tables
    let base = std::fs::read_to_string(st.d.join("sim/robot.toml")).unwrap();
    let robot_cases = [
        ("[[tool]]\nname = \"a\"\nquat = [1.0, 0.1, 0.0, 0.0]\n", "norm"),
        ("[[tool]]\nname = \"a\"\nrpy_deg = [0.0, 1.0]\n", "rpy_deg has 2 numbers"),
        ("[[tool]]\nname = \"a\"\nrpy_deg = [0.0, 0.0, 0.0]\nquat = [1.0, 0.0, 0.0, 0.0]\n", "not both"),
        ("[[tool]]\nname = \"a\"\n\n[[tool]]\nname = \"a\"\n", "given twice"),
        ("[[tool]]\nname = \"a\"\nxyz = [0.0, 0.0, 1e9]\n", "xyz"),
        ("[[tool]]\nname = \" \"\n", "name is empty"),
    ];
    for (toml, msg) in robot_cases {
        let r = st.d.join("bad.toml");
        std::fs::write(&r, format!("{base}\n{toml}")).unwrap();
        let t = st.d.join("poses.csv");
        std::fs::write(&t, format!("id,tool,x,y,z,rx,ry,rz\n{ok_row}\n")).unwrap();
        let o = axcal(&["compensate", "--robot", s(&r), "--result", s(&st.result), "--targets", s(&t)]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{msg}: {err}");
        assert!(err.contains("bad.toml:") && err.contains(msg) && err.trim_end().lines().count() == 1, "{msg}: {err}");
    }
}
