//! verify's error/σ ratio with the calibration's own uncertainty (issue
//! #21 item 6): the result's parameter covariance propagated to each
//! held-out point (`J Σ_p Jᵀ`, calib::predict_cov) beside the measurement
//! and repeatability covariance. Checked (a) against a dense 3N × 3N
//! computation written here, with the geometric columns against the
//! analytic chain columns of `iso9283::evaluate::ModelCovariance` (an
//! independent implementation), and (b) by Monte Carlo: `3N ratio²` is
//! χ²(3N) in every trial, so the mean of ratio² over T trials is 1 with sd
//! √(2 / (3N T)).
use axcal::calib::curve::CurveSpec;
use axcal::calib::drift::DriftOptions;
use axcal::calib::params::Coord;
use axcal::calib::predict_cov::prediction_factor;
use axcal::calib::predict_cov::ParameterCovariance;
use axcal::calib::variance::{noise_ratio, Component, VcSpec};
use axcal::calib::{identify, IdentifyOptions, TermKind, TermSet};
use axcal::formats::result_file;
use axcal::formats::verify::{parameter_covariance, verify_result};
use axcal::geom::Vec3;
use axcal::sim::{presets, simulate, DriftShape, Noise, SimDrift, SimOptions, Simulation};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

const SIGMA: f64 = 0.02; // mm
const REPEAT: f64 = 0.015; // mm
const TARGETS: usize = 3;
/// The Monte Carlo's fresh poses per trial (its χ² has 3 · this · TARGETS degrees of freedom).
const MC_VALIDATION_POSES: usize = 10;

fn sim(seed: u64, poses: usize, validation: usize, drift: bool) -> Simulation {
    simulate(
        &presets::industrial6(),
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: SIGMA },
            repeatability: REPEAT,
            readings: true,
            free_poses: poses,
            targets: TARGETS,
            validation_poses: validation,
            drift: drift.then(|| SimDrift {
                centre: Vec3::zeros(),
                warmup: [0.05, -0.03, 0.04, 10e-6, -5e-6, 15e-6],
                shape: DriftShape::Cubic,
                steps: vec![],
            }),
            ..Default::default()
        },
    )
}

/// The curve tables of the Monte Carlo's `curve` case: (joint, 0-based;
/// knot spacing °). Joint 3 every 20° over its calibrated range,
/// unpenalised: its coefficients are a large share of the predicted
/// variance (the 30° table tested before was 2.4 % of the mean ratio²,
/// which the bound could not tell from zero). Finer (15°, a coefficient per
/// ~3 poses) the linearised Σ_p no longer holds: mean ratio² 1.38.
const CURVES: &[(usize, f64)] = &[(2, 20.0)];

/// Geometry, a harmonic on joint 2, (with `drift`) one drift interval and
/// (with `curve`) an unpenalised table on joint 3 with knots every 30°, the
/// isotropic σ and the repeatability estimated.
fn options(s: &Simulation, drift: bool, curve: bool) -> IdentifyOptions {
    let kinds: Vec<_> = s.robot.joints.clone();
    let mut o = IdentifyOptions {
        full_outputs: true,
        terms: Some(TermSet::parse("2:harmonic1", &kinds).unwrap()),
        drift: drift.then(|| DriftOptions { intervals: Some(1), breaks: vec![], centre: Some(Vec3::zeros()) }),
        curves: CurveSpec { joints: if curve { vec![(2, Some(30f64.to_radians()), Some(f64::INFINITY))] } else { vec![] } },
        ..Default::default()
    };
    o.refine.variance = Some(VcSpec::parse("isotropic,repeatability", &s.robot, &s.dataset).unwrap());
    o
}

