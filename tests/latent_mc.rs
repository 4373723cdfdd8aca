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
//! The z band. A joint's z = e / σ̂, e ~ N(0, v(ŵ)) the blended angle's
//! error at the fit's blend ŵ, v(w) = (1 − w)² σ_q² + w² σ_c², and σ̂ the
//! quoted σ (`AngleSigma::effective`): σ̂_e² = σ̂_q² σ̂_c² / (σ̂_q² + σ̂_c²)
//! plus the estimated blend's own error, M̂ σ̂_e² (Kackar–Harville: v(ŵ) =
//! v(w) + (ŵ − w)² (σ_q² + σ_c²), dw = 2 w (1 − w)(ε_q − ε_c), so
//! E[v(ŵ)] = v(w)(1 + M), M = 4 w (1 − w)(r_q² + r_c² − 2 ρ r_q r_c), r the
//! quoted 1σ of σ_q and σ_c over themselves, ρ their correlation from
//! LS-VCE's N⁻¹). Given the fit, z² = κ χ²₁ with κ = v(ŵ) / σ̂². LS-VCE's
//! σ² estimates are unbiased, so E[σ²/σ̂²] = 1 + 4 r² to second order, and
//! 1/σ̂_e² = 1/σ̂_q² + 1/σ̂_c² is linear in them: E[v(w)/σ̂_e²] = 1 +
//! 4 ((1 − w) r_q² + w r_c²). With M̂ ≈ M the expectation is E[κ] = 1 +
//! 4 ((1 − w) r_q² + w r_c²) (the correlation cancels in it; it enters
//! M̂ and the spread). κ's sd over fits ≈ 2 s, s² = (1 − w)² r_q² +
//! w² r_c² + 2 w (1 − w) ρ r_q r_c (d ln σ̂_e = (1 − w) ε_q + w ε_c). The mean of z²
//! over the n z-scores has variance 2 E[κ²] / n (the χ²₁ draws, independent
//! given the fits) plus the fits' own, the 6 joints of a trial taken fully
//! dependent (the widest): (mean over joints of 2 s)² / TRIALS. The band is
//! ±3 sd of that (two-sided 0.27 %), from the trial count alone: at 100
//! trials about ±0.1, so a σ quoted 7 % small (RMS² × 1.15) is outside.
//!
//! The joints with a σ held at its boundary are not in the band: their
//! quoted σ uses that σ's one-sided upper bound, which covers the truth
//! unless the hold itself was an event rarer than 5 %
//! (`variance::boundary_upper`), and the holds here are such rare events
//! (≈ 0.5 % of joints): their bounds (7.8-9.0″) fall below the true 10″,
//! and their κ, printed from the simulated truth, is 1.24-1.63, not the
//! "[0, ~1]" an earlier doc claimed. Counted in the band at κ ≤ 1 they
//! biased it low.
//!
//! Measured (seeds 9000-9099): z RMS² 1.128 over 11,940 z-scores of the
//! estimated joints, E 1.109, band 1.017-1.200; the σ_q/σ_c correlation is
//! small here (median −0.034, −0.21 to −0.01), so it moves the quoted σ
//! little; the earlier excess (1.161 against E ≈ 1.10, 1.9 sd) was the
//! held joints counted at κ ≤ 1 and the expectation's E[(σ/σ̂)²] taken for
//! unbiased σ (1 + 3 r²) rather than LS-VCE's unbiased σ² (1 + 4 r²). A held joint quoted its held value (~0.02″ for a real ~10″, z ≈ 600)
//! before the bound existed; 3 of 600 joints here, bounded at 2 %.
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
    // the prediction's angle on fresh draws, against its quoted σ (a held σ by its upper bound)
    let mut z = Zs::default();
    let held = ja.joints.iter().filter(|j| j.q_boundary || j.c_boundary).count();
    let (tq, tc) = (rad(SIGMA_Q_ARCSEC), rad(SIGMA_C_ARCSEC));
    for j in &ja.joints {
        let a = j.angle_sigma();
        let bounded = j.q_boundary || j.c_boundary;
        assert_eq!(a.bounded(), bounded, "joint {}: a held σ has its upper bound: {j:?}", j.joint + 1);
        let sigma = a.effective(true);
        let w = j.weight().expect("a blend");
        let (sq, sc) = (j.sigma_q, j.sigma_c.expect("commands"));
        // κ given the fit, from the simulated truth
        let kappa = ((1.0 - w).powi(2) * tq * tq + w * w * tc * tc) / (sigma * sigma);
        if bounded {
            let at_held = AngleSigma { sigma_q_upper: None, sigma_c_upper: None, ..a }.effective(true);
            let arcsec = |v: f64| v.to_degrees() * 3600.0;
            println!("seed {seed}, joint {}: a σ held (truth {SIGMA_Q_ARCSEC}″, {SIGMA_C_ARCSEC}″): σ_q {:.2}″, σ_c {:.3}″, upper bounds {:?}″, {:?}″: quoted σ {:.2}″ (at the held values {:.3}″), κ {kappa:.3}", j.joint + 1, arcsec(sq), arcsec(sc), j.sigma_q_upper.map(arcsec), j.sigma_c_upper.map(arcsec), arcsec(sigma), arcsec(at_held));
        }
        let mut zz = 0.0;
        for _ in 0..DRAWS {
            let theta = g(1.0);
            let (q, c) = (theta + g(tq), theta + g(tc));
            let e = q + w * (c - q) - theta;
            zz += (e / sigma).powi(2);
        }
        if bounded {
            z.held_zz += zz;
            z.held_kappa += kappa;
            continue;
        }
        // the expectation of κ and its sd (module doc), per joint
        // (σs not told apart carry no 1σ: counted at E[κ] = 1)
        let (rq, rc) = (j.sigma_q_std.unwrap_or(0.0) / sq, j.sigma_c_std.unwrap_or(0.0) / sc);
        let rho = j.qc_correlation.unwrap_or(0.0);
        let s2 = (1.0 - w).powi(2) * rq * rq + w * w * rc * rc + 2.0 * w * (1.0 - w) * rho * rq * rc;
        z.zz += zz;
        z.n += DRAWS;
        z.expect += DRAWS as f64 * (1.0 + 4.0 * ((1.0 - w) * rq * rq + w * rc * rc));
        z.two_s += 2.0 * s2.max(0.0).sqrt() / ja.joints.len() as f64;
        z.rho.push(rho);
    }
    (inside, count, z, held)
}

