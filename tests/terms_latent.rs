//! `--terms auto` weighing the latent joint angles (issue #21 item 1 with
//! item 3): where the file has commanded columns and the selection chose a
//! `commanded` blend, the nested cross-validation's outer folds fit the
//! selection's model again with latent angles and predict their poses as
//! verify does (readings and commands); the latent model is kept when its
//! paired gain exceeds LATENT_GAIN_SE standard errors. Scored against the
//! held-out error measured on independent validation poses of the same
//! simulated robot (never the engine against itself).
//!
//! Reading and command are made independent about the true angle here:
//! `simulate --reading-noise-arcsec S` gives q = plan + N(0, S), c = plan
//! and a true angle that follows the command (the plan); the test adds
//! its own seeded N(0, S_c) to every command (calibration and validation
//! alike), so neither source is the truth. That is where the latent model
//! can gain over the blend: the blend's prediction `q + w (c − q)` is the
//! latent model's too, but the latent fit ties each pose's angles to its
//! points, so its geometry is not fitted through the angle noise.
use axcal::calib::terms_auto::{AutoOptions, LatentCandidate};
use axcal::calib::{identify, verify, Calibration, Dataset, IdentifyOptions};
use axcal::formats::result_file;
use axcal::sim::{presets, simulate, Noise, SimOptions};
use rand::rngs::ChaCha8Rng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

const ARCSEC: f64 = std::f64::consts::PI / (180.0 * 3600.0);

/// Adds N(0, s) to every revolute joint's command of `ds` (a seeded stream).
fn noisy_commands(ds: &mut Dataset, s: f64, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Normal::new(0.0, s).unwrap();
    for c in ds.commanded.as_mut().expect("commanded columns").iter_mut() {
        c.iter_mut().for_each(|v| *v += g.sample(&mut rng));
    }
}

/// Swaps readings and commands: the reading is then the true angle and
/// the command carries the noise (no reading noise).
fn exact_readings(ds: &mut Dataset) {
    let c = ds.commanded.as_mut().expect("commanded columns");
    for (p, cp) in ds.poses.iter_mut().zip(c.iter_mut()) {
        let q = p.q.as_mut().expect("readings");
        std::mem::swap(q, cp);
    }
}

struct Trial {
    /// True held-out mean point error of auto, of the geometric model, and
    /// of auto with the latent angles not weighed (its blends alone; NaN where not run).
    auto: f64,
    geometric: f64,
    blend: f64,
    /// The nested CV's expected held-out error of the model returned.
    expected: f64,
    latent: bool,
}

/// One simulated dataset (ur-like arm, `poses` free poses, 3 targets,
/// 0.005 mm, reading noise `sq`, command noise `sc` added here; `swap`:
/// readings exact, commands noisy), identified with `--terms auto` and
/// with the geometric model, both verified on 300 fresh poses.
fn trial(seed: u64, poses: usize, sq: f64, sc: f64, swap: bool, blend: bool) -> Trial {
    let robot = presets::ur_like();
    let mut s = simulate(
        &robot,
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: 0.005 },
            readings: true,
            free_poses: poses,
            targets: 3,
            validation_poses: 300,
            reading_noise: sq,
            ..Default::default()
        },
    );
    if sc > 0.0 {
        noisy_commands(&mut s.dataset, sc, seed ^ 0xC0DE);
        noisy_commands(&mut s.validation, sc, seed ^ 0xBEEF);
    }
    if swap {
        exact_readings(&mut s.dataset);
        exact_readings(&mut s.validation);
    }
    let held_out = |cal: &Calibration| {
        let file = result_file(cal, s.robot.length_unit, 0.5, false).unwrap();
        verify(&file.model_for(&s.robot).unwrap(), None, &s.validation).unwrap().after.mean
    };
    let opts = IdentifyOptions { auto_terms: Some(AutoOptions { curves: false, ..AutoOptions::default() }), ..Default::default() };
    let auto = identify(&s.robot, &s.dataset, &opts).unwrap();
    let geo = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
    let nested = auto.terms.as_ref().and_then(|t| t.selection.as_ref()).and_then(|s| s.nested.clone()).expect("nested CV ran");
    let latent = auto.joint_angles.is_some();
    assert_eq!(latent, nested.latent_chosen(), "seed {seed}: the model returned carries the latent angles the nested CV chose");
    let blend = if blend {
        let off = AutoOptions { curves: false, latent: LatentCandidate::Off, ..AutoOptions::default() };
        held_out(&identify(&s.robot, &s.dataset, &IdentifyOptions { auto_terms: Some(off), ..Default::default() }).unwrap())
    } else {
        f64::NAN
    };
    Trial { auto: held_out(&auto), geometric: held_out(&geo), blend, expected: nested.expected().0, latent }
}

