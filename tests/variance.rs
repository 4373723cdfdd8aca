//! Noise from the data (issue #21 item 6): variance components estimated
//! by LS-VCE/REML around the chain fit (`identify --variance-components`),
//! checked against the truth they were simulated with, and verify's
//! error/σ ratio against its χ² band. (The closed-form check of the
//! estimator on a linear model is in `calib::variance`'s unit tests.)
use axcal::calib::variance::{noise_ratio, Component, ComponentEstimate, VarianceComponents, VcSpec};
use axcal::calib::{identify, IdentifyOptions, TrackerModel};
use axcal::formats::result_file;
use axcal::sim::{presets, simulate, Noise, SimOptions, Simulation};
use rayon::prelude::*;

const RANGE: f64 = 0.010; // mm
const ANGLE: f64 = 5e-6; // rad
const REPEAT: f64 = 0.015; // mm

fn sim(seed: u64, poses: usize, validation: usize) -> Simulation {
    simulate(
        &presets::industrial6(),
        &SimOptions {
            seed,
            noise: Noise::Tracker(TrackerModel::at_origin(RANGE, ANGLE)),
            repeatability: REPEAT,
            readings: true,
            free_poses: poses,
            targets: 3,
            validation_poses: validation,
            ..Default::default()
        },
    )
}

fn options(s: &Simulation, full: bool) -> IdentifyOptions {
    let mut o = IdentifyOptions { full_outputs: full, ..Default::default() };
    o.refine.variance = Some(VcSpec::parse("auto", &s.robot, &s.dataset).unwrap());
    o
}

/// The tracker's range and angle σ and the robot's repeatability, each
/// recovered within 1.96 × its quoted 1σ in 95 ± 3 % of 300 seeded
/// trials (40 free poses, 3 targets each). Were the quoted σ right, the
/// count is Binomial(300, 0.95): sd 1.26 %, so ±3 % is ±2.4 sd (a right
/// estimator fails one component's check with probability 1.7 %); a σ
/// quoted 25 % too small gives 88 % coverage, outside.
#[test]
fn components_are_recovered_within_their_quoted_uncertainty() {
    let trials = 300u64;
    let truth = [(Component::Range, RANGE), (Component::Angle, ANGLE), (Component::Repeatability, REPEAT)];
    let hits: Vec<[bool; 3]> = (0..trials)
        .into_par_iter()
        .map(|seed| {
            let s = sim(1000 + seed, 40, 0);
            let cal = identify(&s.robot, &s.dataset, &options(&s, false)).unwrap();
            let v = cal.variance.expect("components");
            assert!(v.converged, "seed {seed}: the components did not settle in {} rounds", v.iterations);
            let mut h = [false; 3];
            for (i, (c, t)) in truth.iter().enumerate() {
                let e = v.components.iter().find(|e| e.component == *c).expect("a component");
                assert!(e.std > 0.0 && e.std.is_finite());
                h[i] = (e.sigma - t).abs() <= 1.96 * e.std;
            }
            h
        })
        .collect();
    for (i, (c, _)) in truth.iter().enumerate() {
        let cover = hits.iter().filter(|h| h[i]).count() as f64 / trials as f64;
        println!("{}: within 1.96 quoted σ in {:.1} % of {trials} trials", c.name(), 100.0 * cover);
        assert!((0.92..=0.98).contains(&cover), "{}: coverage {:.1} % outside 95 ± 3 %", c.name(), 100.0 * cover);
    }
}

/// verify's ratio on held-out poses: with the noise the data were made
/// with, `3N ratio²` is χ²(3N) (up to the calibration's own uncertainty,
/// ≈ p/m ≈ 1 % of the variance with 150 calibration poses, not in the
/// ratio), so the ratio lies in its 95 % band; with every σ doubled it is
/// near 0.5, outside. The ratio from the estimated components (what
/// `axcal verify` prints) is reported.
#[test]
fn verify_ratio_lies_in_the_chi2_band_with_the_true_noise() {
    let s = sim(77, 150, 120);
    let cal = identify(&s.robot, &s.dataset, &options(&s, true)).unwrap();
    let file = result_file(&cal, s.robot.length_unit, axcal::tol::PARALLEL_AXES_DEG, true).unwrap();
    let checked = axcal::formats::verify::verify_result(&file, &s.robot, &s.validation).unwrap();
    let estimated = checked.noise_ratio.clone().expect("a ratio from the result's components");
    let errors: Vec<[f64; 3]> = checked.verification.points.iter().map(|p| p.after_xyz).collect();
    let comp = |c, sigma| ComponentEstimate { component: c, sigma, std: 0.0, redundancy: 0.0, rows: 0.0, at_boundary: false, upper: None };
    let with = |k: f64| VarianceComponents {
        components: vec![comp(Component::Range, k * RANGE), comp(Component::Angle, k * ANGLE), comp(Component::Repeatability, k * REPEAT)],
        correlation: vec![],
        iterations: 0,
        converged: true,
    };
    let truth = noise_ratio(&with(1.0), &s.robot, &s.validation, &errors, None).unwrap();
    println!(
        "verify ratio: true noise {:.4} (95 % band {:.4}-{:.4}, {} points), estimated components {:.4}",
        truth.ratio, truth.band[0], truth.band[1], truth.points, estimated.ratio
    );
    assert_eq!(truth.points, 360);
    assert!(truth.band[0] <= truth.ratio && truth.ratio <= truth.band[1], "{truth:?}");
    let doubled = noise_ratio(&with(2.0), &s.robot, &s.validation, &errors, None).unwrap();
    assert!(doubled.ratio < doubled.band[0], "{doubled:?}");
    assert_eq!(estimated.band, truth.band);
}

