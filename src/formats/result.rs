//! Result file (JSON, INTERFACE.md "Result file" and result.schema.json).

use crate::calib::{AxisStd, Calibration, LengthUnit, Model, Registration, Residuals, Robot};
use crate::error::{Error, Result};
use crate::geom::Motion;
use crate::geom::{AxisLine, Vec3};
use crate::io::text::{read_text_with, write_atomic_with, MAX_FILE_BYTES};
use crate::kin::{dh_from_chain, mdh_from_dh, Chain, Joint, JointKind};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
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
    /// The fitted (tangent) coordinates: names, 1σ (axis and target
    /// positions in length_unit, everything else in its internal unit:
    /// directions in rad) and their correlation matrix (6 decimals).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_names: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_std: Vec<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlation: Vec<Vec<f64>>,
    /// The coordinates held instead of fitted (`[[fix]]`, `--fix`): their σ
    /// in `parameter_std` is 0 because they were not fitted, not because the
    /// data determine them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub held: Vec<HeldOut>,
}

/// A held coordinate (docs/formats.md).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct HeldOut {
    /// Its name in `parameter_names`.
    pub parameter: String,
    /// Where its value came from: "seed" or "nominal".
    pub from: String,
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
    pub joint_values: serde_json::Map<String, serde_json::Value>,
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

impl ResultFile {
    pub fn unit(&self) -> LengthUnit {
        if self.length_unit == "m" {
            LengthUnit::M
        } else {
            LengthUnit::Mm
        }
    }

    /// The chain the file's axes describe (internal units).
    pub fn chain(&self) -> Chain {
        let s = self.unit().to_mm();
        Chain {
            joints: self
                .axes
                .iter()
                .map(|a| Joint { kind: a.kind, line: AxisLine::new(Vec3::from(a.point) * s, Vec3::from(a.direction)) })
                .collect(),
        }
    }

    /// Target positions (internal units), in file order.
    pub fn target_list(&self) -> Vec<(String, Vec3)> {
        let s = self.unit().to_mm();
        self.targets
            .iter()
            .filter_map(|(k, v)| {
                let a = v.as_array()?;
                let f = |i: usize| a.get(i).and_then(|x| x.as_f64());
                Some((k.clone(), Vec3::new(f(0)?, f(1)?, f(2)?) * s))
            })
            .collect()
    }

    /// The model the file describes (internal units).
    pub fn model(&self) -> Model {
        let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
        let s = self.unit().to_mm();
        let reference_q = if self.reference_q.len() == kinds.len() {
            self.reference_q.iter().zip(&kinds).map(|(v, k)| k.value_from_file(*v, s)).collect()
        } else {
            vec![0.0; kinds.len()]
        };
        Model { chain: self.chain(), reference_q, targets: self.target_list(), terms: None }
    }

    /// [`ResultFile::model`] with the file's joint-angle terms, whose φ need
    /// the robot file (nominal model and masses for gravity).
    pub fn model_for(&self, robot: &Robot) -> Result<Model> {
        let mut m = self.model();
        if let Some(t) = &self.terms {
            let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
            let (set, coefficients) =
                super::result_terms::terms_in(t, &kinds, self.unit().to_mm()).map_err(crate::error::Error::Options)?;
            if set.per_joint.iter().flatten().any(|k| k.needs_masses()) && (robot.masses.is_empty() || robot.nominal.is_none()) {
                return Err(crate::error::Error::Options(
                    "the result's gravity term needs the robot file's [[mass]] table and [[nominal]] model".into(),
                ));
            }
            if !set.is_empty() {
                m.terms = Some(crate::calib::ModelTerms { ctx: crate::calib::TermContext::of(robot), set, coefficients });
            }
        }
        Ok(m)
    }

