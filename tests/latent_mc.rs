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
//!   `σ_q σ_c / √(σ_q² + σ_c²)` (AngleSigma::effective; a σ held at its
//!   boundary enters by its one-sided 95 % upper bound): the z-scores' RMS²
//!   over every joint of every trial, held ones included, against what an
//!   honest σ gives (below).
//!
//! The binomial bound: were the quoted σs right, each check is Bernoulli(0.95);
//! n = 13 × TRIALS checks have sd √(0.95·0.05/n) = 0.60 % at 100 trials (if
//! independent; the 13 of a trial share the fit, so the true sd is larger,
//! at most √13 × that = 2.2 % if fully dependent): ±3 % is 5 sd independent,
//! 1.4 sd fully dependent. A quoted σ 25 % too small gives ~88 % coverage, outside.
//!
//! The z band. A joint's z = e / σ̂, e ~ N(0, v(w)) the blended angle's
//! error at the fit's blend w, v(w) = (1 − w)² σ_q² + w² σ_c², and σ̂ the
//! quoted σ. Given the fit, z² = κ χ²₁ with κ = v(w) / σ̂². An honest σ̂,
//! estimated with relative errors ε_q, ε_c (sd r_q, r_c: the quoted 1σ of
//! σ_q and σ_c over themselves), has to second order (delta method)
//! E[κ] = 1 + 3 s² + 4 w (1 − w) (r_q² + r_c²): 3 s² from E[(1 + ε)⁻²]
//! (s² = a² r_q² + b² r_c², a, b the shares of d ln σ̂), the second term the
//! misweighting, v(w) − v(w*) = (w − w*)² (σ_q² + σ_c²) with
//! dw = 2 w (1 − w)(ε_q − ε_c). A joint held at its boundary quotes an upper
//! bound: its κ lies in [0, ~1], counted 1 in the upper expectation and 0
//! in the lower. The mean of z² over the n z-scores has variance 2 E[κ²] / n
//! (the χ²₁ draws, independent given the fits) plus the fits' own: κ's sd
//! ≈ 2 s per joint, the 6 of a trial taken fully dependent (the widest),
//! (mean over joints of 2 s)² / TRIALS. The band is ±3 sd of that (two-sided
//! 0.27 %), from the trial count alone: at 100 trials ±0.095 about
//! E ≈ 1.10, so a σ quoted 7 % small (RMS² × 1.15 ≈ 1.26) is outside.
//!
//! The boundary: a joint whose σ_c (true 10″) is held at its boundary (its
//! estimate within 1σ of zero while falling) quoted ~0.02″ for a real ~10″
//! error before its upper bound was (z ≈ 600, RMS² ≈ 5e4 over all joints,
//! printed as "held value"); 3 of 600 joints here, bounded at 2 %.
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

/// One trial: (components within 1.96 quoted σ, components, the
/// prediction's z-scores, joints with a σ held at its boundary).
fn trial(seed: u64) -> (usize, usize, Zs, usize) {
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
    // the prediction's angle on fresh draws, against its quoted σ (every joint: a held σ by its upper bound)
    let mut z = Zs::default();
    let held = ja.joints.iter().filter(|j| j.q_boundary || j.c_boundary).count();
    let (tq, tc) = (rad(SIGMA_Q_ARCSEC), rad(SIGMA_C_ARCSEC));
    for j in &ja.joints {
        let a = AngleSigma {
            joint: j.joint,
            sigma_q: j.sigma_q,
            sigma_c: j.sigma_c,
            sigma_q_upper: j.sigma_q_upper,
            sigma_c_upper: j.sigma_c_upper,
        };
        let bounded = j.q_boundary || j.c_boundary;
        assert_eq!(a.bounded(), bounded, "joint {}: a held σ has its upper bound: {j:?}", j.joint + 1);
        let sigma = a.effective(true);
        let at_held = AngleSigma { sigma_q_upper: None, sigma_c_upper: None, ..a }.effective(true);
        let w = j.weight().expect("a blend");
        let (sq, sc) = (j.sigma_q, j.sigma_c.expect("commands"));
        if bounded {
            let arcsec = |v: f64| v.to_degrees() * 3600.0;
            println!("seed {seed}, joint {}: a σ held (truth {SIGMA_Q_ARCSEC}″, {SIGMA_C_ARCSEC}″): σ_q {:.2}″, σ_c {:.3}″, upper bounds {:?}″, {:?}″: quoted σ {:.2}″ (at the held values {:.3}″)", j.joint + 1, arcsec(sq), arcsec(sc), j.sigma_q_upper.map(arcsec), j.sigma_c_upper.map(arcsec), arcsec(sigma), arcsec(at_held));
        }
        for _ in 0..DRAWS {
            let theta = g(1.0);
            let (q, c) = (theta + g(tq), theta + g(tc));
            let e = q + w * (c - q) - theta;
            z.zz += (e / sigma).powi(2);
            z.held_zz += (e / at_held).powi(2);
            z.n += 1;
        }
        // the expectation of κ and its sd (module doc), per joint
        let (a, b) = (sc * sc / (sq * sq + sc * sc), sq * sq / (sq * sq + sc * sc));
        if bounded {
            z.expect_hi += DRAWS as f64;
        } else {
            let (rq, rc) = (j.sigma_q_std.unwrap_or(0.0) / sq, j.sigma_c_std.unwrap_or(0.0) / sc);
            let s2 = a * a * rq * rq + b * b * rc * rc;
            let e = 1.0 + 3.0 * s2 + 4.0 * w * (1.0 - w) * (rq * rq + rc * rc);
            z.expect_hi += DRAWS as f64 * e;
            z.expect_lo += DRAWS as f64 * e;
            z.two_s += 2.0 * s2.sqrt() / ja.joints.len() as f64;
        }
    }
    (inside, count, z, held)
}

