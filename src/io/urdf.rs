//! URDF export of a calibrated chain (`axcal convert --to urdf`).
//!
//! Every link frame is parallel to the export frame at the reference
//! configuration and sits at its joint's axis point: joint i's origin is
//! `p_i − p_{i−1}` (rpy 0) and its axis `n_i`. URDF's forward kinematics
//! `T_i = T_{i−1} · Trans(o_i) · Rot(n_i, θ_i)` then equals the product of
//! exponentials exactly, `E₁···E_n · Trans(p_n)`; each target is a fixed
//! link at `t_ref − p_n`. Lengths in metres, as URDF requires.

use crate::geom::{Motion, Vec3};
use crate::kin::{Chain, JointKind};
use nalgebra::Point3;
use std::fmt::Write as _;

/// URDF text for `chain` and `targets` (internal mm), expressed in the frame
/// `export_from_tracker` maps the tracker frame to.
pub fn to_urdf(name: &str, chain: &Chain, targets: &[(String, Vec3)], export_from_tracker: &Motion) -> String {
    let m = 1e-3;
    let pt = |p: &Vec3| (export_from_tracker * Point3::from(*p)).coords;
    let dir = |d: &Vec3| export_from_tracker.rotation * d;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\"?>\n<!-- written by axcal {}: calibrated axis invariants; lengths in m -->",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(s, "<robot name=\"{}\">", xml(name));
    let _ = writeln!(s, "  <link name=\"base_link\"/>");
    let mut prev = Vec3::zeros();
    for (i, j) in chain.joints.iter().enumerate() {
        let p = pt(&j.line.point);
        let n = dir(&j.line.dir);
        let o = (p - prev) * m;
        let parent = if i == 0 { "base_link".to_string() } else { format!("link{i}") };
        let (kind, limit) = match j.kind {
            JointKind::Revolute => ("continuous", String::new()),
            JointKind::Prismatic => ("prismatic", "\n    <limit lower=\"-10\" upper=\"10\" effort=\"0\" velocity=\"0\"/>".to_string()),
        };
        let _ = writeln!(s, "  <link name=\"link{}\"/>", i + 1);
        let _ = writeln!(
            s,
            "  <joint name=\"joint{}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/>\n    <child link=\"link{}\"/>\n    <origin xyz=\"{:.15e} {:.15e} {:.15e}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"{:.17e} {:.17e} {:.17e}\"/>{limit}\n  </joint>",
            i + 1,
            i + 1,
            o.x,
            o.y,
            o.z,
            n.x,
            n.y,
            n.z
        );
        prev = p;
    }
    let last = format!("link{}", chain.len());
    for (tn, t) in targets {
        let o = (pt(t) - prev) * m;
        let _ = writeln!(s, "  <link name=\"target_{}\"/>", xml(tn));
        let _ = writeln!(s, "  <joint name=\"target_{}_mount\" type=\"fixed\">\n    <parent link=\"{last}\"/>\n    <child link=\"target_{}\"/>\n    <origin xyz=\"{:.15e} {:.15e} {:.15e}\" rpy=\"0 0 0\"/>\n  </joint>", xml(tn), xml(tn), o.x, o.y, o.z);
    }
    s.push_str("</robot>\n");
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