/// Reading noise and command noise of 40″ each (the true angle between
/// them), 60 poses with 3 targets at 0.005 mm: the angle noise, about
/// 0.15 mm at the arm's reach, is 30 times the tracker's, so the blend's
/// geometry is fitted through it and the latent fit's is not.
///
/// - auto keeps the latent angles in at least 6 of 10 trials (measured:
///   10 of 10), and its true held-out error is below that of auto with
///   the latent angles not weighed (the blends alone) by more than twice
///   the paired difference's standard error over the trials;
/// - auto's true held-out error is below the geometric model's in every
///   trial (the blends alone halve it);
/// - the nested-CV estimate is within ±20 % of the true held-out error on
///   average over the trials (the promise on real data; 300 fresh
///   poses give the true error to about 2 %).
#[test]
fn auto_keeps_latent_angles_where_reading_and_command_are_both_noisy() {
    let trials: Vec<Trial> = (0..10u64).into_par_iter().map(|k| trial(71_000 + k, 60, 40.0 * ARCSEC, 40.0 * ARCSEC, false, true)).collect();
    let chosen = trials.iter().filter(|t| t.latent).count();
    let ratio = trials.iter().map(|t| t.expected / t.auto).sum::<f64>() / trials.len() as f64;
    for (k, t) in trials.iter().enumerate() {
        println!(
            "seed {}: latent {} auto {:.4} (blends alone {:.4}) geometric {:.4} expected {:.4} mm",
            71_000 + k,
            t.latent,
            t.auto,
            t.blend,
            t.geometric,
            t.expected
        );
    }
    // the latent model's gain over the blends, paired per trial, and its standard error over the trials
    let d: Vec<f64> = trials.iter().map(|t| t.blend - t.auto).collect();
    let dm = d.iter().sum::<f64>() / d.len() as f64;
    let dse = (d.iter().map(|x| (x - dm).powi(2)).sum::<f64>() / (d.len() - 1) as f64 / d.len() as f64).sqrt();
    println!(
        "latent kept in {chosen}/10; nested estimate / true held-out {ratio:.3} on average; blends alone − auto {dm:.4} ± {dse:.4} mm"
    );
    for t in &trials {
        assert!(t.auto < t.geometric, "auto {:.4} not below geometric {:.4}", t.auto, t.geometric);
    }
    assert!(chosen >= 6, "the latent angles kept in only {chosen}/10");
    // kept because they predict better: auto's true held-out error below the blends' alone, by more than 2 SE over the trials
    assert!(dm > 2.0 * dse, "auto with latent angles gains {dm:.4} ± {dse:.4} mm over the blends alone on fresh poses");
    assert!((0.8..=1.2).contains(&ratio), "nested estimate / true held-out error {ratio:.3} on average");
}

/// Readings exact (the true angle), commands noisy by 40″: the commands
/// explain no reading noise, so the latent angles must be left out in
/// ≥ 95 % of the trials: at most 1 of 40. A rule that keeps them with
/// probability p per trial fails that with probability 1 − P(Bin(40, p) ≤
/// 1): 6 % at p = 0.01 (the 2-SE rule's one-sided 2.3 %, behind the
/// selection's own false-add rate for the blend the latent fit needs),
/// while a rule at p = 0.1 passes it with 8 %. And auto is never worse
/// than the geometric model by more than 2 %.
#[test]
fn auto_leaves_latent_angles_out_without_reading_noise() {
    let trials: Vec<Trial> = (0..40u64).into_par_iter().map(|k| trial(72_000 + k, 40, 40.0 * ARCSEC, 0.0, true, false)).collect();
    let chosen = trials.iter().filter(|t| t.latent).count();
    println!("without reading noise the latent angles kept in {chosen}/40");
    assert!(chosen <= 1, "latent angles kept in {chosen}/40 trials without reading noise");
    for t in &trials {
        assert!(t.auto <= 1.02 * t.geometric, "auto {:.4} worse than geometric {:.4}", t.auto, t.geometric);
    }
}

