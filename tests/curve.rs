//! `curve` terms (issue #21 item 2): per-joint cubic B-spline tables fitted
//! with the chain. Data are made here with a known spline on the joint
//! (the truth's points recomputed at `θ + s(q)`), so the fit's table can be
//! compared with the truth exactly; noise is added here with its σ known.

use axcal::calib::curve::{Curve, FittedCurve};
use axcal::calib::curve_fit::with_curves;
use axcal::calib::refine::{problem_at, Estimate, Scope};
use axcal::calib::{identify, verify, IdentifyOptions};
use axcal::geom::Vec3;
use axcal::nlls::{check_columns, check_gradients, ColumnOptions};
use axcal::sim::{presets, simulate, Noise, SimOptions, Simulation};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// The curved joints (0-based) and the knot spacing the tests use.
const JOINTS: [usize; 2] = [1, 2];
const SPACING_DEG: f64 = 15.0;

/// A simulation of `poses` free poses whose joints `JOINTS` carry true
/// spline tables on the knots `identify --terms J:curve:15deg` makes (the
/// readings' range), of amplitude `amp_deg`; points recomputed from the
/// truth at `θ + s(q)` plus isotropic noise `sigma` (mm, each point carrying it).
fn spline_sim(seed: u64, poses: usize, amp_deg: f64, sigma: f64) -> (Simulation, Vec<FittedCurve>) {
    let robot = presets::industrial6();
    let opts = SimOptions { seed, readings: true, free_poses: poses, noise: Noise::Isotropic { sigma: 0.0 }, ..Default::default() };
    let mut s = simulate(&robot, &opts);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let ranges = axcal::calib::curve_fit::ranges(&s.dataset, 6);
    let truth: Vec<FittedCurve> = JOINTS
        .iter()
        .map(|&j| {
            let curve = Curve::new(j, ranges[j].0, ranges[j].1, SPACING_DEG.to_radians(), true, f64::INFINITY, false);
            let phase: f64 = rng.random_range(0.0..6.0);
            let coefficients = (0..curve.count()).map(|k| amp_deg.to_radians() * (0.9 * k as f64 + phase).sin()).collect();
            FittedCurve { curve, coefficients, covariance: None }
        })
        .collect();
    let chain = s.truth.chain.clone();
    for (p, pose) in s.dataset.poses.iter_mut().enumerate() {
        let q = pose.q.clone().unwrap();
        let mut th = s.truth.thetas[p].clone();
        // the unchanged truth reproduces the simulated point (the construction is right)
        for (t, pt) in pose.points.iter().enumerate() {
            if let Some(pt) = pt {
                assert!((chain.predict(&th, &s.truth.targets[t]) - pt.pos).norm() < 1e-9, "the truth reproduces the points");
            }
        }
        for c in &truth {
            th[c.curve.joint] += c.correction(q[c.curve.joint]).unwrap();
        }
        for (t, pt) in pose.points.iter_mut().enumerate() {
            if let Some(pt) = pt {
                let e = Vec3::from_fn(|_, _| StandardNormal.sample(&mut rng));
                pt.pos = chain.predict(&th, &s.truth.targets[t]) + e * sigma;
                pt.sigma = Some(sigma.max(1e-3));
            }
        }
    }
    (s, truth)
}

fn curve_options(s: &Simulation, terms: &str) -> IdentifyOptions {
    let mut o = IdentifyOptions::default();
    o.set_terms(&s.robot, Some(terms), 5, 1).unwrap();
    o
}

/// The fitted table's shape at the knots minus the truth's (both
/// gauge-free: constant removed over the same knots), and the quoted 1σ.
fn shape_errors(fit: &FittedCurve, truth: &FittedCurve) -> Vec<(f64, f64)> {
    assert_eq!(fit.curve.knots(), truth.curve.knots(), "the fit's knots are the truth's");
    fit.table().iter().zip(truth.table()).map(|(a, b)| (a.shape - b.shape, a.sigma.unwrap())).collect()
}

