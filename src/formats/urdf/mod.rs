//! URDF out (`axcal convert --to urdf`, `--update NOMINAL.urdf`) and a
//! nominal model in (a user's URDF as the nominal kinematics).
//!
//! **Zero.** URDF joint value = the controller's physical joint value
//! (its reading after `[[coupling]]`): the result's axes, given at the
//! reference configuration (`reference_q`), are first moved to where every
//! joint value is zero ([`at_zero_reading`]). Without readings the reference
//! is home and its controller values are the robot file's `home_q`; with
//! readings it is already the zero.
//!
//! **Fresh export** ([`to_urdf`]). Every link frame is parallel to the
//! export frame at zero and sits at its joint's axis point: joint i's origin
//! is `p_i − p_{i−1}` (rpy 0) and its axis `n_i`, so URDF's forward
//! kinematics `T_i = T_{i−1} · Trans(o_i) · Rot(n_i, q_i)` is the product of
//! exponentials exactly. Each target is a fixed link on the last link; in
//! the base frame the tracker frame is a fixed link on the root.
//!
//! **Update** ([`update_urdf`]). The user's URDF keeps every element but
//! the `<origin>` of the chain's movable joints: the child frame of movable
//! joint i is the nominal one moved by the smallest rigid correction that
//! puts its axis on the calibrated axis (the minimal rotation between the
//! two directions, then the shift onto the calibrated line), so the axis in
//! the child frame is unchanged and visuals stay where they were relative to
//! their joint. Fixed joints inside the chain keep their origin. The
//! calibrated targets and the tracker frame are added as fixed joints.
//!
//! Lengths in metres and angles in radians, as URDF requires.
//!
//! The files: `export.rs` the fresh export ([`to_urdf`]), `read.rs` the
//! parsed URDF and its chain ([`read_urdf`], [`Urdf`]), `update.rs` the
//! update of a user's URDF and the alignment of two chains
//! ([`update_urdf`], [`align_chains`]).

mod export;
mod read;
mod update;

pub use export::{to_urdf, UrdfSpec};
pub use read::{read_urdf, Urdf, UrdfChain, UrdfJoint};
pub use update::{align_chains, update_urdf};

use crate::calib::Model;
use crate::geom::{Motion, Vec3};
use crate::kin::{Chain, Joint};
use nalgebra::Point3;

/// How closely a URDF and a robot file's nominal model must agree (the reason is at [`crate::tol::NOMINAL_MATCH_MM`]).
pub use crate::tol::NOMINAL_MATCH_MM;

/// The model moved to zero joint values: the axes and targets where every
/// physical joint value is zero (see the module doc).
pub fn at_zero_reading(model: &Model) -> (Chain, Vec<(String, Vec3)>) {
    let theta0: Vec<f64> = model.reference_q.iter().map(|r| -r).collect();
    let lines = model.chain.axes_at(&theta0);
    let chain = Chain { joints: model.chain.joints.iter().zip(lines).map(|(j, line)| Joint { kind: j.kind, line }).collect() };
    let f = model.chain.forward(&theta0);
    let targets = model.targets.iter().map(|(n, t)| (n.clone(), (f * Point3::from(*t)).coords)).collect();
    (chain, targets)
}

pub(super) fn xyz(v: &Vec3) -> String {
    format!("{:.15e} {:.15e} {:.15e}", v.x, v.y, v.z)
}

pub(super) fn origin_elem(m: &Motion) -> String {
    let (r, p, y) = m.rotation.euler_angles();
    format!("<origin xyz=\"{}\" rpy=\"{:.17e} {:.17e} {:.17e}\"/>", xyz(&(m.translation.vector * 1e-3)), r, p, y)
}

pub(super) fn zero_note(has_terms: bool) -> &'static str {
    if has_terms {
        "URDF joint value = physical controller value (after [[coupling]]); NOTE: the result's joint-angle terms are not representable in URDF and are left out"
    } else {
        "URDF joint value = physical controller value (the reading after any [[coupling]]); 0 is the controller's zero"
    }
}
