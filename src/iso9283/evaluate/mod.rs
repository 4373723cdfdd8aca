//! `axcal iso9283 evaluate`: the attained positions of an ISO 9283 run
//! grouped by commanded pose (`P<i>`) and cycle (`c<j>`), the commanded
//! positions from a model, and every characteristic of [`super::formulas`]
//! with its uncertainty (docs/iso9283.md §4): by linearisation (GUM) for
//! AP and AD, by an adaptive Monte Carlo (JCGM 101 §7.9) for RP.

pub mod bounds;
mod calibration;
mod figures;
mod monte_carlo;
mod registration;
mod run;

pub use calibration::ModelCovariance;
pub use figures::*;
pub use monte_carlo::{McOptions, MAX_MC_ASKED, NOISE_RP_BATCHES, SHAPE_TRIALS};
pub use registration::registration_terms;
pub use run::{commanded_from_plan, group, parse_pose_id, pose_id, Attained, Run};

use super::formulas as f;
use crate::calib::{Dataset, Model, Registration, Robot};
use crate::error::{Error, Result};
use crate::geom::{Mat3, Vec3};
use monte_carlo::{noise_rp, rp_monte_carlo, sample_cov};
use nalgebra::Point3;

/// The distance characteristics' pair of poses (0-based): the standard's P2 → P4.
pub const DISTANCE_POSES: [(usize, usize); 1] = [(1, 3)];

/// Three SMRs closer to one line than this fraction of their spread fix no
/// flange frame (the second singular value of their cross-covariance
/// relative to the first): below it the rotation about the line is noise.
pub const FRAME_REL: f64 = 1e-4;

/// Where a model puts the targets: the commanded positions (tracker frame, mm).
pub enum Commander<'a> {
    /// The nominal model under a given registration (held exact).
    Nominal(&'a Registration),
    /// The nominal model under a registration fitted on this run's points
    /// (`calib::register_nominal_at`): its uncertainty, correlated with the
    /// barycentres, enters AP's (docs/iso9283.md §5).
    Registered(&'a Registration),
    /// The calibrated model (its own tracker frame), the registration giving
    /// its base frame, and the covariance of its coordinates (the result's),
    /// propagated into the commanded positions (docs/iso9283.md §5).
    Calibrated(&'a Model, Option<&'a Registration>, Option<&'a ModelCovariance>),
}

impl Commander<'_> {
    fn predict(&self, q: &[f64], name: &str) -> Option<Vec3> {
        match self {
            Commander::Nominal(r) | Commander::Registered(r) => r.predict_named(q, name),
            Commander::Calibrated(m, ..) => m.predict(q, name),
        }
    }

    /// Rotation tracker → base (components are reported in the base frame), if known.
    fn base_rotation(&self) -> Option<Mat3> {
        let r = match self {
            Commander::Nominal(r) | Commander::Registered(r) => Some(*r),
            Commander::Calibrated(_, r, _) => *r,
        }?;
        Some(r.tracker_from_base.rotation.to_rotation_matrix().matrix().transpose())
    }
}

/// Cycles per drift group when none is given: three groups in the standard's 30 cycles (axcal's choice, docs/iso9283.md §4).
pub const DRIFT_CYCLES: usize = 10;

/// What `evaluate` is run with.
#[derive(Clone, Copy, Debug)]
pub struct EvalOptions {
    pub mc: McOptions,
    /// Cycles per drift group (consecutive in measurement order; at least 2).
    pub drift_cycles: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions { mc: McOptions::default(), drift_cycles: DRIFT_CYCLES }
    }
}

