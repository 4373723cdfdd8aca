#![allow(dead_code)]
//! Helpers shared by the integration tests.

use axcal::geom::{angle_between, Vec3};
use axcal::kin::{Chain, JointKind};

/// Per axis: (direction error rad, position error mm). The position error is
/// the distance between the lines at the point of the true line nearest `at`
/// (the targets' centroid: where the axis matters).
pub fn axis_errors(truth: &Chain, est: &Chain, at: &Vec3) -> Vec<(f64, f64)> {
    truth
        .joints
        .iter()
        .zip(&est.joints)
        .map(|(t, e)| {
            let dir = angle_between(&t.line.dir, &e.line.dir);
            let pos = if t.kind == JointKind::Prismatic { 0.0 } else { e.line.distance(&t.line.foot(at)) };
            (dir, pos)
        })
        .collect()
}

pub fn centroid(p: &[Vec3]) -> Vec3 {
    p.iter().sum::<Vec3>() / p.len() as f64
}

/// Exact recovery at zero noise: every axis, target and joint value of `cal`
/// to 1e-9 relative to the robot's 3 m.
pub fn assert_exact(s: &axcal::sim::Simulation, cal: &axcal::calib::Calibration, label: &str) {
    let scale = 3000.0;
    let at = centroid(&s.truth.targets);
    for (j, (d, p)) in axis_errors(&s.truth.chain, &cal.chain, &at).into_iter().enumerate() {
        assert!(d < 1e-9 && p < 1e-9 * scale, "{label} joint {}: {d:e} rad {p:e} mm", j + 1);
    }
    for ((_, e), t) in cal.targets.iter().zip(&s.truth.targets) {
        assert!((e - t).norm() < 1e-9 * scale, "{label}: target {e} vs {t}");
    }
    for ((_, e), t) in cal.joint_values.iter().zip(&s.truth.thetas) {
        for (a, b) in e.iter().zip(t) {
            assert!((a - b).abs() < 1e-9, "{label}: joint value {a} vs {b}");
        }
    }
}

/// Runs the real `axcal` binary.
pub fn axcal(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_axcal")).args(args).output().expect("run axcal")
}

/// Absolute path of a file under `fixtures/`.
pub fn fixture(p: &str) -> String {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures").join(p).to_string_lossy().into_owned()
}

/// `axcal identify` on the shipped example, writing `out`, with `extra` arguments.
pub fn identify_example(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let (robot, meas) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    let mut args = vec!["identify", "--robot", robot.as_str(), "--measurements", meas.as_str(), "--out", out.to_str().expect("utf-8 path")];
    args.extend_from_slice(extra);
    axcal(&args)
}
