//! Circle and chain estimators against simulated truth and the Cramér–Rao bound.

mod common;
use axcal::calib::params::Family;
use axcal::calib::refine::{cramer_rao, problem_at, Estimate, RefineOptions, Scope};
use axcal::calib::uncertainty::axis_std;
use axcal::calib::{identify, Dataset, IdentifyOptions, Method, Robot};
use axcal::geom::{angle_between, Vec3};
use axcal::kin::{dh_from_chain, JointKind};
use axcal::nlls::{check_columns, check_gradients, ColumnOptions};
use axcal::sim::{presets, simulate, Noise, SimOptions, Simulation};
use common::*;

fn opts(method: Method) -> IdentifyOptions {
    IdentifyOptions { method, ..Default::default() }
}

fn truth_estimate(s: &Simulation) -> Estimate {
    Estimate {
        lines: s.truth.chain.joints.iter().map(|j| j.line).collect(),
        targets: s.truth.targets.clone(),
        thetas: s.truth.thetas.clone(),
        ..Default::default()
    }
}

/// Zero noise: circle and chain recover every axis, target and joint value
/// to 1e-9 (relative to the robot's 3 m), 1-3 targets, with and without
/// readings, 6R industrial, UR-like (three parallel axes), SCARA (RRPR).
#[test]
fn exact_recovery_at_zero_noise() {
    for name in presets::NAMES {
        for readings in [false, true] {
            for targets in 1..=3 {
                for method in [Method::Circle, Method::Chain] {
                    let robot = presets::by_name(name).unwrap();
                    let s = simulate(&robot, &SimOptions { readings, targets, seed: 21, poses_per_sweep: 8, ..Default::default() });
                    let cal = identify(&s.robot, &s.dataset, &opts(method)).unwrap();
                    assert_exact(&s, &cal, &format!("{name} {method:?} readings={readings} targets={targets}"));
                    assert_eq!(cal.residuals.outlier_points.len(), 0, "{name} {method:?}: no outliers at zero noise");
                }
            }
        }
    }
}

/// Per-axis RMS errors (direction rad, position mm at the targets' centroid)
/// over trials, and the Cramér–Rao bound at the same point.
struct Study {
    err2: Vec<(f64, f64)>,
    bound: Vec<(f64, f64)>,
    trials: usize,
}

impl Study {
    fn new(n: usize) -> Self {
        Study { err2: vec![(0.0, 0.0); n], bound: vec![(0.0, 0.0); n], trials: 0 }
    }
    fn ratios(&self) -> Vec<(f64, f64)> {
        self.err2
            .iter()
            .zip(&self.bound)
            .map(|(e, b)| {
                (
                    (e.0 / self.trials as f64).sqrt() / (b.0 / self.trials as f64).sqrt(),
                    (e.1 / self.trials as f64).sqrt() / (b.1 / self.trials as f64).sqrt(),
                )
            })
            .collect()
    }
}

/// Adds one trial: the estimator's per-axis errors and, at the same point,
/// the bound of `scope(joint)` (the chain's, or the one sweep a circle uses).
fn accumulate_with(
    study: &mut Study,
    s: &Simulation,
    ds: &Dataset,
    robot: &Robot,
    method: Method,
    refine: &RefineOptions,
    scope: &dyn Fn(usize) -> Scope,
) {
    let cal = identify(robot, ds, &IdentifyOptions { method, refine: refine.clone(), ..Default::default() }).unwrap();
    let at = centroid(&s.truth.targets);
    for (j, (d, p)) in axis_errors(&s.truth.chain, &cal.chain, &at).into_iter().enumerate() {
        let (cov, blocks) = cramer_rao(ds, robot, &truth_estimate(s), scope(j), 1.0).unwrap();
        let id = blocks.get(Family::Axis, j).unwrap();
        let line = s.truth.chain.joints[j].line;
        let sd = axis_std(robot.joints[j], &cov.block(id, id).unwrap(), line.dir.dot(&(at - line.point)));
        study.err2[j].0 += d * d;
        study.err2[j].1 += p * p;
        study.bound[j].0 += sd.direction.unwrap().powi(2);
        study.bound[j].1 += sd.point.unwrap_or(0.0).powi(2);
    }
    study.trials += 1;
}

