//! Commanded joint values and reading noise (issue #21 item 3): `c1..cN`
//! columns beside the readings, the `commanded` term's blend
//! θ = q + w (c − q) fitted per joint, and prediction with and without the
//! columns.
mod common;
use axcal::calib::{identify, verify, Dataset, IdentifyOptions, TermKind, TermSet};
use axcal::error::Error;
use axcal::formats::{parse_measurements, result_file, write_measurements};
use axcal::sim::{presets, simulate, Noise, SimOptions, Simulation};
use std::path::Path;

const ARCSEC: f64 = std::f64::consts::PI / (180.0 * 3600.0);

fn sim(seed: u64, noise: f64, free: usize, blends: &[(usize, f64)]) -> Simulation {
    let robot = presets::ur_like();
    let mut set = TermSet::none(6);
    for (j, _) in blends {
        set.insert(*j, TermKind::Commanded);
    }
    let c: Vec<f64> = axcal::calib::terms::layout(&set).iter().map(|(j, ..)| blends.iter().find(|b| b.0 == *j).unwrap().1).collect();
    simulate(
        &robot,
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: noise },
            readings: true,
            free_poses: free,
            targets: 2,
            validation_poses: 30,
            reading_noise: 20.0 * ARCSEC,
            terms: Some((set, c)),
            ..Default::default()
        },
    )
}

fn all_blends(robot: &axcal::calib::Robot) -> TermSet {
    TermSet::parse("commanded", &robot.joints).unwrap()
}

/// Zero measurement noise, 20″ reading noise, blends 0.7 and 0.4 on joints
/// 2 and 4 (the others follow the command, w = 1): identify with a blend on
/// every joint recovers each w to 1e-9, and verify on the validation file
/// predicts every point to 1e-9 of the arm's size with its commanded
/// columns; without them the prediction is at the readings, which the
/// simulator's true chain (an independent reference) gives at the
/// readings: equal to it, and far from the measured points.
#[test]
fn zero_noise_blend_recovered_and_predicted_with_and_without_the_columns() {
    let s = sim(3, 0.0, 200, &[(1, 0.7), (3, 0.4)]);
    let set = all_blends(&s.robot);
    let cal = identify(&s.robot, &s.dataset, &IdentifyOptions { terms: Some(set), ..Default::default() }).unwrap();
    let t = cal.terms.as_ref().unwrap();
    let want = [1.0, 0.7, 1.0, 0.4, 1.0, 1.0];
    for (i, (j, k, _)) in t.layout().into_iter().enumerate() {
        assert_eq!(k, TermKind::Commanded);
        let err = (t.coefficients[i] - want[j]).abs();
        println!("joint {} blend {:.12} (true {}), error {err:e}", j + 1, t.coefficients[i], want[j]);
        assert!(err < 1e-9, "joint {} blend {} vs {}", j + 1, t.coefficients[i], want[j]);
    }
    let model = result_file(&cal, s.robot.length_unit, 0.5, false).unwrap().model_for(&s.robot).unwrap();
    let with = verify(&model, None, &s.validation).unwrap();
    println!("with c columns: max {:e} mm", with.after.max);
    assert!(with.after.max < 1e-6, "with the commanded columns: {:e} mm", with.after.max);
    // the same file without its commanded columns: predicted at the readings
    let bare = Dataset { commanded: None, ..s.validation.clone() };
    let without = verify(&model, None, &bare).unwrap();
    let mut worst_vs_truth = 0.0f64;
    let mut k = 0;
    for p in &s.validation.poses {
        for (ti, pt) in p.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let at_readings = s.truth.chain_zero.predict(p.q.as_ref().unwrap(), &s.truth.targets_zero[ti]);
            let want = (at_readings - pt.pos).norm();
            worst_vs_truth = worst_vs_truth.max((without.points[k].after - want).abs());
            k += 1;
        }
    }
    println!("without c columns: rms {:e} mm, vs the true chain at the readings {worst_vs_truth:e}", without.after.rms);
    assert_eq!(k, without.points.len());
    assert!(worst_vs_truth < 1e-6, "without the columns the prediction is the readings': {worst_vs_truth:e}");
    assert!(without.after.rms > 1e-3, "20″ of reading noise moves the points: {:e}", without.after.rms);
}

