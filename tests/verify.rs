//! verify: before/after on held-out poses (simulated; the real WAM data in tests/terms.rs).

mod common;
use axcal::calib::{identify, verify, IdentifyOptions, Model};
use axcal::sim::{presets, simulate, Noise, SimOptions};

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
        let model = Model { chain: cal.chain.clone(), reference_q: cal.reference_q.clone(), targets: cal.targets.clone(), terms: None };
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

// The Barrett WAM real-data test moved to tests/terms.rs (`wam`), which
// converts the dataset from ../shared/datasets on the fly.
