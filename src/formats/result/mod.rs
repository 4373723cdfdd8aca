//! Result file (JSON, INTERFACE.md "Result file" and result.schema.json):
//! the schema (the `*Out` structs below, serde), built from a calibration
//! ([`build`]), read and checked ([`read`]) and turned back into the
//! engine's types ([`model`]).

mod build;
mod model;
mod read;

pub use build::{parameter_to_file, result_file};
pub use model::NoBaseFrame;
pub use read::read_result;

use crate::calib::params::Coord;
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::io::text::write_atomic_with;
use crate::kin::JointKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AxisOut {
    pub joint: usize,
    pub kind: JointKind,
    pub point: [f64; 3],
    pub direction: [f64; 3],
    #[serde(default)]
    pub direction_std_urad: Option<f64>,
    #[serde(default)]
    pub point_std: Option<f64>,
}

/// A DH row (rad, mm) in file units (degrees, `mm_per_unit`), joint `i` 0-based.
pub(crate) fn dh_out(i: usize, r: &crate::kin::DhRow, mm_per_unit: f64, std: Option<DhStdOut>) -> DhOut {
    let s = mm_per_unit;
    DhOut {
        joint: i + 1,
        theta: r.theta.to_degrees(),
        d: r.d / s,
        a: r.a / s,
        alpha: r.alpha.to_degrees(),
        beta: r.beta.map(f64::to_degrees),
        parallel: r.beta.is_some(),
        std,
    }
}

