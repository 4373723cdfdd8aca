//! Controller data with one target near the last axis against sweeps, per
//! point (issue #24 item 3: ≤ 3×): `identify --method chain` in-process on
//! (a) 6 sweeps × 60 poses × 2 targets of the 6R arm (720 points, no
//! readings) and (n) 1,000 free UR5-like poses with readings, one target
//! 0.1 mm off axis 6 (1,000 points). Also `tables_drift`: the
//! identifiability decision's cost on a full-rank table + drift fit,
//! `identify --terms curve:1deg:30arcsec --drift 20` on `simulate --preset
//! ur-like --seed 42 --readings --free-poses 600 --targets 2 --inject
//! 1:curve=0.02,20 --inject 2:curve=0.017,20,17 --inject 3:curve=0.011,30,63
//! --drift-mm 0.1 --drift-urad 30` rebuilt in the library (558 table
//! coefficients here, the CLI's run 738: the simulations differ in what
//! the CLI adds to SimOptions' defaults; `D S D`'s
//! eigenvalues decide there, src/nlls/covariance/units.rs). Run quickly:
//! `cargo bench --bench gauge -- --warm-up-time 1 --measurement-time 2`.
//! Figures: docs/benchmarks.md.

use axcal::calib::drift::DriftOptions;
use axcal::calib::{identify, IdentifyOptions, Method};
use axcal::sim::{presets, simulate, DriftShape, Noise, SimCurve, SimDrift, SimOptions};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("gauge");
    g.sample_size(10);
    let sweeps = simulate(
        &presets::industrial6(),
        &SimOptions { seed: 3, noise: Noise::Isotropic { sigma: 0.02 }, poses_per_sweep: 60, targets: 2, ..Default::default() },
    );
    let near = simulate(
        &presets::ur_like(),
        &SimOptions {
            seed: 1,
            noise: Noise::Isotropic { sigma: 0.02 },
            readings: true,
            free_poses: 1000,
            targets: 1,
            target_distance: 0.1,
            ..Default::default()
        },
    );
    let opts = IdentifyOptions { method: Method::Chain, ..Default::default() };
    for (name, s) in [("a_sweeps_720", &sweeps), ("n_near_axis_1000", &near)] {
        let points = s.dataset.point_count();
        let cal = identify(&s.robot, &s.dataset, &opts).unwrap();
        let it: usize = cal.solver.iter().filter(|st| st.stage.starts_with("chain LM")).map(|st| st.iterations).sum();
        eprintln!("{name}: {points} points, {it} chain LM iterations");
        g.bench_with_input(BenchmarkId::new("identify_chain", name), &(), |b, _| b.iter(|| identify(&s.robot, &s.dataset, &opts).unwrap()));
    }
    // the same with --free-unidentifiable: what finding the gauge costs
    let mut free = opts.clone();
    free.refine.gauge = false;
    g.bench_with_input(BenchmarkId::new("identify_chain_free_unidentifiable", "n_near_axis_1000"), &(), |b, _| {
        b.iter(|| identify(&near.robot, &near.dataset, &free).unwrap())
    });
    // the full-rank table + drift fit (the CLI's simulate options above, in the library)
    let curve = |joint, a: f64, p: f64, phase: f64| SimCurve {
        joint,
        amplitude: a.to_radians(),
        period: p.to_radians(),
        phase: phase.to_radians(),
    };
    let (d, r) = (0.1, 30e-6);
    let tables = simulate(
        &presets::ur_like(),
        &SimOptions {
            seed: 42,
            readings: true,
            free_poses: 600,
            targets: 2,
            curves: vec![curve(0, 0.02, 20.0, 0.0), curve(1, 0.017, 20.0, 17.0), curve(2, 0.011, 30.0, 63.0)],
            drift: Some(SimDrift {
                centre: axcal::geom::Vec3::zeros(),
                warmup: [0.6 * d, 0.0, 0.8 * d, 0.0, 0.6 * r, 0.8 * r],
                shape: DriftShape::Exponential { tau: 100.0 },
                steps: vec![],
            }),
            ..Default::default()
        },
    );
    let mut fit = IdentifyOptions { drift: Some(DriftOptions { intervals: Some(20), ..Default::default() }), ..Default::default() };
    fit.set_terms(&tables.robot, Some("curve:1deg:30arcsec"), 5, 1).expect("a valid list");
    let cal = identify(&tables.robot, &tables.dataset, &fit).expect("tables + drift fit");
    let coefficients: usize = cal.curves.as_ref().map_or(0, |c| c.tables.iter().map(|t| t.coefficients.len()).sum());
    eprintln!("tables_drift: {} points, {coefficients} table coefficients, drift {}", tables.dataset.point_count(), cal.drift.is_some());
    g.bench_function("tables_drift", |b| b.iter(|| identify(&tables.robot, &tables.dataset, &fit).expect("fit")));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
