//! Drift of the tracker over the measuring run (issue #21 item 4): the
//! tracker-to-base transform as a cubic spline in the measurement time,
//! with steps at break points; prediction at the validation pose's time or
//! at the run's end.
mod common;
use axcal::calib::drift::DriftOptions;
use axcal::calib::{identify, verify, Dataset, IdentifyOptions};
use axcal::formats::result_file;
use axcal::geom::Vec3;
use axcal::sim::{presets, simulate, DriftShape, Noise, SimDrift, SimOptions, Simulation};
use nalgebra::{Point3, Rotation3};

fn drift(steps: bool) -> SimDrift {
    SimDrift {
        centre: Vec3::zeros(),
        warmup: [0.08, -0.05, 0.06, 20e-6, -10e-6, 30e-6],
        shape: DriftShape::Cubic,
        steps: if steps { vec![(70.0, [0.03, 0.02, -0.04, 5e-6, 0.0, -5e-6])] } else { vec![] },
    }
}

fn sim(seed: u64, noise: f64, free: usize, d: &SimDrift) -> Simulation {
    simulate(
        &presets::ur_like(),
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: noise },
            readings: true,
            free_poses: free,
            targets: 2,
            validation_poses: 25,
            drift: Some(d.clone()),
            ..Default::default()
        },
    )
}

/// The drift written out independently of the engine: nalgebra's Euler
/// rotation (roll x, pitch y, yaw z: Rz Ry Rx) about the tracker's origin.
fn drifted(d: &[f64; 6], y: &Vec3) -> Vec3 {
    Rotation3::from_euler_angles(d[3], d[4], d[5]) * y + Vec3::new(d[0], d[1], d[2])
}

fn options(breaks: &[f64]) -> IdentifyOptions {
    IdentifyOptions {
        drift: Some(DriftOptions { intervals: Some(1), breaks: breaks.to_vec(), centre: Some(Vec3::zeros()) }),
        ..Default::default()
    }
}

/// Zero noise, 120 free poses, a cubic warm-up (0.1 mm, 37 µrad) and a
/// step at pose 70: one knot interval per segment carries it exactly, so
/// the fitted transform equals the simulated one at every pose to 1e-9 mm
/// (1e-12 rad), and verify predicts the validation poses (times between
/// the calibration poses') to 1e-9 of the arm's size. Without the
/// validation file's time column every pose is predicted at the run's
/// end, equal to the simulator's chain through the true end transform
/// (written with nalgebra's Euler rotation, not the engine's).
#[test]
fn zero_noise_drift_with_a_step_recovered_and_predicted() {
    let d = drift(true);
    let s = sim(11, 0.0, 120, &d);
    let cal = identify(&s.robot, &s.dataset, &options(&[70.0])).unwrap();
    let fd = cal.drift.as_ref().expect("a drift");
    assert_eq!(fd.basis.segments.len(), 2);
    let (mut dt, mut dr) = (0.0f64, 0.0f64);
    for (i, p) in s.dataset.poses.iter().enumerate() {
        let t = p.time.expect("simulated times");
        assert_eq!(t, i as f64);
        let (got, want) = (fd.at(t), d.at(t, 120));
        for c in 0..3 {
            dt = dt.max((got[c] - want[c]).abs());
            dr = dr.max((got[c + 3] - want[c + 3]).abs());
        }
    }
    println!("drift error over the run: translation {dt:e} mm, rotation {dr:e} rad; rms {:e} mm", cal.residuals.rms);
    assert!(dt < 1e-9 && dr < 1e-12, "translation {dt:e} mm, rotation {dr:e} rad");
    let model = result_file(&cal, s.robot.length_unit, 0.5, false).unwrap().model_for(&s.robot).unwrap();
    let with = verify(&model, None, &s.validation).unwrap();
    println!("validation with times: max {:e} mm", with.after.max);
    assert!(with.after.max < 1e-6, "with times: {:e} mm", with.after.max);
    // the same file without times: every pose through the run's end
    let mut bare: Dataset = s.validation.clone();
    bare.poses.iter_mut().for_each(|p| p.time = None);
    let without = verify(&model, None, &bare).unwrap();
    let end = d.at(119.0, 120);
    let (mut k, mut worst) = (0, 0.0f64);
    for p in &s.validation.poses {
        let q = p.q.as_ref().unwrap();
        for (ti, pt) in p.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let y = (s.truth.chain_zero.forward(q) * Point3::from(s.truth.targets_zero[ti])).coords;
            let want = (drifted(&end, &y) - pt.pos).norm();
            worst = worst.max((without.points[k].after - want).abs());
            k += 1;
        }
    }
    println!("validation without times: rms {:e} mm, vs the true end transform {worst:e}", without.after.rms);
    assert_eq!(k, without.points.len());
    // zero noise: the only error is rounding, 1e-9 of the arm's size (the
    // farthest measured point from the tracker)
    let size = s.validation.poses.iter().flat_map(|p| p.points.iter().flatten()).map(|pt| pt.pos.norm()).fold(0.0, f64::max);
    assert!(size > 100.0, "arm size {size} mm");
    assert!(worst < 1e-9 * size, "vs the true end transform: {worst:e} mm (tolerance {:e})", 1e-9 * size);
    assert!(without.after.rms > 0.02, "the run's end is not the validation poses' drift: {:e}", without.after.rms);
}

