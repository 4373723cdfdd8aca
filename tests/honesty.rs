//! Numerical honesty (issue #25 item 11): over 50 seeds of two simulated
//! cases that gave confident wrong answers, no fit that succeeds has an axis
//! direction off the simulated truth by more than 5 of its quoted σ.
//!
//! - one target 0.3 mm from axis 6 (1 target, `target_distance` 0.3, noise
//!   0.02 mm): circle and chain returned axis 6 reversed (3.0-3.1 rad off,
//!   quoted 1σ 0.1-0.2 rad) in 3 seeds of 16 with exit 0;
//! - readings on 2° sweeps: circle fitted worse than the registered nominal
//!   model (0.15-0.37 mm against 0.05) with axes 4-8 quoted σ off.
//!
//! A normal error beyond 5σ has probability 6e-7 per axis (2.4e-4 over the
//! 400 axes checked here per case and method): a failure is a defect, not
//! chance. Refusals (exit 2) are allowed and counted: they are honest.

use axcal::calib::{identify, IdentifyOptions, Method};
use axcal::sim::{presets, simulate, Noise, SimOptions};

const SEEDS: u64 = 50;
const MAX_SIGMAS: f64 = 5.0;

fn case(name: &str, seed: u64) -> SimOptions {
    let base = SimOptions { seed, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() };
    match name {
        "target on axis 6" => SimOptions { targets: 1, target_distance: 0.3, ..base },
        "readings on 2 deg sweeps" => SimOptions { readings: true, range_deg: 2.0, ..base },
        _ => unreachable!(),
    }
}

#[test]
fn no_confident_wrong_axis_over_50_seeds() {
    let robot = presets::industrial6();
    let mut report = Vec::new();
    for name in ["target on axis 6", "readings on 2 deg sweeps"] {
        for method in [Method::Circle, Method::Chain] {
            let (mut ok, mut refused, mut worst, mut turned, mut to_chain) = (0, 0, 0.0f64, 0, 0);
            for seed in 1..=SEEDS {
                let s = simulate(&robot, &case(name, seed));
                let cal = match identify(&s.robot, &s.dataset, &IdentifyOptions { method, ..Default::default() }) {
                    Ok(c) => c,
                    Err(_) => {
                        refused += 1;
                        continue;
                    }
                };
                ok += 1;
                turned += usize::from(cal.warnings.iter().any(|w| w.contains("reversed axis")));
                to_chain += usize::from(cal.warnings.iter().any(|w| w.contains("this result is --method chain's")));
                for (j, (fit, truth)) in cal.chain.joints.iter().zip(&s.truth.chain.joints).enumerate() {
                    let angle = fit.line.dir.dot(&truth.line.dir).clamp(-1.0, 1.0).acos();
                    let sigma =
                        cal.axis_std[j].direction.unwrap_or_else(|| panic!("{name} {method:?} seed {seed}: axis {} has no σ", j + 1));
                    let z = angle / sigma;
                    worst = worst.max(z);
                    assert!(
                        z <= MAX_SIGMAS,
                        "{name}, {method:?}, seed {seed}: axis {} is {angle:.4} rad off the truth, {z:.1} x its quoted 1σ {sigma:.2e} rad (warnings: {:?})",
                        j + 1,
                        cal.warnings
                    );
                }
            }
            report.push(format!(
                "{name}, {method:?}: {ok} fits ({turned} turned to the motion's sense, {to_chain} replaced by chain's), {refused} refused, worst axis {worst:.2} σ"
            ));
            // the cases must be fitted, not refused wholesale
            assert!(ok >= SEEDS as usize / 2, "{name} {method:?}: only {ok} of {SEEDS} seeds fitted");
        }
    }
    println!("{}", report.join("\n"));
}