/// At zero noise the injected tables are recovered at every knot to 1e-6
/// of their amplitude (the only error left is the solver's convergence),
/// and the held-out error falls to the same level.
#[test]
fn zero_noise_tables_recovered_at_the_knots() {
    let amp = 0.05;
    let (s, truth) = spline_sim(11, 120, amp, 0.0);
    let cal = identify(&s.robot, &s.dataset, &curve_options(&s, "2:curve:15deg:inf,3:curve:15deg:inf")).unwrap();
    let curves = cal.curves.as_ref().unwrap();
    for t in &truth {
        let f = curves.of(t.curve.joint).unwrap();
        let worst = shape_errors(f, t).iter().map(|e| e.0.abs()).fold(0.0, f64::max);
        assert!(worst < 1e-6 * amp.to_radians(), "joint {}: worst error at a knot {worst:e} rad", t.curve.joint + 1);
    }
    // the geometric model leaves the table in the residuals
    let geo = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
    assert!(geo.residuals.rms > 1e3 * cal.residuals.rms.max(1e-9), "geometric rms {} vs curves {}", geo.residuals.rms, cal.residuals.rms);
}

/// The curve coefficients' Jacobian columns (basis value × the joint's
/// screw column) and the penalty rows against central differences, at
/// nonzero coefficients, periodic and not.
#[test]
fn curve_columns_match_finite_differences() {
    let (s, _) = spline_sim(5, 40, 0.05, 0.01);
    let seed = Estimate {
        lines: s.truth.chain.joints.iter().map(|j| j.line).collect(),
        targets: s.truth.targets.clone(),
        thetas: s.truth.thetas.clone(),
        ..Default::default()
    };
    let ranges = axcal::calib::curve_fit::ranges(&s.dataset, 6);
    let curves = vec![
        Curve::new(1, ranges[1].0, ranges[1].1, 10f64.to_radians(), true, 1e-3, false),
        Curve::new(2, ranges[2].0, ranges[2].1, 20f64.to_radians(), true, 1e-4, true),
        // a periodic table (its range declared a full turn)
        Curve::new(4, -4.0, 4.0, 30f64.to_radians(), true, 1e-3, false),
    ];
    assert!(curves[2].periodic);
    let mut est = with_curves(&s.dataset, &seed, curves);
    est.curve_coefficients = (0..est.curve_coefficients.len()).map(|i| 1e-3 * ((i as f64) * 0.37).sin()).collect();
    let fit = est.curve.clone().unwrap();
    for i in 0..fit.count() {
        if fit.held(i) {
            est.curve_coefficients[i] = 0.0;
        }
    }
    est.refresh_thetas();
    let p = problem_at(&s.dataset, &s.robot, &est, Scope::Chain);
    let points = s.dataset.point_count();
    assert!(p.num_residual_blocks() > points, "the penalty rows are in the problem");
    let worst = check_gradients(&p, 1e-6).iter().map(|c| c.max_rel_error).fold(0.0, f64::max);
    assert!(worst < 1e-6, "worst relative Jacobian error {worst:e}");
    let cols = check_columns(&p, &ColumnOptions::default());
    assert!(cols.len() > 100);
    for c in cols {
        assert!(c.passed(), "{c:?}");
    }
    // through a drift too (its rotation turns the curves' columns; they were once left out there: zero columns)
    let opts = axcal::calib::drift::DriftOptions { intervals: Some(2), ..Default::default() };
    let mut est = axcal::calib::drift::with_drift(&est, &s.dataset, &opts, 2);
    est.drift_coefficients = (0..est.drift_coefficients.len())
        .map(|i| if i == 0 { [0.0; 6] } else { std::array::from_fn(|c| 0.05 * ((i * 6 + c) as f64 * 0.61).cos()) })
        .collect();
    let p = problem_at(&s.dataset, &s.robot, &est, Scope::Chain);
    let worst = check_gradients(&p, 1e-6).iter().map(|c| c.max_rel_error).fold(0.0, f64::max);
    assert!(worst < 1e-6, "with a drift: worst relative Jacobian error {worst:e}");
    for c in check_columns(&p, &ColumnOptions::default()) {
        assert!(c.passed(), "with a drift: {c:?}");
    }
}

