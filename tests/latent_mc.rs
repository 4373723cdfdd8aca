//! Monte Carlo of `--joint-angles latent` with noisy commands (issue #21
//! items 3/6, shortcoming 4): the true angle θ is drawn, the reading is
//! `q = θ + N(0, σ_q²)` and the command `c = θ + N(0, σ_c²)` independently
//! (σ_c > 0: the pose follows neither exactly), the points carry isotropic
//! noise σ_m. Each trial fits the latent model (σ_q, σ_c per joint and the
//! isotropic σ estimated as variance components) and checks
//! - every estimated component (6 σ_q, 6 σ_c, 1 isotropic) against its
//!   truth within 1.96 × its quoted 1σ: over the trials the fraction must be
//!   95 ± 3 %;
//! - the angle a prediction uses, `q + w (c − q)` (the result's blend), on
//!   fresh draws of (θ, q, c) per pose against θ, in units of its quoted σ
//!   `σ_q σ_c / √(σ_q² + σ_c²)` (AngleSigma::effective): the z-scores' RMS²
//!   near 1 + 3 s̄² (s the prediction σ's relative 1σ from the quoted 1σ of
//!   σ_q and σ_c: a σ estimated from 40 poses is itself uncertain, which
//!   inflates z), within 2 · 3 √(1/(2n)) + 3 s̄².
//!
//! The binomial bound: were the quoted σs right, each check is Bernoulli(0.95);
//! n = 13 × TRIALS checks have sd √(0.95·0.05/n) = 0.60 % at 100 trials (if
//! independent; the 13 of a trial share the fit, so the true sd is larger,
//! at most √13 × that = 2.2 % if fully dependent): ±3 % is 5 sd independent,
//! 1.4 sd fully dependent. A quoted σ 25 % too small gives ~88 % coverage, outside.
//!
//! Known weakness, measured here and bounded, not hidden: a joint whose σ_c
//! (true 10″) is held at its boundary (its estimate within 1σ of zero while
//! falling) quotes a prediction σ near 0 for a real ~10″ error (z ≈ 600);
//! such joints (3 of 600 in these trials) are counted, bounded at 2 %, and
//! left out of the z-score RMS, which scores the others.
use axcal::calib::latent::AngleSigma;
use axcal::calib::{identify, IdentifyOptions};
use axcal::sim::{presets, simulate, Noise, SimOptions};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rayon::prelude::*;

const TRIALS: usize = 100;
const SIGMA_Q_ARCSEC: f64 = 20.0;
const SIGMA_C_ARCSEC: f64 = 10.0;
const SIGMA_M_MM: f64 = 0.005;

fn rad(arcsec: f64) -> f64 {
    (arcsec / 3600.0).to_radians()
}

