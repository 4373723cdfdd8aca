//! verify: before/after on held-out poses, simulated and real (Barrett WAM).

mod common;
use axcal::calib::{identify, verify, IdentifyOptions, Model};
use axcal::io::{read_measurements, read_robot};
use axcal::sim::{presets, simulate, Noise, SimOptions};
use std::path::Path;

/// Simulated robot with known errors: after calibration the held-out RMS is
/// within 1.5× the noise-limited value (σ√3 per point, the measurement noise
/// of the validation point itself), and the nominal "before" figure is the
/// injected errors' effect (the truth's own prediction error from the
/// registered nominal, computed independently here).
#[test]
fn held_out_error_is_noise_limited_and_before_is_the_injected_error() {
    let sigma = 0.02;
    for name in ["industrial6", "ur-like"] {
        let robot = presets::by_name(name).unwrap();
        let s = simulate(
            &robot,
            &SimOptions { seed: 77, noise: Noise::Isotropic { sigma }, poses_per_sweep: 40, validation_poses: 60, ..Default::default() },
        );
        let cal = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
        let model = Model { chain: cal.chain.clone(), reference_q: cal.reference_q.clone(), targets: cal.targets.clone() };
        let v = verify(&model, cal.registration.as_ref(), &s.validation).unwrap();
        let limit = sigma * 3f64.sqrt();
        println!("{name}: after rms {:.4} mm (noise-limited {limit:.4}), before {:.4} mm", v.after.rms, v.before.unwrap().rms);
        assert!(v.after.rms <= 1.5 * limit, "{name}: {} vs {}", v.after.rms, limit);
        // Before: the nominal model registered on the calibration data predicts the
        // validation points; compare with the noise-free truth to isolate the
        // injected errors' effect.
        let reg = cal.registration.as_ref().unwrap();
        let mut e2 = 0.0;
        let mut n = 0;
        for p in &s.validation.poses {
            let q = p.q.as_ref().unwrap();
            for (t, _) in p.points.iter().enumerate() {
                let truth = s.truth.chain_zero.predict(q, &s.truth.targets_zero[t]);
                e2 += (reg.predict(q, t).unwrap() - truth).norm_squared();
                n += 1;
            }
        }
        let injected = (e2 / n as f64).sqrt();
        let before = v.before.unwrap().rms;
        // the measured "before" adds the validation noise in quadrature
        let expected = (injected * injected + limit * limit).sqrt();
        assert!((before - expected).abs() <= 0.05 * expected, "{name}: before {before} vs injected {expected}");
        assert!(injected > 0.3, "the injected errors matter: {injected}");
    }
}

/// Real data: the Barrett WAM, calibrated from its nominal model on the 215
/// grid poses, predicts the 20 held-out random poses better than the nominal
/// model registered on the same grid poses.
#[test]
fn barrett_wam_held_out_poses_improve() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/jacobi-wam");
    let robot = read_robot(&dir.join("robot.toml")).unwrap();
    let cal_ds = read_measurements(&dir.join("calibration.csv"), &robot).unwrap();
    let val = read_measurements(&dir.join("validation.csv"), &robot).unwrap();
    let cal = identify(&robot, &cal_ds, &IdentifyOptions::default()).unwrap();
    let model = Model { chain: cal.chain.clone(), reference_q: cal.reference_q.clone(), targets: cal.targets.clone() };
    let v = verify(&model, cal.registration.as_ref(), &val).unwrap();
    let b = v.before.unwrap();
    println!("WAM held-out: before mean {:.3} rms {:.3} mm, after mean {:.3} rms {:.3} mm", b.mean, b.rms, v.after.mean, v.after.rms);
    assert!(v.after.rms < b.rms && v.after.mean < b.mean);
    assert_eq!(v.after.count, 20);
    assert!(cal.warnings.iter().any(|w| w.contains("noise model")), "says the geometric model does not explain the data");
}