/// One tracker σ held at its boundary leaves the other its rows (review of
/// 7fceebc: with the angle held, range got none and the next round refused
/// "a group has no redundancy"): a tracker of true angle σ 0 and range σ
/// 0.01 mm, `range,angle` asked, 40 poses of 3 targets, seeds 1-8; the angle
/// is held, the range estimated, the rounds settled.
///
/// The range σ was biased low here (measured 0.0077-0.0106 mm, z −4.3..+0.8,
/// before `refine::outliers::Cut`): the outlier tests run before the
/// variance rounds, under the robot file's model, whose angle σ the data
/// lack, so a point's whitened norm is ~χ₁ (the range alone), and the χ₃
/// median scale (÷ 1.538) took σ̂ as ~0.44 of its value: the tests cut the
/// true tail of the range noise (0-10 of the 120 points) and a σ
/// estimated from a truncated normal is low. The cut now follows each
/// whitened coordinate's own robust variance (range χ₁, across-beam χ₂):
/// the quantile of `f_r χ²₁ + f_a χ²₂` at the false-alarm rate 5σ̂ means
/// for a χ₃ norm, 1.54e-5 a point. So, robust stage on or off, the range is
/// unbiased as REML's should be: each seed within 3.5 of its quoted 1σ
/// (16 fits: a false failure 16 × 4.7e-4 = 0.8 %), each set's mean z within
/// ±3/√8; and with it on at most one point a seed is cut (a false cut is
/// 1.54e-5 a point: two among 120 have probability 120² / 2 × (1.54e-5)² ≈
/// 2e-6). On main the robust-on seeds cut up to 10 points, z −4.3.
#[test]
fn a_held_angle_sigma_leaves_the_range_its_rows() {
    let fit = |seed: u64, robust: bool| {
        let mut s = simulate(
            &presets::industrial6(),
            &SimOptions {
                seed,
                noise: Noise::Tracker(TrackerModel::at_origin(RANGE, 0.0)),
                readings: true,
                free_poses: 40,
                targets: 3,
                ..Default::default()
            },
        );
        // the robot file's tracker model (the rounds' start) quotes an angle σ the data lack
        s.robot.tracker = Some(TrackerModel::at_origin(RANGE, ANGLE));
        let mut o = IdentifyOptions::default();
        o.refine.robust = robust;
        o.refine.variance = Some(VcSpec::parse("range,angle", &s.robot, &s.dataset).unwrap());
        let cal = identify(&s.robot, &s.dataset, &o).expect("a held angle σ leaves a fit");
        let v = cal.variance.expect("components");
        let get = |c: Component| v.components.iter().find(|e| e.component == c).expect("a component").clone();
        let (r, a) = (get(Component::Range), get(Component::Angle));
        assert!(a.at_boundary, "seed {seed}: true angle σ 0: held, {a:?}");
        assert!(!r.at_boundary && r.std > 0.0, "seed {seed}: range {r:?}");
        assert!(v.converged, "seed {seed}: settled");
        (r, cal.residuals.outlier_points.len())
    };
    for robust in [true, false] {
        let mut zs = Vec::new();
        for seed in 1..=8 {
            let (r, cut) = fit(seed, robust);
            let z = (r.sigma - RANGE) / r.std;
            if robust {
                assert!(cut <= 1, "seed {seed}: {cut} of 120 points cut as outliers (none is one)");
            } else {
                assert!(cut == 0 && r.rows == 120.0, "seed {seed}: every point kept without the robust stage: {r:?}");
            }
            assert!(z.abs() <= 3.5, "seed {seed}, robust {robust}: range {} ± {} (z {z:.2}) against {RANGE}, {cut} cut", r.sigma, r.std);
            zs.push(z);
        }
        let mean = zs.iter().sum::<f64>() / zs.len() as f64;
        println!("range σ with the angle held, robust stage {robust}: z {zs:.2?}, mean {mean:.2}");
        assert!(mean.abs() <= 3.0 / (zs.len() as f64).sqrt(), "robust {robust}: mean z {mean:.2} over {} seeds", zs.len());
    }
}

/// Every σ asked held at its boundary is a finished estimate, not an
/// unsettled one (review of 7fceebc: repeatability alone on data without
/// any wrote converged: false and "the data are fitted exactly").
#[test]
fn a_lone_component_at_its_boundary_is_settled() {
    let s = simulate(
        &presets::industrial6(),
        &SimOptions {
            seed: 6,
            noise: Noise::Tracker(TrackerModel::at_origin(RANGE, ANGLE)),
            readings: true,
            free_poses: 40,
            targets: 3,
            ..Default::default()
        },
    );
    let mut o = IdentifyOptions::default();
    o.refine.variance = Some(VcSpec::parse("repeatability", &s.robot, &s.dataset).unwrap());
    let cal = identify(&s.robot, &s.dataset, &o).expect("a fit");
    let v = cal.variance.expect("components");
    let rep = v.components.iter().find(|e| e.component == Component::Repeatability).expect("repeatability");
    assert!(rep.at_boundary, "no true repeatability: held, {rep:?}");
    assert!(v.converged, "every σ asked at its boundary is settled");
    assert!(!cal.warnings.iter().any(|w| w.contains("fitted exactly")), "{:?}", cal.warnings);
}