/// The chi-square quantile of `k` degrees of freedom at the standard normal
/// quantile `z` (Wilson–Hilferty; within 1 % for k ≥ 30 out to |z| = 3.3).
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let h = 2.0 / (9.0 * k);
    k * (1.0 - h + z * h.sqrt()).powi(3)
}

/// Monte Carlo, 100 trials: 60 free poses, 0.01 mm isotropic noise, 20″
/// reading noise, w = 0.7 on joint 2 (the others follow the command, w = 1)
/// and a blend fitted on every joint. Each trial's z = (ŵ − w)/σ̂ (σ̂ the quoted 1σ): the mean z
/// within 3.29/√N of zero and Σz² within the χ²_N band of probability 0.999
/// (two-sided 0.1 %), per joint. A σ quoted 30 % small (Σz² ≈ 2N) or a bias
/// of half a σ fails.
#[test]
fn monte_carlo_blend_within_its_quoted_sigma() {
    const N: usize = 100;
    let set = all_blends(&presets::ur_like());
    let want = [1.0, 0.7, 1.0, 1.0, 1.0, 1.0];
    let mut z: Vec<Vec<f64>> = vec![Vec::new(); 6];
    for seed in 0..N as u64 {
        let s = sim(1000 + seed, 0.01, 60, &[(1, 0.7)]);
        let cal = identify(&robot_of(&s), &s.dataset, &IdentifyOptions { terms: Some(set.clone()), ..Default::default() }).unwrap();
        let t = cal.terms.unwrap();
        for (i, want) in want.iter().enumerate() {
            let sd = t.std[i].expect("a quoted sigma");
            z[i].push((t.coefficients[i] - want) / sd);
        }
    }
    let k = N as f64;
    let (lo, hi) = (chi2_quantile(k, -3.29), chi2_quantile(k, 3.29));
    for (i, zs) in z.iter().enumerate() {
        let mean = zs.iter().sum::<f64>() / k;
        let ss: f64 = zs.iter().map(|v| v * v).sum();
        println!("joint {}: mean z {mean:.3}, sum z² {ss:.1} (band {lo:.1}..{hi:.1})", i + 1);
        assert!(mean.abs() < 3.29 / k.sqrt(), "joint {}: mean z {mean}", i + 1);
        assert!((lo..hi).contains(&ss), "joint {}: sum z² {ss} outside {lo}..{hi}", i + 1);
    }
}

fn robot_of(s: &Simulation) -> axcal::calib::Robot {
    s.robot.clone()
}