fn accumulate(study: &mut Study, s: &Simulation, ds: &Dataset, robot: &Robot, method: Method, refine: &RefineOptions) {
    accumulate_with(study, s, ds, robot, method, refine, &|_| Scope::Chain);
}

/// σ = 0.02 mm, 300 seeded trials (each a new robot): the chain estimator's
/// RMS error per axis over its own Cramér–Rao bound (the whitened Jacobian at
/// the truth, per-pose angles as nuisance parameters) is within [0.85, 1.1];
/// the circle fit ≤ 1.3; the closed form is reported. With 300 trials the
/// RMS of a 2-D error is known to ±2.9 % (1σ), so 1.1 is 3.4σ above an
/// efficient estimator and 0.85 5σ below.
#[test]
fn chain_reaches_the_cramer_rao_bound() {
    let sigma = 0.02;
    let trials = 300;
    let n = 6;
    let (mut chain, mut circle, mut closed, mut circle_own) = (Study::new(n), Study::new(n), Study::new(n), Study::new(n));
    for seed in 0..trials {
        let robot = presets::industrial6();
        let s = simulate(
            &robot,
            &SimOptions { seed: 1000 + seed, noise: Noise::Isotropic { sigma }, poses_per_sweep: 20, ..Default::default() },
        );
        let ds = s.dataset.with_sigma(sigma);
        accumulate(&mut chain, &s, &ds, &s.robot, Method::Chain, &RefineOptions::default());
        accumulate(&mut circle, &s, &ds, &s.robot, Method::Circle, &RefineOptions::default());
        accumulate(&mut closed, &s, &ds, &s.robot, Method::ClosedForm, &RefineOptions::default());
        accumulate_circle_own(&mut circle_own, &s, &ds, &s.robot);
    }
    println!("RMS error / CRB per axis (direction, position):");
    for (name, st) in [("chain", &chain), ("circle", &circle), ("closed-form", &closed)] {
        let r: Vec<String> = st.ratios().iter().map(|(a, b)| format!("{a:.3}/{b:.3}")).collect();
        println!("  {name:<12} {}", r.join("  "));
    }
    for (j, (d, p)) in chain.ratios().into_iter().enumerate() {
        assert!((0.85..=1.1).contains(&d) && (0.85..=1.1).contains(&p), "chain axis {}: {d:.3} {p:.3}", j + 1);
    }
    // The circle fit uses each sweep alone (its home targets are its own
    // parameters), so its bound is that of its sweep: within 1.3 of it.
    for (j, (d, p)) in circle_own.ratios().into_iter().enumerate() {
        assert!(d <= 1.3 && p <= 1.3 && d >= 0.85, "circle axis {} against its own bound: {d:.3} {p:.3}", j + 1);
    }
    println!("  circle / own {:?}", circle_own.ratios().iter().map(|(a, b)| format!("{a:.3}/{b:.3}")).collect::<Vec<_>>());
}

/// The circle estimator's error against the bound of the one sweep it uses.
fn accumulate_circle_own(study: &mut Study, s: &Simulation, ds: &Dataset, robot: &Robot) {
    let sweep_of = |j: usize| Scope::Sweep(ds.sweeps.iter().position(|w| w.joint == j + 1).unwrap());
    accumulate_with(study, s, ds, robot, Method::Circle, &RefineOptions::default(), &sweep_of);
}

