//! A user's URDF with the calibrated kinematics ([`update_urdf`]) and the
//! rigid motion between two descriptions of one chain ([`align_chains`]).

use super::{origin_elem, xyz, zero_note, Urdf, UrdfChain};
use crate::error::Result;
use crate::geom::{Motion, Vec3};
use crate::io::xml_escape as xml;
use crate::kin::{Chain, JointKind};
use nalgebra::{Point3, Rotation3, Translation3, UnitQuaternion};
use std::fmt::Write as _;
use std::ops::Range;

/// The rotation of least angle taking unit `a` to unit `b`.
fn minimal_rotation(a: &Vec3, b: &Vec3) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(a, b).unwrap_or_else(|| {
        // anti-parallel: half a turn about any perpendicular
        let p = crate::geom::any_perpendicular(a);
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(p), std::f64::consts::PI)
    })
}

/// The user's URDF with the calibrated kinematics (module doc).
/// `chain`/`targets`: calibrated, zero joint values, in the URDF's root frame (mm);
/// `root_from_tracker` places the tracker frame.
pub fn update_urdf(urdf: &Urdf, c: &UrdfChain, chain: &Chain, targets: &[(String, Vec3)], root_from_tracker: &Motion) -> Result<String> {
    // The parts kinematics does not read (colours, inertias, limits' efforts)
    // are copied as they are, as urdfdom reads them: `effort="inf"` (no
    // limit) or a `nan` in a colour is the user's file, valid where it came
    // from, and read already (session 17's review: --update refused them).
    // What axcal writes into it, the calibrated origins, is finite.
    if chain.len() != c.movable.len() {
        return Err(urdf.err(format!("the chain has {} movable joints, the result {} axes", c.movable.len(), chain.len())));
    }
    let nominal_frames = urdf.frames(c);
    let mut calibrated = Vec::with_capacity(c.path.len());
    let mut edits: Vec<(Range<usize>, String)> = Vec::new();
    let mut prev = Motion::identity();
    let mut axis_i = 0;
    for (k, &j) in c.path.iter().enumerate() {
        let uj = &urdf.joints[j];
        let f = if uj.movable().is_some() {
            let nf = nominal_frames[k];
            let line = &chain.joints[axis_i].line;
            axis_i += 1;
            let nominal_dir = nf.rotation * uj.axis;
            let rot = minimal_rotation(&nominal_dir, &line.dir) * nf.rotation;
            let origin = match uj.movable() {
                // a prismatic axis has no position: keep the frame's origin
                Some(JointKind::Prismatic) => nf.translation.vector,
                _ => line.foot(&nf.translation.vector),
            };
            let cf = Motion::from_parts(Translation3::from(origin), rot);
            let rel = prev.inverse() * cf;
            let text = format!(
                "<origin xyz=\"{}\" rpy=\"{:.17e} {:.17e} {:.17e}\"/>",
                xyz(&(rel.translation.vector * 1e-3)),
                rel.rotation.euler_angles().0,
                rel.rotation.euler_angles().1,
                rel.rotation.euler_angles().2
            );
            match &uj.origin_range {
                Some(r) => edits.push((r.clone(), text)),
                None => {
                    // no <origin>: insert one after the opening tag
                    let open = urdf.text[uj.range.clone()].find('>').expect("an element has a '>'") + uj.range.start + 1;
                    edits.push((open..open, format!("\n    {text}")));
                }
            }
            cf
        } else {
            prev * uj.origin
        };
        calibrated.push(f);
        prev = f;
    }
    let tip_frame = calibrated.last().copied().unwrap_or_else(Motion::identity);
    let mut added = String::new();
    let _ = writeln!(added, "  <!-- added by axcal {}: the tracker frame and the calibrated targets (SMRs) -->", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(
        added,
        "  <link name=\"axcal_tracker\"/>\n  <joint name=\"axcal_tracker_mount\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"axcal_tracker\"/>\n    {}\n  </joint>",
        xml(&c.root),
        origin_elem(root_from_tracker)
    );
    for (tn, t) in targets {
        let o = tip_frame.inverse() * Point3::from(*t);
        let _ = writeln!(
            added,
            "  <link name=\"axcal_target_{}\"/>\n  <joint name=\"axcal_target_{}_mount\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"axcal_target_{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n  </joint>",
            xml(tn),
            xml(tn),
            xml(&c.tip),
            xml(tn),
            xyz(&(o.coords * 1e-3))
        );
    }
    let end = urdf.text.rfind("</robot>").ok_or_else(|| urdf.err("no closing </robot>".into()))?;
    edits.push((end..end, added));
    edits.sort_by_key(|(r, _)| r.start);
    let mut out = String::with_capacity(urdf.text.len() + 4096);
    let mut at = 0;
    for (r, t) in &edits {
        out.push_str(&urdf.text[at..r.start]);
        out.push_str(t);
        at = r.end;
    }
    out.push_str(&urdf.text[at..]);
    // The header comment after the XML declaration (or first).
    let note = format!(
        "<!-- updated by axcal {} from {}: the origins of the movable joints {} → {} are calibrated; everything else is the original. Root link {} = the robot's base frame. {}. -->\n",
        env!("CARGO_PKG_VERSION"),
        xml(&urdf.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()),
        xml(&c.root),
        xml(&c.tip),
        xml(&c.root),
        zero_note(false)
    );
    let insert_at = if out.trim_start().starts_with("<?xml") { out.find("?>").map_or(0, |i| i + 2) } else { 0 };
    let sep = if insert_at > 0 { "\n" } else { "" };
    out.insert_str(insert_at, &format!("{sep}{note}"));
    Ok(out)
}

/// The rigid motion `X` with `X · a_j ≈ b_j` for two chains that describe the
/// same robot in different frames, from their axis lines at several joint
/// configurations (directions by Kabsch, then the translation that puts
/// every line on its partner by linear least squares). Returns `X` and the
/// largest remaining line distance (mm) at the configurations' reference points.
pub fn align_chains(a: &Chain, b: &Chain) -> Option<(Motion, f64)> {
    let n = a.len();
    if n != b.len() || n == 0 {
        return None;
    }
    let configs: Vec<Vec<f64>> =
        (0..4).map(|k| (0..n).map(|j| if k == 0 { 0.0 } else { (((k * 7 + j * 5) % 11) as f64 - 5.0) * 0.21 }).collect()).collect();
    let mut la = Vec::new();
    let mut lb = Vec::new();
    for q in &configs {
        la.extend(a.axes_at(q));
        lb.extend(b.axes_at(q));
    }
    // Rotation: Kabsch on directions (no centring: directions are free vectors).
    let h: nalgebra::Matrix3<f64> = la.iter().zip(&lb).map(|(x, y)| x.dir * y.dir.transpose()).sum();
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = nalgebra::Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(vt.transpose() * d * u.transpose()));
    // Translation: Σ (I − n nᵀ) t = Σ (I − n nᵀ)(p_b − R p_a), revolute lines only
    // (a prismatic line's position means nothing).
    let mut m = nalgebra::Matrix3::zeros();
    let mut rhs = Vec3::zeros();
    for (j, (x, y)) in la.iter().zip(&lb).enumerate() {
        if a.joints[j % n].kind == JointKind::Prismatic {
            continue;
        }
        let p = nalgebra::Matrix3::identity() - y.dir * y.dir.transpose();
        m += p;
        rhs += p * (y.point - r * x.point);
    }
    let t = m.lu().solve(&rhs).unwrap_or_default();
    let x = Motion::from_parts(Translation3::from(t), r);
    let worst = la
        .iter()
        .zip(&lb)
        .enumerate()
        .map(|(j, (p, q))| {
            let moved = p.transformed(&x);
            let dir = (moved.dir - q.dir).norm() * 1000.0;
            let pos = if a.joints[j % n].kind == JointKind::Prismatic { 0.0 } else { q.distance(&moved.point) };
            dir.max(pos)
        })
        .fold(0.0, f64::max);
    Some((x, worst))
}
