//! Built-in nominal robots (standard DH; mm, degrees in the comments).

use crate::calib::{LengthUnit, Robot};
use crate::kin::{DhRow, JointKind};

fn dh(theta_deg: f64, d: f64, a: f64, alpha_deg: f64) -> DhRow {
    DhRow { theta: theta_deg.to_radians(), d, a, alpha: alpha_deg.to_radians(), beta: None }
}

fn robot(name: &str, joints: Vec<JointKind>, home_deg_mm: &[f64], rows: Vec<DhRow>) -> Robot {
    let home_q = home_deg_mm.iter().zip(&joints).map(|(v, k)| k.value_from_file(*v, 1.0)).collect();
    Robot { name: name.into(), length_unit: LengthUnit::Mm, joints, home_q, nominal: Some(rows), ..Default::default() }
}

/// A 6R industrial arm (IRB-2600-like); joints 2 and 3 are parallel.
pub fn industrial6() -> Robot {
    robot(
        "industrial6",
        vec![JointKind::Revolute; 6],
        &[10.0, -20.0, 15.0, 20.0, 40.0, 0.0],
        vec![
            dh(0.0, 445.0, 150.0, -90.0),
            dh(-90.0, 0.0, 700.0, 0.0),
            dh(0.0, 0.0, 115.0, -90.0),
            dh(0.0, 795.0, 0.0, 90.0),
            dh(0.0, 0.0, 0.0, -90.0),
            dh(0.0, 85.0, 0.0, 0.0),
        ],
    )
}

/// A UR5-like arm: joints 2, 3 and 4 are parallel.
pub fn ur_like() -> Robot {
    robot(
        "ur-like",
        vec![JointKind::Revolute; 6],
        &[0.0, -70.0, 80.0, -100.0, -90.0, 20.0],
        vec![
            dh(0.0, 89.159, 0.0, 90.0),
            dh(0.0, 0.0, -425.0, 0.0),
            dh(0.0, 0.0, -392.25, 0.0),
            dh(0.0, 109.15, 0.0, 90.0),
            dh(0.0, 94.65, 0.0, -90.0),
            dh(0.0, 82.3, 0.0, 0.0),
        ],
    )
}

/// A SCARA (R-R-P-R): every axis vertical.
pub fn scara() -> Robot {
    robot(
        "scara",
        vec![JointKind::Revolute, JointKind::Revolute, JointKind::Prismatic, JointKind::Revolute],
        &[20.0, 40.0, 50.0, 10.0],
        vec![dh(0.0, 400.0, 350.0, 0.0), dh(0.0, 0.0, 300.0, 180.0), dh(0.0, 0.0, 0.0, 0.0), dh(0.0, 50.0, 0.0, 0.0)],
    )
}

/// A preset by name: `industrial6`, `ur-like`, `scara`.
pub fn by_name(name: &str) -> Option<Robot> {
    match name {
        "industrial6" => Some(industrial6()),
        "ur-like" => Some(ur_like()),
        "scara" => Some(scara()),
        _ => None,
    }
}

pub const NAMES: [&str; 3] = ["industrial6", "ur-like", "scara"];