    /// The stored nominal registration, rebuilt for `robot` (None if absent).
    pub fn registration(&self, robot: &Robot) -> Option<Registration> {
        let r = self.nominal_registration.as_ref()?;
        let s = self.unit().to_mm();
        let [w, x, y, z] = r.rotation_wxyz;
        let m = Motion::from_parts(
            Translation3::new(r.translation[0] * s, r.translation[1] * s, r.translation[2] * s),
            UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)),
        );
        let names: Vec<String> = r.targets_flange.keys().cloned().collect();
        let pts = r
            .targets_flange
            .values()
            .map(|v| {
                let a = v.as_array()?;
                Some(Vec3::new(a.first()?.as_f64()?, a.get(1)?.as_f64()?, a.get(2)?.as_f64()?) * s)
            })
            .collect();
        Registration::from_parts(robot, m, names, pts, r.rms * s).ok()
    }

    /// Fills `dh` and `mdh` from the axes (with Hayati β where near-parallel).
    pub fn fill_derived(&mut self, parallel_deg: f64) -> Result<()> {
        let s = self.unit().to_mm();
        let chain = self.chain();
        let table = dh_from_chain(&chain, parallel_deg)?;
        self.dh = table
            .rows
            .iter()
            .enumerate()
            // σ kept when the axes are unchanged (a result read back keeps its uncertainties)
            .map(|(i, r)| dh_out(i, r, s, self.dh.get(i).and_then(|d| d.std.clone())))
            .collect();
        self.mdh = mdh_from_dh(&table.rows)
            .iter()
            .enumerate()
            .map(|(i, r)| mdh_out(i, r, s, self.mdh.get(i).and_then(|m| m.std.clone())))
            .collect();
        Ok(())
    }
}

/// A value of the fitted coordinate `name` (`identifiability.parameter_names`,
/// internal units) in file units: axis and target positions in the length
/// unit, directions (rad) and term coefficients as they are.
pub fn parameter_to_file(name: &str, v: f64, mm_per_unit: f64) -> f64 {
    if name.contains(" position") || name.starts_with("target ") {
        v / mm_per_unit
    } else {
        v
    }
}