/// `--terms auto --joint-angles latent`: the latent angles asked for are in
/// the model whatever their gain, the blends are no candidates (before
/// this session a chosen blend made the latent fit refuse), and the
/// nested CV's expected error is the latent model's, scored on its outer
/// folds, within ±20 % of the true held-out error of that very model on
/// fresh poses (one trial: 300 poses give it to about 2 %; the fold
/// estimate's own spread on 60 poses is about 6 %).
#[test]
fn auto_with_latent_asked_scores_the_latent_model() {
    let robot = presets::ur_like();
    let mut s = simulate(
        &robot,
        &SimOptions {
            seed: 73_001,
            noise: Noise::Isotropic { sigma: 0.005 },
            readings: true,
            free_poses: 60,
            targets: 3,
            validation_poses: 300,
            reading_noise: 40.0 * ARCSEC,
            ..Default::default()
        },
    );
    noisy_commands(&mut s.dataset, 40.0 * ARCSEC, 1);
    noisy_commands(&mut s.validation, 40.0 * ARCSEC, 2);
    let opts =
        IdentifyOptions { auto_terms: Some(AutoOptions { curves: false, ..AutoOptions::default() }), latent: true, ..Default::default() };
    let cal = identify(&s.robot, &s.dataset, &opts).unwrap();
    let t = cal.terms.as_ref().unwrap();
    let nested = t.selection.as_ref().and_then(|s| s.nested.clone()).unwrap();
    let l = nested.latent.clone().expect("the latent model scored");
    assert!(l.forced && l.chosen && cal.joint_angles.is_some());
    assert!(
        (0..6).all(|j| !t.set.of(j).contains(&axcal::calib::TermKind::Commanded)),
        "no blends beside the latent angles: {}",
        t.set.describe()
    );
    let file = result_file(&cal, s.robot.length_unit, 0.5, false).unwrap();
    let true_mean = verify(&file.model_for(&s.robot).unwrap(), None, &s.validation).unwrap().after.mean;
    println!("forced latent: expected {:.4} ± {:.4} mm, true {true_mean:.4} mm", l.mean, l.se);
    assert_eq!(nested.expected().0, l.mean);
    assert!((l.mean / true_mean - 1.0).abs() <= 0.2, "expected {:.4} vs true {true_mean:.4}", l.mean);
}

/// The latent model's gain must be material, not only significant
/// (terms_nested::LATENT_MIN_GAIN): 700 poses, one target, 0.01 mm, 20″
/// reading noise and exact commands. The blend then predicts as the latent
/// model does (w = 1 where the command is exact) and the latent angles gain
/// a fraction of a per cent, beyond 2 SE (docs/benchmarks.md measured
/// 4.5e-5 ± 2.0e-5 mm, 0.28 %: main kept them, doubling the fit's cost).
/// Asserted: the gain is below 1 % of auto's error; the latent angles are
/// not returned, the blends are, the decision is the rule's own
/// ([`latent_gain_kept`] of the figures identify recorded), and the
/// expected error printed is auto's.
///
/// Not asserted (it was, and made the test fragile): that the gain is
/// above 2 SE, i.e. that the size rule and not the significance rule is
/// what decides. Measured 2.25 SE at seed 41: an estimate 12 % from its
/// bound, which any change of the fits' numerics or of what the outer
/// folds score moves (session 15 scores the full fit's outliers too).
/// Which rule decided is printed; both sides of both bounds are checked
/// on the rule itself by terms_nested's unit test
/// `latent_gain_needs_both_significance_and_size`.
#[test]
fn auto_leaves_out_latent_angles_whose_gain_is_significant_but_immaterial() {
    use axcal::calib::terms_nested::{latent_gain_kept, LATENT_GAIN_SE, LATENT_MIN_GAIN};
    let s = simulate(
        &presets::ur_like(),
        &SimOptions {
            seed: 41,
            noise: Noise::Isotropic { sigma: 0.01 },
            readings: true,
            free_poses: 700,
            targets: 1,
            reading_noise: 20.0 * ARCSEC,
            ..Default::default()
        },
    );
    let opts = IdentifyOptions { auto_terms: Some(AutoOptions { curves: false, ..AutoOptions::default() }), ..Default::default() };
    let cal = identify(&s.robot, &s.dataset, &opts).unwrap();
    let t = cal.terms.as_ref().unwrap();
    let n = t.selection.as_ref().and_then(|s| s.nested.clone()).expect("nested CV ran");
    let l = n.latent.clone().expect("the latent model weighed (the selection chose blends)");
    println!(
        "latent gain {:.3e} ± {:.3e} mm over auto {:.4} mm ({:.2} SE, {:.3} %)",
        l.gain,
        l.gain_se,
        n.auto_mean,
        l.gain / l.gain_se,
        100.0 * l.gain / n.auto_mean
    );
    println!(
        "decided by the {} rule",
        if l.gain > LATENT_GAIN_SE * l.gain_se { "size" } else { "significance (the size rule untested by this seed)" }
    );
    let other = if n.kept_geometric { n.geometric_mean } else { n.auto_mean };
    assert_eq!(l.chosen, latent_gain_kept(l.gain, l.gain_se, other), "the decision is the rule's");
    assert!(l.gain < LATENT_MIN_GAIN * n.auto_mean, "the gain {:.3e} is material ({:.4} mm)", l.gain, n.auto_mean);
    assert!(!l.chosen && cal.joint_angles.is_none(), "latent angles returned on an immaterial gain");
    assert!((0..6).any(|j| t.set.of(j).contains(&axcal::calib::TermKind::Commanded)), "the blends returned: {}", t.set.describe());
    assert_eq!(n.expected(), (n.auto_mean, n.auto_se));
}