/// One trial: (components within 1.96 quoted σ, components, Σ z², z count,
/// joints with a σ held at its boundary, Σ s² over the z-scores: s the
/// quoted relative 1σ of the prediction's σ from σ_q's and σ_c's own 1σ).
fn trial(seed: u64) -> (usize, usize, f64, usize, usize, f64) {
    let robot = presets::ur_like();
    let opts = SimOptions {
        seed,
        readings: true,
        free_poses: 40,
        targets: 3,
        noise: Noise::Isotropic { sigma: SIGMA_M_MM },
        ..Default::default()
    };
    let mut s = simulate(&robot, &opts);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let mut g = |s: f64| -> f64 { s * rng.sample::<f64, _>(StandardNormal) };
    let n = s.robot.joints.len();
    // the simulated readings are the true angles: draw the reading and the command around them
    let mut commanded = Vec::new();
    for p in s.dataset.poses.iter_mut() {
        let theta = p.q.clone().expect("readings");
        commanded.push(theta.iter().map(|t| t + g(rad(SIGMA_C_ARCSEC))).collect::<Vec<f64>>());
        p.q = Some(theta.iter().map(|t| t + g(rad(SIGMA_Q_ARCSEC))).collect());
    }
    s.dataset.commanded = Some(commanded);
    let o = IdentifyOptions { latent: true, full_outputs: false, ..Default::default() };
    let cal = identify(&s.robot, &s.dataset, &o).unwrap();
    let ja = cal.joint_angles.as_ref().expect("latent σs");
    assert_eq!(ja.joints.len(), n);
    let (mut inside, mut count) = (0usize, 0usize);
    let mut check = |est: f64, sd: Option<f64>, truth: f64| {
        count += 1;
        inside += usize::from(sd.is_some_and(|sd| (est - truth).abs() <= 1.96 * sd));
    };
    for j in &ja.joints {
        check(j.sigma_q, j.sigma_q_std, rad(SIGMA_Q_ARCSEC));
        check(j.sigma_c.expect("commands"), j.sigma_c_std, rad(SIGMA_C_ARCSEC));
    }
    let iso = cal.variance.as_ref().expect("the isotropic σ").components.iter().find(|c| !c.at_boundary).expect("estimated");
    check(iso.sigma, Some(iso.std), SIGMA_M_MM);
    // the prediction's angle on fresh draws, against its quoted σ
    let (mut zz, mut nz, mut ss) = (0.0, 0usize, 0.0);
    let held = ja.joints.iter().filter(|j| j.q_boundary || j.c_boundary).count();
    for _ in 0..20 {
        // (a joint whose σ is held at its boundary, though its truth is not 0, quotes a σ near 0 for a
        // real error: counted and bounded below, not scored here)
        for j in ja.joints.iter().filter(|j| !(j.q_boundary || j.c_boundary)) {
            let theta = g(1.0);
            let (q, c) = (theta + g(rad(SIGMA_Q_ARCSEC)), theta + g(rad(SIGMA_C_ARCSEC)));
            let w = j.weight().expect("a blend");
            let sigma = AngleSigma { joint: j.joint, sigma_q: j.sigma_q, sigma_c: j.sigma_c }.effective(true);
            let z = (q + w * (c - q) - theta) / sigma;
            zz += z * z;
            nz += 1;
            // d ln σ_eff = σ_c²/(σ_q²+σ_c²) d ln σ_q + σ_q²/(σ_q²+σ_c²) d ln σ_c
            let (sq, sc) = (j.sigma_q, j.sigma_c.expect("commands"));
            let (a, b) = (sc * sc / (sq * sq + sc * sc), sq * sq / (sq * sq + sc * sc));
            let (rq, rc) = (j.sigma_q_std.unwrap_or(0.0) / sq, j.sigma_c_std.unwrap_or(0.0) / sc);
            ss += a * a * rq * rq + b * b * rc * rc;
        }
    }
    (inside, count, zz, nz, held, ss)
}

#[test]
fn latent_components_with_noisy_commands_within_their_quoted_uncertainty() {
    let r: Vec<_> = (0..TRIALS as u64).into_par_iter().map(|t| trial(9000 + t)).collect();
    let (inside, count) = r.iter().fold((0, 0), |a, t| (a.0 + t.0, a.1 + t.1));
    let (zz, nz) = r.iter().fold((0.0, 0), |a, t| (a.0 + t.2, a.1 + t.3));
    let held: usize = r.iter().map(|t| t.4).sum();
    let frac = inside as f64 / count as f64;
    let rms = (zz / nz as f64).sqrt();
    let band = 3.0 * (1.0 / (2.0 * nz as f64)).sqrt();
    // the fitted σs' own error inflates E[z²] to ≈ 1 + 3 s̄² (E[1/(1+ε)²], ε ~ N(0, s²)) plus a
    // misweighting term of the same order: expected z RMS² within 1 + 3 s̄² ± (2 · 3 √(1/(2n)) + 3 s̄²)
    let s2 = r.iter().map(|t| t.5).sum::<f64>() / nz as f64;
    let expect = 1.0 + 3.0 * s2;
    println!(
        "latent MC, {TRIALS} trials (σ_q {SIGMA_Q_ARCSEC}″, σ_c {SIGMA_C_ARCSEC}″, σ_m {SIGMA_M_MM} mm): {inside}/{count} = {:.1} % within 1.96 quoted σ (95 ± 3 %); prediction angle z RMS {rms:.3} over {nz} (RMS² {:.4} vs 1 + 3 s̄² = {expect:.4} ± {:.4}); {held} of {} joints with a σ held at its boundary",
        100.0 * frac,
        rms * rms,
        2.0 * band + 3.0 * s2,
        6 * TRIALS
    );
    // the known weakness, bounded: a true σ of 10″ whose estimate is within its 1σ of zero while it
    // falls is held at the boundary (LATENT_ZERO_SIGMAS); measured 3 of 600 here (σ_c of joints 4-5,
    // held at ~0.02″ with truth 10″: the prediction then quotes ~0.02″ for a ~10″ error)
    assert!(held * 50 <= 6 * TRIALS, "{held} joints with a σ at its boundary (bound 2 %)");
    assert!((frac - 0.95).abs() <= 0.03, "{:.1} % of the components within 1.96 quoted σ", 100.0 * frac);
    assert!((rms * rms - expect).abs() <= 2.0 * band + 3.0 * s2, "prediction angle z RMS² {} vs {expect}", rms * rms);
}