/// Laser-tracker noise (10 µm along the beam, 5 µrad ≈ 15 µm across at 3 m):
/// weighting each point by the [tracker] model's covariance beats equal
/// weights and reaches the bound.
#[test]
fn tracker_weighting_beats_isotropic_and_reaches_the_bound() {
    let tracker = axcal::calib::TrackerModel::at_origin(0.002, 5e-6);
    let trials = 150;
    let (mut weighted, mut equal) = (Study::new(6), Study::new(6));
    for seed in 0..trials {
        let robot = presets::industrial6();
        let s =
            simulate(&robot, &SimOptions { seed: 5000 + seed, noise: Noise::Tracker(tracker), poses_per_sweep: 20, ..Default::default() });
        let mut r_w = s.robot.clone();
        r_w.tracker = Some(tracker);
        accumulate(&mut weighted, &s, &s.dataset, &r_w, Method::Chain, &RefineOptions::default());
        let mut r_e = s.robot.clone();
        r_e.tracker = None;
        // Bound for the equal-weight fit is still the weighted one (it is the CRB).
        let cal = identify(&r_e, &s.dataset, &opts(Method::Chain)).unwrap();
        let at = centroid(&s.truth.targets);
        for (j, (d, p)) in axis_errors(&s.truth.chain, &cal.chain, &at).into_iter().enumerate() {
            equal.err2[j].0 += d * d;
            equal.err2[j].1 += p * p;
        }
        equal.trials += 1;
        equal.bound.clone_from(&weighted.bound);
    }
    let w = weighted.ratios();
    let e = equal.ratios();
    println!("tracker noise, RMS/CRB per axis: weighted {:?}\n  equal weights {:?}", w, e);
    let (sw, se): (f64, f64) = (weighted.err2.iter().map(|x| x.0).sum(), equal.err2.iter().map(|x| x.0).sum());
    assert!(sw < se, "weighted direction error² {sw:e} vs equal {se:e}");
    for (j, (d, p)) in w.into_iter().enumerate() {
        // 150 trials: RMS known to ±4.1 %; 1.15 is 3.7σ above the bound.
        assert!(d <= 1.15 && p <= 1.15, "weighted axis {}: {d:.3} {p:.3}", j + 1);
    }
}

/// 3 % gross outliers of 0.5-5 mm: the robust chain stays within 1.2× the
/// clean bound and flags exactly the injected outliers; plain least squares
/// (robust stage off, no rejection) does not stay within it.
#[test]
fn robust_chain_rejects_gross_outliers() {
    let sigma = 0.02;
    let trials = 200;
    let (mut robust, mut plain) = (Study::new(6), Study::new(6));
    let (mut injected, mut found, mut partner, mut unexplained, mut points) = (0, 0, 0, 0, 0);
    for seed in 0..trials {
        let robot = presets::industrial6();
        let s = simulate(
            &robot,
            &SimOptions {
                seed: 9000 + seed,
                noise: Noise::Isotropic { sigma },
                outlier_fraction: 0.03,
                poses_per_sweep: 20,
                ..Default::default()
            },
        );
        let ds = s.dataset.with_sigma(sigma);
        // the clean bound: the same data without the outliers' points changes nothing in J at the truth
        accumulate(&mut robust, &s, &ds, &s.robot, Method::Chain, &RefineOptions::default());
        accumulate(&mut plain, &s, &ds, &s.robot, Method::Chain, &RefineOptions { robust: false, ..Default::default() });
        let cal = identify(&s.robot, &ds, &opts(Method::Chain)).unwrap();
        let flagged: Vec<(String, String)> = cal.residuals.outlier_points.clone();
        let truth: Vec<(String, String)> = s.truth.outliers.iter().map(|&(p, t)| (ds.poses[p].id.clone(), ds.targets[t].clone())).collect();
        injected += truth.len();
        points += ds.point_count();
        found += truth.iter().filter(|x| flagged.contains(x)).count();
        for f in flagged.iter().filter(|x| !truth.contains(x)) {
            if truth.iter().any(|t| t.0 == f.0) {
                partner += 1;
            } else {
                unexplained += 1;
            }
        }
    }
    let r = robust.ratios();
    let p = plain.ratios();
    println!("outliers: injected {injected}, flagged {found}; also flagged: {partner} partners in an outlier's pose, {unexplained} others, of {points} points\n  robust RMS/CRB {r:?}\n  plain {p:?}");
    assert_eq!(found, injected, "every injected outlier (≥ 25σ) is flagged");
    // A point beyond 5σ̂ with no outlier in its pose: P(χ²₃ > 25) = 1.5e-5, so
    // about 0.7 expected over 48,000 points; P(Poisson(0.7) > 4) < 0.1 %.
    assert!(unexplained <= 4, "{unexplained} false outliers in clean poses");
    // In a pose with two targets a purely tangential outlier and its partner
    // cannot be told apart; such mix-ups stay a small share of the outliers.
    assert!(partner * 20 <= injected, "{partner} partners flagged for {injected} outliers");
    for (j, (d, pp)) in r.iter().enumerate() {
        assert!(*d <= 1.2 && *pp <= 1.2, "robust axis {}: {d:.3} {pp:.3}", j + 1);
    }
    assert!(p.iter().any(|(d, pp)| *d > 1.2 || *pp > 1.2), "plain least squares should break the bound: {p:?}");
}

