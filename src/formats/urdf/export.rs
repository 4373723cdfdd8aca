//! A fresh URDF export ([`to_urdf`]; the module doc of `formats::urdf`).

use super::{origin_elem, xyz, zero_note};
use crate::calib::JointLimit;
use crate::error::{Error, Result};
use crate::geom::{Motion, Vec3};
use crate::io::xml_escape as xml;
use crate::kin::{Chain, JointKind};
use std::fmt::Write as _;

/// What a fresh URDF holds.
pub struct UrdfSpec<'a> {
    pub name: &'a str,
    /// The chain at zero joint values in the export frame (mm).
    pub chain: &'a Chain,
    /// Targets at zero joint values, export frame (mm).
    pub targets: &'a [(String, Vec3)],
    /// Physical limits per joint (rad / mm); a revolute joint without one is
    /// `continuous`, a prismatic joint without one is refused.
    pub limits: &'a [Option<JointLimit>],
    /// `export_from_tracker` when the export frame is not the tracker frame:
    /// a fixed `tracker` link is added on the root.
    pub tracker: Option<Motion>,
    /// One sentence for the file's comment: which frame the root is.
    pub frame_note: &'a str,
}

fn limit_elem(kind: JointKind, l: &JointLimit) -> String {
    let (lo, hi) = match kind {
        JointKind::Revolute => (l.min, l.max),
        JointKind::Prismatic => (l.min * 1e-3, l.max * 1e-3),
    };
    // effort and velocity are required by URDF; 0 says "not given" (axcal knows neither).
    format!("\n    <limit lower=\"{lo:.17e}\" upper=\"{hi:.17e}\" effort=\"0\" velocity=\"0\"/>")
}

/// URDF text of a fresh export (module doc).
pub fn to_urdf(spec: &UrdfSpec) -> Result<String> {
    let m = 1e-3;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\"?>\n<!-- written by axcal {}: calibrated kinematics. Root link base_link = {}. {}. Lengths in m, angles in rad. -->",
        env!("CARGO_PKG_VERSION"),
        xml(spec.frame_note),
        zero_note(false)
    );
    let _ = writeln!(s, "<robot name=\"{}\">", xml(spec.name));
    let _ = writeln!(s, "  <link name=\"base_link\"/>");
    if let Some(t) = &spec.tracker {
        let _ = writeln!(
            s,
            "  <link name=\"tracker\"/>\n  <joint name=\"tracker_mount\" type=\"fixed\">\n    <parent link=\"base_link\"/>\n    <child link=\"tracker\"/>\n    {}\n  </joint>",
            origin_elem(t)
        );
    }
    let mut prev = Vec3::zeros();
    for (i, j) in spec.chain.joints.iter().enumerate() {
        let p = j.line.point;
        let n = j.line.dir;
        let o = (p - prev) * m;
        let parent = if i == 0 { "base_link".to_string() } else { format!("link{i}") };
        let limit = spec.limits.get(i).copied().flatten();
        let (kind, limit) = match (j.kind, limit) {
            (JointKind::Revolute, None) => ("continuous", String::new()),
            (JointKind::Revolute, Some(l)) => ("revolute", limit_elem(j.kind, &l)),
            (JointKind::Prismatic, Some(l)) => ("prismatic", limit_elem(j.kind, &l)),
            (JointKind::Prismatic, None) => {
                return Err(Error::Options(format!(
                    "joint {} is prismatic and URDF needs its limits: give them as [[limits]] in the robot file (--robot)",
                    i + 1
                )))
            }
        };
        let _ = writeln!(s, "  <link name=\"link{}\"/>", i + 1);
        let _ = writeln!(
            s,
            "  <joint name=\"joint{}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/>\n    <child link=\"link{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"{:.17e} {:.17e} {:.17e}\"/>{limit}\n  </joint>",
            i + 1,
            i + 1,
            xyz(&o),
            n.x,
            n.y,
            n.z
        );
        prev = p;
    }
    let last = format!("link{}", spec.chain.len());
    for (tn, t) in spec.targets {
        let o = (t - prev) * m;
        let _ = writeln!(s, "  <link name=\"target_{}\"/>", xml(tn));
        let _ = writeln!(
            s,
            "  <joint name=\"target_{}_mount\" type=\"fixed\">\n    <parent link=\"{last}\"/>\n    <child link=\"target_{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n  </joint>",
            xml(tn),
            xml(tn),
            xyz(&o)
        );
    }
    s.push_str("</robot>\n");
    Ok(s)
}