/// AP of one pose's attained positions `a` about `commanded` (tracker
/// frame, mm), components rotated by `to_base` (tracker → base).
/// `registration`: the covariance Δ a registration fitted on these data adds
/// to S/n ([`registration_terms`]); `model`: the covariance of the commanded
/// position from the calibrated model's own uncertainty
/// ([`ModelCovariance::prediction`]; independent of this run's points), both
/// tracker frame.
pub fn ap_figures(
    a: &[Attained],
    commanded: &Vec3,
    to_base: &Mat3,
    registration: Option<&Mat3>,
    model: Option<&Mat3>,
) -> (Quoted, [Quoted; 3], ApBudget) {
    let pts: Vec<Vec3> = a.iter().map(|x| x.pos).collect();
    let n = pts.len();
    let acc = f::position_accuracy(&pts, commanded);
    // GUM, linearised: u²(x̄) = S / n (type A: the scatter of the barycentre),
    // plus the registration's Δ when it was fitted on these points, plus
    // Var(x_c) from the calibrated model's covariance.
    let scatter = sample_cov(&pts) / n as f64;
    let cov_diff = scatter + registration.copied().unwrap_or_else(Mat3::zeros) + model.copied().unwrap_or_else(Mat3::zeros);
    let g = if acc.ap > 0.0 { acc.components / acc.ap } else { Vec3::zeros() };
    let along = |c: &Mat3| (g.transpose() * c * g)[0];
    let ap = Quoted::new(acc.ap, along(&cov_diff).max(0.0).sqrt());
    let cb = to_base * cov_diff * to_base.transpose();
    let comp = to_base * acc.components;
    let ap_xyz = [0, 1, 2].map(|k| Quoted::new(comp[k], cb[(k, k)].max(0.0).sqrt()));
    let budget = ApBudget {
        scatter_u: along(&scatter).max(0.0).sqrt(),
        tracker_u: tracker_cov(a).map(|c| along(&(c / n as f64)).max(0.0).sqrt()),
        registration_variance: registration.map(along),
        model_variance: model.map(along),
        not_propagated: Vec::new(),
    };
    (ap, ap_xyz, budget)
}

/// The tracker's mean covariance over the points (None: the noise is not known at every point).
fn tracker_cov(a: &[Attained]) -> Option<Mat3> {
    a.iter().all(|x| x.cov.is_some()).then(|| a.iter().map(|x| x.cov.expect("checked")).sum::<Mat3>() / a.len() as f64)
}

/// RP of one pose's attained positions with its Monte Carlo uncertainty
/// (mm): a property of the points alone, the same under every model.
pub fn rp_figure(a: &[Attained], o: &McOptions, seed: u64) -> RpFigure {
    let pts: Vec<Vec3> = a.iter().map(|x| x.pos).collect();
    let rep = f::position_repeatability(&pts).expect("two cycles (group)");
    let (u, interval95, trials, stable) = rp_monte_carlo(&pts, o, seed);
    let tracker_rp = tracker_cov(a).map(|c| noise_rp(&c, pts.len(), seed ^ 0x5eed, o.batch));
    RpFigure {
        value: rep.rp,
        l_mean: rep.l_mean,
        s_l: rep.s_l,
        u,
        expanded: 2.0 * u,
        interval95,
        mc_trials: trials,
        mc_stable: stable,
        tracker_rp,
        at_tracker_noise: tracker_rp.map(|t| interval95[0] <= t),
    }
}

/// RP of every measured (pose, target) of a run (mm, `rp[i][t]`; None: not
/// measured), each on its own seed: computed once and shared by the models
/// [`evaluate_all`] evaluates (the Monte Carlo is the evaluation's cost).
pub fn rp_figures(run: &Run, o: &McOptions) -> Vec<Vec<Option<RpFigure>>> {
    use rayon::prelude::*;
    let jobs: Vec<(usize, usize)> = (0..run.poses.len()).flat_map(|i| (0..run.targets.len()).map(move |t| (i, t))).collect();
    let figs: Vec<Option<RpFigure>> =
        jobs.par_iter().map(|&(i, t)| (!run.poses[i][t].is_empty()).then(|| rp_figure(&run.poses[i][t], o, rp_seed(o, i, t)))).collect();
    figs.chunks(run.targets.len().max(1)).map(|c| c.to_vec()).collect()
}

/// The Monte Carlo's seed of pose `i`, target `t`: the same figures on any number of threads.
fn rp_seed(o: &McOptions, i: usize, t: usize) -> u64 {
    o.seed ^ ((i as u64) << 32) ^ t as u64
}

