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

crate::choice! {
    /// A built-in robot (`simulate --preset`, a study file's `robot`),
    /// named (the robot's `name`) in this one table: `Preset::ALL`, the
    /// names and the CLI's `--preset` values come from it, and every match
    /// on it is exhaustive.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Preset ("--preset", "industrial6, ur-like or scara") {
        Industrial6 => ["industrial6"],
        UrLike => ["ur-like"],
        Scara => ["scara"],
    }
}

impl Preset {
    /// The preset's nominal robot.
    pub fn robot(self) -> Robot {
        match self {
            Preset::Industrial6 => industrial6(),
            Preset::UrLike => ur_like(),
            Preset::Scara => scara(),
        }
    }

    /// The preset a name names.
    pub fn from_name(name: &str) -> Option<Preset> {
        Preset::ALL.iter().copied().find(|p| p.name() == name)
    }
}

/// A preset by name: `industrial6`, `ur-like`, `scara`.
pub fn by_name(name: &str) -> Option<Robot> {
    Preset::from_name(name).map(Preset::robot)
}

/// The presets' names.
pub const NAMES: [&str; Preset::ALL.len()] = {
    let mut names = [""; Preset::ALL.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = Preset::ALL[i].name();
        i += 1;
    }
    names
};

/// `r` with a measuring cell for planning (`axcal plan`): joint limits of
/// its kind, a tracker 3 m off at shoulder height (σ 5 µm along the beam,
/// 2.5 µrad across, 20 m range), and three SMRs on the flange facing along
/// its axis (a SCARA's flange axis is vertical: there they face along the
/// flange's x, horizontally) with the default ±30° acceptance.
pub fn with_planning_cell(mut r: Robot) -> Robot {
    use crate::calib::{Cell, JointLimit, TargetSpec, TrackerModel, DEFAULT_CONE_DEG};
    use crate::geom::Vec3;
    let deg: &[(f64, f64)] = match r.name.as_str() {
        "industrial6" => &[(-170.0, 170.0), (-90.0, 110.0), (-120.0, 75.0), (-180.0, 180.0), (-120.0, 120.0), (-180.0, 180.0)],
        "ur-like" => &[(-180.0, 180.0), (-180.0, 0.0), (-160.0, 160.0), (-180.0, 180.0), (-180.0, 180.0), (-180.0, 180.0)],
        "scara" => &[(-130.0, 130.0), (-140.0, 140.0), (0.0, 200.0), (-180.0, 180.0)],
        _ => &[],
    };
    r.limits = deg
        .iter()
        .zip(&r.joints)
        .map(|(&(a, b), k)| Some(JointLimit { min: k.value_from_file(a, 1.0), max: k.value_from_file(b, 1.0) }))
        .collect();
    if r.limits.len() != r.joints.len() {
        r.limits =
            r.joints.iter().map(|k| Some(JointLimit { min: k.value_from_file(-170.0, 1.0), max: k.value_from_file(170.0, 1.0) })).collect();
    }
    r.tracker = Some(TrackerModel::at_origin(0.005, 2.5e-6));
    let normal = if r.name == "scara" { Vec3::x() } else { Vec3::z() };
    let d = 100.0;
    let at = [Vec3::new(d, 0.0, 0.6 * d), Vec3::new(-0.3 * d, 0.95 * d, 0.4 * d), Vec3::new(-0.8 * d, -0.6 * d, 0.8 * d)];
    r.cell = Cell {
        tracker_in_base: Some(Vec3::new(3000.0, 400.0, 600.0)),
        max_range: Some(20000.0),
        targets: at
            .iter()
            .enumerate()
            .map(|(i, p)| TargetSpec { name: format!("S{}", i + 1), position: *p, normal, cone: DEFAULT_CONE_DEG.to_radians() })
            .collect(),
    };
    r
}