/// Wilson–Hilferty: the p-quantile of χ² with k degrees of freedom.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// Monte Carlo (100 trials, σ = 0.02 mm): at three interior knots of each
/// table, Σ over trials of (error / quoted 1σ)² lies within the χ²₁₀₀
/// limits at two-sided 0.1 % each (z = ±3.29: the sum lies in 60..153
/// when the band is right; a band 25 % off fails). No penalty (σ_Δ = inf),
/// so the estimate is unbiased and the band is its sampling σ.
#[test]
fn monte_carlo_table_errors_match_the_band() {
    const TRIALS: usize = 100;
    let mut sums = vec![[0.0f64; 3]; JOINTS.len()];
    let mut rms_ratio = 0.0;
    for trial in 0..TRIALS {
        let (s, truth) = spline_sim(1000 + trial as u64, 60, 0.05, 0.02);
        let mut o = curve_options(&s, "2:curve:15deg:inf,3:curve:15deg:inf");
        o.refine.robust = false;
        let cal = identify(&s.robot, &s.dataset, &o).unwrap();
        let curves = cal.curves.as_ref().unwrap();
        for (ji, t) in truth.iter().enumerate() {
            let e = shape_errors(curves.of(t.curve.joint).unwrap(), t);
            let n = e.len();
            for (slot, k) in [n / 4, n / 2, 3 * n / 4].into_iter().enumerate() {
                sums[ji][slot] += (e[k].0 / e[k].1).powi(2);
            }
            let (se, ss): (f64, f64) = e.iter().fold((0.0, 0.0), |a, x| (a.0 + x.0 * x.0, a.1 + x.1 * x.1));
            rms_ratio += (se / ss).sqrt() / (TRIALS * JOINTS.len()) as f64;
        }
    }
    let (lo, hi) = (chi2_quantile(TRIALS as f64, -3.29), chi2_quantile(TRIALS as f64, 3.29));
    println!("χ² sums {sums:?} (limits {lo:.1}..{hi:.1}); mean RMS error / RMS band {rms_ratio:.3}");
    for (ji, s) in sums.iter().enumerate() {
        for v in s {
            assert!((lo..=hi).contains(v), "joint {}: Σ z² = {v:.1} outside {lo:.1}..{hi:.1}", JOINTS[ji] + 1);
        }
    }
}

/// A reading outside a table's calibrated range is never extrapolated:
/// verify predicts that pose with the table held at the range's nearer end
/// and flags its points (the count and the first pose's line, joint,
/// reading and range in `outside_range`); the other poses are unchanged and
/// unflagged; `Model::predict` itself still refuses (None).
#[test]
fn extrapolation_is_flagged_not_extrapolated() {
    let (s, _) = spline_sim(3, 60, 0.05, 0.0);
    let cal = identify(&s.robot, &s.dataset, &curve_options(&s, "2:curve:15deg:inf,3:curve:15deg:inf")).unwrap();
    let file = axcal::formats::result_file(&cal, s.robot.length_unit, 1.0, false).unwrap();
    let model = file.model();
    assert!(model.curves.is_some(), "the result file carries the table");
    let ok = verify(&model, None, &s.dataset).unwrap();
    assert!(ok.after.rms < 1e-6, "inside the range the table predicts: {}", ok.after.rms);
    assert!(ok.outside_range.is_none() && ok.points.iter().all(|p| !p.outside_range));
    let mut ds = s.dataset.clone();
    let hi = file.joint_tables.as_ref().unwrap().tables[0].range[1];
    ds.poses[7].q.as_mut().unwrap()[1] = (hi + 0.5).to_radians();
    let v = verify(&model, None, &ds).unwrap();
    let (n, m) = v.outside_range.clone().expect("the pose outside the range is reported");
    assert_eq!(n, 1);
    assert!(m.contains("joint 2 reading") && m.contains("outside its curve's calibrated range") && m.contains(&format!("{hi:.4}")), "{m}");
    assert!(m.contains(&format!(":{}:", ds.poses[7].points.iter().flatten().next().unwrap().line)), "the line is named: {m}");
    let id = &ds.poses[7].id;
    assert!(v.points.iter().all(|p| p.outside_range == (&p.pose == id)), "exactly pose 7's points are flagged");
    for (a, b) in v.points.iter().zip(&ok.points).filter(|(a, _)| &a.pose != id) {
        assert_eq!(a.after, b.after, "the other poses are predicted as before");
    }
    // held at the end: θ₂ differs from the reading at the range's end by
    // exactly the reading's 0.5° beyond it (the table adds s(hi) to both)
    let q = ds.poses[7].q.clone().unwrap();
    let mut q_hi = q.clone();
    q_hi[1] = hi.to_radians();
    let dir = vec![0.0; q.len()];
    let (t_out, t_hi) = (model.thetas(&q, &dir, None, true).unwrap(), model.thetas(&q_hi, &dir, None, false).unwrap());
    assert!((t_out[1] - t_hi[1] - 0.5f64.to_radians()).abs() < 1e-12, "{} vs {}", t_out[1], t_hi[1]);
    assert!(model.predict(&q, &s.dataset.targets[0]).is_none());
}