/// Free poses with readings (no sweeps), seeded from the nominal model the
/// truth departs from by 0.05-0.3° and 0.1-1 mm per axis: the chain converges
/// to the truth (exactly at zero noise).
#[test]
fn free_poses_from_the_nominal_model_converge() {
    for name in ["industrial6", "ur-like"] {
        let robot = presets::by_name(name).unwrap();
        let s = simulate(&robot, &SimOptions { seed: 33, readings: true, validation_poses: 150, targets: 2, ..Default::default() });
        let free = s.validation.clone();
        let cal = identify(&s.robot, &free, &opts(Method::Chain)).unwrap();
        let at = centroid(&s.truth.targets_zero);
        for (j, (d, p)) in axis_errors(&s.truth.chain_zero, &cal.chain, &at).into_iter().enumerate() {
            assert!(d < 1e-9 && p < 3e-6, "{name} joint {}: {d:e} rad {p:e} mm", j + 1);
        }
        assert!(cal.nominal_rms.unwrap() > 0.1, "the nominal model was really off");
    }
}

/// Parallel axes after the chain fit: Hayati rows, no kilometre offsets,
/// and the propagated DH 1σ (`dh_std`) is the real spread: over
/// [`DH_MC_TRIALS`] noisy simulations the z-score (error against the truth's
/// DH, over the quoted σ) of every parameter of rows 2-5 has an RMS within
/// the χ² band of that trial count (Wilson–Hilferty quantiles at a 1e-4
/// two-sided level per parameter, Bonferroni over the ~17 compared: the
/// band is about [0.70, 1.32] at 80 trials, so a σ off by 10× or by 1.5× fails).
#[test]
fn chain_dh_on_parallel_axes_is_hayati() {
    const DH_MC_TRIALS: usize = 80;
    let robot = presets::ur_like();
    let names = ["θ", "d", "a", "α", "β"];
    let mut z2 = vec![[0.0f64; 5]; 6];
    let mut count = vec![[0usize; 5]; 6];
    for trial in 0..DH_MC_TRIALS {
        let s = simulate(&robot, &SimOptions { seed: 4000 + trial as u64, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() });
        let cal = identify(&s.robot, &s.dataset, &opts(Method::Chain)).unwrap();
        let o = opts(Method::Chain);
        let t = dh_from_chain(&cal.chain, o.parallel_deg).unwrap();
        let truth = dh_from_chain(&s.truth.chain, o.parallel_deg).unwrap();
        if trial == 0 {
            assert!(t.rows[1].beta.is_some() && t.rows[2].beta.is_some(), "joints 2∥3∥4");
            for r in &t.rows {
                assert!(r.d.abs() < 5000.0 && r.a.abs() < 5000.0, "{r:?}");
            }
            assert_eq!(cal.dh_std.len(), 6);
        }
        // Rows 2-5: row 1's d and θ hang on the arbitrary point and frame 0 of
        // axis 1, and row 6 is the placeholder.
        for i in 1..5 {
            let (e, r, sd) = (&t.rows[i], &truth.rows[i], &cal.dh_std[i]);
            assert_eq!(e.beta.is_some(), r.beta.is_some(), "row {}: Hayati in both", i + 1);
            let err = [
                axcal::geom::wrap_pi(e.theta - r.theta),
                e.d - r.d,
                e.a - r.a,
                axcal::geom::wrap_pi(e.alpha - r.alpha),
                e.beta.unwrap_or(0.0) - r.beta.unwrap_or(0.0),
            ];
            let q = [sd.theta, sd.d, sd.a, sd.alpha, sd.beta.unwrap_or(0.0)];
            for k in 0..5 {
                if q[k] > 0.0 {
                    z2[i][k] += (err[k] / q[k]).powi(2);
                    count[i][k] += 1;
                } else {
                    // Only a fixed parameter (Hayati's d = 0, no β) has no σ.
                    assert!(err[k].abs() < 1e-9 && (k == 1 || k == 4), "row {} {}: σ 0 but error {:e}", i + 1, names[k], err[k]);
                }
            }
        }
    }
    // χ²(T) quantiles by Wilson–Hilferty; z of a 5e-5 tail.
    let chi2 = |k: f64, z: f64| k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3);
    let mut compared = 0;
    for i in 1..5 {
        for k in 0..5 {
            let n = count[i][k];
            if n == 0 {
                continue;
            }
            assert_eq!(n, DH_MC_TRIALS, "row {} {}: a σ in every trial or none", i + 1, names[k]);
            let rms_z = (z2[i][k] / n as f64).sqrt();
            let (lo, hi) = ((chi2(n as f64, -3.89) / n as f64).sqrt(), (chi2(n as f64, 3.89) / n as f64).sqrt());
            println!("row {} {}: RMS z {rms_z:.3} (band {lo:.3}-{hi:.3})", i + 1, names[k]);
            assert!((lo..hi).contains(&rms_z), "row {} {}: RMS z {rms_z:.3} outside [{lo:.3}, {hi:.3}]", i + 1, names[k]);
            compared += 1;
        }
    }
    assert!(compared >= 14, "{compared} parameters compared");
}

