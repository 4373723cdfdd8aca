//! `axcal plan` as one library call, shared by the CLI and the Python
//! module: the request as the command line's options spell it, checked
//! where it enters; out come the plan file's text, the summary JSON and the
//! printed report, so every front end gives the same bytes. The design
//! itself is [`crate::plan`]'s; here are its files (`output.rs`: the plan
//! CSV through the one measurement writer, the summary, the report text).

mod output;

use crate::calib::Robot;
use crate::error::{Error, Result};
use crate::limits::{check_count, MAX_PLAN_POSES, MAX_PLAN_SEARCH, MAX_PLAN_WORK, MAX_SIM_POSES};
use crate::plan::search::{plan, total_travel, PlanOptions};
use crate::plan::{predict, Criterion, Mode, Region, Setup};
use output::{plan_csv, prediction_json, prediction_text};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// The options of `axcal plan`, in its words (file units, degrees).
#[derive(Clone, Debug)]
pub struct PlanRequest {
    pub mode: Mode,
    /// Poses in all; `None`: 20 per joint.
    pub budget: Option<usize>,
    pub criterion: Criterion,
    pub seed: u64,
    /// `limits` or `JOINT=MIN:MAX,...` (file units).
    pub validation_region: String,
    pub validation_poses: usize,
    /// Nelder–Mead iterations per continuous refinement.
    pub iterations: usize,
    /// Random admissible homes tried by the greedy start.
    pub candidates: usize,
    /// The plan file's name, recorded in the summary.
    pub plan_file: Option<String>,
}

impl Default for PlanRequest {
    fn default() -> Self {
        PlanRequest {
            mode: Mode::Sweeps,
            budget: None,
            criterion: Criterion::I,
            seed: 1,
            validation_region: "limits".into(),
            validation_poses: 200,
            iterations: 150,
            candidates: 32,
            plan_file: None,
        }
    }
}

/// What a plan gives: the plan file (CSV text), its summary and the report.
#[derive(Clone, Debug)]
pub struct PlanRun {
    pub csv: String,
    pub summary: serde_json::Value,
    pub text: String,
}

