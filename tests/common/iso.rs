#![allow(dead_code)]
//! ISO 9283 test helpers shared by tests/iso*.rs and benches/iso9283.rs:
//! plain-array references (no nalgebra, none of the module's code), the
//! example robot with limits and its DH rows written out, a planned run.

use axcal::geom::Vec3;
use axcal::iso9283::plan::{plan, CubeSpec, Plan, PlanOptions};
use std::path::Path;

pub type P = [f64; 3];

pub fn v(p: &P) -> Vec3 {
    Vec3::new(p[0], p[1], p[2])
}

/// Reference: the mean coordinate by coordinate, summed from the last point.
pub fn ref_mean(pts: &[P]) -> P {
    let mut m = [0.0; 3];
    for k in 0..3 {
        let mut s = 0.0;
        for p in pts.iter().rev() {
            s += p[k];
        }
        m[k] = s / pts.len() as f64;
    }
    m
}

pub fn ref_dist(a: &P, b: &P) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Reference sample standard deviation, two-pass from the last value.
pub fn ref_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().rev().fold(0.0, |s, v| s + v) / n;
    let ss = x.iter().rev().fold(0.0, |s, v| s + (v - m) * (v - m));
    (m, (ss / (n - 1.0)).sqrt())
}

/// Agreement to 1e-12 of `scale`: the magnitude of the inputs the figure is
/// a difference of (coordinates up to 2000 mm carry rounding of 2000 ε each,
/// so a repeatability of a few µm computed two ways differs by ~1e-12 mm).
pub fn close(a: f64, b: f64, scale: f64, what: &str) {
    assert!((a - b).abs() <= 1e-12 * scale.max(1.0), "{what}: {a} vs reference {b}");
}

/// Rz(c) Ry(b) Rx(a) written out by hand, row-major.
pub fn rot_xyz(a: f64, b: f64, c: f64) -> [[f64; 3]; 3] {
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let (sc, cc) = c.sin_cos();
    [
        [cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa],
        [sc * cb, sc * sb * sa + cc * ca, sc * sb * ca - cc * sa],
        [-sb, cb * sa, cb * ca],
    ]
}

/// Standard DH forward kinematics written out here: T = Rz(θ) Tz(d) Tx(a) Rx(α); the point `p` of the flange frame in the base frame.
pub fn dh_forward(rows: &[(f64, f64, f64, f64)], q: &[f64], p: &P) -> P {
    let t = dh_frame(rows, q);
    [0, 1, 2].map(|i| t[i][0] * p[0] + t[i][1] * p[1] + t[i][2] * p[2] + t[i][3])
}

/// The 4×4 base_from_flange of standard DH rows at `q` (row-major), written out here.
pub fn dh_frame(rows: &[(f64, f64, f64, f64)], q: &[f64]) -> [[f64; 4]; 4] {
    let mut t = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    for (k, &(theta, d, a, alpha)) in rows.iter().enumerate() {
        let (st, ct) = (theta + q[k]).sin_cos();
        let (sa, ca) = alpha.sin_cos();
        let m = [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]];
        let mut n = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                n[i][j] = (0..4).map(|l| t[i][l] * m[l][j]).sum();
            }
        }
        t = n;
    }
    t
}

/// The example robot's DH rows (fixtures/example/robot.toml), radians.
pub fn example_dh() -> Vec<(f64, f64, f64, f64)> {
    let r = |t: f64, d: f64, a: f64, al: f64| (t.to_radians(), d, a, al.to_radians());
    vec![
        r(0.0, 445.0, 150.0, -90.0),
        r(-90.0, 0.0, 700.0, 0.0),
        r(0.0, 0.0, 115.0, -90.0),
        r(0.0, 795.0, 0.0, 90.0),
        r(0.0, 0.0, 0.0, -90.0),
        r(0.0, 85.0, 0.0, 0.0),
    ]
}

pub const LIMITS: [(f64, f64); 6] = [(-170.0, 170.0), (-65.0, 85.0), (-180.0, 70.0), (-300.0, 300.0), (-130.0, 130.0), (-360.0, 360.0)];

pub fn example_robot_with_limits() -> axcal::calib::Robot {
    let mut text = std::fs::read_to_string("fixtures/example/robot.toml").expect("example robot");
    for (j, (a, b)) in LIMITS.iter().enumerate() {
        text.push_str(&format!("\n[[limits]]\njoint = {}\nmin = {a}\nmax = {b}\n", j + 1));
    }
    axcal::formats::parse_robot(&text, Path::new("robot.toml")).expect("robot")
}

/// The example robot with limits planned on a 400 mm cube about the default
/// centre, `cycles` cycles: the plan and its commanded (nominal) joint values.
pub fn plan_400(robot: &axcal::calib::Robot, cycles: usize) -> (Plan, Vec<Vec<f64>>) {
    let o = PlanOptions { cube: CubeSpec::Edge(400.0), centre: None, cycles, tcp: None, orientation: None };
    let p = plan(robot, Path::new("robot.toml"), None, &o).expect("plan");
    let commanded = p.poses.iter().map(|x| x.q_nominal.clone()).collect();
    (p, commanded)
}

/// The nominal model with the base at the tracker's origin and one target "TCP" at the flange origin.
pub fn tcp_at_flange(robot: &axcal::calib::Robot) -> axcal::calib::Registration {
    axcal::calib::Registration::from_parts(robot, axcal::geom::Motion::identity(), vec!["TCP".into()], vec![Some(Vec3::zeros())], 0.0)
        .expect("registration")
}
