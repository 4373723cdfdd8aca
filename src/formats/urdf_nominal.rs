//! The nominal model from a URDF (robot file `[nominal_urdf]`, an addition
//! to INTERFACE.md documented in docs/formats.md).
//!
//! The chain runs from `base_link` (default: the URDF's root link) to
//! `tip_link` (default: the child of the last movable joint of the longest
//! chain). Fixed joints inside it are folded into their neighbours;
//! revolute and continuous joints are `R`, prismatic `P`; any other type is
//! refused at its line. Joint value 0 of the URDF is the controller's zero
//! (as in axcal's URDF export).
//!
//! The movable joints' axes at zero, in the base link's frame, become the
//! standard DH rows by [`dh_in_own_base`]: frame 0 is the base link's frame
//! itself, which needs joint 1's axis to be the base link's +z through its
//! origin (the rule of ROS descriptions; otherwise refused: name as
//! `base_link` a link whose z is joint 1's axis). Consecutive axes within
//! [`PARALLEL_AXES_DEG`] of parallel get Hayati's β, as everywhere in axcal.
//! The last row places frame n at the tip link's origin (exactly), its x
//! along the tip's radial offset from axis n or, on the axis, along the
//! tip's x laid ⊥ axis n, and its z the tip's z turned about that x: exact
//! whenever one DH row can hold the tip frame (a flange on axis n).
//!
//! `<limit lower upper>` of each movable joint become the robot's
//! `[[limits]]` when the robot file gives none.

use super::urdf::{read_urdf, Urdf};
use crate::calib::JointLimit;
use crate::error::{Error, Result};
use crate::geom::{signed_angle, AxisLine, Motion, Vec3};
use crate::kin::{dh_in_own_base, Chain, DhRow, Joint, JointKind};
use crate::limits;
use crate::tol::{PARALLEL_AXES_DEG, URDF_BASE_MATCH};
use std::path::{Path, PathBuf};

/// What a `[nominal_urdf]` gives the robot.
#[derive(Clone, Debug)]
pub(crate) struct UrdfNominal {
    /// Standard DH rows, frame 0 = the base link's frame (rad / mm).
    pub rows: Vec<DhRow>,
    /// The movable joints' `<limit>`s (rad / mm).
    pub limits: Vec<Option<JointLimit>>,
    /// The URDF file read.
    pub file: PathBuf,
}

/// Names of the parts of a `[nominal_urdf]` table, for errors placed in the
/// robot file: `at(key, message)` builds the error at that key's line.
pub(crate) struct UrdfRequest<'a> {
    pub file: PathBuf,
    pub base_link: Option<&'a str>,
    pub tip_link: Option<&'a str>,
    pub kinds: &'a [JointKind],
}

