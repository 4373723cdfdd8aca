//! The latent joint angles' residual rows and their elimination
//! ([`super::latent`]): the chain point's offset columns and the prior rows
//! against differences, the Schur-eliminated normal equations against a
//! dense inverse of the full system, and exact recovery at zero noise.

use super::latent::LatentFit;
use super::params::test_cases::truth;
use super::refine::{inspect, Estimate, Scope};
use crate::nlls::{check_columns, check_gradients, covariance, ColumnOptions, CovarianceOptions, ParamId, Problem};
use crate::sim::{presets, simulate, Noise, SimOptions, Simulation};
use nalgebra::DMatrix;
use std::sync::Arc;

/// `free_poses` free poses with readings of `robot`, points with isotropic
/// noise `sigma` mm, reading noise `arcsec` (with commanded columns when
/// above zero), seeded by `seed`.
pub(crate) fn sim(robot: crate::calib::Robot, seed: u64, free_poses: usize, sigma: f64, arcsec: f64) -> Simulation {
    let opts = SimOptions {
        seed,
        readings: true,
        free_poses,
        targets: 3,
        noise: Noise::Isotropic { sigma },
        reading_noise: (arcsec / 3600.0f64).to_radians(),
        ..Default::default()
    };
    simulate(&robot, &opts)
}

/// The truth as a latent estimate: each pose's base values are its readings
/// (the truth moved by `q − θ`), its offsets `offsets(pose)`; the σs given.
pub(crate) fn latent_at_truth(s: &Simulation, sq: f64, sc: f64, offsets: impl Fn(usize, &[f64]) -> Vec<f64>) -> Estimate {
    let mut est = truth(s);
    let ds = &s.dataset;
    let mut l = LatentFit::of(ds, &s.robot.joints, &est.thetas).expect("a latent model");
    // base: the truth less the true offsets (θ = c with reading noise: δ = c − q)
    let gap = |p: usize| -> Vec<f64> {
        match (&l.gap, ds.commanded_of(p)) {
            (Some(g), Some(_)) => g[p].clone(),
            _ => vec![0.0; l.joints.len()],
        }
    };
    for p in 0..ds.poses.len() {
        let g = gap(p);
        for (k, &j) in l.joints.iter().enumerate() {
            l.base[p][j] -= g[k];
        }
    }
    l.sigma_q = vec![sq; l.joints.len()];
    if l.sigma_c.is_some() {
        l.sigma_c = Some(vec![sc; l.joints.len()]);
    }
    est.latent_values = (0..ds.poses.len()).map(|p| offsets(p, &gap(p))).collect();
    est.latent = Some(Arc::new(l));
    est.refresh_thetas();
    est
}

/// Every latent offset column of the chain point (joint screws, turned by a
/// drift's rotation too) and the prior rows against central differences,
/// block by block, and against the per-column checker: a 6R arm with
/// commands, a UR-like arm without (reading rows only), the SCARA's
/// prismatic joint, and under a drift.
#[test]
fn latent_columns_match_differences() {
    let mut cases: Vec<(String, Problem)> = Vec::new();
    for (name, robot, arcsec) in [
        ("industrial6 commands", presets::industrial6(), 20.0),
        ("ur_like readings", presets::ur_like(), 0.0),
        ("scara", presets::scara(), 30.0),
    ] {
        let s = sim(robot, 3, 12, 0.02, arcsec);
        let est =
            latent_at_truth(&s, 4e-5, 2e-5, |p, g| g.iter().enumerate().map(|(k, v)| v + 1e-4 * (1.0 + ((p + k) % 5) as f64)).collect());
        let (p, ..) = inspect(&s.dataset, &s.robot, &est, Scope::Chain);
        cases.push((name.into(), p));
    }
    {
        let s = sim(presets::ur_like(), 4, 17, 0.02, 20.0);
        let est =
            latent_at_truth(&s, 4e-5, 2e-5, |p, g| g.iter().enumerate().map(|(k, v)| v - 2e-4 * (1.0 + ((p * k) % 3) as f64)).collect());
        let d = crate::calib::drift::DriftOptions { intervals: Some(2), breaks: vec![], centre: Some(crate::geom::Vec3::zeros()) };
        let mut est = crate::calib::drift::with_drift(&est, &s.dataset, &d, 2);
        for (i, b) in est.drift_coefficients.iter_mut().enumerate().skip(1) {
            for (c, v) in b.iter_mut().enumerate() {
                *v = 0.02 * (1.0 + (i * 6 + c) as f64 % 5.0) * if c % 2 == 0 { 1.0 } else { -1.0 };
            }
        }
        let (p, ..) = inspect(&s.dataset, &s.robot, &est, Scope::Chain);
        cases.push(("ur_like drift".into(), p));
    }
    for (label, p) in &cases {
        let mut checked = 0;
        for c in check_gradients(p, 1e-6) {
            assert!(c.max_rel_error < 1e-6, "{label}: {c:?}");
            checked += 1;
        }
        for c in check_columns(p, &ColumnOptions::default()) {
            assert!(c.passed(), "{label}: {c:?}");
        }
        assert!(checked > 0, "{label}: nothing checked");
    }
}