/// The drift at pose `i` for target `t`: groups of `g` consecutive cycles in
/// measurement order (a trailing group of fewer than `g` cycles is left
/// out), AP and RP per group about `commanded`; None for fewer than two groups.
pub fn drift_groups(a: &[Attained], commanded: &Vec3, g: usize) -> Option<(Vec<DriftGroup>, f64, f64)> {
    let g = g.max(2);
    let mut by_order: Vec<&Attained> = a.iter().collect();
    by_order.sort_by(|x, y| x.order.total_cmp(&y.order));
    let groups: Vec<DriftGroup> = by_order
        .chunks_exact(g)
        .map(|c| {
            let pts: Vec<Vec3> = c.iter().map(|x| x.pos).collect();
            DriftGroup {
                cycles: [c[0].cycle, c[g - 1].cycle],
                order: [c[0].order, c[g - 1].order],
                ap: f::position_accuracy(&pts, commanded).ap,
                rp: f::position_repeatability(&pts).expect("g >= 2").rp,
            }
        })
        .collect();
    if groups.len() < 2 {
        return None;
    }
    let (first, last) = (groups[0], groups[groups.len() - 1]);
    Some((groups, (last.ap - first.ap).abs(), (last.rp - first.rp).abs()))
}

/// Evaluates a run under one model. `k`: mm per output length unit.
pub fn evaluate(run: &Run, cmd: &Commander, name: &str, commanded_from: &str, eo: &EvalOptions, k: f64) -> Result<ModelFigures> {
    evaluate_shared(run, cmd, name, commanded_from, eo, k, None)
}

