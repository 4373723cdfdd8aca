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
use axcal::calib::terms_auto::AutoOptions;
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
    /// True held-out mean point error of auto, of the geometric model, and of the blends alone.
    auto: f64,
    geometric: f64,
    /// The nested CV's expected held-out error of the model returned.
    expected: f64,
    latent: bool,
}

/// One simulated dataset (ur-like arm, `poses` free poses, 3 targets,
/// 0.005 mm, reading noise `sq`, command noise `sc` added here; `swap`:
/// readings exact, commands noisy), identified with `--terms auto` and
/// with the geometric model, both verified on 300 fresh poses.
fn trial(seed: u64, poses: usize, sq: f64, sc: f64, swap: bool) -> Trial {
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
    Trial { auto: held_out(&auto), geometric: held_out(&geo), expected: nested.expected().0, latent }
}

/// Reading noise and command noise of 40″ each (the true angle between
/// them), 60 poses with 3 targets at 0.005 mm: the angle noise, about
/// 0.15 mm at the arm's reach, is 30 times the tracker's, so the blend's
/// geometry is fitted through it and the latent fit's is not.
///
/// - auto keeps the latent angles in at least 6 of 10 trials (measured
///   beforehand: chosen where its fold gain exceeds 2 SE);
/// - auto's true held-out error is below the geometric model's in every
///   trial (the blends alone halve it);
/// - the nested-CV estimate is within ±20 % of the true held-out error on
///   average over the trials (the promise on real data; 300 fresh
///   poses give the true error to about 2 %).
#[test]
fn auto_keeps_latent_angles_where_reading_and_command_are_both_noisy() {
    let trials: Vec<Trial> = (0..10u64).into_par_iter().map(|k| trial(71_000 + k, 60, 40.0 * ARCSEC, 40.0 * ARCSEC, false)).collect();
    let chosen = trials.iter().filter(|t| t.latent).count();
    let ratio = trials.iter().map(|t| t.expected / t.auto).sum::<f64>() / trials.len() as f64;
    for (k, t) in trials.iter().enumerate() {
        println!("seed {}: latent {} auto {:.4} geometric {:.4} expected {:.4} mm", 71_000 + k, t.latent, t.auto, t.geometric, t.expected);
    }
    println!("latent kept in {chosen}/10; nested estimate / true held-out {ratio:.3} on average");
    for t in &trials {
        assert!(t.auto < t.geometric, "auto {:.4} not below geometric {:.4}", t.auto, t.geometric);
    }
    assert!(chosen >= 6, "the latent angles kept in only {chosen}/10");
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
    let trials: Vec<Trial> = (0..40u64).into_par_iter().map(|k| trial(72_000 + k, 40, 40.0 * ARCSEC, 0.0, true)).collect();
    let chosen = trials.iter().filter(|t| t.latent).count();
    println!("without reading noise the latent angles kept in {chosen}/40");
    assert!(chosen <= 1, "latent angles kept in {chosen}/40 trials without reading noise");
    for t in &trials {
        assert!(t.auto <= 1.02 * t.geometric, "auto {:.4} worse than geometric {:.4}", t.auto, t.geometric);
    }
}