/// The chi-square quantile of `k` degrees of freedom at the standard normal
/// quantile `z` (Wilson–Hilferty; within 1 % for k ≥ 30 out to |z| = 3.3).
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let h = 2.0 / (9.0 * k);
    k * (1.0 - h + z * h.sqrt()).powi(3)
}

/// Monte Carlo, 100 trials: 60 free poses, 0.01 mm isotropic noise, the
/// cubic warm-up without a step. The drift at the run's end is the last
/// coefficient of the clamped spline, so its quoted 1σ is the std of that
/// block: per component z = (fitted − true)/σ, mean within 3.29/√N of 0
/// and Σz² in the χ²_N band of probability 0.999. A σ quoted 30 % small
/// (Σz² ≈ 2N) or a bias of half a σ fails.
#[test]
fn monte_carlo_drift_at_the_end_within_its_quoted_sigma() {
    const N: usize = 100;
    let d = drift(false);
    let mut z: Vec<Vec<f64>> = vec![Vec::new(); 6];
    for seed in 0..N as u64 {
        let s = sim(2000 + seed, 0.01, 60, &d);
        let cal = identify(&s.robot, &s.dataset, &options(&[])).unwrap();
        let fd = cal.drift.unwrap();
        let last = fd.coefficients.len() - 1;
        let want = d.at(59.0, 60);
        for c in 0..6 {
            z[c].push((fd.coefficients[last][c] - want[c]) / fd.std[last][c]);
        }
    }
    let k = N as f64;
    let (lo, hi) = (chi2_quantile(k, -3.29), chi2_quantile(k, 3.29));
    for (c, zs) in z.iter().enumerate() {
        let mean = zs.iter().sum::<f64>() / k;
        let ss: f64 = zs.iter().map(|v| v * v).sum();
        println!("component {c}: mean z {mean:.3}, sum z² {ss:.1} (band {lo:.1}..{hi:.1})");
        assert!(mean.abs() < 3.29 / k.sqrt(), "component {c}: mean z {mean}");
        assert!((lo..hi).contains(&ss), "component {c}: sum z² {ss} outside {lo}..{hi}");
    }
}

/// `--drift-breaks auto` on a simulated step (0.054 mm and 7 µrad after
/// pose 70 of 200, the cubic warm-up besides, σ = 0.005 mm): found at pose
/// 70 exactly, its size from the refit within 0.01 mm of the truth; and on
/// 100 step-free runs (σ = 0.01 mm, 120 poses) no step is reported in at
/// least 95 of them (the scan's family-wise false-alarm rate is 1 %).
#[test]
fn breaks_detected_at_the_step_and_not_without_one() {
    let with = drift(true);
    let s = sim(41, 0.005, 200, &with);
    let o = IdentifyOptions { drift_detect: true, ..options(&[]) };
    let cal = identify(&s.robot, &s.dataset, &o).unwrap();
    let fd = cal.drift.as_ref().unwrap();
    println!("detected: {:?}", fd.detected);
    assert_eq!(fd.detected.len(), 1, "{:?}", fd.detected);
    let b = &fd.detected[0];
    assert_eq!(b.time, 70.0, "the step's pose");
    let st = with.steps[0].1;
    let truth = Vec3::new(st[0], st[1], st[2]).norm();
    assert!((b.translation - truth).abs() < 0.01, "{} vs {truth}", b.translation);
    assert!(b.statistic > b.threshold && b.threshold > 16.8, "{b:?}");
    assert_eq!(fd.basis.segments.len(), 2);
    // step-free runs
    let without = drift(false);
    let mut false_alarms = Vec::new();
    for seed in 0..100u64 {
        let s = sim(5000 + seed, 0.01, 120, &without);
        let cal = identify(&s.robot, &s.dataset, &o).unwrap();
        let d = cal.drift.unwrap();
        if !d.detected.is_empty() {
            false_alarms.push((seed, d.detected[0].time, d.detected[0].statistic, d.detected[0].threshold));
        }
    }
    println!("step-free runs with a step reported: {} of 100 {false_alarms:?}", false_alarms.len());
    assert!(false_alarms.len() <= 5, "{false_alarms:?}");
}