/// The validation region of `spec` (`limits` or per-joint intervals in file units).
pub fn region(spec: &str, setup: &Setup, poses: usize, seed: u64) -> Result<Region> {
    let mut bounds = setup.limits.clone();
    let s = setup.robot.length_unit.to_mm();
    if spec.trim() != "limits" {
        for part in spec.split(',') {
            let bad = || Error::Options(format!("--validation-region '{spec}': use \"limits\" or JOINT=MIN:MAX,... (got '{part}')"));
            let (j, r) = part.split_once('=').ok_or_else(bad)?;
            let (a, b) = r.split_once(':').ok_or_else(bad)?;
            let j: usize = j.trim().parse().map_err(|_| bad())?;
            let (a, b): (f64, f64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
            if j < 1 || j > setup.joints() || !(a.is_finite() && b.is_finite() && a <= b) {
                return Err(bad());
            }
            let k = setup.robot.joints[j - 1];
            bounds[j - 1] = (k.value_from_file(a, s), k.value_from_file(b, s));
        }
    }
    if poses == 0 {
        return Err(Error::Options("--validation-poses must be at least 1".into()));
    }
    Ok(Region { bounds, poses, seed })
}

/// Nelder–Mead evaluations counted per iteration: a reflection and, most
/// often, an expansion or a contraction (1.6 an iteration measured at the
/// defaults, industrial6; a rare shrink takes one a variable).
const NM_EVALUATIONS_PER_ITERATION: f64 = 2.0;

/// The search's work before it starts, in point evaluations (one target's
/// position and Jacobian at one configuration, 4-7 µs with the designs'
/// construction: [`MAX_PLAN_WORK`]): each
/// random home and Nelder–Mead evaluation is a design of the proxy's
/// poses (at most [`crate::plan::search::PROXY`] a sweep) at every target,
/// plus, under the I-criterion without readings (each design at its own
/// home), the validation moment over every validation pose and target
/// (with readings the reference is fixed and the moment is formed once;
/// the D-criterion needs none); the moment and the predicted figures of
/// the plan and its baseline once more. The full-size evaluations (pose
/// exchange, the free poses' pool, the tour) grow with `--budget` alone,
/// bounded by [`MAX_PLAN_POSES`].
pub fn plan_work(setup: &Setup, req: &PlanRequest, budget: usize) -> f64 {
    let t = setup.targets_zero.len().max(1) as f64;
    let v = req.validation_poses as f64;
    let proxy: usize = crate::plan::search::split(budget, setup.joints()).iter().map(|&k| k.min(crate::plan::search::PROXY)).sum();
    let moment = if req.criterion == Criterion::I && req.mode == Mode::Sweeps { v } else { 0.0 };
    let evaluations = req.candidates as f64 + NM_EVALUATIONS_PER_ITERATION * req.iterations as f64 + 1.0;
    evaluations * t * (proxy as f64 + moment) + 3.0 * t * v
}

/// Plans the poses for `robot` (read from `robot_path`, named in errors).
pub fn run(robot: &Robot, robot_path: &Path, req: &PlanRequest) -> Result<PlanRun> {
    let (mode, criterion) = (req.mode, req.criterion);
    let setup = Setup::new(robot, robot_path)?;
    let n = setup.joints();
    let opt = |r: std::result::Result<usize, String>| r.map_err(Error::Options);
    let budget = opt(check_count(req.budget.unwrap_or(20 * n), (1, MAX_PLAN_POSES), "--budget"))?;
    opt(check_count(req.validation_poses, (1, MAX_SIM_POSES), "--validation-poses"))?;
    opt(check_count(req.iterations, (0, MAX_PLAN_SEARCH), "--iterations"))?;
    opt(check_count(req.candidates, (1, MAX_PLAN_SEARCH), "--candidates"))?;
    // The search's work, bounded before it starts (each option within its
    // own range, their product was not: `--candidates 1000000` ran for half
    // an hour): plan_work counts what each evaluation really costs.
    let work = plan_work(&setup, req, budget);
    if work > MAX_PLAN_WORK {
        return Err(Error::Options(format!(
            "--candidates {} + --iterations {} with --validation-poses {}, --criterion {}, --mode {} and {} targets: {} point evaluations, at most {} (limits::MAX_PLAN_WORK, about {} s of CPU); use fewer candidates, iterations or validation poses",
            req.candidates,
            req.iterations,
            req.validation_poses,
            criterion.name(),
            mode.name(),
            setup.targets_zero.len(),
            crate::limits::show(work),
            crate::limits::show(MAX_PLAN_WORK),
            crate::limits::PLAN_WORK_SECONDS
        )));
    }
    let reg = region(&req.validation_region, &setup, req.validation_poses, req.seed)?;
    let samples = reg.sample();
    let t0 = Instant::now();
    let p = plan(
        &setup,
        &PlanOptions {
            mode,
            budget,
            criterion,
            seed: req.seed,
            region: samples.clone(),
            iterations: req.iterations,
            candidates: req.candidates,
        },
    )?;
    let seconds = t0.elapsed().as_secs_f64();
    let pred = predict(&setup, &p.design, &samples);
    let base = predict(&setup, &p.baseline, &samples);
    let s = robot.length_unit.to_mm();
    let to_file = |q: &[f64]| -> Vec<f64> { q.iter().zip(&robot.joints).map(|(v, k)| k.value_to_file(*v, s)).collect() };
    let home_note = if mode == Mode::Sweeps {
        format!(
            "\nwithout readings: set the robot file's home_q = {:?} (the plan's home) and measure without q columns",
            to_file(&p.design.reference)
        )
    } else {
        String::new()
    };
    let comment = format!(
        "axcal plan --mode {} --budget {budget} --criterion {} --seed {} (robot '{}')\nx, y, z: predicted at the nominal model in the robot's base frame ({}); q: joint values to command{home_note}",
        mode.name(),
        criterion.name(),
        req.seed,
        robot.name,
        robot.length_unit.name()
    );
    let start: Vec<f64> = (0..n).map(|j| robot.home_q[j].clamp(setup.limits[j].0, setup.limits[j].1)).collect();
    let gain = |x: f64, b: f64| if x.is_finite() && b.is_finite() && b > 0.0 { json!(1.0 - x / b) } else { serde_json::Value::Null };
    let summary = json!({
        "axcal_version": env!("CARGO_PKG_VERSION"),
        "length_unit": robot.length_unit.name(),
        "mode": mode.name(),
        "criterion": criterion.name(),
        "budget": budget,
        "seed": req.seed,
        "plan_file": req.plan_file,
        "home_q": to_file(&p.design.reference),
        "validation_region": {"bounds": reg.bounds.iter().zip(&robot.joints).map(|(b, k)| [k.value_to_file(b.0, s), k.value_to_file(b.1, s)]).collect::<Vec<_>>(), "poses": reg.poses},
        "travel_rad": total_travel(&setup, &p.design, &start),
        "predicted": prediction_json(&setup, &pred),
        "baseline": prediction_json(&setup, &base),
        "gain": {"validation_rms": gain(pred.validation_rms, base.validation_rms), "validation_p95": gain(pred.validation_p95, base.validation_p95)},
        "search": {"evaluations": p.evaluations, "seconds": seconds},
    });
    let mut text = prediction_text(&setup, &format!("plan ({})", mode.name()), &pred);
    text += &prediction_text(&setup, "baseline (evenly spaced sweeps over the limits)", &base);
    if pred.validation_rms.is_finite() && base.validation_rms.is_finite() {
        text +=
            &format!("gain: validation RMS {:.1} % lower than the baseline\n", 100.0 * (1.0 - pred.validation_rms / base.validation_rms));
    }
    if mode == Mode::Sweeps {
        text += &format!("home_q for the robot file (the plan's home): {:?}\n", to_file(&p.design.reference));
    }
    Ok(PlanRun { csv: plan_csv(&setup, &p.design, &comment), summary, text })
}
