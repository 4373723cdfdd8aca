//! ISO 9283 under a calibrated model: the result's covariance propagated
//! into the commanded position (docs/iso9283.md §5). Over many
//! calibrate-then-evaluate runs (a fresh calibration and a fresh ISO run
//! each, seeded) the spread of AP about its mean is compared with the quoted
//! u(AP); the scatter-only u is shown to miss it, so the check can fail.

mod common;
use axcal::calib::{identify, IdentifyOptions, Model};
use axcal::iso9283::evaluate::{evaluate, group, Commander, EvalOptions, McOptions, ModelCovariance};
use axcal::iso9283::simulate::{measure, IsoSim};
use common::iso::*;
use rand::rngs::ChaCha8Rng;
use rand::SeedableRng;

#[test]
fn calibrated_ap_uncertainty_holds_the_calibrations_covariance() {
    let robot = example_robot_with_limits();
    let (_, commanded) = plan_400(&robot, 30);
    let trials = 200;
    let poses = commanded.len();
    // per pose: a known bias (mm), well away from AP = 0 where the linearisation fails
    let bias: Vec<axcal::geom::Vec3> = (0..poses).map(|i| axcal::geom::Vec3::new(0.3, -0.2 + 0.05 * i as f64, 0.15)).collect();
    let mut ap: Vec<Vec<f64>> = Vec::new();
    let (mut u, mut us) = (Vec::new(), Vec::new());
    // one robot and one design (40 free poses with readings, two SMRs); the calibration's noise fresh each trial
    let so = axcal::sim::SimOptions {
        seed: 1,
        noise: axcal::sim::Noise::Isotropic { sigma: 0.05 },
        readings: true,
        free_poses: 40,
        validation_poses: 0,
        ..Default::default()
    };
    let truth_sim = axcal::sim::simulate(&robot, &so);
    for trial in 0..trials {
        let ds = remeasure(&truth_sim.dataset, &truth_sim, 0.05, 1000 + trial as u64);
        let cal = identify(&truth_sim.robot, &ds, &IdentifyOptions::default()).expect("identify");
        let model = Model::geometric(&cal);
        let id = cal.identifiability.as_ref().expect("identifiability");
        let mc = ModelCovariance::from_parts(&model, &id.coordinates, &id.parameter_std, &id.correlation).expect("covariance");
        assert!(mc.left_out.is_empty(), "{:?}", mc.left_out);
        let names = ds.targets.clone();
        let t = &truth_sim.truth;
        let truth = |q: &[f64], k: usize| {
            let th: Vec<f64> = q.iter().zip(&t.reference_q).map(|(a, b)| a - b).collect();
            t.chain.predict(&th, &t.targets[k])
        };
        let iso = IsoSim {
            truth: &truth,
            targets: names.clone(),
            commanded: commanded.clone(),
            cycles: 30,
            bias: bias.clone(),
            repeatability: 0.01,
            noise: axcal::sim::Noise::Isotropic { sigma: 0.005 },
            rotation_bias: Vec::new(),
            rotation_repeatability: 0.0,
            pivot: 0,
        };
        let run_ds = measure(&iso, &mut ChaCha8Rng::seed_from_u64(77 + trial as u64));
        let run = group(&run_ds, &truth_sim.robot, Some(&commanded)).unwrap();
        let o = EvalOptions { mc: McOptions { seed: trial as u64, batch: 100, max_batches: 2, digits: 1 }, ..Default::default() };
        let m = evaluate(&run, &Commander::Calibrated(&model, None, Some(&mc)), "calibrated", "test", &o, 1.0).unwrap();
        if ap.is_empty() {
            ap = vec![Vec::new(); m.poses.len()];
            u = vec![Vec::new(); m.poses.len()];
            us = vec![Vec::new(); m.poses.len()];
        }
        for (k, f) in m.poses.iter().enumerate() {
            assert!(f.ap_budget.model_variance.is_some_and(|v| v > 0.0));
            ap[k].push(f.ap.value);
            u[k].push(f.ap.u);
            us[k].push(f.ap_budget.scatter_u);
        }
    }
    let c = ap.len() as f64;
    let pooled = |x: &[Vec<f64>]| (x.iter().map(|v| v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sum::<f64>() / c).sqrt();
    let spread = (ap.iter().map(|v| ref_sd(v).1.powi(2)).sum::<f64>() / c).sqrt();
    let ratio = pooled(&u) / spread;
    let scatter_only = pooled(&us) / spread;
    // the brief's band [0.85, 1.15]: the spread of one cluster over 200 runs has a relative
    // 1σ of 1/sqrt(2 · 199) = 0.05 (clusters of one run share its calibration, so pooling
    // gains less than sqrt(10)): the band is 0.15 / 0.0501 = 2.99 of those σ
    let sd1 = 1.0 / (2.0 * (trials as f64 - 1.0)).sqrt();
    assert!(0.15 >= 2.95 * sd1, "band 0.15 is under 2.95 σ ({sd1}) of {trials} runs");
    eprintln!("calibrated: u(AP)/spread {ratio:.3}, scatter-only {scatter_only:.3} over {trials} runs x {c} clusters (1σ of one cluster's ratio {sd1:.3})");
    assert!((0.85..=1.15).contains(&ratio), "u(AP) {} vs spread {spread}: ratio {ratio}", pooled(&u));
    assert!(scatter_only < 0.6, "the scatter alone ({scatter_only}) should miss the calibration's share: the check could not fail");
}

/// The poses of `ds` measured again on `truth`'s robot: each point at the true
/// position for the pose's true joint values, plus isotropic noise σ (seeded).
fn remeasure(ds: &axcal::calib::Dataset, truth: &axcal::sim::Simulation, sigma: f64, seed: u64) -> axcal::calib::Dataset {
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = ds.clone();
    let t = &truth.truth;
    for p in out.poses.iter_mut() {
        let q = p.q.clone().expect("readings");
        let th: Vec<f64> = q.iter().zip(&t.reference_q).map(|(a, b)| a - b).collect();
        for (k, pt) in p.points.iter_mut().enumerate() {
            if let Some(pt) = pt {
                let x = t.chain.predict(&th, &t.targets[k]);
                let g = axcal::geom::Vec3::new(
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                );
                pt.pos = x + g * sigma;
            }
        }
    }
    out
}