/// Builds the result file of a calibration, in the robot's length unit.
pub fn result_file(cal: &Calibration, unit: LengthUnit, parallel_deg: f64, noise_model: bool) -> Result<ResultFile> {
    // The maps below hold JSON values, in which a NaN would silently become
    // null: the numbers are checked here (the rest by write_json_atomic).
    // (`what` is formatted only for the message: not once per pose.)
    fn finite(what: impl FnOnce() -> String, mut v: impl Iterator<Item = f64>) -> Result<()> {
        match v.all(|x| x.is_finite()) {
            true => Ok(()),
            false => Err(Error::Degenerate(format!("the fit produced a non-finite {} (the data or the geometry is degenerate)", what()))),
        }
    }
    for (name, p) in &cal.targets {
        finite(|| format!("position of target '{name}'"), p.iter().copied())?;
    }
    for (id, th) in &cal.joint_values {
        finite(|| format!("joint value of pose '{id}'"), th.iter().copied())?;
    }
    finite(|| "target σ".into(), cal.target_std.iter().flatten().copied())?;
    if let Some(r) = &cal.registration {
        finite(|| "nominal registration".into(), r.targets_flange.iter().flatten().flat_map(|t| [t.x, t.y, t.z]))?;
    }
    let s = unit.to_mm();
    let kinds: Vec<JointKind> = cal.chain.joints.iter().map(|j| j.kind).collect();
    let q_out = |q: &[f64]| -> Vec<f64> { q.iter().zip(&kinds).map(|(v, k)| k.value_to_file(*v, s)).collect() };
    let axes = cal
        .chain
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let std = cal.axis_std.get(i).copied().unwrap_or(AxisStd::default());
            AxisOut {
                joint: i + 1,
                kind: j.kind,
                point: v3(&j.line.point, s),
                direction: [j.line.dir.x, j.line.dir.y, j.line.dir.z],
                direction_std_urad: std.direction.map(|v| v * 1e6),
                point_std: if j.kind == JointKind::Prismatic { None } else { std.point.map(|v| v / s) },
            }
        })
        .collect();
    let mut targets = serde_json::Map::new();
    for (name, p) in &cal.targets {
        targets.insert(name.clone(), serde_json::json!(v3(p, s)));
    }
    let mut joint_values = serde_json::Map::new();
    for (id, th) in &cal.joint_values {
        joint_values.insert(id.clone(), serde_json::json!(q_out(th)));
    }
    let Residuals { count, rms, max, outlier_points, points } = &cal.residuals;
    let mut file = ResultFile {
        axcal_version: env!("CARGO_PKG_VERSION").to_string(),
        length_unit: unit.name().to_string(),
        method: cal.method.name().to_string(),
        axes,
        reference_q: q_out(&cal.reference_q),
        targets,
        joint_values,
        dh: vec![],
        mdh: vec![],
        residuals: ResidualsOut {
            count: *count,
            rms: rms / s,
            max: max / s,
            outliers: outlier_points.len(),
            outlier_points: outlier_points.iter().map(|(p, t)| OutlierOut { pose: p.clone(), target: t.clone() }).collect(),
            points: points
                .iter()
                .map(|(p, t, e, o)| PointResidualOut {
                    pose: cal.joint_values[*p].0.clone(),
                    target: cal.targets[*t].0.clone(),
                    r: v3(e, s),
                    outlier: *o,
                })
                .collect(),
        },
        sweeps: cal
            .sweeps
            .iter()
            .map(|w| SweepOut {
                sweep: w.label.clone(),
                joint: w.joint,
                poses: w.poses,
                range: kinds[w.joint - 1].value_to_file(w.range, s),
                rms: w.rms / s,
                pose_ids: w.pose_ids.clone(),
            })
            .collect(),
        warnings: cal.warnings.clone(),
        target_std: cal
            .targets
            .iter()
            .zip(&cal.target_std)
            .filter_map(|((n, _), sd)| sd.map(|v| (n.clone(), serde_json::json!(v / s))))
            .collect(),
        identifiability: cal.identifiability.as_ref().map(|i| IdentifiabilityOut {
            singular_values: i.singular_values.clone(),
            condition_number: i.condition_number,
            observability: i.observability,
            unidentifiable: i.unidentifiable.clone(),
            residuals: i.num_residuals,
            parameters: i.num_parameters,
            parameter_names: i.parameter_names.clone(),
            parameter_std: i.parameter_names.iter().zip(&i.parameter_std).map(|(n, v)| parameter_to_file(n, *v, s)).collect(),
            correlation: i.correlation.iter().map(|r| r.iter().map(|v| (v * 1e6).round() / 1e6).collect()).collect(),
            held: i.held.iter().map(|h| HeldOut { parameter: h.name.clone(), from: h.from.clone(), by: h.by.clone() }).collect(),
        }),
        sigma_hat: cal.sigma_hat.map(|v| if noise_model { v } else { v / s }),
        sigma_hat_unit: cal.sigma_hat.map(|_| if noise_model { "noise model".to_string() } else { unit.name().to_string() }),
        nominal_rms: cal.nominal_rms.map(|v| v / s),
        nominal_registration: cal.registration.as_ref().map(|r| {
            let q = r.tracker_from_base.rotation.quaternion().coords;
            RegistrationOut {
                rotation_wxyz: [q[3], q[0], q[1], q[2]],
                translation: v3(&r.tracker_from_base.translation.vector, s),
                targets_flange: r
                    .names
                    .iter()
                    .zip(&r.targets_flange)
                    .filter_map(|(n, t)| t.map(|t| (n.clone(), serde_json::json!(v3(&t, s)))))
                    .collect(),
                rms: r.rms / s,
            }
        }),
        base_frame: None,
        provenance: Some(ProvenanceOut {
            axcal_version: env!("CARGO_PKG_VERSION").to_string(),
            angle_unit: "deg".into(),
            length_unit: unit.name().to_string(),
            solver: cal
                .solver
                .iter()
                .map(|st| SolverStageOut {
                    stage: st.stage.clone(),
                    iterations: st.iterations,
                    termination: st.termination.clone(),
                    converged: st.converged,
                    initial_cost: st.initial_cost,
                    final_cost: st.final_cost,
                    seconds: st.seconds,
                })
                .collect(),
            ..Default::default()
        }),
        terms: None,
    };
    if let Some(t) = &cal.terms {
        let n = kinds.len();
        let mut range = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
        for (_, th) in &cal.joint_values {
            for j in 0..n {
                let v = th[j] + cal.reference_q.get(j).copied().unwrap_or(0.0);
                range[j] = (range[j].0.min(v), range[j].1.max(v));
            }
        }
        file.terms = Some(super::result_terms::terms_out(t, &kinds, s, &range));
    }
    file.fill_derived(parallel_deg)?;
    for (row, sd) in file.dh.iter_mut().zip(&cal.dh_std) {
        row.std = Some(DhStdOut {
            theta: sd.theta.to_degrees(),
            d: sd.d / s,
            a: sd.a / s,
            alpha: sd.alpha.to_degrees(),
            beta: sd.beta.map(f64::to_degrees),
        });
    }
    if !cal.dh_std.is_empty() {
        for (i, row) in file.mdh.iter_mut().enumerate() {
            let cur = &cal.dh_std[i];
            let prev = if i == 0 { crate::calib::DhStd::default() } else { cal.dh_std[i - 1] };
            row.std = Some(DhStdOut {
                theta: cur.theta.to_degrees(),
                d: cur.d / s,
                a: prev.a / s,
                alpha: prev.alpha.to_degrees(),
                beta: prev.beta.map(f64::to_degrees),
            });
        }
    }

    Ok(file)
}

