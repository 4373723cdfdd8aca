//! The `joint_angles` section of the result file (docs/formats.md "Latent
//! joint angles"): per latent joint the reading's and the command's σ with
//! their 1σ, whether each is at its boundary, and the prediction's blend
//! `w = σ_q² / (σ_q² + σ_c²)` toward the command.

use crate::calib::latent::{JointSigma, LatentComponents};
use crate::kin::JointKind;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct LatentJointOut {
    /// 1-based.
    pub joint: usize,
    /// `arcsec` (revolute) or the length unit (prismatic).
    pub unit: String,
    pub sigma_reading: f64,
    /// 1σ of `sigma_reading` (null: at the boundary, or not told apart).
    pub sigma_reading_std: Option<f64>,
    pub reading_at_boundary: bool,
    /// null without commanded columns.
    pub sigma_command: Option<f64>,
    pub sigma_command_std: Option<f64>,
    pub command_at_boundary: bool,
    /// The prediction's blend toward the command (null without commands).
    pub weight: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct JointAnglesOut {
    /// `latent`.
    pub model: String,
    pub method: String,
    pub joints: Vec<LatentJointOut>,
    /// Re-weight-and-refit rounds, and whether the σs settled.
    pub iterations: usize,
    pub converged: bool,
}

/// The section of a fit's latent σs, prismatic lengths in the unit of `mm_per_unit` mm named `unit`.
pub fn joint_angles_out(l: &LatentComponents, kinds: &[JointKind], mm_per_unit: f64, unit: &str) -> JointAnglesOut {
    let joints = l
        .joints
        .iter()
        .map(|j: &JointSigma| {
            let (k, u) = match kinds[j.joint] {
                JointKind::Revolute => (3600.0 * 180.0 / std::f64::consts::PI, "arcsec".to_string()),
                JointKind::Prismatic => (1.0 / mm_per_unit, unit.to_string()),
            };
            LatentJointOut {
                joint: j.joint + 1,
                unit: u,
                sigma_reading: j.sigma_q * k,
                sigma_reading_std: j.sigma_q_std.map(|v| v * k),
                reading_at_boundary: j.q_boundary,
                sigma_command: j.sigma_c.map(|v| v * k),
                sigma_command_std: j.sigma_c_std.map(|v| v * k),
                command_at_boundary: j.c_boundary,
                weight: j.weight(),
            }
        })
        .collect();
    JointAnglesOut {
        model: "latent".into(),
        method: crate::formats::result_variance::VC_METHOD.into(),
        joints,
        iterations: l.iterations,
        converged: l.converged,
    }
}

/// The prediction's blends (0-based joint, w) of a file's section; a
/// malformed one (a joint out of range, a weight outside [0, 1]) is refused.
pub fn blends_in(j: &JointAnglesOut, joints: usize) -> std::result::Result<Vec<(usize, f64)>, String> {
    let mut out = Vec::new();
    for r in &j.joints {
        if r.joint == 0 || r.joint > joints {
            return Err(format!("joint_angles: joint {} does not exist (the result has {joints} joints)", r.joint));
        }
        if let Some(w) = r.weight {
            if !(0.0..=1.0).contains(&w) {
                return Err(format!("joint_angles: joint {}'s weight {w} is not within 0..1", r.joint));
            }
            out.push((r.joint - 1, w));
        }
    }
    Ok(out)
}