/// The whole problem's whitened Jacobian, densely, every free block a
/// global column range in block order (no elimination): per block its
/// column offset (None: constant).
fn dense_jacobian(p: &Problem) -> (DMatrix<f64>, Vec<Option<usize>>) {
    let mut off = Vec::new();
    let mut n = 0;
    for i in 0..p.num_parameter_blocks() {
        let id = ParamId(i);
        if p.is_constant(id) {
            off.push(None);
        } else {
            off.push(Some(n));
            n += p.manifold(id).tangent_size();
        }
    }
    let layout = p.layout(false).unwrap();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    p.linearize_dense(&layout, &p.values, |i, r, jac| {
        let params = p.residual_params(i);
        let m = r.len();
        let mut block = vec![vec![0.0; n]; m];
        for (k, j) in jac {
            let o = off[params[*k].0].expect("a free block");
            let t = j.len() / m;
            for rr in 0..m {
                for c in 0..t {
                    block[rr][o + c] += j[rr * t + c];
                }
            }
        }
        rows.extend(block);
    })
    .unwrap();
    (DMatrix::from_fn(rows.len(), n, |r, c| rows[r][c]), off)
}

/// The Schur-eliminated normal equations (the latent offsets of every pose
/// eliminated): the marginal covariance of the geometry nlls forms from
/// `S = A − Σ_e B_e C_e⁻¹ B_eᵀ` equals the geometry's block of the inverse
/// of the full dense `JᵀJ` (offsets kept), formed here with nalgebra's LU,
/// to 1e-10 of its largest entry; with commands (two prior rows a joint)
/// and without (the reading rows alone).
#[test]
fn eliminated_normal_equations_match_a_dense_inverse() {
    for (label, arcsec) in [("commands", 20.0), ("readings only", 0.0)] {
        let s = sim(presets::industrial6(), 8, 25, 0.02, arcsec);
        let est = latent_at_truth(&s, 5e-5, 3e-5, |_, g| g.to_vec());
        let (p, ..) = inspect(&s.dataset, &s.robot, &est, Scope::Chain);
        let cov = covariance(&p, &CovarianceOptions { sigma2: Some(1.0), singular_values: false, ..Default::default() }).unwrap();
        assert!(cov.null_space.is_empty(), "{label}: a full-rank case");
        let (j, off) = dense_jacobian(&p);
        let h = j.transpose() * &j;
        let inv = h.clone().lu().try_inverse().expect("JᵀJ regular");
        let mut ncheck = 0;
        let scale = cov.matrix.amax();
        let mut worst = 0.0f64;
        for &(a, oa, ta) in &cov.blocks {
            for &(b, ob, tb) in &cov.blocks {
                let (da, db) = (off[a.0].unwrap(), off[b.0].unwrap());
                for x in 0..ta {
                    for y in 0..tb {
                        let e = (cov.matrix[(oa + x, ob + y)] - inv[(da + x, db + y)]).abs();
                        worst = worst.max(e);
                        ncheck += 1;
                    }
                }
            }
        }
        assert!(worst <= 1e-10 * scale, "{label}: marginal covariance off the dense inverse by {worst:e} (scale {scale:e})");
        // the eliminated blocks are the offsets: one per pose with points, and not in the covariance
        let globals: usize = cov.blocks.iter().map(|b| b.2).sum();
        assert_eq!(globals + 25 * est.latent.as_ref().unwrap().joints.len(), h.nrows(), "{label}");
        println!("{label}: {ncheck} entries, worst {:.2e} of the largest", worst / scale);
    }
}

