//! Adaptive trial counts (`trials = "auto"`, JCGM 101 §7.9; #27) on a case
//! with a known answer, the linear-Gaussian one: y = Aθ + e, e ~ N(0, σ²I),
//! θ̂ = (AᵀA)⁻¹Aᵀy, so θ̂ − θ ~ N(0, σ²(AᵀA)⁻¹) and the RMS error is exactly
//! σ√tr((AᵀA)⁻¹) (the Cramér–Rao bound, attained). Each trial's squared
//! error goes into the study's own sums (`Agg`) as a direction error, in
//! blocks and runs seeded as a study's are, and the study's stopping rule
//! (`stop_run`) decides; the stopped RMS is compared with the analytic
//! value. Then the adaptive study end to end: one process, any thread count,
//! the same table; the count it used recorded; merge refuses a cut-short run.

use axcal::sim::study::{merge, next_round, run, run_blocks, stop_run, trial_seed, Agg, StudyConfig, Tolerance, BLOCK, RUN_BLOCKS};
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use std::collections::BTreeMap;

fn cfg(text: &str) -> StudyConfig {
    toml::from_str(text).unwrap()
}

/// The linear-Gaussian case: (estimator B = (AᵀA)⁻¹Aᵀ, σ, analytic RMS error in µrad).
fn case() -> (DMatrix<f64>, f64, f64) {
    let (m, n) = (12, 3);
    let a = DMatrix::from_fn(m, n, |i, j| ((i + 1) as f64 * (j as f64 + 0.7)).sin() + if i % n == j { 1.0 } else { 0.0 });
    let ata_inv = (a.transpose() * &a).try_inverse().unwrap();
    let b = &ata_inv * a.transpose();
    let sigma = 1e-4;
    (b, sigma, sigma * ata_inv.trace().sqrt() * 1e6)
}

/// One block of 10 trials of grid point 0, seeded as a study's trials are.
fn block(seed: u64, bi: usize, b: &DMatrix<f64>, sigma: f64) -> Agg {
    let mut a = Agg {
        dir2: vec![0.0],
        pos2: vec![0.0],
        bdir2: vec![0.0],
        bpos2: vec![0.0],
        hdir: vec![BTreeMap::new()],
        hpos: vec![BTreeMap::new()],
        ..Default::default()
    };
    for i in bi * BLOCK..(bi + 1) * BLOCK {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(trial_seed(seed, 0, i));
        let e = DVector::from_fn(b.ncols(), |_, _| sigma * rng.sample::<f64, _>(rand_distr::StandardNormal));
        a.dir2[0] += (b * e).norm_squared();
        a.trials += 1;
    }
    a
}

/// Runs the adaptive procedure on the linear-Gaussian case: (stopped RMS µrad, trials).
fn adaptive(seed: u64, tol: &str) -> (f64, usize) {
    let c = cfg(&format!("seed = {seed}\ntrials = \"auto\"\ntolerance = {tol}\nestimators = [\"chain\"]\n"));
    let (b, sigma, _) = case();
    // the study's own rounds: next_round names the blocks, stop_run (inside it) decides
    let mut blocks: Vec<(usize, usize, usize, Agg)> = Vec::new();
    loop {
        let work = next_round(&c, &blocks).unwrap();
        if work.is_empty() {
            break;
        }
        blocks.extend(work.iter().map(|&(g, bi)| (g, 0, bi, block(seed, bi, &b, sigma))));
    }
    let mut all = Agg::default();
    blocks.sort_by_key(|b| b.2);
    for (_, _, _, a) in &blocks {
        all.fold(a);
    }
    let runs: Vec<Vec<Agg>> = blocks
        .chunks(RUN_BLOCKS)
        .map(|c| {
            vec![c.iter().fold(Agg::default(), |mut s, b| {
                s.fold(&b.3);
                s
            })]
        })
        .collect();
    assert_eq!(stop_run(&c, &runs), Some(runs.len()));
    (all.dir_rms(0) * 1e6, all.trials)
}

#[test]
fn tolerance_words_and_delta() {
    assert_eq!(Tolerance::parse("2 significant digits").unwrap(), Tolerance::Digits(2));
    assert_eq!(Tolerance::parse(" dir_urad=0.5, pos_mm=1e-3 ").unwrap(), Tolerance::Absolute { dir_urad: 0.5, pos_mm: 1e-3 });
    for bad in [
        "0 significant digits",
        "7 significant digits",
        "two significant digits",
        "dir_urad=1",
        "dir_urad=-1,pos_mm=1",
        "pos_mm=nan,dir_urad=1",
        "1",
    ] {
        assert!(Tolerance::parse(bad).is_err(), "{bad}");
    }
    // δ = ½·10^(l − n + 1) for a figure c·10^l (JCGM 101 §7.9.2)
    let two = Tolerance::Digits(2);
    for (y, d) in [(123.4, 5.0), (0.00123, 0.00005), (9.99, 0.05), (1.0, 0.05), (-45.0, 0.5)] {
        assert!((two.delta(y, true) - d).abs() <= 1e-12 * d, "{y}: {} != {d}", two.delta(y, true));
    }
    let abs = Tolerance::Absolute { dir_urad: 0.5, pos_mm: 1e-3 };
    assert_eq!((abs.delta(7.0, true), abs.delta(7.0, false)), (0.5, 1e-3));
}