/// Reads the nominal model from a URDF (module doc).
pub(crate) fn nominal_from_urdf(req: &UrdfRequest, at: &dyn Fn(&str, String) -> Error) -> Result<UrdfNominal> {
    // A URDF that cannot be read at all is the robot file's `file` line's problem.
    let u = read_urdf(&req.file).map_err(|e| match e {
        Error::Input { line: None, msg, .. } => at("file", format!("[nominal_urdf] file {}: {msg}", req.file.display())),
        e => e,
    })?;
    for (key, name) in [("base_link", req.base_link), ("tip_link", req.tip_link)] {
        if let Some(n) = name {
            if !u.links.iter().any(|l| l == n) {
                return Err(at(key, format!("[nominal_urdf] {key} = \"{n}\": no such link in {}", req.file.display())));
            }
        }
    }
    let c = u.chain(req.tip_link, None)?;
    let frames = u.frames(&c);
    let (start, root_from_base) = match req.base_link {
        None => (0, Motion::identity()),
        Some(b) if b == c.root => (0, Motion::identity()),
        Some(b) => match c.path.iter().position(|&j| u.joints[j].child == b) {
            Some(k) => (k + 1, frames[k]),
            None => return Err(at("base_link", format!("[nominal_urdf] base_link = \"{b}\" is not on the chain {} → {}", c.root, c.tip))),
        },
    };
    if let Some(&j) = c.path[..start].iter().find(|&&j| u.joints[j].movable().is_some()) {
        let uj = &u.joints[j];
        return Err(Error::input(
            &req.file,
            Some(uj.line),
            format!(
                "URDF joint '{}' moves but lies before base_link '{}': name a base_link before it",
                uj.name,
                req.base_link.unwrap_or("")
            ),
        ));
    }
    let base_from_root = root_from_base.inverse();
    let mut joints = Vec::new();
    let mut jlimits = Vec::new();
    for (k, &j) in c.path.iter().enumerate().skip(start) {
        let uj = &u.joints[j];
        if let Some(kind) = uj.movable() {
            let f = base_from_root * frames[k];
            joints.push(Joint { kind, line: AxisLine::new(f.translation.vector, (f.rotation * uj.axis).normalize()) });
            jlimits.push(uj.limit.map(|l| (l, uj.line)));
        }
    }
    let got: Vec<JointKind> = joints.iter().map(|j| j.kind).collect();
    if got != req.kinds {
        let show = |k: &[JointKind]| k.iter().map(|k| k.letter()).collect::<String>();
        return Err(at(
            "file",
            format!(
                "[nominal_urdf]: the URDF's chain {} → {} has movable joints {}, the robot file's joints are {}",
                req.base_link.unwrap_or(&c.root),
                c.tip,
                show(&got),
                show(req.kinds)
            ),
        ));
    }
    let chain = Chain { joints };
    let base_name = req.base_link.unwrap_or(&c.root).to_string();
    let table = dh_in_own_base(&chain, PARALLEL_AXES_DEG)
        .map_err(|e| Error::input(&req.file, None, format!("URDF chain {base_name} → {}: {e}", c.tip)))?;
    let base_from_frame0 = table.frames[0];
    if base_from_frame0.translation.vector.norm() > URDF_BASE_MATCH || base_from_frame0.rotation.angle() > URDF_BASE_MATCH {
        let j1 = &u.joints[c.movable[0]];
        return Err(Error::input(
            &req.file,
            Some(j1.line),
            format!(
                "URDF joint '{}' (joint 1) is not the +z axis of base_link '{base_name}' through its origin: a DH table starts there; name as base_link a link whose z is joint 1's axis",
                j1.name
            ),
        ));
    }
    let n = chain.len();
    let mut rows = table.rows;
    let base_from_tip = base_from_root * frames.last().copied().unwrap_or_else(Motion::identity);
    rows[n - 1] = flange_row(&table.frames[n - 1], &base_from_tip);
    for (i, r) in rows.iter().enumerate() {
        let what = |p: &str| format!("URDF chain {base_name} → {}: DH row {} {p}", c.tip, i + 1);
        let check = limits::check_length(r.d, r.d, &what("d"))
            .and_then(|_| limits::check_length(r.a, r.a, &what("a")))
            .and_then(|_| limits::check_angle_deg(r.theta.to_degrees(), &what("theta")))
            .and_then(|_| limits::check_angle_deg(r.alpha.to_degrees(), &what("alpha")));
        // DH row i is placed at movable joint i's element (row n: the tip)
        check.map_err(|m| Error::input(&req.file, Some(u.joints[c.movable[i]].line), m))?;
    }
    let mut out_limits = Vec::with_capacity(n);
    for (i, l) in jlimits.into_iter().enumerate() {
        out_limits.push(match l {
            None => None,
            Some((l, line)) => {
                let kind = got[i];
                for v in [l.min, l.max] {
                    limits::check_joint_value(kind, kind.value_to_file(v, 1.0), 1.0, &format!("URDF joint {} limit", i + 1))
                        .map_err(|m| Error::input(&req.file, Some(line), m))?;
                }
                Some(l)
            }
        });
    }
    Ok(UrdfNominal { rows, limits: out_limits, file: req.file.clone() })
}

/// The DH row from frame n−1 (z along axis n) to the tip link's frame: its
/// origin exactly (cylindrical coordinates about z), x and z as close as a
/// row allows (module doc).
fn flange_row(frame_prev: &Motion, base_from_tip: &Motion) -> DhRow {
    let t = frame_prev.inverse() * base_from_tip;
    let o = t.translation.vector;
    let z_tip = t.rotation * Vec3::z();
    let radial = (o.x * o.x + o.y * o.y).sqrt();
    let (theta, a, x_n) = if radial > crate::tol::COINCIDENT_MM {
        let th = o.y.atan2(o.x);
        (th, radial, Vec3::new(th.cos(), th.sin(), 0.0))
    } else {
        // x_n: the tip's x laid into the plane ⊥ z (exact when the tip's x
        // is ⊥ axis n); where the tip's x is along axis n, the direction
        // about which z turns into the tip's z.
        let xt = t.rotation * Vec3::x();
        let c = Vec3::z().cross(&z_tip);
        let x = if xt.xy().norm() > URDF_BASE_MATCH {
            Vec3::new(xt.x, xt.y, 0.0)
        } else if c.norm() > URDF_BASE_MATCH {
            c
        } else {
            Vec3::x()
        };
        let th = x.y.atan2(x.x);
        (th, 0.0, Vec3::new(th.cos(), th.sin(), 0.0))
    };
    DhRow { theta, d: o.z, a, alpha: signed_angle(&Vec3::z(), &z_tip, &x_n), beta: None }
}

impl Urdf {
    /// The robot file's view of a URDF path: relative to the robot file's folder.
    pub(crate) fn resolve(robot_file: &Path, file: &str) -> PathBuf {
        let p = Path::new(file);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            robot_file.parent().map_or_else(|| p.to_path_buf(), |d| d.join(p))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kin::dh_transform;

    #[test]
    fn flange_row_reproduces_a_representable_tip() {
        let prev = Motion::from_parts(
            nalgebra::Translation3::new(10.0, -20.0, 300.0),
            nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        for want in [
            DhRow { theta: 0.4, d: 82.3, a: 0.0, alpha: 0.0, beta: None },
            DhRow { theta: -1.2, d: 15.0, a: 40.0, alpha: 0.7, beta: None },
            DhRow { theta: 2.0, d: -5.0, a: 0.0, alpha: -1.1, beta: None },
        ] {
            let tip = prev * dh_transform(&want);
            let got = flange_row(&prev, &tip);
            let back = prev * dh_transform(&got);
            assert!((back.to_homogeneous() - tip.to_homogeneous()).norm() < 1e-9, "{want:?} → {got:?}");
        }
    }
}