/// The ratio verify prints against `eᵀ C⁻¹ e` with `C = V + B Bᵀ` formed
/// densely here (V: σ̂² I per point plus σ̂_rep² between the pose's points,
/// written from the components directly), to 1e-9; and each point's
/// geometric share against the analytic chain columns
/// (`ModelCovariance::prediction`, geometry alone) on a result without
/// terms or drift, to 1e-6.
#[test]
fn ratio_matches_a_dense_computation_and_the_analytic_columns() {
    let s = sim(5, 30, 12, true);
    let cal = identify(&s.robot, &s.dataset, &options(&s, true, false)).unwrap();
    let file = result_file(&cal, s.robot.length_unit, axcal::tol::PARALLEL_AXES_DEG, true).unwrap();
    let checked = verify_result(&file, &s.robot, &s.validation).unwrap();
    let r = checked.noise_ratio.clone().expect("a ratio");
    assert!(r.with_parameters, "{:?}", checked.warnings);
    let model = file.model_for(&s.robot).unwrap();
    let pc = parameter_covariance(&file).unwrap();
    assert!(
        pc.names.iter().any(|n| matches!(n, Coord::Drift { .. }))
            && pc.names.iter().any(|n| matches!(n, Coord::Term { kind: TermKind::Harmonic1 | TermKind::Harmonic2, .. })),
        "{:?}",
        pc.names
    );
    let b = prediction_factor(&model, &s.validation, &pc).unwrap();
    let vc = cal.variance.clone().unwrap();
    let (si, sr) = (vc.sigma(Component::Isotropic).unwrap(), vc.sigma(Component::Repeatability).unwrap());
    let n3 = b.nrows();
    let mut c = &b * b.transpose();
    let mut e = DVector::zeros(n3);
    let mut pose_of = Vec::new();
    for (pi, p) in s.validation.poses.iter().enumerate() {
        pose_of.extend(p.points.iter().flatten().map(|_| pi));
    }
    for (i, pt) in checked.verification.points.iter().enumerate() {
        for d in 0..3 {
            e[3 * i + d] = pt.after_xyz[d];
            for k in 0..pose_of.len() {
                if pose_of[k] == pose_of[i] {
                    c[(3 * i + d, 3 * k + d)] += sr * sr;
                }
            }
            c[(3 * i + d, 3 * i + d)] += si * si;
        }
    }
    let dense = e.dot(&c.clone().cholesky().unwrap().solve(&e));
    let noise_only = e.dot(&(c - &b * b.transpose()).cholesky().unwrap().solve(&e));
    let engine = r.ratio * r.ratio * n3 as f64;
    println!(
        "ratio {:.5} (dense {:.5}), noise alone {:.5} (dense {:.5})",
        r.ratio,
        (dense / n3 as f64).sqrt(),
        r.noise_only,
        (noise_only / n3 as f64).sqrt()
    );
    assert!((engine - dense).abs() <= 1e-9 * dense, "{engine} vs dense {dense}");
    let engine0 = r.noise_only * r.noise_only * n3 as f64;
    assert!((engine0 - noise_only).abs() <= 1e-9 * noise_only, "{engine0} vs dense {noise_only}");
    assert!(dense < noise_only);

    // geometry alone: B_i B_iᵀ against the analytic columns
    let s = sim(6, 30, 12, false);
    let mut o = IdentifyOptions { full_outputs: true, ..Default::default() };
    o.refine.variance = Some(VcSpec::parse("isotropic,repeatability", &s.robot, &s.dataset).unwrap());
    let cal = identify(&s.robot, &s.dataset, &o).unwrap();
    let file = result_file(&cal, s.robot.length_unit, axcal::tol::PARALLEL_AXES_DEG, true).unwrap();
    let cr = axcal::formats::iso::calibrated(&file, &s.robot, None, std::path::Path::new("robot.toml")).unwrap();
    let mc = cr.covariance.expect("a covariance");
    assert!(mc.left_out.is_empty(), "{:?}", mc.left_out);
    let pc = parameter_covariance(&file).unwrap();
    let b = prediction_factor(&cr.model, &s.validation, &pc).unwrap();
    let mut i = 0;
    let mut worst = 0.0f64;
    for p in &s.validation.poses {
        for (t, pt) in p.points.iter().enumerate() {
            if pt.is_none() {
                continue;
            }
            let want = mc.prediction(&cr.model, p.q.as_ref().unwrap(), &s.validation.targets[t]).unwrap();
            let bi = b.rows(3 * i, 3);
            let got = bi * bi.transpose();
            let w = DMatrix::from_fn(3, 3, |r, c| want[(r, c)]);
            let rel = (&got - &w).norm() / w.norm();
            worst = worst.max(rel);
            i += 1;
        }
    }
    println!("per-point J Σ Jᵀ against the analytic columns: worst relative difference {worst:e} over {i} points");
    assert!(worst <= 1e-6, "{worst:e}");
}

/// Monte Carlo over 200 seeded calibrations (20 free poses, 3 targets:
/// m = 180 rows for p = 38 coordinates, so the calibration's own
/// uncertainty is a large share), each verified on 10 fresh poses (30
/// points). Under the true noise (σ, σ_rep) and the result's parameter
/// covariance `3N ratio²` is χ²(90) in every trial, so the mean of ratio²
/// is 1 with sd √(2/(90·200)) = 0.0105: within ±4 sd (0.042); with the
/// noise alone it is above 1.15 (the parameters' share, ≈ p/m ≈ 0.2 on
/// poses like the calibration's, left out). What verify prints (the
/// estimated components: with 20 poses σ_rep's own estimate is uncertain
/// by ~40 % in variance, and 1/σ̂² is biased up by it) is printed, not
/// bounded.
#[test]
fn monte_carlo_ratio_is_one_with_the_parameter_covariance() {
    monte_carlo(false, false);
}