/// `--drift-breaks auto` with `--terms auto` (refused until this test's
/// commit): the step of `breaks_detected_at_the_step_and_not_without_one`
/// is found before the selection, at pose 70 exactly, its size within
/// 0.01 mm of the truth; the selection then keeps a drift (the warm-up is
/// there too) whose segments break at the step, and the fit's residual RMS
/// (of the points' 3-D errors) is at the simulated noise, √3 · 0.005 mm
/// within 10 % (the χ² spread of 1,200 residuals is 2 %, the parameters'
/// share of the degrees of freedom under 7 %), where the same selection
/// without the breaks leaves the step in the residuals.
#[test]
fn breaks_detected_before_terms_auto() {
    use axcal::calib::terms_auto::AutoOptions;
    let s = sim(41, 0.005, 200, &drift(true));
    let auto = AutoOptions { curves: false, ..Default::default() };
    let drift_auto = Some(DriftOptions { intervals: None, breaks: vec![], centre: Some(Vec3::zeros()) });
    let o = IdentifyOptions { auto_terms: Some(auto.clone()), drift: drift_auto.clone(), drift_detect: true, ..Default::default() };
    let cal = identify(&s.robot, &s.dataset, &o).unwrap();
    let fd = cal.drift.as_ref().expect("the selection keeps a drift");
    assert_eq!(fd.detected.len(), 1, "{:?}", fd.detected);
    let b = &fd.detected[0];
    assert_eq!(b.time, 70.0, "the step's pose");
    let st = drift(true).steps[0].1;
    let truth = Vec3::new(st[0], st[1], st[2]).norm();
    assert!((b.translation - truth).abs() < 0.01, "{} vs {truth}", b.translation);
    assert_eq!(fd.basis.segments.len(), 2, "segments break at the step");
    assert!(cal.warnings.iter().any(|w| w.contains("--drift-breaks auto: a step") && w.contains("at time 70 ")), "{:?}", cal.warnings);
    let rms = |c: &axcal::calib::Calibration| c.residuals.rms;
    let without = identify(&s.robot, &s.dataset, &IdentifyOptions { drift_detect: false, ..o }).unwrap();
    println!("RMS with the step found {:.5} mm, without {:.5} mm", rms(&cal), rms(&without));
    assert!((rms(&cal) / (0.005 * 3f64.sqrt()) - 1.0).abs() < 0.1, "{}", rms(&cal));
    assert!(rms(&without) > 1.1 * rms(&cal), "{} vs {}", rms(&without), rms(&cal));
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = common::axcal(args);
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

/// The CLI end to end: simulate a warm-up with a step writes a time column;
/// identify --drift auto --drift-breaks prints the drift's size and keeps
/// it in the result; verify predicts at the file's times, and without them
/// says it uses the run's end; bad options and a damaged drift section are
/// refused with exit 2.
#[test]
fn cli_drift_end_to_end_and_refusals() {
    let dir = std::env::temp_dir().join(format!("axcal-drift-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap().to_string();
    let (code, _, err) = run(&[
        "simulate",
        "--preset",
        "ur-like",
        "--out-dir",
        &d,
        "--readings",
        "--free-poses",
        "400",
        "--targets",
        "1",
        "--noise",
        "0.005",
        "--drift-mm",
        "0.1",
        "--drift-poses",
        "60",
        "--drift-step-mm",
        "0.07",
        "--drift-step-at",
        "250",
    ]);
    assert_eq!(code, 0, "{err}");
    let m = std::fs::read_to_string(dir.join("measurements.csv")).unwrap();
    assert!(m.lines().find(|l| l.starts_with("pose")).unwrap().ends_with(",time"));
    let (robot, meas, res) = (format!("{d}/robot.toml"), format!("{d}/measurements.csv"), format!("{d}/r.json"));
    let (code, out, err) =
        run(&["identify", "--robot", &robot, "--measurements", &meas, "--out", &res, "--drift", "auto", "--drift-breaks", "250"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("drift of the tracker over the run (2 segment(s)"), "{out}");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    assert_eq!(r["drift"]["source"], "cross-validated");
    // identifiability's σ of each drift coordinate is the drift section's
    // (translations in the length unit, rotations in rad; the fit's rotation
    // coordinate is ρ·1000 mm, which the σ had kept: 1000× the section's)
    let id = &r["identifiability"];
    let (names, std) = (id["parameter_names"].as_array().unwrap(), id["parameter_std"].as_array().unwrap());
    let mut compared = 0;
    for (name, sd) in names.iter().zip(std) {
        let name = name.as_str().unwrap();
        let Some(rest) = name.strip_prefix("drift ") else { continue };
        let (k, part) = rest.split_once(' ').unwrap();
        let c = ["x", "y", "z", "rotation x", "rotation y", "rotation z"].iter().position(|p| *p == part).unwrap();
        let want = r["drift"]["std"][k.parse::<usize>().unwrap() - 1][c].as_f64().unwrap();
        let got = sd.as_f64().unwrap();
        assert!((got - want).abs() <= 1e-9 * want, "{name}: identifiability σ {got}, drift section {want}");
        compared += 1;
    }
    assert!(compared >= 6, "the drift's coordinates are in identifiability ({compared})");
    let end = r["drift"]["magnitude"]["end_translation"].as_f64().unwrap();
    // the truth at the end: 0.1 (0.6, 0, 0.8) + 0.07 (0, 0.6, -0.8) = 0.077 mm at the data
    assert!((end - 0.0769).abs() < 0.01, "{end}");
    // the step found without being named
    let auto_res = format!("{d}/auto.json");
    let (code, out, err) =
        run(&["identify", "--robot", &robot, "--measurements", &meas, "--out", &auto_res, "--drift", "2", "--drift-breaks", "auto"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("step found at time"), "{out}");
    let ra: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&auto_res).unwrap()).unwrap();
    // one point per pose at σ = 0.005 mm: the 0.07 mm step's place is known to a few poses (found at 252 here)
    let at = ra["drift"]["detected"][0]["time"].as_f64().unwrap();
    assert!((at - 250.0).abs() <= 3.0, "{at}");
    assert_eq!(ra["drift"]["segments"][1]["start"].as_f64().unwrap(), at);
    assert!((ra["drift"]["detected"][0]["translation"].as_f64().unwrap() - 0.07).abs() < 0.015);
    let val = format!("{d}/validation.csv");
    let (code, _, err) = run(&["verify", "--robot", &robot, "--result", &res, "--measurements", &val]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("no time (or order) column"), "{err}");
    let v = std::fs::read_to_string(&val).unwrap();
    let bare: Vec<String> =
        v.lines().map(|l| if l.starts_with('#') { l.to_string() } else { l.rsplit_once(',').unwrap().0.to_string() }).collect();
    std::fs::write(dir.join("bare.csv"), bare.join("\n")).unwrap();
    let (code, _, err) = run(&["verify", "--robot", &robot, "--result", &res, "--measurements", &format!("{d}/bare.csv")]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("no time (or order) column: every pose is predicted through the transform at the run's end"), "{err}");
    for (args, want) in [
        (vec!["--drift", "0"], "--drift '0'"),
        (vec!["--drift", "x"], "--drift 'x'"),
        (vec!["--drift", "2", "--drift-breaks", "3,abc"], "--drift-breaks: 'abc' is not a finite number"),
        (vec!["--drift", "2", "--drift-breaks", "30,20"], "--drift-breaks: the times must increase"),
        // (--drift with --terms auto is allowed since 872772f, --drift-breaks auto with it since
        // breaks_detected_before_terms_auto's commit)
    ] {
        let out2 = format!("{d}/x.json");
        let mut a = vec!["identify", "--robot", &robot, "--measurements", &meas, "--out", &out2];
        a.extend(args);
        let (code, _, err) = run(&a);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(want), "{err} (wanted {want})");
    }
    // a damaged drift section: a segment without knot intervals
    let text = std::fs::read_to_string(&res).unwrap();
    let mut j: serde_json::Value = serde_json::from_str(&text).unwrap();
    j["drift"]["segments"][0]["intervals"] = serde_json::json!(0);
    std::fs::write(dir.join("bad.json"), serde_json::to_string(&j).unwrap()).unwrap();
    let (code, _, err) = run(&["verify", "--robot", &robot, "--result", &format!("{d}/bad.json"), "--measurements", &val]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("drift: segment 1"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
