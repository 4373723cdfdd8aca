//! The drift's stiffness chosen by cross-validation (issue #21 item 4: "a
//! spline in time with CV on its stiffness"): `--drift auto` fits the spline
//! with the most knot intervals the run allows and a second-difference
//! penalty whose σ (the stiffness) is chosen by 5-fold CV by pose among
//! five decades of the residuals' σ, unpenalised, and no drift. On
//! simulated warm-ups its held-out error is compared with every fixed
//! choice's, each fitted on the same data and scored on the same fresh
//! poses (at their own times).
use axcal::calib::drift::{DriftOptions, STIFFNESS_GRID};
use axcal::calib::{identify, verify, IdentifyOptions, Model};
use axcal::geom::Vec3;
use axcal::sim::{presets, simulate, DriftShape, Noise, SimDrift, SimOptions, Simulation};
use rayon::prelude::*;

const NOISE: f64 = 0.01; // mm

fn sim(seed: u64, tau: f64) -> Simulation {
    simulate(
        &presets::ur_like(),
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: NOISE },
            readings: true,
            free_poses: 320,
            targets: 2,
            validation_poses: 60,
            drift: Some(SimDrift {
                centre: Vec3::zeros(),
                warmup: [0.08, -0.05, 0.06, 20e-6, -10e-6, 30e-6],
                shape: DriftShape::Exponential { tau },
                steps: vec![],
            }),
            ..Default::default()
        },
    )
}

/// Mean held-out point error of a calibration of `s` (the validation poses at their times).
fn held_out(s: &Simulation, o: &IdentifyOptions) -> (f64, Option<f64>, usize) {
    let cal = identify(&s.robot, &s.dataset, o).unwrap();
    if let Some(d) = cal.drift.as_ref().filter(|d| !d.cv.is_empty()) {
        println!("CV cv: {:?}", d.cv.iter().map(|(l, k, e)| format!("{l}/{k:?}:{e:.5}")).collect::<Vec<_>>());
    }
    let mut m = Model::geometric(&cal);
    m.drift = cal.drift.clone();
    let v = verify(&m, None, &s.validation).unwrap();
    let d = cal.drift.as_ref();
    (v.after.mean, d.and_then(|d| d.stiffness), d.map_or(0, |d| d.basis.segments[0].intervals))
}

fn drift(intervals: Option<usize>) -> Option<DriftOptions> {
    Some(DriftOptions { intervals, breaks: vec![], centre: Some(Vec3::zeros()) })
}

/// Over 8 seeded runs (320 poses, 2 targets, σ 0.01 mm; exponential
/// warm-ups of 0.11 mm with τ = 15-60 poses, sharper than the cubic the
/// spline's pieces carry exactly), the CV choice's held-out mean error
/// against the best of the fixed choices (the same 16 intervals at each
/// stiffness of the grid × the CV's σ, unpenalised, one unpenalised
/// interval, none), each run scored on its 60 fresh poses. The CV choice
/// is at most one CV standard error worse by design (the least flexible
/// candidate within one SE of the best: ≈ 0.52 × mean / √(2 × 320) ≈ 2 %
/// of the mean error, poses as clusters); bounded at 3 % on the
/// runs' mean ratio and 8 % on any run (its fresh poses' own sampling of
/// the difference, 120 points). Measured: mean 1.0126, worst 1.0557 (the
/// one-SE rule keeping a 1σ stiffness at τ 50 and 60); 1.0644 / 1.2070
/// while the CV left the fit without drift's outliers (the warm-up's own
/// points) out of its scores.
#[test]
fn cv_stiffness_is_no_worse_than_fixed_stiffnesses() {
    let taus = [15.0, 20.0, 25.0, 30.0, 40.0, 45.0, 50.0, 60.0];
    let rows: Vec<(f64, f64, Option<f64>, usize)> = taus
        .par_iter()
        .enumerate()
        .map(|(i, &tau)| {
            let s = sim(300 + i as u64, tau);
            let (cv, k, l) = held_out(&s, &IdentifyOptions { drift: drift(None), ..Default::default() });
            // the fixed choices: the grid over the residuals' σ of the fit without drift, at the most intervals
            let geo = identify(&s.robot, &s.dataset, &IdentifyOptions { full_outputs: false, ..Default::default() }).unwrap();
            let sigma = geo.residuals.rms / 3f64.sqrt();
            let (mut best, none) = (f64::INFINITY, held_out(&s, &IdentifyOptions::default()).0);
            let mut table = Vec::new();
            for g in STIFFNESS_GRID.iter().map(|g| Some(g * sigma)).chain([None]) {
                let o = IdentifyOptions { drift: drift(Some(16)), drift_stiffness: g, ..Default::default() };
                let e = held_out(&s, &o).0;
                table.push((g.map(|g| g / sigma), e));
                best = best.min(e);
            }
            println!("FRESH tau {tau}: none {none:.5} fixed {:?}", table.iter().map(|(g, e)| format!("{g:?}:{e:.5}")).collect::<Vec<_>>());
            best = best.min(none).min(held_out(&s, &IdentifyOptions { drift: drift(Some(1)), ..Default::default() }).0);
            (cv, best, k, l)
        })
        .collect();
    let mut sum = 0.0;
    for (i, (cv, best, k, l)) in rows.iter().enumerate() {
        println!(
            "τ {:>4}: CV choice {l} intervals, stiffness {k:?}: held-out {cv:.5} mm; best fixed {best:.5} mm; ratio {:.4}",
            taus[i],
            cv / best
        );
        sum += cv / best;
    }
    let mean = sum / rows.len() as f64;
    println!("mean ratio {mean:.4}");
    assert!(mean <= 1.03, "{mean}");
    let worst = rows.iter().map(|r| r.0 / r.1).fold(0.0f64, f64::max);
    assert!(worst <= 1.08, "worst run {worst}");
}