/// The same with a curve table ([`CURVES`]: joint 3, knots every 20° over
/// its calibrated range, no penalty: an unbiased fit, so its
/// covariance is the error's): the tables' free coefficients are in Σ_p
/// (the result file's `joint_tables.covariance`) and their columns in J;
/// same bounds. Discriminating: with the tables' coefficients left out of
/// Σ_p the mean ratio² must miss the bound by more than the bound again
/// (above 1 + 2 × 4 sd = 1.084), so a verify that dropped them fails here.
/// Measured: 1.0258 with them, 2.6934 without, 5.3820 with the noise alone.
#[test]
fn monte_carlo_ratio_is_one_with_a_curve_table() {
    monte_carlo(false, true);
}

/// The same with a drift (a cubic warm-up of 0.07 mm and 19 µrad, one
/// knot interval fitted; the validation poses at their times): the drift's
/// coefficients are in Σ_p and their columns in J; same bounds.
#[test]
fn monte_carlo_ratio_is_one_with_a_drift() {
    monte_carlo(true, false);
}

fn monte_carlo(drift: bool, curve: bool) {
    let trials = 200u64;
    let r: Vec<[f64; 4]> = (0..trials)
        .into_par_iter()
        .map(|seed| {
            let s = sim(500 + seed, 20, MC_VALIDATION_POSES, drift);
            let mut o = options(&s, drift, curve);
            if curve {
                o.curves = CurveSpec { joints: CURVES.iter().map(|&(j, h)| (j, Some(h.to_radians()), Some(f64::INFINITY))).collect() };
            }
            let cal = identify(&s.robot, &s.dataset, &o).unwrap();
            assert_eq!(cal.drift.is_some(), drift);
            assert_eq!(cal.curves.is_some(), curve);
            let file = result_file(&cal, s.robot.length_unit, axcal::tol::PARALLEL_AXES_DEG, true).unwrap();
            let c = verify_result(&file, &s.robot, &s.validation).unwrap();
            assert!(!c.warnings.iter().any(|w| w.contains("curve tables' uncertainty")), "{:?}", c.warnings);
            let printed = c.noise_ratio.expect("a ratio");
            assert!(printed.with_parameters && printed.points == MC_VALIDATION_POSES * TARGETS);
            let pc = parameter_covariance(&file).unwrap();
            let curves = pc.names.iter().filter(|n| matches!(n, Coord::Curve { .. })).count();
            assert_eq!(curves > 0, curve, "{:?}", pc.names);
            let errors: Vec<[f64; 3]> = c.verification.points.iter().map(|p| p.after_xyz).collect();
            let mut truth = cal.variance.clone().unwrap();
            for e in &mut truth.components {
                e.sigma = if e.component == Component::Isotropic { SIGMA } else { REPEAT };
            }
            let model = file.model_for(&s.robot).unwrap();
            let b = prediction_factor(&model, &s.validation, &pc).unwrap();
            let t = noise_ratio(&truth, &s.robot, &s.validation, &errors, Some(&b)).unwrap();
            // the tables' share left out (what verify did before their covariance was kept)
            let keep: Vec<usize> = (0..pc.names.len()).filter(|&i| !matches!(pc.names[i], Coord::Curve { .. })).collect();
            let without = ParameterCovariance {
                names: keep.iter().map(|&i| pc.names[i].clone()).collect(),
                std: keep.iter().map(|&i| pc.std[i]).collect(),
                correlation: keep.iter().map(|&i| keep.iter().map(|&k| pc.correlation[i][k]).collect()).collect(),
            };
            let b0 = prediction_factor(&model, &s.validation, &without).unwrap();
            let t0 = noise_ratio(&truth, &s.robot, &s.validation, &errors, Some(&b0)).unwrap();
            [t.ratio * t.ratio, t.noise_only * t.noise_only, printed.ratio * printed.ratio, t0.ratio * t0.ratio]
        })
        .collect();
    let mean = |k: usize| r.iter().map(|x| x[k]).sum::<f64>() / trials as f64;
    let (with, alone, printed, no_tables) = (mean(0), mean(1), mean(2), mean(3));
    println!(
        "drift {drift}, curve {curve}: mean ratio² over {trials} trials, true noise: {with:.4} with the parameter covariance ({no_tables:.4} without the tables' coefficients), {alone:.4} with the noise alone; verify's (estimated components) {printed:.4}"
    );
    // ratio² × 3N is χ²(3N) per trial (N points): the mean's sd √(2/(3N T)), bounded at 4 sd
    let dof = (3 * MC_VALIDATION_POSES * TARGETS) as f64;
    let bound = 4.0 * (2.0 / (dof * trials as f64)).sqrt();
    assert!((with - 1.0).abs() <= bound, "mean ratio² {with}: not within 1 ± {bound:.4}");
    assert!(alone > 1.15, "noise alone {alone}");
    if curve {
        assert!(no_tables - 1.0 > 2.0 * bound, "without the tables' coefficients {no_tables}: the tables' share is too small to test");
    }
}

