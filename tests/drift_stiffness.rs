//! The drift's stiffness chosen by cross-validation (issue #21 item 4: "a
//! spline in time with CV on its stiffness"): `--drift auto` fits the spline
//! with the most knot intervals the run allows and a second-difference
//! penalty whose σ (the stiffness) is chosen by 5-fold CV by pose among
//! five decades of the residuals' σ, unpenalised, and no drift. On
//! simulated runs where a penalty must win (many intervals, few points per
//! interval, a smooth true drift) its held-out error is compared with the
//! unpenalised spline's and with every fixed choice's, each fitted on the
//! same data and scored on the same fresh poses (at their own times).
use axcal::calib::drift::{DriftOptions, STIFFNESS_GRID};
use axcal::calib::{identify, verify, IdentifyOptions, Model};
use axcal::geom::Vec3;
use axcal::sim::{presets, simulate, DriftShape, Noise, SimDrift, SimOptions, Simulation};
use rayon::prelude::*;

const NOISE: f64 = 0.02; // mm
const POSES: usize = 320; // 16 intervals of 20 poses: `--drift auto`'s most
const TRIALS: usize = 8;

fn sim(seed: u64, tau: f64) -> Simulation {
    simulate(
        &presets::ur_like(),
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: NOISE },
            readings: true,
            free_poses: POSES,
            // one point a pose: 20 points (60 rows) against each basis function's 6 coefficients
            targets: 1,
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
    let mut m = Model::geometric(&cal);
    m.drift = cal.drift.clone();
    let v = verify(&m, None, &s.validation).unwrap();
    let d = cal.drift.as_ref();
    (v.after.mean, d.and_then(|d| d.stiffness), d.map_or(0, |d| d.basis.segments[0].intervals))
}

fn drift(intervals: Option<usize>) -> Option<DriftOptions> {
    Some(DriftOptions { intervals, breaks: vec![], centre: Some(Vec3::zeros()) })
}

/// Over 8 seeded runs (320 poses, one target, σ 0.02 mm; smooth
/// exponential warm-ups of 0.11 mm with τ = 80-220 poses, the run's span
/// 320), `--drift auto` (16 intervals of 20 poses) against the same 16
/// intervals unpenalised (19 × 6 − 6 = 108 drift coefficients on 960 rows:
/// the held-out mean square error ≈ 1 + 108/960 of the noise's, against
/// ≈ 1 + 12/960 for a nearly straight spline, so ≈ 5 % on the mean error)
/// and against the best fixed choice (each stiffness of the grid × the
/// residuals' σ at 16 intervals, unpenalised, one interval, none).
///
/// The penalty must win: d = ln(unpenalised / CV) per run, its mean over the
/// runs above 3 standard errors of that mean (sd/√8, from the runs' own
/// scatter) and above 1 % (a fifth of the predicted gain). A build that
/// ignored the stiffness fits every candidate but "none" as the unpenalised
/// spline, so d = 0 on every run and both bounds fail. The CV choice stays
/// within 3 % of the best fixed on the runs' mean ratio (one CV standard
/// error by design: the least flexible candidate within one SE of the
/// best) and 8 % on any run. The 8 % is a margin, not derived: "best" is
/// the minimum of ~10 candidates scored on the same 60 fresh points, so it
/// is biased low by that choice as well as scattered by the points'
/// sampling (measured worst 1.050 when this test was written).
#[test]
fn cv_stiffness_beats_unpenalised_and_is_near_the_best_fixed() {
    let taus: Vec<f64> = (0..TRIALS).map(|i| 80.0 + 20.0 * i as f64).collect();
    let rows: Vec<(f64, f64, f64, Option<f64>)> = taus
        .par_iter()
        .enumerate()
        .map(|(i, &tau)| {
            let s = sim(700 + i as u64, tau);
            let (cv, k, l) = held_out(&s, &IdentifyOptions { drift: drift(None), ..Default::default() });
            assert_eq!(l, 16, "auto's intervals");
            // the fixed choices: the grid over the residuals' σ of the fit without drift, at 16 intervals
            let geo = identify(&s.robot, &s.dataset, &IdentifyOptions { full_outputs: false, ..Default::default() }).unwrap();
            let sigma = geo.residuals.rms / 3f64.sqrt();
            let mut table = Vec::new();
            for g in STIFFNESS_GRID.iter().map(|g| Some(g * sigma)).chain([None]) {
                let o = IdentifyOptions { drift: drift(Some(16)), drift_stiffness: g, ..Default::default() };
                table.push((g.map(|g| g / sigma), held_out(&s, &o).0));
            }
            let unpenalised = table.last().expect("the unpenalised spline").1;
            let none = held_out(&s, &IdentifyOptions::default()).0;
            let one = held_out(&s, &IdentifyOptions { drift: drift(Some(1)), ..Default::default() }).0;
            let best = table.iter().map(|t| t.1).fold(none.min(one), f64::min);
            println!(
                "τ {tau}: CV stiffness {:?} σ: {cv:.5}; none {none:.5}, one interval {one:.5}, 16: {:?}",
                k.map(|k| k / sigma),
                table.iter().map(|(g, e)| format!("{g:?}:{e:.5}")).collect::<Vec<_>>()
            );
            (cv, unpenalised, best, k)
        })
        .collect();
    let d: Vec<f64> = rows.iter().map(|r| (r.1 / r.0).ln()).collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let se = sd / n.sqrt();
    let ratio = rows.iter().map(|r| r.0 / r.2).sum::<f64>() / n;
    let worst = rows.iter().map(|r| r.0 / r.2).fold(0.0f64, f64::max);
    println!("ln(unpenalised / CV): mean {mean:.4} ± {se:.4} (SE of {TRIALS}); CV / best fixed: mean {ratio:.4}, worst {worst:.4}");
    assert!(rows.iter().all(|r| r.3.is_some()), "a penalised choice on every run: {rows:?}");
    assert!(mean > 3.0 * se && mean > 0.01, "the penalty did not win: {mean} ± {se}");
    assert!(ratio <= 1.03, "CV / best fixed {ratio}");
    assert!(worst <= 1.08, "worst run {worst}");
}

/// `--drift auto`'s grid is a second difference's prior σ `K·σ̂` of g × the
/// residuals' σ (docs/formats.md): for points without a σ (whitened by
/// 1 mm, σ̂ then their scatter in mm) K is the grid value g itself
/// (K = g σ_r / σ_w with σ_w = σ_r), not g σ_r in mm (main's: 2.63e-6 for
/// g = 1e-4, σ_r = 0.026 mm: an effective prior σ of g σ_r²/mm, 38× stiffer
/// than documented, and a number in mm).
#[test]
fn auto_grid_is_relative_to_the_points_own_scatter_without_row_sigmas() {
    let mut s = sim(3, 60.0);
    for p in &mut s.dataset.poses {
        p.points.iter_mut().flatten().for_each(|pt| pt.sigma = None);
    }
    let cal = identify(&s.robot, &s.dataset, &IdentifyOptions { drift: drift(None), ..Default::default() }).unwrap();
    let d = cal.drift.as_ref().expect("a drift");
    let ks: Vec<f64> = d.cv.iter().filter_map(|c| c.1).collect();
    assert_eq!(ks.len(), STIFFNESS_GRID.len(), "{:?}", d.cv);
    for (k, g) in ks.iter().zip(STIFFNESS_GRID) {
        assert!((k / g - 1.0).abs() < 1e-9, "candidate stiffness {k} against the grid's {g}");
    }
}
