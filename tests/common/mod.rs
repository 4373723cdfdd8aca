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