/// The stopped figure is within the tolerance of the truth in ≥ 95 % of 200
/// seeds. The rule stops when t·s ≤ δ, s the standard error of the run mean
/// and t Student's 97.5 % point for h − 1 degrees of freedom: the error of
/// the stopped figure is then within δ with about 95 % probability (less for
/// the optional stopping, more as s falls below δ/t between runs); 200 seeds
/// estimate the rate to ±1.5 %.
#[test]
fn stopped_figure_within_tolerance_of_the_analytic_truth() {
    let (_, _, truth) = case();
    let tol = 1.0; // µrad, 2 % of the truth (49.86 µrad)
    let mut inside = 0;
    let n = 200;
    for seed in 1..=n {
        let (rms, trials) = adaptive(seed, &format!("{{ dir_urad = {tol}, pos_mm = 1.0 }}"));
        assert!(trials >= 10 * RUN_BLOCKS * BLOCK && trials % (RUN_BLOCKS * BLOCK) == 0);
        if (rms - truth).abs() <= tol {
            inside += 1;
        }
    }
    println!("truth {truth:.3} µrad: within ±{tol} µrad in {inside} of {n} seeds");
    assert!(inside as f64 >= 0.95 * n as f64, "within tolerance in {inside} of {n} seeds");
}

/// The trial count scales as tolerance⁻²: halving δ four-folds the mean
/// count (20 seeds each; the count's spread per seed is ~20 %, its mean's
/// ~5 %, so each ratio is within [3.2, 5]).
#[test]
fn trial_count_scales_as_tolerance_to_minus_two() {
    let mean = |tol: f64| (1..=20).map(|s| adaptive(s, &format!("{{ dir_urad = {tol}, pos_mm = 1.0 }}")).1 as f64).sum::<f64>() / 20.0;
    let counts: Vec<f64> = [1.0, 0.5, 0.25].iter().map(|&t| mean(t)).collect();
    println!("mean trials at 1, 0.5, 0.25 µrad: {counts:?}");
    for w in counts.windows(2) {
        let r = w[1] / w[0];
        assert!((3.2..=5.0).contains(&r), "halving the tolerance multiplied the trials by {r:.2} ({counts:?})");
    }
    let slope = (counts[2] / counts[0]).ln() / (0.25f64).ln();
    assert!((-2.3..=-1.7).contains(&slope), "log-log slope {slope:.2}");
}

/// A real adaptive study (scara, small): it stops at whole runs ≥ 10, its
/// table does not depend on the thread count, the rounds run by a driver
/// through `next_round`/`run_blocks` (as the Python executor does) give the
/// same table, and merge refuses a study cut short.
#[test]
fn adaptive_study_end_to_end() {
    let c = cfg("seed = 4\ntrials = \"auto\"\ntolerance = \"1 significant digit\"\nmax_trials = 3000\nestimators = [\"chain\"]\nrobot = \"scara\"\nvalidation_poses = 4\n[grid]\nsigma = [0.01, 0.05]\nposes = [6]\n");
    let one = run(&c, None, (0, 1), &|_| {}).unwrap();
    let aggs = merge(&c, std::slice::from_ref(&one)).unwrap();
    for row in &aggs {
        assert!(row[0].trials >= 1000 && row[0].trials <= 3000 && row[0].trials % 100 == 0, "{}", row[0].trials);
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let three = pool.install(|| run(&c, None, (0, 1), &|_| {})).unwrap();
    let csv = |a: &[Vec<Agg>]| axcal::sim::study::to_csv(&c, a, 4);
    assert_eq!(csv(&merge(&c, &[three]).unwrap()), csv(&aggs));
    // a driver's rounds, each cut into 3 shards run in reverse order
    let mut blocks = Vec::new();
    loop {
        let work = next_round(&c, &blocks).unwrap();
        if work.is_empty() {
            break;
        }
        for i in (0..3).rev() {
            let part: Vec<(usize, usize)> = work.iter().copied().skip(i).step_by(3).collect();
            blocks.extend(run_blocks(&c, None, &part, &|_| {}).unwrap());
        }
    }
    let parts = axcal::sim::study::Partials { config: Some(c.clone()), shard: (0, 1), blocks };
    assert_eq!(csv(&merge(&c, std::slice::from_ref(&parts)).unwrap()), csv(&aggs));
    // cut short: the last run of grid point 0 missing
    let mut short = parts.clone();
    let last = short.blocks.iter().filter(|b| b.0 == 0).map(|b| b.2).max().unwrap();
    short.blocks.retain(|b| !(b.0 == 0 && b.2 + RUN_BLOCKS > last));
    let e = merge(&c, &[short]).unwrap_err().to_string();
    assert!(e.contains("do not end where the adaptive rule stops"), "{e}");
    // shards of an adaptive study are refused with the reason
    let e = run(&c, None, (0, 2), &|_| {}).unwrap_err().to_string();
    assert!(e.contains("runs in rounds"), "{e}");
}
