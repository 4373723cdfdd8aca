//! The result file built from a calibration: each part of [`ResultFile`]
//! by one function, in the robot's length unit.

use super::{
    v3, AxisOut, DhStdOut, HeldOut, IdentifiabilityOut, OutlierOut, PointResidualOut, PriorOut, ProvenanceOut, RegistrationOut,
    ResidualsOut, ResultFile, SolverStageOut, SweepOut,
};
use crate::calib::params::Coord;
use crate::calib::{AxisStd, Calibration, Identifiability, LengthUnit, Registration, Residuals};
use crate::error::{Error, Result};
use crate::kin::JointKind;

/// A value of the fitted coordinate `c` (internal units) in file units:
/// lengths ([`Coord::is_length`]: axis and target positions, drift
/// translations) in the length unit, directions, rotations (rad) and term
/// coefficients as they are.
pub fn parameter_to_file(c: &Coord, v: f64, mm_per_unit: f64) -> f64 {
    if c.is_length() {
        v / mm_per_unit
    } else {
        v
    }
}

/// Builds the result file of a calibration, in the robot's length unit.
pub fn result_file(cal: &Calibration, unit: LengthUnit, parallel_deg: f64, noise_model: bool) -> Result<ResultFile> {
    check_finite(cal)?;
    // (estimated components are the rows' noise model)
    let noise_model = noise_model || cal.variance.is_some();
    let s = unit.to_mm();
    let kinds: Vec<JointKind> = cal.chain.joints.iter().map(|j| j.kind).collect();
    let q_out = |q: &[f64]| -> Vec<f64> { q.iter().zip(&kinds).map(|(v, k)| k.value_to_file(*v, s)).collect() };
    let targets = cal.targets.iter().map(|(name, p)| (name.clone(), serde_json::json!(v3(p, s)))).collect();
    let mut joint_values = super::super::joint_values::JointValues::with_capacity(cal.joint_values.len());
    for (id, th) in &cal.joint_values {
        joint_values.push(id.clone(), q_out(th));
    }
    let mut file = ResultFile {
        axcal_version: env!("CARGO_PKG_VERSION").to_string(),
        length_unit: unit.name().to_string(),
        method: cal.method.name().to_string(),
        axes: axes_out(cal, s),
        reference_q: q_out(&cal.reference_q),
        targets,
        joint_values,
        dh: vec![],
        mdh: vec![],
        residuals: residuals_out(cal, s),
        sweeps: sweeps_out(cal, &kinds, s),
        warnings: cal.warnings.clone(),
        target_std: cal
            .targets
            .iter()
            .zip(&cal.target_std)
            .filter_map(|((n, _), sd)| sd.map(|v| (n.clone(), serde_json::json!(v / s))))
            .collect(),
        identifiability: cal.identifiability.as_ref().map(|i| identifiability_out(i, s)),
        sigma_hat: cal.sigma_hat.map(|v| if noise_model { v } else { v / s }),
        variance_components: cal.variance.as_ref().map(|v| crate::formats::result_variance::variance_out(v, s, unit.name())),
        joint_angles: cal.joint_angles.as_ref().map(|l| crate::formats::result_latent::joint_angles_out(l, &kinds, s, unit.name())),
        sigma_hat_unit: cal.sigma_hat.map(|_| if noise_model { "noise model".to_string() } else { unit.name().to_string() }),
        nominal_rms: cal.nominal_rms.map(|v| v / s),
        nominal_registration: cal.registration.as_ref().map(|r| registration_out(r, s)),
        base_frame: None,
        provenance: Some(provenance_out(cal, unit)),
        terms: None,
        drift: cal.drift.as_ref().map(|d| crate::formats::result_drift::drift_out(d, s)),
        joint_tables: cal.curves.as_ref().map(|c| crate::formats::result_curves::tables_out(c, &kinds, s)),
    };
    if let Some(t) = &cal.terms {
        file.terms = Some(crate::formats::result_terms::terms_out(t, &kinds, s, &joint_ranges(cal, kinds.len())));
    }
    file.fill_derived(parallel_deg)?;
    dh_std_out(&mut file, cal, s);
    Ok(file)
}

/// The maps of the file hold JSON values, in which a NaN would silently
/// become null: the numbers are checked here (the rest by write_json_atomic).
fn check_finite(cal: &Calibration) -> Result<()> {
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
    Ok(())
}

/// The axes with their 1σ (µrad for directions, the length unit for points
/// of revolute joints).
fn axes_out(cal: &Calibration, s: f64) -> Vec<AxisOut> {
    cal.chain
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
        .collect()
}

fn residuals_out(cal: &Calibration, s: f64) -> ResidualsOut {
    let Residuals { count, rms, max, outlier_points, points } = &cal.residuals;
    ResidualsOut {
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
    }
}

fn sweeps_out(cal: &Calibration, kinds: &[JointKind], s: f64) -> Vec<SweepOut> {
    cal.sweeps
        .iter()
        .map(|w| SweepOut {
            sweep: w.label.clone(),
            joint: w.joint,
            poses: w.poses,
            range: kinds[w.joint - 1].value_to_file(w.range, s),
            rms: w.rms / s,
            pose_ids: w.pose_ids.clone(),
        })
        .collect()
}

fn identifiability_out(i: &Identifiability, s: f64) -> IdentifiabilityOut {
    IdentifiabilityOut {
        singular_values: i.singular_values.clone(),
        condition_number: i.condition_number,
        observability: i.observability,
        unidentifiable: i.unidentifiable.clone(),
        residuals: i.num_residuals,
        parameters: i.num_parameters,
        parameter_names: i.coordinates.clone(),
        parameter_std: i.coordinates.iter().zip(&i.parameter_std).map(|(n, v)| parameter_to_file(n, *v, s)).collect(),
        correlation: i.correlation.iter().map(|r| r.iter().map(|v| (v * 1e6).round() / 1e6).collect()).collect(),
        held: i.held.iter().map(|h| HeldOut { parameter: h.name.clone(), from: h.from, by: h.by.clone() }).collect(),
        priors: i
            .priors
            .iter()
            .map(|p| PriorOut {
                parameter: p.parameter.clone(),
                unit: p.unit.clone(),
                prior_value: p.prior_value,
                prior_sigma: p.prior_sigma,
                posterior_value: p.posterior_value,
                posterior_sigma: p.posterior_sigma,
                ratio: p.posterior_sigma.map(|s| s / p.prior_sigma),
                prior_dominated: p.prior_dominated,
                source: p.source.clone(),
            })
            .collect(),
    }
}

fn registration_out(r: &Registration, s: f64) -> RegistrationOut {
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
}

/// Version, units and the solver's stages (the inputs are added by the CLI).
fn provenance_out(cal: &Calibration, unit: LengthUnit) -> ProvenanceOut {
    ProvenanceOut {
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
    }
}

/// Each joint's (min, max) over the poses, reference added (the terms'
/// fitted range).
fn joint_ranges(cal: &Calibration, n: usize) -> Vec<(f64, f64)> {
    let mut range = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
    for (_, th) in &cal.joint_values {
        for j in 0..n {
            let v = th[j] + cal.reference_q.get(j).copied().unwrap_or(0.0);
            range[j] = (range[j].0.min(v), range[j].1.max(v));
        }
    }
    range
}

/// The DH rows' 1σ, and the modified-DH rows' (whose a and α are the
/// previous DH row's).
fn dh_std_out(file: &mut ResultFile, cal: &Calibration, s: f64) {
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
}