/// Zero noise (points and readings): from a start off the truth (axes
/// tilted, targets moved, every offset 50″), the chain fit with the latent
/// offsets recovers every axis and target to 1e-9 of the arm's size, and
/// the offsets to zero (the readings are the truth).
#[test]
fn zero_noise_latent_fit_recovers_the_geometry() {
    let s = sim(presets::industrial6(), 11, 40, 0.0, 0.0);
    let mut est = latent_at_truth(&s, 5e-5, 5e-5, |_, g| g.iter().map(|_| 2.4e-4).collect());
    for (i, l) in est.lines.iter_mut().enumerate() {
        l.point += crate::geom::Vec3::new(0.3, -0.2, 0.1) * (1.0 + i as f64 * 0.1);
        l.dir = (l.dir + crate::geom::Vec3::new(1e-3, -2e-3, 1.5e-3)).normalize();
    }
    for t in est.targets.iter_mut() {
        *t += crate::geom::Vec3::new(0.5, 0.2, -0.4);
    }
    est.refresh_thetas();
    let tight =
        crate::nlls::Options { function_tolerance: 1e-20, parameter_tolerance: 1e-14, gradient_tolerance: 1e-20, ..Default::default() };
    let ro = super::refine::RefineOptions { robust: false, max_rounds: 1, solver: tight, covariance: false, ..Default::default() };
    let r = super::refine::refine(&s.dataset, &s.robot, &est, Scope::Chain, &ro).unwrap();
    let size = 3000.0;
    let t = truth(&s);
    for j in 0..t.lines.len() {
        let (a, b) = (&r.estimate.lines[j], &t.lines[j]);
        let dir = (a.dir - b.dir).norm();
        // the same line: the fitted point's distance from the true line
        let across = (a.point - b.point).cross(&b.dir).norm();
        assert!(dir < 1e-9 && across < 1e-9 * size, "joint {}: direction {dir:e}, across {across:e} mm", j + 1);
    }
    for (a, b) in r.estimate.targets.iter().zip(&t.targets) {
        assert!((a - b).norm() < 1e-9 * size, "target {:e} mm off", (a - b).norm());
    }
    let worst = r.estimate.latent_values.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(worst < 1e-10, "offsets {worst:e} rad");
}

/// The latent fit of a simulation through `identify` (the chain, latent
/// angles, σs estimated; no report outputs).
fn fit_latent(s: &Simulation) -> crate::calib::Calibration {
    let o = crate::calib::IdentifyOptions { latent: true, full_outputs: false, ..Default::default() };
    crate::calib::identify(&s.robot, &s.dataset, &o).unwrap()
}

/// Monte Carlo of the reading σ (simulate's reading noise, 20″ on every
/// joint of the UR-like arm, commands exact, points 0.01 mm; 45 free poses
/// of 3 targets): over N = 100 trials × 6 joints the estimate is within
/// twice its quoted 1σ of the truth in at least 95.45 % − 3 binomial σ
/// (√(p(1−p)/(6N))·3 = 2.55 %, so ≥ 92.9 % ≥ 90 %), and the z-scores'
/// RMS is 1 within 3 of its standard errors (√(1/(2·6N))): a quoted σ
/// too small or too large fails.
#[test]
fn reading_sigma_within_its_quoted_uncertainty_monte_carlo() {
    let (trials, arcsec) = (100usize, 20.0);
    let truth = arcsec;
    let (mut inside, mut n, mut zz, mut zsum) = (0usize, 0usize, 0.0, 0.0);
    let mut est_mean = 0.0;
    for t in 0..trials {
        let s = sim(presets::ur_like(), 1000 + t as u64, 45, 0.01, arcsec);
        let cal = fit_latent(&s);
        let l = cal.joint_angles.as_ref().expect("latent σs");
        for j in &l.joints {
            let sq = j.sigma_q * 180.0 / std::f64::consts::PI * 3600.0;
            let sd = j.sigma_q_std.expect("the reading σ is resolved") * 180.0 / std::f64::consts::PI * 3600.0;
            let z = (sq - truth) / sd;
            inside += usize::from(z.abs() <= 2.0);
            zz += z * z;
            zsum += z;
            est_mean += sq;
            n += 1;
        }
    }
    let p = 0.9545;
    let frac = inside as f64 / n as f64;
    let lower = p - 3.0 * (p * (1.0 - p) / n as f64).sqrt();
    let rms = (zz / n as f64).sqrt();
    let rms_band = 3.0 * (1.0 / (2.0 * n as f64)).sqrt();
    println!(
        "reading σ MC: {n} estimates, {:.1} % within 2 quoted σ (bound {:.1} %), z RMS {rms:.3} (1 ± {rms_band:.3}), mean z {:.3}, mean σ̂ {:.3}″ (true {truth}″)",
        100.0 * frac,
        100.0 * lower,
        zsum / n as f64,
        est_mean / n as f64
    );
    assert!(lower >= 0.90);
    assert!(frac >= lower, "only {:.1} % within 2 quoted σ", 100.0 * frac);
    assert!((rms - 1.0).abs() <= rms_band, "z RMS {rms}");
}