/// Fresh draws per joint and trial.
const DRAWS: usize = 20;

/// One trial's z-scores over its estimated joints: Σ z², their count, Σ
/// E[κ] per z-score, the mean over the trial's joints of κ's sd ≈ 2 s,
/// each joint's σ_q/σ_c correlation; and over its held joints Σ z² and Σ κ
/// (from the truth).
#[derive(Default)]
struct Zs {
    zz: f64,
    n: usize,
    expect: f64,
    two_s: f64,
    rho: Vec<f64>,
    held_zz: f64,
    held_kappa: f64,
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
    let e = sum(|z| z.expect) / n as f64;
    // the band (module doc): 3 sd of the mean of z², the χ²₁ draws' and the fits' own
    let fits = r.iter().map(|t| t.2.two_s * t.2.two_s).sum::<f64>() / TRIALS as f64 / TRIALS as f64;
    let sd = (2.0 * e * e / n as f64 + fits).sqrt();
    let band = [e - 3.0 * sd, e + 3.0 * sd];
    let mut rho: Vec<f64> = r.iter().flat_map(|t| t.2.rho.iter().copied()).collect();
    rho.sort_by(f64::total_cmp);
    let (held_zz, held_kappa) = (sum(|z| z.held_zz) / (held * DRAWS).max(1) as f64, sum(|z| z.held_kappa) / held.max(1) as f64);
    println!(
        "latent MC, {TRIALS} trials (σ_q {SIGMA_Q_ARCSEC}″, σ_c {SIGMA_C_ARCSEC}″, σ_m {SIGMA_M_MM} mm): {inside}/{count} = {:.1} % within 1.96 quoted σ (95 ± 3 %); prediction angle z RMS² {rms2:.4} over {n} z-scores of the estimated joints (E {e:.4}, sd {sd:.4}: band {:.4}-{:.4}); σ_q/σ_c correlation median {:.3} (range {:.3} to {:.3}); {held} of {} joints with a σ held at its boundary: z RMS² {held_zz:.3}, mean κ from the truth {held_kappa:.3}",
        100.0 * frac,
        band[0],
        band[1],
        rho[rho.len() / 2],
        rho[0],
        rho[rho.len() - 1],
        6 * TRIALS
    );
    assert!(held * 50 <= 6 * TRIALS, "{held} joints with a σ at its boundary (bound 2 %)");
    assert!((frac - 0.95).abs() <= 0.03, "{:.1} % of the components within 1.96 quoted σ", 100.0 * frac);
    assert!(band[0] <= rms2 && rms2 <= band[1], "prediction angle z RMS² {rms2} outside {band:?}");
}