/// A modified-DH row (rad, mm) in file units, joint `i` 0-based.
pub(crate) fn mdh_out(i: usize, r: &crate::kin::MdhRow, mm_per_unit: f64, std: Option<DhStdOut>) -> MdhOut {
    let s = mm_per_unit;
    MdhOut {
        joint: i + 1,
        alpha: r.alpha.to_degrees(),
        a: r.a / s,
        theta: r.theta.to_degrees(),
        d: r.d / s,
        beta: r.beta.map(f64::to_degrees),
        parallel: r.beta.is_some(),
        std,
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DhOut {
    pub joint: usize,
    pub theta: f64,
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub beta: Option<f64>,
    #[serde(skip_serializing_if = "std::ops::Not::not", default)]
    pub parallel: bool,
    /// 1σ of each parameter (degrees / length unit), propagated from the axes.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub std: Option<DhStdOut>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DhStdOut {
    pub theta: f64,
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub beta: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct IdentifiabilityOut {
    /// Singular values of the whitened Jacobian (per-pose joint values profiled out), descending.
    pub singular_values: Vec<f64>,
    pub condition_number: f64,
    /// O1-O5 of Sun & Hollerbach (2008).
    pub observability: [f64; 5],
    pub unidentifiable: Vec<String>,
    pub residuals: usize,
    pub parameters: usize,
    /// The fitted (tangent) coordinates: names, 1σ (lengths in
    /// length_unit: axis and target positions, drift translations; the rest
    /// in its internal unit: directions in rad) and their correlation matrix
    /// (6 decimals).
    /// Written as their names; read through [`Coord::parse`] (serde of
    /// [`Coord`]: an unknown name is refused at its line).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_names: Vec<Coord>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_std: Vec<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlation: Vec<Vec<f64>>,
    /// The coordinates held instead of fitted (`[[fix]]`, `--fix`): their σ
    /// in `parameter_std` is 0 because they were not fitted, not because the
    /// data determine them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub held: Vec<HeldOut>,
    /// Every `[[prior]]`: prior against posterior (docs/formats.md).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub priors: Vec<PriorOut>,
}

/// A `[[prior]]` against the fit (docs/formats.md), in the result's units.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PriorOut {
    pub parameter: String,
    pub unit: String,
    pub prior_value: f64,
    pub prior_sigma: f64,
    /// null when the prior's DH entry cannot be formed from the fitted
    /// axes (a warning says so): never a σ of 0
    pub posterior_value: Option<f64>,
    pub posterior_sigma: Option<f64>,
    /// posterior σ / prior σ (null with the posterior)
    pub ratio: Option<f64>,
    /// ratio above tol::PRIOR_DOMINATED_RATIO: the data add little to the data sheet
    pub prior_dominated: bool,
    pub source: String,
}

/// A held coordinate (docs/formats.md).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct HeldOut {
    /// Its name in `parameter_names`.
    pub parameter: String,
    /// Where its value came from: "seed" or "nominal" (its word in the file).
    pub from: crate::calib::HoldFrom,
    /// The entry that held it, and where it was given.
    pub by: String,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MdhOut {
    pub joint: usize,
    pub alpha: f64,
    pub a: f64,
    pub theta: f64,
    pub d: f64,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub beta: Option<f64>,
    #[serde(skip_serializing_if = "std::ops::Not::not", default)]
    pub parallel: bool,
    /// 1σ (the same frames as DH, re-indexed: α, a, β from DH row i−1).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub std: Option<DhStdOut>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OutlierOut {
    pub pose: String,
    pub target: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, Default)]
pub struct ResidualsOut {
    pub count: usize,
    pub rms: f64,
    pub max: f64,
    pub outliers: usize,
    #[serde(default)]
    pub outlier_points: Vec<OutlierOut>,
    /// Every point: pose, target, residual (prediction − measurement,
    /// length_unit), and whether it was rejected.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<PointResidualOut>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PointResidualOut {
    pub pose: String,
    pub target: String,
    pub r: [f64; 3],
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub outlier: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepOut {
    pub sweep: String,
    pub joint: usize,
    pub poses: usize,
    /// degrees for R, length_unit for P
    pub range: f64,
    pub rms: f64,
    #[serde(default)]
    pub pose_ids: Vec<String>,
}

/// The result file. Maps keep the order of the input (pose order, target order).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ResultFile {
    #[serde(default)]
    pub axcal_version: String,
    #[serde(default = "default_unit")]
    pub length_unit: String,
    #[serde(default)]
    pub method: String,
    pub axes: Vec<AxisOut>,
    #[serde(default)]
    pub reference_q: Vec<f64>,
    #[serde(default)]
    pub targets: serde_json::Map<String, serde_json::Value>,
    #[serde(default)]
    pub joint_values: super::joint_values::JointValues,
    #[serde(default)]
    pub dh: Vec<DhOut>,
    #[serde(default)]
    pub mdh: Vec<MdhOut>,
    #[serde(default)]
    pub residuals: ResidualsOut,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sweeps: Vec<SweepOut>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// 1σ of each target position (root-sum-square of x, y, z; length unit).
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub target_std: serde_json::Map<String, serde_json::Value>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identifiability: Option<IdentifiabilityOut>,
    /// A-posteriori σ of the residuals: relative to the noise model (1 = as
    /// modelled) when the data carry one, else per coordinate in length_unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_hat: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_hat_unit: Option<String>,
    /// RMS of the registered nominal model on the calibration data (length unit), when used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal_rms: Option<f64>,
    /// The nominal model registered on the calibration data (for verify's "before").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal_registration: Option<RegistrationOut>,
    /// Version, options, input hashes, units and solver summary of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<ProvenanceOut>,
    /// Joint-angle error terms fitted with the chain (docs/formats.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terms: Option<super::result_terms::TermsOut>,
    /// The tracker's drift over the calibration run (docs/formats.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift: Option<super::result_drift::DriftOut>,
    /// `curve` tables fitted with the chain (docs/formats.md "Curve tables").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_tables: Option<super::result_curves::JointTablesOut>,
    /// Variance components estimated from the data (docs/formats.md "Variance components").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variance_components: Option<super::result_variance::VarianceOut>,
    /// Latent joint angles' σs and blends (docs/formats.md "Latent joint angles").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_angles: Option<super::result_latent::JointAnglesOut>,
    /// DH/MDH in the base frame, written by `convert --to json --frame base` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_frame: Option<BaseFrameOut>,
}

/// Where a result came from (docs/formats.md "Provenance").
#[derive(Clone, Debug, Serialize, Deserialize, Default)]
pub struct ProvenanceOut {
    pub axcal_version: String,
    /// The subcommand (`identify`).
    pub command: String,
    /// The command line as given.
    pub argv: Vec<String>,
    /// Every option's value as used (defaults included).
    pub options: serde_json::Map<String, serde_json::Value>,
    /// Every input file: role, path, size, SHA-256.
    pub inputs: Vec<InputOut>,
    /// Unit of every angle in this file (joint values, DH angles; `direction_std_urad` is µrad).
    pub angle_unit: String,
    pub length_unit: String,
    /// The nonlinear solves of the fit, in order.
    pub solver: Vec<SolverStageOut>,
    /// Wall time of the whole identification (s).
    pub seconds: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct InputOut {
    pub role: String,
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

impl InputOut {
    /// Reads `path` and records its size and SHA-256 (standard input, `-`,
    /// is consumed by then: recorded with an empty hash).
    pub fn of(role: &str, path: &Path) -> Result<InputOut> {
        if crate::io::is_stdio(path) {
            return Ok(InputOut { role: role.into(), path: "-".into(), bytes: 0, sha256: String::new() });
        }
        let b = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
        Ok(InputOut::of_bytes(role, path, &b))
    }

    /// The record of an input from the bytes already read for parsing (the
    /// hash is of what was parsed; standard input as in [`InputOut::of`]).
    pub fn of_bytes(role: &str, path: &Path, bytes: &[u8]) -> InputOut {
        if crate::io::is_stdio(path) {
            return InputOut { role: role.into(), path: "-".into(), bytes: 0, sha256: String::new() };
        }
        InputOut {
            role: role.into(),
            path: path.display().to_string(),
            bytes: bytes.len() as u64,
            sha256: crate::io::hash::sha256_hex(bytes),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SolverStageOut {
    pub stage: String,
    pub iterations: usize,
    pub termination: String,
    pub converged: bool,
    pub initial_cost: f64,
    pub final_cost: f64,
    pub seconds: f64,
}

/// The calibrated DH/MDH tables in the robot's base frame (`convert --to json --frame base`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BaseFrameOut {
    pub note: String,
    pub mounting: MountingOut,
    pub dh: Vec<DhOut>,
    pub mdh: Vec<MdhOut>,
}

/// `base_from_frame0`: translation (length unit) and roll, pitch, yaw
/// (degrees; R = Rz(yaw) Ry(pitch) Rx(roll)).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MountingOut {
    pub xyz: [f64; 3],
    pub rpy_deg: [f64; 3],
}

/// `tracker_from_base` of the nominal model and its targets on the flange.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RegistrationOut {
    /// Unit quaternion [w, x, y, z].
    pub rotation_wxyz: [f64; 4],
    pub translation: [f64; 3],
    pub targets_flange: serde_json::Map<String, serde_json::Value>,
    pub rms: f64,
}

fn default_unit() -> String {
    "mm".into()
}

fn v3(v: &Vec3, s: f64) -> [f64; 3] {
    [v.x / s, v.y / s, v.z / s]
}

/// Writes any serialisable value as JSON (`io::json` layout), atomically,
/// refusing a value holding a non-finite number: the check runs within the
/// one serialisation (`io::json::to_writer_finite`), into the temporary
/// file, which is removed; the path itself is never written.
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    use crate::io::json::Unwritten;
    let refused = |field: String| {
        Error::Degenerate(format!(
            "refusing to write {}: {field} is not a finite number (the data or the geometry is degenerate)",
            path.display()
        ))
    };
    if crate::io::text::is_stdio(path) {
        let text = match crate::io::json::to_string_finite(value) {
            Ok(t) => t + "\n",
            Err(Unwritten::NonFinite(field)) => return Err(refused(field)),
            Err(Unwritten::Io(source)) => return Err(Error::Io { path: path.to_path_buf(), source }),
        };
        return crate::io::text::write_atomic(path, text.as_bytes());
    }
    let mut non_finite = None;
    let written = write_atomic_with(path, |w| match crate::io::json::to_writer_finite(&mut *w, value) {
        Ok(()) => std::io::Write::write_all(w, b"\n"),
        Err(Unwritten::NonFinite(field)) => {
            non_finite = Some(field);
            Err(std::io::Error::other("a non-finite number"))
        }
        Err(Unwritten::Io(e)) => Err(e),
    });
    match (non_finite, written) {
        (Some(field), _) => Err(refused(field)),
        // The output failed before the serialisation reached the number
        // (a folder that does not exist): the refusal of the value still
        // wins, as with any output (exit 2, not the I/O error's 1).
        (None, Err(e)) => Err(crate::io::json::first_non_finite(value).map_or(e, refused)),
        (None, Ok(())) => Ok(()),
    }
}