/// RMS of the 3-D errors of a result's predictions on a validation set
/// (measured − predicted at each pose's readings and commands), recomputed
/// here from the result file's model.
fn held_out_rms(cal: &crate::calib::Calibration, s: &Simulation) -> f64 {
    let f = crate::formats::result_file(cal, s.robot.length_unit, crate::tol::PARALLEL_AXES_DEG, false).unwrap();
    let m = f.model_for(&s.robot).unwrap();
    let v = &s.validation;
    let (mut ss, mut k) = (0.0, 0usize);
    for (pi, pose) in v.poses.iter().enumerate() {
        let q = pose.q.as_ref().unwrap();
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let y = m.predict_with(q, &[], v.commanded_of(pi), &v.targets[t]).unwrap();
            ss += (m.drifted(None, y) - pt.pos).norm_squared();
            k += 1;
        }
    }
    (ss / k as f64).sqrt()
}

/// Held out: on the same simulated data (UR-like, 20″ reading noise,
/// commands exact, 0.01 mm points, 120 free poses, 200 validation poses
/// with commands), the latent model's prediction (the precision-weighted
/// mean of reading and command) is as good as the fitted blend
/// (`commanded` terms on every joint) within 1 % over 8 seeds, and both
/// beat the readings alone by far.
#[test]
fn latent_held_out_as_good_as_the_blend() {
    let (mut lat, mut ble, mut geo) = (0.0, 0.0, 0.0);
    for seed in 0..8u64 {
        let s = sim(presets::ur_like(), 500 + seed, 120, 0.01, 20.0);
        let cal = fit_latent(&s);
        let set = crate::calib::TermSet::parse("1:commanded,2:commanded,3:commanded,4:commanded,5:commanded,6:commanded", &s.robot.joints)
            .unwrap();
        let o = crate::calib::IdentifyOptions { terms: Some(set), full_outputs: false, ..Default::default() };
        let blend = crate::calib::identify(&s.robot, &s.dataset, &o).unwrap();
        let plain =
            crate::calib::identify(&s.robot, &s.dataset, &crate::calib::IdentifyOptions { full_outputs: false, ..Default::default() })
                .unwrap();
        lat += held_out_rms(&cal, &s) / 8.0;
        ble += held_out_rms(&blend, &s) / 8.0;
        geo += held_out_rms(&plain, &s) / 8.0;
    }
    println!("held-out RMS over 8 seeds: latent {lat:.5} mm, blend {ble:.5} mm, readings alone {geo:.5} mm");
    assert!(lat <= 1.01 * ble, "latent {lat} vs blend {ble}");
    assert!(lat < 0.8 * geo, "latent {lat} vs readings alone {geo}");
}