/// Reads a result file; only `axes` is required. Every number the engine
/// computes with is checked against [`crate::limits`] and the parts must
/// agree on the joint count; errors name the file and the line of the field.
pub fn read_result(path: &Path) -> Result<ResultFile> {
    let text = read_text_with(path, MAX_FILE_BYTES, None)?;
    let r: ResultFile = serde_json::from_str(&text).map_err(|e| Error::input(path, Some(e.line()), format!("result JSON: {e}")))?;
    check_result(&r).map_err(|(needle, msg)| Error::input(path, Some(line_of(&text, &needle)), msg))?;
    Ok(r)
}

/// Line of the first occurrence of `needle` in `text` (1 if absent).
fn line_of(text: &str, needle: &str) -> usize {
    text.find(needle).map_or(1, |off| crate::io::text::line_of_offset(text, off))
}

fn check_result(r: &ResultFile) -> std::result::Result<(), (String, String)> {
    use crate::limits::{check_length, check_range, MAX_ANGLE_DEG};
    let at = |needle: &str, m: String| (needle.to_string(), m);
    let s = match r.length_unit.as_str() {
        "mm" => 1.0,
        "m" => 1000.0,
        other => return Err(at("\"length_unit\"", format!("length_unit {}: must be \"mm\" or \"m\"", crate::error::quote(other)))),
    };
    if r.axes.is_empty() {
        return Err(at("\"axes\"", "result has no axes".into()));
    }
    let n = r.axes.len();
    for (i, a) in r.axes.iter().enumerate() {
        let needle = format!("\"joint\": {}", a.joint);
        if a.joint != i + 1 {
            return Err(at(&needle, format!("axes[{i}] has joint {}: axes are listed base to tip as joints 1..{n}", a.joint)));
        }
        let d = Vec3::from(a.direction);
        if !(d.norm() > crate::tol::UNIT_READ_NORM.0 && d.norm() < crate::tol::UNIT_READ_NORM.1) {
            return Err(at(&needle, format!("axis {}: direction must be a unit vector", a.joint)));
        }
        for v in a.point {
            check_length(v * s, v, &format!("axis {} point", a.joint)).map_err(|m| at(&needle, m))?;
        }
    }
    if !r.reference_q.is_empty() {
        if r.reference_q.len() != n {
            return Err(at("\"reference_q\"", format!("reference_q has {} values for {n} axes", r.reference_q.len())));
        }
        for (k, (v, a)) in r.reference_q.iter().zip(&r.axes).enumerate() {
            crate::limits::check_joint_value(a.kind, *v, s, &format!("reference_q[{}]", k + 1)).map_err(|m| at("\"reference_q\"", m))?;
        }
    }
    let triple = |v: &serde_json::Value, what: &str| -> std::result::Result<(), String> {
        let a = v.as_array().filter(|a| a.len() == 3).ok_or_else(|| format!("{what} must be [x, y, z]"))?;
        for x in a {
            let x = x.as_f64().ok_or_else(|| format!("{what} must hold numbers"))?;
            check_length(x * s, x, what)?;
        }
        Ok(())
    };
    for (name, v) in &r.targets {
        let what = format!("target {}", crate::error::quote(name));
        triple(v, &what).map_err(|m| at(&format!("\"{name}\""), m))?;
    }
    for (id, v) in &r.joint_values {
        let bad =
            || at(&format!("\"{id}\""), format!("joint_values of pose {}: {n} numbers within ±{MAX_ANGLE_DEG}", crate::error::quote(id)));
        let a = v.as_array().filter(|a| a.len() == n).ok_or_else(bad)?;
        for x in a {
            check_range(x.as_f64().ok_or_else(bad)?, (-MAX_ANGLE_DEG, MAX_ANGLE_DEG), "joint value").map_err(|_| bad())?;
        }
    }
    if let Some(id) = &r.identifiability {
        check_identifiability(id).map_err(|(k, m)| at(k, m))?;
    }
    if let Some(reg) = &r.nominal_registration {
        let q = reg.rotation_wxyz;
        let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(qn > crate::tol::UNIT_READ_NORM.0 && qn < crate::tol::UNIT_READ_NORM.1) {
            return Err(at("\"rotation_wxyz\"", "nominal_registration.rotation_wxyz must be a unit quaternion".into()));
        }
        for v in reg.translation {
            check_length(v * s, v, "nominal_registration.translation").map_err(|m| at("\"translation\"", m))?;
        }
        for (name, v) in &reg.targets_flange {
            triple(v, &format!("flange target {}", crate::error::quote(name))).map_err(|m| at("\"targets_flange\"", m))?;
        }
    }
    Ok(())
}

