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
    /// At the boundary: `sigma_reading`'s one-sided 95 % upper bound, what a
    /// prediction's σ uses (written only then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_reading_upper: Option<f64>,
    /// null without commanded columns.
    pub sigma_command: Option<f64>,
    pub sigma_command_std: Option<f64>,
    pub command_at_boundary: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_command_upper: Option<f64>,
    /// The correlation of the `sigma_reading` and `sigma_command` estimates
    /// (written only when both have a 1σ): what widens the blend's
    /// uncertainty in a prediction's σ (`calib::latent::AngleSigma::effective`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reading_command_correlation: Option<f64>,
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
                sigma_reading_upper: j.sigma_q_upper.map(|v| v * k),
                sigma_command: j.sigma_c.map(|v| v * k),
                sigma_command_std: j.sigma_c_std.map(|v| v * k),
                command_at_boundary: j.c_boundary,
                sigma_command_upper: j.sigma_c_upper.map(|v| v * k),
                reading_command_correlation: j.qc_correlation,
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

/// How far a file's blend may be from σ_q²/(σ_q² + σ_c²) of its own σs:
/// both are written in shortest round-trip form from the same fit, so they
/// agree to rounding; 1e-9 leaves room for σs a user rounded to 10 digits.
const WEIGHT_READ_TOL: f64 = 1e-9;

/// The prediction's blends (0-based joint, w) of a file's section; a
/// malformed one is refused: a joint out of range or listed twice (its
/// blend would be applied twice), a σ not finite or not positive, a weight
/// outside [0, 1], without a command σ, or not the one its σs give.
pub fn blends_in(j: &JointAnglesOut, joints: usize) -> std::result::Result<Vec<(usize, f64)>, String> {
    use crate::limits::show;
    let mut out = Vec::new();
    let mut seen = vec![false; joints];
    for r in &j.joints {
        if r.joint == 0 || r.joint > joints {
            return Err(format!("joint_angles: joint {} does not exist (the result has {joints} joints)", r.joint));
        }
        if std::mem::replace(&mut seen[r.joint - 1], true) {
            return Err(format!("joint_angles: joint {} is listed twice", r.joint));
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(r.sigma_reading) {
            return Err(format!("joint_angles: joint {}'s sigma_reading {} is not a positive number", r.joint, show(r.sigma_reading)));
        }
        if let Some(c) = r.sigma_command.filter(|c| !positive(*c)) {
            return Err(format!("joint_angles: joint {}'s sigma_command {} is not a positive number", r.joint, show(c)));
        }
        for (name, upper, at, sigma) in [
            ("reading", r.sigma_reading_upper, r.reading_at_boundary, Some(r.sigma_reading)),
            ("command", r.sigma_command_upper, r.command_at_boundary, r.sigma_command),
        ] {
            let Some(u) = upper else { continue };
            if !at {
                return Err(format!("joint_angles: joint {}'s sigma_{name}_upper is given but its {name} σ is not at_boundary", r.joint));
            }
            if !(positive(u) && sigma.is_some_and(|s| u >= s)) {
                return Err(format!(
                    "joint_angles: joint {}'s sigma_{name}_upper {} is not a positive number at least its sigma_{name}",
                    r.joint,
                    show(u)
                ));
            }
        }
        if let Some(rho) = r.reading_command_correlation {
            if !(-1.0..=1.0).contains(&rho) {
                return Err(format!("joint_angles: joint {}'s reading_command_correlation {} is not within -1..1", r.joint, show(rho)));
            }
            if r.sigma_reading_std.is_none() || r.sigma_command_std.is_none() {
                return Err(format!(
                    "joint_angles: joint {}'s reading_command_correlation is given but its sigma_reading_std or sigma_command_std is not",
                    r.joint
                ));
            }
        }
        for (name, sd) in [("reading", r.sigma_reading_std), ("command", r.sigma_command_std)] {
            if let Some(sd) = sd.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(format!("joint_angles: joint {}'s sigma_{name}_std {} is not a non-negative number", r.joint, show(sd)));
            }
        }
        if let Some(w) = r.weight {
            if !(0.0..=1.0).contains(&w) {
                return Err(format!("joint_angles: joint {}'s weight {} is not within 0..1", r.joint, show(w)));
            }
            let Some(c) = r.sigma_command else {
                return Err(format!("joint_angles: joint {} has a weight but no sigma_command", r.joint));
            };
            let (q2, c2) = (r.sigma_reading * r.sigma_reading, c * c);
            let want = q2 / (q2 + c2);
            if (w - want).abs() > WEIGHT_READ_TOL {
                return Err(format!(
                    "joint_angles: joint {}'s weight {} is not σ_q²/(σ_q² + σ_c²) = {} of its σs",
                    r.joint,
                    show(w),
                    show(want)
                ));
            }
            out.push((r.joint - 1, w));
        }
    }
    Ok(out)
}

/// The section's σs in internal units (the file's prismatic lengths in its
/// unit of `mm_per_unit` mm), the section checked by [`blends_in`] first.
pub fn angle_sigmas_in(
    j: &JointAnglesOut,
    kinds: &[JointKind],
    mm_per_unit: f64,
) -> std::result::Result<Vec<crate::calib::latent::AngleSigma>, String> {
    blends_in(j, kinds.len())?;
    Ok(j.joints
        .iter()
        .map(|r| {
            let kind = kinds[r.joint - 1];
            let v = |x: f64| match kind {
                JointKind::Revolute => (x / 3600.0).to_radians(),
                JointKind::Prismatic => x * mm_per_unit,
            };
            crate::calib::latent::AngleSigma {
                joint: r.joint - 1,
                sigma_q: v(r.sigma_reading),
                sigma_c: r.sigma_command.map(v),
                sigma_q_upper: r.sigma_reading_upper.map(v),
                sigma_c_upper: r.sigma_command_upper.map(v),
                sigma_q_std: r.sigma_reading_std.map(v),
                sigma_c_std: r.sigma_command_std.map(v),
                qc_correlation: r.reading_command_correlation,
            }
        })
        .collect())
}
