//! Steps of the tracker's drift as candidates of `--terms auto`'s default
//! drift (issue #21 lesson 3: a step of 0.07 mm when the room's temperature
//! changed): a step in the data is found near its pose and kept, and the
//! held-out error falls; on long runs without drift (hundreds of poses,
//! smooth candidates up to 16 knot intervals, and the step scan) a drift is
//! kept in few runs, with the bound derived from the trial count.

use axcal::calib::terms_auto::AutoOptions;
use axcal::calib::{identify, Calibration, IdentifyOptions};
use axcal::sim::{presets, simulate, DriftShape, Noise, SimDrift, SimOptions, Simulation};

/// Noise per coordinate (mm).
const SIGMA: f64 = 0.01;

/// A run of the industrial arm (free poses with times, 2 targets, `SIGMA`),
/// the tracker drifting by a cubic warm-up `warmup` and `steps`.
fn sim(seed: u64, poses: usize, warmup: [f64; 6], steps: Vec<(f64, [f64; 6])>, validation: usize) -> Simulation {
    simulate(
        &presets::industrial6(),
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: SIGMA },
            readings: true,
            free_poses: poses,
            targets: 2,
            validation_poses: validation,
            drift: Some(SimDrift { centre: axcal::geom::Vec3::zeros(), warmup, shape: DriftShape::Cubic, steps }),
            ..Default::default()
        },
    )
}

/// `--terms auto` as the CLI runs it without `--drift` (the default drift, steps weighed).
fn by_default() -> IdentifyOptions {
    IdentifyOptions { auto_terms: Some(AutoOptions::default()), ..Default::default() }
}

/// `--terms auto --drift auto`: the smooth drift's candidates alone (no step
/// is weighed: what the default weighed before the step candidates).
fn smooth_only() -> IdentifyOptions {
    IdentifyOptions {
        auto_terms: Some(AutoOptions::default()),
        drift: Some(axcal::calib::drift::DriftOptions::default()),
        ..Default::default()
    }
}

/// The selection's candidate labels.
fn labels(cal: &Calibration) -> Vec<String> {
    cal.terms.as_ref().and_then(|t| t.selection.as_ref()).map_or(vec![], |s| s.candidates.iter().map(|c| c.label.clone()).collect())
}

/// Mean held-out point error on the validation poses (each at its time: the drift there).
fn validation_mean(s: &Simulation, cal: &Calibration) -> f64 {
    let file = axcal::formats::result_file(cal, s.robot.length_unit, 0.5, false).unwrap();
    axcal::calib::verify(&file.model_for(&s.robot).unwrap(), None, &s.validation).unwrap().after.mean
}

/// Mean norm of an isotropic 3-D Gaussian error of σ per coordinate: 2√(2/π)·σ.
fn norm_mean(sigma: f64) -> f64 {
    2.0 * (2.0 / std::f64::consts::PI).sqrt() * sigma
}

/// A step of 0.07 mm (translation (0.04, −0.04, 0.04)) before pose 230 of
/// 400, beside a cubic warm-up of 0.1 mm and 30 µrad over the run, 0.01 mm
/// noise: `--terms auto` without `--drift` keeps a drift with one step,
/// found within 2 poses of pose 230 (a 0.07 mm step moves 2 targets by 7σ:
/// misplacing it by one pose costs the fit ~100 in χ²), sized within 0.02
/// mm of 0.07, named in `terms.model` (`drift:L+step@T`) and in the drift's
/// steps; the held-out error (100 validation poses spread over the run)
/// is at most 1.25 × the noise's norm 2√(2/π)·σ = 0.020 mm (the right
/// model's error is the noise's norm plus a few % of prediction error) and
/// below the smooth drift's alone (`--drift auto`, no step weighed), which
/// cannot follow the step. Fails without the step candidates (no step kept).
#[test]
fn a_step_is_found_at_its_pose_and_the_held_out_error_falls() {
    let step = [0.04, -0.04, 0.04, 0.0, 0.0, 0.0];
    let s = sim(21_000, 400, [0.06, -0.05, 0.06, 20e-6, -10e-6, 20e-6], vec![(230.0, step)], 100);
    let with = identify(&s.robot, &s.dataset, &by_default()).unwrap();
    let smooth = identify(&s.robot, &s.dataset, &smooth_only()).unwrap();
    let model = with.terms.as_ref().and_then(|t| t.model.clone()).unwrap_or_default();
    let d = with.drift.as_ref().expect("a drift is kept");
    let (a, b) = (validation_mean(&s, &with), validation_mean(&s, &smooth));
    println!("model {model}; steps {:?}; held out {a:.4} mm, smooth drift alone {b:.4} mm", d.detected);
    assert!(labels(&smooth).iter().all(|l| !l.contains("step")), "--drift auto weighs no step");
    assert_eq!(d.detected.len(), 1, "one step kept: {:?}", d.detected);
    let t = d.detected[0].time;
    assert!((t - 230.0).abs() <= 2.0, "the step at pose {t}, not within 2 of 230");
    let size = (step[0] * step[0] + step[1] * step[1] + step[2] * step[2]).sqrt();
    assert!((d.detected[0].translation - size).abs() < 0.02, "step size {} vs {size:.4}", d.detected[0].translation);
    assert!(model.contains(&format!("+step@{t}")), "terms.model names the step: {model}");
    assert!(d.basis.segments.iter().any(|g| g.start == t), "the step starts a segment");
    assert!(a <= 1.25 * norm_mean(SIGMA), "held out {a:.4} mm above 1.25 × {:.4}", norm_mean(SIGMA));
    assert!(a < b, "the step lowers the held-out error: {a:.4} vs {b:.4}");
}