/// The identifiability section agrees with itself: one σ per named
/// coordinate, a square correlation matrix over them with entries in
/// [−1, 1], every figure finite (a report draws them all).
fn check_identifiability(id: &IdentifiabilityOut) -> std::result::Result<(), (&'static str, String)> {
    let n = id.parameter_names.len();
    if !id.parameter_std.is_empty() && id.parameter_std.len() != n {
        return Err(("\"parameter_std\"", format!("parameter_std has {} values for {n} parameter_names", id.parameter_std.len())));
    }
    if !id.correlation.is_empty() {
        if id.correlation.len() != n {
            return Err(("\"correlation\"", format!("correlation has {} rows for {n} parameter_names", id.correlation.len())));
        }
        if let Some((i, row)) = id.correlation.iter().enumerate().find(|(_, row)| row.len() != n) {
            return Err(("\"correlation\"", format!("correlation row {} has {} entries for {n} parameter_names", i + 1, row.len())));
        }
        if let Some(v) = id.correlation.iter().flatten().find(|v| !(v.is_finite() && v.abs() <= 1.0 + 1e-6)) {
            return Err(("\"correlation\"", format!("correlation holds {}: a correlation lies in [-1, 1]", crate::limits::show(*v))));
        }
    }
    if let Some(v) = id.parameter_std.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        return Err(("\"parameter_std\"", format!("parameter_std holds {}: a σ is finite and not negative", crate::limits::show(*v))));
    }
    if let Some(v) = id.singular_values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        return Err(("\"singular_values\"", format!("singular_values holds {}: must be finite and not negative", crate::limits::show(*v))));
    }
    if let Some(v) = id.observability.iter().find(|v| !v.is_finite()) {
        return Err(("\"observability\"", format!("observability holds {}: must be finite", crate::limits::show(*v))));
    }
    Ok(())
}

impl ResultFile {
    /// Refuses a robot file whose joints are not the result's (count and
    /// kinds): every command that uses both calls this first.
    pub fn check_robot(&self, robot: &Robot, result_path: &Path, robot_path: &Path) -> Result<()> {
        let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
        if kinds.len() != robot.joints.len() {
            return Err(Error::input(
                robot_path,
                robot.joints_line,
                format!(
                    "the robot has {} joints but the result {} has {} axes: not the same robot",
                    robot.joints.len(),
                    result_path.display(),
                    kinds.len()
                ),
            ));
        }
        if let Some(k) = (0..kinds.len()).find(|&k| kinds[k] != robot.joints[k]) {
            return Err(Error::input(
                robot_path,
                robot.joints_line,
                format!(
                    "joint {} is {} here but {} in the result {}: not the same robot",
                    k + 1,
                    robot.joints[k].letter(),
                    kinds[k].letter(),
                    result_path.display()
                ),
            ));
        }
        Ok(())
    }
}

/// Writes any serialisable value as JSON (`io::json` layout), atomically,
/// refusing (before anything is written) a value holding a non-finite number.
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    if let Some(field) = crate::io::json::first_non_finite(value) {
        return Err(Error::Degenerate(format!(
            "refusing to write {}: {field} is not a finite number (the data or the geometry is degenerate)",
            path.display()
        )));
    }
    if crate::io::text::is_stdio(path) {
        let text = crate::io::json::to_string(value).map_err(|source| Error::Io { path: path.to_path_buf(), source })? + "\n";
        return crate::io::text::write_atomic(path, text.as_bytes());
    }
    write_atomic_with(path, |w| {
        crate::io::json::to_writer(&mut *w, value)?;
        std::io::Write::write_all(w, b"\n")
    })
}