/// A check of J through the result file (issue #21 round 2; not an
/// independent differencing: predict_cov forms its columns by the same
/// central differences of the same prediction, so this checks the mapping
/// from file coordinates to model handles and the σ units, which is where
/// 26768e0's bug was): each column of the
/// joint-angle terms and of the curve table, formed by central differences
/// of verify's own prediction (`verify_result`, outside calib::predict_cov)
/// on result files whose coefficient is edited in the file's units, per 1σ
/// of the file; against the engine's column (`prediction_factor` of that one
/// coordinate at its σ), to 1e-6 of the column's norm.
#[test]
fn term_and_table_columns_match_differences_of_edited_result_files() {
    let s = sim(7, 30, 12, false);
    let cal = identify(&s.robot, &s.dataset, &options(&s, false, true)).unwrap();
    let file = result_file(&cal, s.robot.length_unit, axcal::tol::PARALLEL_AXES_DEG, true).unwrap();
    let model = file.model_for(&s.robot).unwrap();
    let pc = parameter_covariance(&file).unwrap();
    let predicted = |f: &axcal::formats::ResultFile| -> Vec<f64> {
        let c = verify_result(f, &s.robot, &s.validation).unwrap();
        // measured − predicted: the prediction's change is minus the error's
        c.verification.points.iter().flat_map(|p| p.after_xyz.map(|x| -x)).collect()
    };
    let engine_column = |name: &str| -> DVector<f64> {
        let k = pc.names.iter().position(|n| n.to_string() == name).unwrap_or_else(|| panic!("{name} not in {:?}", pc.names));
        let one = ParameterCovariance { names: vec![pc.names[k].clone()], std: vec![pc.std[k]], correlation: vec![vec![1.0]] };
        let b = prediction_factor(&model, &s.validation, &one).unwrap();
        DVector::from_column_slice(b.column(0).as_slice())
    };
    let mut checked = 0;
    let mut worst = 0.0f64;
    let mut check = |name: String, edit: &dyn Fn(&mut axcal::formats::ResultFile, f64), sd_file: f64| {
        let h = 1e-3 * sd_file;
        let (mut plus, mut minus) = (file.clone(), file.clone());
        edit(&mut plus, h);
        edit(&mut minus, -h);
        let (a, b) = (predicted(&plus), predicted(&minus));
        let fd = DVector::from_iterator(a.len(), a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * h) * sd_file));
        let e = engine_column(&name);
        let rel = (&fd - &e).norm() / e.norm();
        assert!(e.norm() > 0.0, "{name}: a zero column");
        worst = worst.max(rel);
        checked += 1;
        assert!(rel <= 1e-6, "{name}: relative difference {rel:e} (|column| {:e})", e.norm());
    };
    let terms = file.terms.as_ref().unwrap();
    // (the file lists the coefficients in the set's layout, the covariance its coordinates likewise)
    let term_names: Vec<String> = pc.names.iter().filter(|n| matches!(n, Coord::Term { .. })).map(|n| n.to_string()).collect();
    assert_eq!(term_names.len(), terms.coefficients.len(), "{term_names:?}");
    for (i, c) in terms.coefficients.iter().enumerate() {
        check(term_names[i].clone(), &|f, d| f.terms.as_mut().unwrap().coefficients[i].value += d, c.std.unwrap());
    }
    let tables = file.joint_tables.as_ref().unwrap();
    let cov = tables.covariance.as_ref().expect("the tables' covariance in the file");
    assert!(!cov.names.is_empty());
    for (a, name) in cov.names.iter().enumerate() {
        let Coord::Curve { k, .. } = *name else { panic!("{name} is not a table coefficient") };
        check(name.to_string(), &|f, d| f.joint_tables.as_mut().unwrap().tables[0].coefficients[k] += d, cov.std[a]);
    }
    println!("{checked} columns of terms and table against edited result files: worst relative difference {worst:e}");
}
