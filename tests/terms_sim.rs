//! Issue 12 through the simulator: `simulate --inject` → `identify --terms`
//! from the command line.

mod common;

use std::path::PathBuf;

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-terms-sim-{}-{name}", std::process::id()))
}

fn run(args: &[&str]) -> (i32, String) {
    let o = common::axcal(args);
    (o.status.code().unwrap_or(-1), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
}

/// The preset industrial6's robot file plus a made-up mass table (6 links,
/// 6.0 down to 2.4 kg, centres off the axes), for the gravity terms.
fn robot_with_masses(dir: &std::path::Path) -> PathBuf {
    let base = dir.join("preset");
    let (code, text) = run(&["simulate", "--preset", "industrial6", "--out-dir", base.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    let mut toml = std::fs::read_to_string(base.join("robot.toml")).unwrap();
    for l in 1..=6 {
        toml += &format!("\n[[mass]]\nlink = {l}\nkg = {}\ncom = [{}, 30.0, 40.0]\n", 6.0 - 0.6 * l as f64, -20.0 + 5.0 * l as f64);
    }
    let p = dir.join("robot.toml");
    std::fs::write(&p, toml).unwrap();
    p
}

fn coefficients(path: &std::path::Path) -> Vec<(usize, String, f64)> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["terms"]["coefficients"]
        .as_array()
        .expect("a terms section")
        .iter()
        .map(|c| (c["joint"].as_u64().unwrap() as usize, c["name"].as_str().unwrap().to_string(), c["value"].as_f64().unwrap()))
        .collect()
}

/// Every term family injected from the command line (scale, both
/// harmonics, gravity on the mass table and a cross term, direction), on
/// 200 free poses with readings, zero noise: `identify --terms LIST`
/// recovers each coefficient to 1e-9 relative, for four seeds. truth.json
/// records exactly the injected values. (The floor is the CSV's 9 decimals
/// of a mm: ≈3e-10 mm per coordinate, a coefficient's 1σ from it ≈1e-10
/// relative at these sizes; the solver's default tolerances stop below.)
#[test]
fn simulate_inject_then_identify_terms_recovers_the_coefficients() {
    let dir = tmpdir("inject");
    let robot = robot_with_masses(&dir);
    let inject = [
        ("2:scale=5e-3", 2, "scale", 5e-3),
        ("2:gravity=0.01", 2, "gravity", 0.01),
        ("3:harmonic1=0.3,-0.2", 3, "harmonic1 sin", 0.3),
        ("3:harmonic1=0.3,-0.2", 3, "harmonic1 cos", -0.2),
        ("3:gravity@2=0.005", 3, "gravity@2", 0.005),
        ("4:harmonic2=-0.2,0.15", 4, "harmonic2 sin", -0.2),
        ("4:harmonic2=-0.2,0.15", 4, "harmonic2 cos", 0.15),
        ("5:direction=0.1", 5, "direction", 0.1),
    ];
    for seed in ["1", "2", "3", "4"] {
        let out = dir.join(format!("s{seed}"));
        let mut args = vec!["simulate", "--robot", robot.to_str().unwrap(), "--out-dir", out.to_str().unwrap(), "--seed", seed];
        args.extend(["--readings", "--free-poses", "200", "--targets", "3"]);
        let mut seen = Vec::new();
        for (item, ..) in &inject {
            if !seen.contains(item) {
                seen.push(*item);
                args.extend(["--inject", item]);
            }
        }
        let (code, text) = run(&args);
        assert_eq!(code, 0, "{text}");
        let truth = coefficients(&out.join("truth.json"));
        assert_eq!(truth.len(), inject.len(), "{truth:?}");
        for ((j, name, v), (_, wj, wn, wv)) in truth.iter().zip(&inject) {
            assert!(j == wj && name == wn && (v - wv).abs() <= 1e-15 * wv.abs(), "truth.json {j} {name} {v} vs {wj} {wn} {wv}");
        }
        let res = out.join("result.json");
        let list = "2:scale+gravity,3:harmonic1+gravity@2,4:harmonic2,5:direction";
        let s = |p: &PathBuf| p.to_str().unwrap().to_string();
        let (code, text) = run(&[
            "identify",
            "--robot",
            &s(&out.join("robot.toml")),
            "--measurements",
            &s(&out.join("measurements.csv")),
            "--out",
            &s(&res),
            "--terms",
            list,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{text}");
        for ((j, name, v), (_, _, _, wv)) in coefficients(&res).iter().zip(&inject) {
            assert!((v - wv).abs() <= 1e-9 * wv.abs(), "seed {seed}: joint {j} {name}: {v:e} vs {wv:e} (rel {:e})", (v - wv) / wv);
        }
    }
}

/// Bad `--inject` items are refused with exit 2 and a one-line reason.
#[test]
fn bad_inject_items_are_refused() {
    let dir = tmpdir("bad");
    let robot = robot_with_masses(&dir);
    let out = dir.join("out");
    let cases: &[(&str, &str, &str)] = &[
        ("2:scale", "", "J:TERM=VALUE"),
        ("scale=1e-3", "", "joint J first"),
        ("9:scale=1e-3", "", "not in 1..6"),
        ("2:wobble=1", "", "unknown term"),
        ("2:scale=0.5", "", "must lie in"),
        ("2:scale=nan", "", "must lie in"),
        ("2:harmonic1=0.1", "", "takes 2 value(s)"),
        ("2:direction=x", "", "not a number"),
        ("2:gravity@2=0.01", "", "use \"gravity\""),
        ("2:scale=1e-3", "2:scale=2e-3", "injected twice"),
    ];
    for (a, b, needle) in cases {
        let mut args =
            vec!["simulate", "--robot", robot.to_str().unwrap(), "--out-dir", out.to_str().unwrap(), "--readings", "--inject", a];
        if !b.is_empty() {
            args.extend(["--inject", b]);
        }
        let (code, text) = run(&args);
        assert_eq!(code, 2, "{a} {b}: {text}");
        assert!(text.contains(needle) && text.trim().lines().count() == 1, "{a} {b}: '{text}' lacks '{needle}'");
    }
    // the gravity terms need a mass table: the preset has none
    let (code, text) =
        run(&["simulate", "--preset", "industrial6", "--out-dir", out.to_str().unwrap(), "--readings", "--inject", "2:gravity=0.01"]);
    assert!(code == 2 && text.contains("[[mass]]"), "{text}");
    // terms and free poses need readings (clap refuses with its usage, exit 2)
    let (code, _) = run(&["simulate", "--preset", "industrial6", "--out-dir", out.to_str().unwrap(), "--inject", "2:scale=1e-3"]);
    assert_eq!(code, 2);
    let (code, _) = run(&["simulate", "--preset", "industrial6", "--out-dir", out.to_str().unwrap(), "--free-poses", "10"]);
    assert_eq!(code, 2);
}

/// Per Monte Carlo trial: coefficient errors, their z, axis direction z, axis position z.
type Trial = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// The chi-square quantile of `k` degrees of freedom at the standard normal
/// quantile `z` (Wilson–Hilferty; within 1 % of the exact quantile for k ≥ 30
/// out to |z| = 3.3).
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let h = 2.0 / (9.0 * k);
    k * (1.0 - h + z * h.sqrt()).powi(3)
}

/// The band an RMS z-score of `n` independent unit-variance samples lies in
/// with probability 0.999 (√(χ²_{n, 0.0005} / n), √(χ²_{n, 0.9995} / n)).
fn rms_z_band(n: usize) -> (f64, f64) {
    const Z: f64 = 3.29; // two-sided 0.1 %
    let k = n as f64;
    ((chi2_quantile(k, -Z) / k).sqrt(), (chi2_quantile(k, Z) / k).sqrt())
}

#[test]
fn chi2_band_matches_tables() {
    // χ²_{100, 0.999} = 149.449, χ²_{100, 0.001} = 61.918 (tables)
    assert!((chi2_quantile(100.0, 3.0902) - 149.449).abs() < 0.5);
    assert!((chi2_quantile(100.0, -3.0902) - 61.918).abs() < 0.5);
}

/// Monte Carlo over seeds, every term family on a 6R and a 7R arm (gravity
/// on a mass table), 60 free poses with readings, 3 targets, 0.01 mm
/// isotropic noise, the quoted σ from the a-posteriori σ̂:
/// - each coefficient's mean error within 3 standard errors (sd/√N) of zero;
/// - each coefficient's RMS z-score (error / its quoted 1σ) in the band a
///   χ² of N degrees of freedom allows (probability 0.999);
/// - each axis's direction and position errors against their quoted 1σ
///   (root-sum-square of the two across components, so z² has expectation
///   one) in the same band: the axes stay at the bound of the extended
///   model; N dof is the wider band, two equal components would give 2N.
#[test]
fn monte_carlo_coefficients_unbiased_and_sigma_honest() {
    use axcal::calib::{identify, IdentifyOptions, TermKind};
    use axcal::geom::angle_between;
    use common::terms::{arm7, sim, six, truth_terms};
    use rayon::prelude::*;
    const TRIALS: usize = 300;
    let kinds = [TermKind::Scale, TermKind::Harmonic1, TermKind::Harmonic2, TermKind::Gravity, TermKind::Direction];
    let (lo, hi) = rms_z_band(TRIALS);
    let mut bad = Vec::new();
    for robot in [six(), arm7()] {
        let (set, c) = truth_terms(&robot, &kinds);
        let n = robot.joints.len();
        // per trial: coefficient errors and z, axis direction and position z
        let runs: Vec<Trial> = (0..TRIALS as u64)
            .into_par_iter()
            .map(|seed| {
                let s = sim(&robot, &set, &c, 0.01, 5000 + seed, 60);
                let cal = identify(&s.robot, &s.dataset, &IdentifyOptions { terms: Some(set.clone()), ..Default::default() }).unwrap();
                let t = cal.terms.as_ref().unwrap();
                let err: Vec<f64> = t.coefficients.iter().zip(&c).map(|(e, w)| e - w).collect();
                let z = err.iter().zip(&t.std).map(|(e, s)| e / s.expect("a coefficient's 1σ")).collect();
                let at = common::centroid(&s.truth.targets);
                let ax = common::axis_errors(&s.truth.chain, &cal.chain, &at);
                let zd = (0..n)
                    .map(|j| {
                        angle_between(&s.truth.chain.joints[j].line.dir, &cal.chain.joints[j].line.dir) / cal.axis_std[j].direction.unwrap()
                    })
                    .collect();
                let zp = (0..n).map(|j| ax[j].1 / cal.axis_std[j].point.unwrap()).collect();
                (err, z, zd, zp)
            })
            .collect();
        let rms = |v: &mut dyn Iterator<Item = f64>| {
            let (s, k) = v.fold((0.0, 0), |(s, k), x| (s + x * x, k + 1));
            (s / k as f64).sqrt()
        };
        for (i, truth) in c.iter().enumerate() {
            let e: Vec<f64> = runs.iter().map(|r| r.0[i]).collect();
            let mean = e.iter().sum::<f64>() / TRIALS as f64;
            let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (TRIALS - 1) as f64).sqrt();
            let se = sd / (TRIALS as f64).sqrt();
            let rz = rms(&mut runs.iter().map(|r| r.1[i]));
            println!("{} coefficient {i}: truth {truth:.3e}, bias {mean:.2e} ± {se:.2e} (SE), RMS z {rz:.3}", robot.name);
            if mean.abs() > 3.0 * se {
                bad.push(format!("{} coefficient {i}: bias {mean:e} beyond 3 SE ({se:e})", robot.name));
            }
            if !(lo..=hi).contains(&rz) {
                bad.push(format!("{} coefficient {i}: RMS z {rz:.3} outside [{lo:.3}, {hi:.3}]", robot.name));
            }
        }
        for j in 0..n {
            let zd = rms(&mut runs.iter().map(|r| r.2[j]));
            let zp = rms(&mut runs.iter().map(|r| r.3[j]));
            println!("{} axis {}: RMS z direction {zd:.3}, position {zp:.3} (band [{lo:.3}, {hi:.3}])", robot.name, j + 1);
            if !((lo..=hi).contains(&zd) && (lo..=hi).contains(&zp)) {
                bad.push(format!("{} axis {}: RMS z {zd:.3} / {zp:.3} outside [{lo:.3}, {hi:.3}]", robot.name, j + 1));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// `--terms auto` on simulated data with known terms (joint 2 harmonic1,
/// joint 3 gravity on the mass table, joint 5 direction; 100 free poses,
/// 0.01 mm noise, the 6R arm: 24 candidates) and on data with none: the
/// true set is chosen exactly in ≥ 90 % of trials, and a term absent from
/// the truth is added in ≤ 10 % (each case).
///
/// Binomial reasoning, N = 200 trials per case: a selector whose true rate
/// of picking the set is 85 % passes the ≥ 180 assertion with probability
/// 2.5 % (one whose false-add rate is 15 % passes ≤ 20 with 2.5 %), while
/// one at the design false-add rate (terms_auto::FALSE_ADD_RATE, 5 % per
/// step) fails with probability 0.1 %: the assertion separates 5 % from 15 %.
///
/// The parametric families only (`curves: false`): with curve tables among
/// the candidates (the CLI's default since session 8) a table on joint 2
/// replaces the true harmonic1 in every trial, which this exact-set test
/// cannot score; tests/terms_nested.rs scores that choice on held-out poses.
#[test]
fn cv_selection_picks_the_true_terms_and_rarely_adds_absent_ones() {
    use axcal::calib::terms_auto::AutoOptions;
    use axcal::calib::{identify, IdentifyOptions, TermKind, TermSet};
    use common::terms::{sim, six, truth_terms};
    use rayon::prelude::*;
    const TRIALS: u64 = 200;
    let robot = six();
    for kinds in [vec![TermKind::Harmonic1, TermKind::Gravity, TermKind::Direction], vec![]] {
        let (set, c) = truth_terms(&robot, &kinds);
        let res: Vec<(bool, bool, String)> = (0..TRIALS)
            .into_par_iter()
            .map(|seed| {
                let s = sim(&robot, &set, &c, 0.01, 9000 + seed, 100);
                let opts =
                    IdentifyOptions { auto_terms: Some(AutoOptions { curves: false, ..AutoOptions::default() }), ..Default::default() };
                let cal = identify(&s.robot, &s.dataset, &opts).unwrap();
                let chosen = cal.terms.as_ref().map_or_else(|| TermSet::none(6), |t| t.set.clone());
                let exact = (0..6).all(|j| chosen.of(j) == set.of(j));
                let extra = (0..6).any(|j| chosen.of(j).iter().any(|k| !set.of(j).contains(k)));
                (exact, extra, chosen.describe())
            })
            .collect();
        let exact = res.iter().filter(|r| r.0).count();
        let extra = res.iter().filter(|r| r.1).count();
        let wrong: Vec<&str> = res.iter().filter(|r| !r.0).map(|r| r.2.as_str()).take(5).collect();
        println!("truth {}: chosen exactly {exact}/{TRIALS}, an absent term added {extra}/{TRIALS}; e.g. {wrong:?}", set.describe());
        assert!(exact as f64 >= 0.9 * TRIALS as f64, "truth {}: exact in {exact}/{TRIALS}: {wrong:?}", set.describe());
        assert!(extra as f64 <= 0.1 * TRIALS as f64, "truth {}: absent terms added in {extra}/{TRIALS}: {wrong:?}", set.describe());
    }
}