/// c columns are read (coupled like q), written back, and refused where bad
/// (FILE:LINE).
#[test]
fn commanded_columns_round_trip_and_refuse_bad_values() {
    let robot = axcal::calib::Robot { joints: vec![axcal::kin::JointKind::Revolute; 2], ..Default::default() };
    let text = "pose,joint,target,x,y,z,q1,q2,c1,c2\np1,0,S1,1,2,3,10,20,10.001,19.999\np1,0,S2,1,2,40,10,20,10.001,19.999\np2,0,S1,1,2,3,30,20,30,20\n";
    let ds = parse_measurements(text, Path::new("m.csv"), &robot).unwrap();
    let c = ds.commanded.clone().unwrap();
    assert_eq!(c.len(), 2);
    assert!((c[0][0] - 10.001f64.to_radians()).abs() < 1e-15 && (c[1][1] - 20f64.to_radians()).abs() < 1e-15);
    let back = parse_measurements(&write_measurements(&ds, &robot, ""), Path::new("w.csv"), &robot).unwrap();
    let cb = back.commanded.unwrap();
    for (a, b) in c.iter().flatten().zip(cb.iter().flatten()) {
        assert!((a - b).abs() < 1e-13, "{a} vs {b}");
    }
    let bad = |t: &str, want: &str| {
        let e = parse_measurements(t, Path::new("m.csv"), &robot).unwrap_err();
        assert!(matches!(e, Error::Input { .. }), "{e}");
        let m = e.to_string();
        assert!(m.contains(want), "{m} (wanted {want})");
    };
    bad("pose,joint,target,x,y,z,q1,q2,c1,c2\np1,0,S1,1,2,3,0.1,0.2,abc,1\n", "m.csv:2: column 'c1': 'abc' is not a number");
    bad("pose,joint,target,x,y,z,q1,q2,c1,c2\np1,0,S1,1,2,3,0.1,0.2,1,\n", "m.csv:2: column 'c2' is empty");
    bad("pose,joint,target,x,y,z,q1,q2,c1\np1,0,S1,1,2,3,0.1,0.2,1\n", "m.csv:1: missing column 'c2'");
    bad("pose,joint,target,x,y,z,q1,q2,c1,c2,c3\np1,0,S1,1,2,3,0.1,0.2,1,1,1\n", "m.csv:1: column 'c3'");
    bad("pose,joint,target,x,y,z,c1,c2\np1,1,S1,1,2,3,1,1\n", "m.csv:1: columns c1..c2 (commanded joint values) need the readings");
    bad("pose,joint,target,x,y,z,q1,q2,c1,c2\np1,0,S1,1,2,3,0.1,0.2,1,inf\n", "m.csv:2: column 'c2': 'inf' is not a finite number");
    bad("pose,joint,target,x,y,z,q1,q2,c1,c2\np1,0,S1,1,2,3,0.1,0.2,1e6,1\n", "m.csv:2: column 'c1'");
    bad(
        "pose,joint,target,x,y,z,q1,q2,c1,c2\np1,0,S1,1,2,3,0.1,0.2,1,1\np1,0,S2,1,2,40,0.1,0.2,1,2\n",
        "m.csv:3: pose 'p1' has c2 = 2 here but 1 on line 2",
    );
}

/// The CLI end to end: simulate with reading noise writes c columns and a
/// truth with w = 1; identify --terms commanded recovers it; verify warns
/// when the validation file has no commanded columns.
#[test]
fn cli_simulate_identify_verify_with_commanded_columns() {
    let dir = common::TempDir::new(&format!("axcal-commanded-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let out = common::axcal(&[
        "simulate",
        "--preset",
        "ur-like",
        "--out-dir",
        d,
        "--readings",
        "--free-poses",
        "80",
        "--reading-noise-arcsec",
        "20",
        "--inject",
        "3:commanded=0.5",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m = std::fs::read_to_string(dir.join("measurements.csv")).unwrap();
    assert!(m.lines().find(|l| l.starts_with("pose")).unwrap().ends_with(",c1,c2,c3,c4,c5,c6"));
    let res = dir.join("r.json");
    let out = common::axcal(&[
        "identify",
        "--robot",
        &format!("{d}/robot.toml"),
        "--measurements",
        &format!("{d}/measurements.csv"),
        "--terms",
        "commanded",
        "--out",
        res.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    let c = r["terms"]["coefficients"].as_array().unwrap().iter().find(|c| c["joint"] == 3).unwrap();
    assert_eq!(c["term"], "commanded");
    assert!((c["value"].as_f64().unwrap() - 0.5).abs() < 1e-9, "{c}");
    // a validation file without the c columns: predicted at the readings, said so
    let v = std::fs::read_to_string(dir.join("validation.csv")).unwrap();
    let stripped: String = v
        .lines()
        .map(|l| if l.starts_with('#') { l.to_string() } else { l.split(',').take(12).collect::<Vec<_>>().join(",") })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("bare.csv"), stripped).unwrap();
    for (file, warned) in [("validation.csv", false), ("bare.csv", true)] {
        let out = common::axcal(&[
            "verify",
            "--robot",
            &format!("{d}/robot.toml"),
            "--result",
            res.to_str().unwrap(),
            "--measurements",
            &format!("{d}/{file}"),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.contains("no commanded columns c1..cN: the blend is not applied"), warned, "{file}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