/// The analytic Jacobians of every residual block of the chain (with and
/// without readings, revolute and prismatic) agree with central differences.
#[test]
fn gradient_checker_passes_on_every_chain_residual() {
    for name in presets::NAMES {
        for readings in [false, true] {
            let robot = presets::by_name(name).unwrap();
            let s = simulate(&robot, &SimOptions { seed: 2, readings, poses_per_sweep: 4, targets: 2, ..Default::default() });
            let p = problem_at(&s.dataset, &s.robot, &truth_estimate(&s), Scope::Chain);
            let checks = check_gradients(&p, 1e-6);
            assert!(!checks.is_empty());
            for c in checks {
                assert!(c.max_rel_error < 1e-6, "{name} readings={readings}: {c:?}");
            }
            // and every column on its own (an error in a small column hides from the block's scale)
            for c in check_columns(&p, &ColumnOptions::default()) {
                assert!(c.passed(), "{name} readings={readings}: {c:?}");
            }
        }
    }
}

/// Uncertainties: quoted 1σ match the spread of the errors (the z-scores of
/// direction errors have RMS ≈ 1), and identifiability is reported.
#[test]
fn quoted_uncertainties_are_honest() {
    let sigma = 0.02;
    let mut z2 = 0.0;
    let mut k = 0;
    for seed in 0..100 {
        let robot = presets::industrial6();
        let s = simulate(
            &robot,
            &SimOptions { seed: 700 + seed, noise: Noise::Isotropic { sigma }, poses_per_sweep: 15, ..Default::default() },
        );
        let cal = identify(&s.robot, &s.dataset, &opts(Method::Chain)).unwrap();
        for (j, t) in s.truth.chain.joints.iter().enumerate() {
            let d = angle_between(&t.line.dir, &cal.chain.joints[j].line.dir);
            // E[d²] = C₀₀ + C₁₁ = σ_dir²: z² has expectation 1.
            z2 += (d / cal.axis_std[j].direction.unwrap()).powi(2);
            k += 1;
        }
        let id = cal.identifiability.as_ref().unwrap();
        assert!(id.unidentifiable.is_empty() && id.condition_number.is_finite());
        assert!((cal.sigma_hat.unwrap() - sigma).abs() < 0.15 * sigma, "σ̂ {} (no noise model: in mm)", cal.sigma_hat.unwrap());
    }
    let rms_z = (z2 / k as f64).sqrt();
    println!("RMS z of direction errors against quoted 1σ: {rms_z:.3}");
    // 600 axis samples, 2 dof each: RMS z known to ±2 % (1σ).
    assert!((0.9..1.1).contains(&rms_z), "{rms_z}");
    let _ = (Vec3::zeros(), JointKind::Revolute);
}

/// Without readings every sweep starts at home: a sweep measured after the
/// robot moved by 1 mm is named in a warning ("was the robot moved?"), or
/// refused with the flag.
#[test]
fn moved_home_is_reported() {
    let robot = presets::industrial6();
    let mut s = simulate(&robot, &SimOptions { seed: 6, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() });
    let sw = s.dataset.sweeps[3].clone();
    for &p in &sw.poses {
        for pt in s.dataset.poses[p].points.iter_mut().flatten() {
            pt.pos += Vec3::new(1.0, 0.0, 0.0);
        }
    }
    let cal = identify(&s.robot, &s.dataset, &opts(Method::Chain)).unwrap();
    assert!(cal.warnings.iter().any(|w| w.contains("sweep '4'") && w.contains("moved")), "{:?}", cal.warnings);
    let e = identify(&s.robot, &s.dataset, &IdentifyOptions { refuse_moved_home: true, ..opts(Method::Chain) }).unwrap_err();
    assert!(e.to_string().contains("sweep '4'"), "{e}");
}