/// Fresh draws per joint and trial.
const DRAWS: usize = 20;

/// One trial's z-scores: Σ z² (the quoted σ), Σ z² at the held values (as
/// before the upper bound), their count, Σ E[κ] per z-score (a held joint
/// counted 1 in `expect_hi`, 0 in `expect_lo`), the mean over the trial's
/// joints of κ's sd ≈ 2 s.
#[derive(Default)]
struct Zs {
    zz: f64,
    held_zz: f64,
    n: usize,
    expect_hi: f64,
    expect_lo: f64,
    two_s: f64,
}

#[test]
fn latent_components_with_noisy_commands_within_their_quoted_uncertainty() {
    let r: Vec<_> = (0..TRIALS as u64).into_par_iter().map(|t| trial(9000 + t)).collect();
    let (inside, count) = r.iter().fold((0, 0), |a, t| (a.0 + t.0, a.1 + t.1));
    let held: usize = r.iter().map(|t| t.3).sum();
    let frac = inside as f64 / count as f64;
    let n: usize = r.iter().map(|t| t.2.n).sum();
    let sum = |f: fn(&Zs) -> f64| r.iter().map(|t| f(&t.2)).sum::<f64>();
    let rms2 = sum(|z| z.zz) / n as f64;
    let at_held = sum(|z| z.held_zz) / n as f64;
    let (hi, lo) = (sum(|z| z.expect_hi) / n as f64, sum(|z| z.expect_lo) / n as f64);
    // the band (module doc): 3 sd of the mean of z², the χ²₁ draws' and the fits' own
    let fits = r.iter().map(|t| t.2.two_s * t.2.two_s).sum::<f64>() / TRIALS as f64 / TRIALS as f64;
    let sd = (2.0 * hi * hi / n as f64 + fits).sqrt();
    let band = [lo - 3.0 * sd, hi + 3.0 * sd];
    println!(
        "latent MC, {TRIALS} trials (σ_q {SIGMA_Q_ARCSEC}″, σ_c {SIGMA_C_ARCSEC}″, σ_m {SIGMA_M_MM} mm): {inside}/{count} = {:.1} % within 1.96 quoted σ (95 ± 3 %); prediction angle z RMS² {rms2:.4} over {n} z-scores, every joint (E {lo:.4}-{hi:.4}, sd {sd:.4}: band {:.4}-{:.4}); at the held values (no upper bound) {at_held:.4}; {held} of {} joints with a σ held at its boundary",
        100.0 * frac,
        band[0],
        band[1],
        6 * TRIALS
    );
    assert!(held * 50 <= 6 * TRIALS, "{held} joints with a σ at its boundary (bound 2 %)");
    assert!((frac - 0.95).abs() <= 0.03, "{:.1} % of the components within 1.96 quoted σ", 100.0 * frac);
    assert!(band[0] <= rms2 && rms2 <= band[1], "prediction angle z RMS² {rms2} outside {band:?}");
}