/// [`evaluate`] with the run's RP figures already computed ([`rp_figures`]; None: computed here).
pub fn evaluate_shared(
    run: &Run,
    cmd: &Commander,
    name: &str,
    commanded_from: &str,
    eo: &EvalOptions,
    k: f64,
    rp: Option<&[Vec<Option<RpFigure>>]>,
) -> Result<ModelFigures> {
    let o = &eo.mc;
    let to_base = cmd.base_rotation();
    let frame = if to_base.is_some() { "base" } else { "tracker" };
    let rb = to_base.unwrap_or_else(Mat3::identity);
    let v3 = |v: &Vec3| [v.x / k, v.y / k, v.z / k];
    let mut commanded: Vec<Vec<Option<Vec3>>> = Vec::new();
    let mut jobs = Vec::new();
    for (i, per) in run.poses.iter().enumerate() {
        let q = &run.commanded_q[i];
        let mut row = Vec::new();
        for (t, a) in per.iter().enumerate() {
            let c = if a.is_empty() { None } else { cmd.predict(q, &run.targets[t]).filter(|c| c.iter().all(|v| v.is_finite())) };
            row.push(c);
            match c {
                Some(c) => jobs.push((i, t, c)),
                None if !a.is_empty() => {
                    return Err(Error::Unidentifiable(format!(
                        "the {name} model does not know target '{}' (pose P{})",
                        run.targets[t],
                        i + 1
                    )))
                }
                None => {}
            }
        }
        commanded.push(row);
    }
    let reg_terms = match cmd {
        Commander::Registered(r) => Some(registration_terms(run, r, &commanded).ok_or_else(|| {
            Error::Degenerate(format!(
                "the {name} model's registration is not determined by these poses (its normal matrix is singular): AP's uncertainty cannot be propagated"
            ))
        })?),
        _ => None,
    };
    let not_propagated: Vec<String> = match cmd {
        Commander::Calibrated(_, _, None) => vec![
            "the calibration's own uncertainty: the result holds no parameter covariance (closed-form method, or no identifiability section): the commanded position is taken as exact".into(),
        ],
        Commander::Calibrated(_, _, Some(mc)) => {
            let mut v = vec!["the result's registration (the base frame): it turns the components, not AP".to_string()];
            if !mc.left_out.is_empty() {
                v.push(format!(
                    "the covariance of the result's coordinates other than the axes and targets ({}): marginalised out, their share of x_c's uncertainty is not propagated",
                    mc.left_out.join(", ")
                ));
            }
            v
        }
        Commander::Nominal(_) => vec!["the registration's uncertainty: the registration is given, taken as exact".into()],
        Commander::Registered(_) => Vec::new(),
    };
    // every pose and target on its own seed: the same figures on any number of threads
    use rayon::prelude::*;
    let figures: Vec<_> = jobs
        .par_iter()
        .map(|&(i, t, c)| {
            let reg = reg_terms.as_ref().and_then(|r| r[i][t].as_ref());
            let model = match cmd {
                Commander::Calibrated(m, _, Some(mc)) => mc.prediction(m, &run.commanded_q[i], &run.targets[t]),
                _ => None,
            };
            let (ap, ap_xyz, budget) = ap_figures(&run.poses[i][t], &c, &rb, reg, model.as_ref());
            let rp = match rp.and_then(|r| r.get(i)?.get(t)?.clone()) {
                Some(r) => r,
                None => rp_figure(&run.poses[i][t], o, rp_seed(o, i, t)),
            };
            (i, t, c, (ap, ap_xyz, budget, rp))
        })
        .collect();
    let mut poses = Vec::new();
    for (i, t, c, (ap, ap_xyz, budget, rp)) in figures {
        {
            let a = &run.poses[i][t];
            let pts: Vec<Vec3> = a.iter().map(|x| x.pos).collect();
            poses.push(PoseFigures {
                pose: format!("P{}", i + 1),
                target: run.targets[t].clone(),
                cycles: a.len(),
                commanded: v3(&c),
                barycentre: v3(&f::barycentre(&pts)),
                ap: ap.scaled(k),
                ap_xyz: ap_xyz.map(|x| x.scaled(k)),
                ap_budget: ApBudget {
                    scatter_u: budget.scatter_u / k,
                    tracker_u: budget.tracker_u.map(|x| x / k),
                    registration_variance: budget.registration_variance.map(|x| x / (k * k)),
                    model_variance: budget.model_variance.map(|x| x / (k * k)),
                    not_propagated: not_propagated.clone(),
                },
                rp: RpFigure {
                    value: rp.value / k,
                    l_mean: rp.l_mean / k,
                    s_l: rp.s_l / k,
                    u: rp.u / k,
                    expanded: rp.expanded / k,
                    interval95: rp.interval95.map(|x| x / k),
                    tracker_rp: rp.tracker_rp.map(|x| x / k),
                    ..rp
                },
            });
        }
    }
    // orientation: the flange frame from every target seen in a cycle, when three or more fix it
    let mut orientation = Vec::new();
    for (i, per) in run.poses.iter().enumerate() {
        let seen: Vec<usize> = (0..run.targets.len()).filter(|&t| commanded[i][t].is_some()).collect();
        if seen.len() < 3 {
            continue;
        }
        let cyc: Vec<usize> =
            per[seen[0]].iter().map(|x| x.cycle).filter(|c| seen.iter().all(|&t| per[t].iter().any(|x| x.cycle == *c))).collect();
        let from: Vec<Vec3> = seen.iter().map(|&t| commanded[i][t].expect("seen")).collect();
        let mut ang = Vec::new();
        for c in &cyc {
            let to: Vec<Vec3> = seen.iter().map(|&t| per[t].iter().find(|x| x.cycle == *c).expect("cycle").pos).collect();
            let Some(r) = f::best_rotation(&from, &to, FRAME_REL) else { continue };
            ang.push(f::rpy(&(rb * r * rb.transpose())));
        }
        let Some(or) = f::orientation(&ang) else { continue };
        let n = ang.len() as f64;
        let ap = [0, 1, 2].map(|kk| Quoted::new(or.ap[kk].to_degrees(), (or.rp[kk] / 3.0).to_degrees() / n.sqrt()));
        orientation.push(OrientationFigures {
            pose: format!("P{}", i + 1),
            cycles: ang.len(),
            ap_abc_deg: ap.map(QuotedAngle::from),
            rp_abc_deg: or.rp.map(|x| x.to_degrees()),
        });
    }
    // distances: the standard's pair P2 → P4 (docs/iso9283.md §4), per target, paired by cycle
    let mut distances = Vec::new();
    for (from, i) in DISTANCE_POSES.iter().filter(|(a, b)| *a.max(b) < run.poses.len()).copied() {
        for t in 0..run.targets.len() {
            let (Some(c1), Some(c2)) = (commanded[from][t], commanded[i][t]) else { continue };
            let (mut p1, mut p2) = (Vec::new(), Vec::new());
            for x in &run.poses[from][t] {
                if let Some(y) = run.poses[i][t].iter().find(|y| y.cycle == x.cycle) {
                    p1.push(x.pos);
                    p2.push(y.pos);
                }
            }
            let Some(d) = f::distance(&p1, &p2, &c1, &c2) else { continue };
            let u = d.rd / 3.0 / (p1.len() as f64).sqrt();
            let comp = rb * d.components;
            distances.push(DistanceFigures {
                from: format!("P{}", from + 1),
                to: format!("P{}", i + 1),
                target: run.targets[t].clone(),
                cycles: p1.len(),
                commanded: d.commanded / k,
                ad: Quoted::new(d.ad, u).scaled(k),
                ad_xyz: [comp.x / k, comp.y / k, comp.z / k],
                rd: d.rd / k,
            });
        }
    }
    // drift at P1 per target, groups of consecutive cycles in measurement order
    let mut drift = Vec::new();
    for t in 0..run.targets.len() {
        let (Some(c), a) = (commanded[0][t], &run.poses[0][t]) else { continue };
        if let Some((groups, dap, drp)) = drift_groups(a, &c, eo.drift_cycles) {
            drift.push(DriftFigures {
                pose: "P1".into(),
                target: run.targets[t].clone(),
                group_cycles: eo.drift_cycles.max(2),
                groups: groups.into_iter().map(|g| DriftGroup { ap: g.ap / k, rp: g.rp / k, ..g }).collect(),
                dap: dap / k,
                drp: drp / k,
            });
        }
    }
    if poses.is_empty() {
        return Err(Error::Unidentifiable(format!("the {name} model predicts none of the measured targets")));
    }
    Ok(ModelFigures {
        model: name.into(),
        commanded_from: commanded_from.into(),
        frame: frame.into(),
        poses,
        orientation,
        distances,
        drift,
    })
}