/// Free poses in which joint 6 never moves: axis 6 cannot be identified.
/// The fit still succeeds (exit 0) and says so in a sentence naming it:
/// by default axis 6 is held at the seed (the gauge), named held; with the
/// gauge off (`--free-unidentifiable`) it is named as the null space.
#[test]
fn unidentifiable_axis_is_named() {
    let robot = presets::industrial6();
    let mut s = simulate(&robot, &SimOptions { seed: 9, readings: true, validation_poses: 120, ..Default::default() });
    // Re-measure the free poses with joint 6 held at zero.
    for p in s.validation.poses.iter_mut() {
        let q = p.q.as_mut().unwrap();
        q[5] = 0.0;
        for (t, pt) in p.points.iter_mut().enumerate() {
            pt.as_mut().unwrap().pos = s.truth.chain_zero.predict(q, &s.truth.targets_zero[t]);
        }
    }
    let cal = identify(&s.robot, &s.validation, &opts(Method::Chain)).unwrap();
    let id = cal.identifiability.as_ref().unwrap();
    assert!(id.unidentifiable.is_empty(), "held, so no null space is left: {:?}", id.unidentifiable);
    assert_eq!(id.held.iter().map(|h| (h.name.as_str(), h.from.name())).collect::<Vec<_>>(), vec![("axis 6", "seed")]);
    assert!(id.condition_number.is_finite());
    assert!(cal.warnings.iter().any(|w| w
        == "the data cannot identify axis 6 at all (4 parameters) (does joint 6 move in these data?): held at the seed (the gauge; identify --free-unidentifiable fits it)"));
    let mut free = opts(Method::Chain);
    free.refine.gauge = false;
    let cal_free = identify(&s.robot, &s.validation, &free).unwrap();
    assert_eq!(
        cal_free.identifiability.as_ref().unwrap().unidentifiable,
        vec!["the data cannot identify axis 6 at all (4 parameters) (does joint 6 move in these data?)".to_string()]
    );
    assert!(cal_free.warnings.iter().any(|w| w.contains("cannot identify axis 6")));
    // Everything else is still recovered exactly.
    let at = centroid(&s.truth.targets_zero);
    for (j, (d, p)) in axis_errors(&s.truth.chain_zero, &cal.chain, &at).into_iter().enumerate().take(5) {
        assert!(d < 1e-7 && p < 1e-5, "joint {}: {d:e} {p:e}", j + 1);
    }
}

/// Real sweeps lose sight of a target now and then, and a joint may be swept
/// twice: at zero noise every estimator still recovers the truth exactly.
#[test]
fn occlusions_and_repeated_sweeps() {
    for readings in [false, true] {
        let robot = presets::industrial6();
        let mut s = simulate(&robot, &SimOptions { seed: 41, readings, poses_per_sweep: 12, targets: 3, ..Default::default() });
        // every third pose loses one target (never at home, never two at once)
        for (i, p) in s.dataset.poses.iter_mut().enumerate() {
            if i % 3 == 1 {
                p.points[i % 2 + 1] = None;
            }
        }
        // joint 2 swept a second time: same poses under a new sweep label
        let sw = s.dataset.sweeps[1].clone();
        let mut new_poses = Vec::new();
        for &p in &sw.poses {
            let mut q = s.dataset.poses[p].clone();
            q.id = format!("{}-again", q.id);
            q.sweep = Some(s.dataset.sweeps.len());
            new_poses.push(s.dataset.poses.len());
            s.truth.thetas.push(s.truth.thetas[p].clone());
            s.dataset.poses.push(q);
        }
        s.dataset.sweeps.push(axcal::calib::Sweep { label: "2b".into(), joint: 2, poses: new_poses, line: 0 });
        for method in [Method::ClosedForm, Method::Circle, Method::Chain] {
            let cal = identify(&s.robot, &s.dataset, &opts(method)).unwrap();
            assert_exact(&s, &cal, &format!("readings={readings} {method:?}"));
        }
    }
}