/// σ̂ of a latent fit (UR-like, 20″ reading noise, 0.01 mm points, 40 free
/// poses, the isotropic σ and the reading σs estimated) is 1 as
/// docs/formats.md's `sigma_hat` promises: σ̂² within 3 of its standard
/// errors √(2/r) of 1 (r ≥ 3N − `num_parameters`, which counts the per-pose
/// offsets), and, the isotropic σ having converged, equal to its group's
/// q/r to 1e-3. Before the fix (σ̂² over 3N − p): 0.962 on seed 0 (the
/// second check fails; the reviewer's 0.693 is not reproduced here).
#[test]
fn latent_sigma_hat_is_one_over_the_redundancy() {
    for seed in 0..3u64 {
        let s = sim(presets::ur_like(), 700 + seed, 40, 0.01, 20.0);
        let o = crate::calib::IdentifyOptions { latent: true, ..Default::default() };
        let cal = crate::calib::identify(&s.robot, &s.dataset, &o).unwrap();
        let id = cal.identifiability.as_ref().expect("a covariance");
        let rows = 3 * s.dataset.poses.iter().flat_map(|p| p.points.iter().flatten()).count();
        // (num_parameters counts the per-pose offsets too: 6 per pose here)
        let r = (rows - id.num_parameters) as f64;
        let s2 = cal.sigma_hat.expect("σ̂").powi(2);
        let band = 3.0 * (2.0 / r).sqrt();
        println!("seed {seed}: σ̂² {s2:.4}, rows {rows}, parameters {}, redundancy ≥ {r}, band ±{band:.3}", id.num_parameters);
        assert!((s2 - 1.0).abs() <= band, "σ̂² {s2} not within 1 ± {band}");
        // the isotropic σ converged (its factor q/r within LATENT_FACTOR_TOL = 1e-4 of 1): σ̂² is that q/r, to 10× it
        assert!(cal.joint_angles.as_ref().expect("latent σs").converged);
        assert!((s2 - 1.0).abs() <= 1e-3, "σ̂² {s2}: not the converged q/r");
    }
}

/// The predicted angle σ with both σs estimated carries the blend's own
/// error (Kackar–Harville, `AngleSigma::effective`): against a reference
/// formed independently, the blend's derivatives in ln σ_q and ln σ_c by
/// central differences of `blend`, `E[dw²] = g_q² r_q² + g_c² r_c² +
/// 2 ρ g_q g_c r_q r_c` and `v = σ_e² + E[dw²] (σ_q² + σ_c²)`; without 1σ
/// (an older file) the precision-weighted mean's σ exactly, and a negative
/// correlation widens it.
#[test]
fn predicted_angle_sigma_carries_the_blends_uncertainty() {
    use crate::calib::latent::{blend, AngleSigma};
    let (q, c) = (2e-4, 1e-4);
    let (sq, sc) = (0.3 * q, 0.25 * c);
    let h = 1e-6;
    let g = |dq: f64, dc: f64| blend(q * dq.exp(), c * dc.exp());
    let (gq, gc) = ((g(h, 0.0) - g(-h, 0.0)) / (2.0 * h), (g(0.0, h) - g(0.0, -h)) / (2.0 * h));
    let base = AngleSigma {
        joint: 0,
        sigma_q: q,
        sigma_c: Some(c),
        sigma_q_upper: None,
        sigma_c_upper: None,
        sigma_q_std: None,
        sigma_c_std: None,
        qc_correlation: None,
    };
    let e2 = q * q * c * c / (q * q + c * c);
    assert!((base.effective(true) - e2.sqrt()).abs() <= 1e-15 * e2.sqrt(), "without 1σ: σ_q σ_c / √(σ_q² + σ_c²)");
    for rho in [-0.8, 0.0, 0.5] {
        let a = AngleSigma { sigma_q_std: Some(sq), sigma_c_std: Some(sc), qc_correlation: Some(rho), ..base };
        let (rq, rc) = (sq / q, sc / c);
        let dw2 = gq * gq * rq * rq + gc * gc * rc * rc + 2.0 * rho * gq * gc * rq * rc;
        let want = (e2 + dw2 * (q * q + c * c)).sqrt();
        // (central differences: relative 1e-9 in the derivatives)
        assert!((a.effective(true) / want - 1.0).abs() < 1e-8, "ρ {rho}: {} against {want}", a.effective(true));
    }
    let wide = |rho: f64| AngleSigma { sigma_q_std: Some(sq), sigma_c_std: Some(sc), qc_correlation: Some(rho), ..base }.effective(true);
    assert!(wide(-0.8) > wide(0.0) && wide(0.0) > base.effective(true), "a negative correlation widens the blend's error");
    assert_eq!(AngleSigma { sigma_q_std: Some(sq), ..base }.effective(false), q, "the reading alone: σ_q");
}