/// The attained points in the base frame of `reg` (for drawing), per pose, target and cycle (mm).
pub fn attained_in_base(run: &Run, reg: &Registration) -> Vec<(usize, usize, usize, Vec3)> {
    let inv = reg.tracker_from_base.inverse();
    let mut out = Vec::new();
    for (i, per) in run.poses.iter().enumerate() {
        for (t, a) in per.iter().enumerate() {
            for x in a {
                out.push((i, t, x.cycle, (inv * Point3::from(x.pos)).coords));
            }
        }
    }
    out
}

/// The calibrated model for [`evaluate_all`]: the model and the result's registration (its base frame).
pub struct Calibrated<'a> {
    pub model: &'a Model,
    pub registration: Option<&'a Registration>,
    /// The result's covariance of the model's coordinates (None: the result holds none).
    pub covariance: Option<&'a ModelCovariance>,
}

/// The whole evaluation (`axcal iso9283 evaluate`, `axcal.iso9283_evaluate`):
/// the nominal model registered on these data at the commanded joint
/// values, and the calibrated one when given, side by side; the document
/// written as iso.json (docs/formats.md). Lengths in the robot's unit.
pub fn evaluate_all(
    robot: &Robot,
    ds: &Dataset,
    calibrated: Option<Calibrated>,
    commanded: Option<&[Vec<f64>]>,
    eo: &EvalOptions,
) -> Result<serde_json::Value> {
    let o = &eo.mc;
    let run = group(ds, robot, commanded)?;
    let k = robot.length_unit.to_mm();
    let qs: Vec<Vec<f64>> = ds.poses.iter().map(|p| run.commanded_q[parse_pose_id(&p.id).expect("grouped").0 - 1].clone()).collect();
    let mut models = Vec::new();
    let mut nominal_reg = None;
    // RP depends on the points alone: one Monte Carlo per (pose, target) for every model
    let rp = rp_figures(&run, o);
    if robot.nominal.is_some() {
        let reg = crate::calib::register_nominal_at(robot, ds, &qs).map_err(|e| ds.locate(e))?;
        let from = format!(
            "the robot file's nominal model at the commanded joint values, registered on these data (base transform and flange targets fitted to this run, RMS {:.4} {}): its AP excludes the part of the error a rigid placement absorbs",
            reg.rms / k,
            robot.length_unit.name()
        );
        models.push(evaluate_shared(&run, &Commander::Registered(&reg), "nominal", &from, eo, k, Some(&rp))?);
        nominal_reg = Some(reg);
    }
    if let Some(c) = &calibrated {
        let from = "the calibrated model (the result) at the commanded joint values, in its own tracker frame (the tracker must not have moved since the calibration)";
        models.push(evaluate_shared(
            &run,
            &Commander::Calibrated(c.model, c.registration, c.covariance),
            "calibrated",
            from,
            eo,
            k,
            Some(&rp),
        )?);
    }
    if models.is_empty() {
        return Err(Error::Options(
            "the robot file has no [[nominal]] model and no --result was given: nothing gives the commanded positions".into(),
        ));
    }
    let base = nominal_reg.as_ref().or(calibrated.as_ref().and_then(|c| c.registration));
    let attained_base = base.map(|r| {
        attained_in_base(&run, r)
            .into_iter()
            .map(|(i, t, c, p)| AttainedBase {
                pose: format!("P{}", i + 1),
                target: run.targets[t].clone(),
                cycle: c,
                base: [p.x / k, p.y / k, p.z / k],
            })
            .collect::<Vec<_>>()
    });
    let commanded_base = nominal_reg.as_ref().map(|r| {
        let inv = r.tracker_from_base.inverse();
        let mut v = Vec::new();
        for (i, q) in run.commanded_q.iter().enumerate() {
            for (t, name) in run.targets.iter().enumerate() {
                if run.poses[i][t].is_empty() {
                    continue;
                }
                if let Some(p) = r.predict_named(q, name) {
                    let b = (inv * Point3::from(p)).coords;
                    v.push(CommandedBase { pose: format!("P{}", i + 1), target: name.clone(), base: [b.x / k, b.y / k, b.z / k] });
                }
            }
        }
        v
    });
    let cycles = run.poses.iter().flatten().map(|a| a.len()).max().unwrap_or(0);
    let doc = Evaluation {
        axcal_version: env!("CARGO_PKG_VERSION").into(),
        kind: "iso9283".into(),
        standard: "ISO 9283:1998 (docs/iso9283.md)".into(),
        length_unit: robot.length_unit.name().into(),
        measurements: ds.source.display().to_string(),
        poses: run.poses.len(),
        cycles,
        targets: run.targets.clone(),
        uncertainty: UncertaintyMethods {
            coverage_factor: 2,
            ap: "GUM linearisation of ‖x̄ − x_c‖ (ap_budget per pose): the scatter of the barycentre S/n (type A: robot repeatability and the tracker's random noise; the tracker's noise model accounts for tracker_u of it, not added again), plus, for the nominal model registered on these data, the registration's covariance and its correlation with the barycentres (linearised registration estimator), plus, for the calibrated model, the result's covariance of its axes and targets propagated into x_c through the chain's Jacobian (model_variance)".into(),
            rp: "adaptive Monte Carlo (JCGM 101 §7.9): n points drawn from N(x̄, S) per trial, with the bootstrap bias correction for the sample covariance's shape (u² = 2 s² − v, v from resampled covariances), batches until u is stable to the stated digits".into(),
            mc: McSettings { seed: o.seed, batch: o.batch, max_batches: o.max_batches, digits: o.digits },
        },
        drift_cycles: eo.drift_cycles.max(2),
        models,
        attained_base,
        commanded_base,
    };
    serde_json::to_value(&doc).map_err(|e| Error::Options(format!("iso9283 evaluation: {e}")))
}