/// No drift, a time on every pose, 400 poses (the smooth drift's
/// candidates 1, 2, 4, 8 and 16 knot intervals, each interval keeping 20
/// poses; the step scan at every selection step): over `TRIALS` runs the
/// smooth candidates are weighed in every one (a test of a candidate never
/// offered would pass vacuously; the count of runs where a step was
/// offered, the scan's 1 % false alarm, is printed), and a drift (smooth or
/// with steps) is kept in at most `KEPT` of them. Bound: the selection's
/// rule for a drift is a fall of its CV error above 2 standard errors
/// (one-sided 2.3 % under normality), then the nested cross-validation's
/// gain above 1 SE; a rule that keeps a drift of no use with probability
/// 0.02 per run fails this with P(Bin(50, 0.02) ≥ 4) ≈ 1.8 %, one at 0.15
/// passes with P(Bin(50, 0.15) ≤ 3) ≈ 4.6 %, one at 0.20 with 0.6 %.
/// ~0.6 s of CPU per run.
#[test]
fn no_drift_on_a_long_run_is_kept_out() {
    use rayon::prelude::*;
    const TRIALS: u64 = 50;
    const KEPT: usize = 3;
    let res: Vec<(bool, bool, bool)> = (0..TRIALS)
        .into_par_iter()
        .map(|k| {
            let s = sim(22_000 + k, 400, [0.0; 6], vec![], 0);
            let cal = identify(&s.robot, &s.dataset, &by_default()).unwrap();
            let l = labels(&cal);
            let smooth = [1, 2, 4, 8, 16].iter().all(|n| l.contains(&format!("drift:{n}")));
            (smooth, l.iter().any(|x| x.contains("+step@")), cal.drift.is_some())
        })
        .collect();
    let (w, st, kept) = (res.iter().filter(|r| r.0).count(), res.iter().filter(|r| r.1).count(), res.iter().filter(|r| r.2).count());
    println!("no drift, 400 poses: smooth 1..16 weighed in {w}/{TRIALS}, a step offered in {st}, a drift kept in {kept}");
    assert_eq!(w as u64, TRIALS, "the smooth candidates 1..16 intervals are weighed in every run");
    assert!(kept <= KEPT, "a drift of no use kept in {kept}/{TRIALS}");
}

/// A smooth drift and no step (a cubic warm-up of 0.1 mm and 30 µrad over
/// 300 poses): the scan at the geometric fit sees the warm-up as a step, so
/// a step candidate is offered in every run (checked: else this passes
/// vacuously), and it must not be kept, the smooth drift carrying the
/// warm-up; over `TRIALS` runs a step is kept in at most `KEPT` and a drift
/// in every one. Bound: a step is kept only when it beats the smooth drift
/// of its step by more than the paired standard error (and, once a smooth
/// drift is in, only past the scan's 1 % threshold), then the nested CV;
/// a rule that keeps a needless step with probability 0.02 per run fails
/// this with P(Bin(30, 0.02) ≥ 3) ≈ 2.2 %, one at 0.20 passes with
/// P(Bin(30, 0.20) ≤ 2) ≈ 4.4 %.
#[test]
fn a_smooth_drift_keeps_no_step() {
    use rayon::prelude::*;
    const TRIALS: u64 = 30;
    const KEPT: usize = 2;
    let res: Vec<(bool, bool, bool)> = (0..TRIALS)
        .into_par_iter()
        .map(|k| {
            let s = sim(23_000 + k, 300, [0.06, -0.05, 0.06, 20e-6, -10e-6, 20e-6], vec![], 0);
            let cal = identify(&s.robot, &s.dataset, &by_default()).unwrap();
            let offered = labels(&cal).iter().any(|x| x.contains("+step@"));
            let step = cal.drift.as_ref().is_some_and(|d| !d.detected.is_empty());
            (offered, cal.drift.is_some(), step)
        })
        .collect();
    let count = |f: fn(&(bool, bool, bool)) -> bool| res.iter().filter(|r| f(r)).count();
    let (offered, drift, step) = (count(|r| r.0), count(|r| r.1), count(|r| r.2));
    println!("smooth drift, 300 poses: a step offered in {offered}/{TRIALS}, a drift kept in {drift}, a step kept in {step}");
    assert_eq!(offered as u64, TRIALS, "a step candidate is weighed in every run");
    assert_eq!(drift as u64, TRIALS, "the true drift is kept in every run");
    assert!(step <= KEPT, "a needless step kept in {step}/{TRIALS}");
}
