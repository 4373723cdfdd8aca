//! Issue #21 item 8: per-joint curve tables with a tracker drift on a
//! UR10-like simulation (`ur-like`, 2,800 free poses, one target, 0.01 mm,
//! 20″ reading noise with the commanded angles beside the readings, a
//! table on every joint, an exponential warm-up of the tracker: the shape
//! `simulate --drift-mm 0.1 --drift-urad 30 --drift-poses 300 --inject
//! J:curve=A,P` gives):
//!
//! - `fit_2800`: `identify` with `commanded,curve:1deg:30arcsec` (a 1° table
//!   on each of the six joints, 558 coefficients) and `--drift 10`;
//! - `auto_400`: the nested-CV `--terms auto --drift auto` on 400 poses
//!   simulated the same way (a set of its own);
//! - `auto_2800`: the same selection on the 2,800 poses of `fit_2800` (issue
//!   #21 item 8's "nested-CV `auto` ≤ 15 s"; tens of seconds a run, so a
//!   sample of ten takes minutes: run it by name, alone, `cargo bench
//!   --bench tables -- auto_2800`; the others skip it).
//!
//! Quick: `cargo bench --bench tables -- --warm-up-time 1 --measurement-time 2 'fit_2800|auto_400'`
//! (the two quick ones).

use axcal::calib::drift::DriftOptions;
use axcal::calib::terms_auto::AutoOptions;
use axcal::calib::{identify, Dataset, IdentifyOptions};
use axcal::sim::{presets, simulate, DriftShape, Noise, SimCurve, SimDrift, SimOptions};
use criterion::{criterion_group, criterion_main, Criterion};

fn dataset(poses: usize) -> (axcal::calib::Robot, Dataset) {
    let arcsec = std::f64::consts::PI / (180.0 * 3600.0);
    let robot = presets::ur_like();
    // (amplitude ″, period °, phase) per joint
    let tables = [(72.0, 20.0, 0.0), (60.0, 20.0, 0.3), (40.0, 30.0, 1.1), (36.0, 15.0, 0.0), (29.0, 25.0, 0.0), (29.0, 40.0, 0.0)];
    let curves = tables
        .iter()
        .enumerate()
        .map(|(joint, &(a, p, phase))| SimCurve { joint, amplitude: a * arcsec, period: f64::to_radians(p), phase })
        .collect();
    let s = simulate(
        &robot,
        &SimOptions {
            seed: 41,
            noise: Noise::Isotropic { sigma: 0.01 },
            readings: true,
            free_poses: poses,
            targets: 1,
            reading_noise: 20.0 * arcsec,
            curves,
            drift: Some(SimDrift {
                centre: axcal::geom::Vec3::zeros(),
                warmup: [0.06, 0.0, 0.08, 0.0, 18e-6, 24e-6],
                shape: DriftShape::Exponential { tau: 300.0 },
                steps: vec![],
            }),
            ..Default::default()
        },
    );
    (s.robot, s.dataset)
}

fn bench(c: &mut Criterion) {
    let (robot, ds) = dataset(2800);
    let mut fit = IdentifyOptions { drift: Some(DriftOptions { intervals: Some(10), ..Default::default() }), ..Default::default() };
    fit.set_terms(&robot, Some("commanded,curve:1deg:30arcsec"), 5, 1).expect("a valid list");
    let r = identify(&robot, &ds, &fit).expect("tables + drift fit");
    let coefficients: usize = r.curves.as_ref().map_or(0, |c| c.tables.iter().map(|t| t.coefficients.len()).sum());
    eprintln!("tables bench: {} points, {coefficients} table coefficients, drift {}", ds.point_count(), r.drift.is_some());

    let (small_robot, small) = dataset(400);
    let auto = IdentifyOptions {
        auto_terms: Some(AutoOptions::default()),
        drift: Some(DriftOptions { intervals: None, ..Default::default() }),
        ..Default::default()
    };
    let a = identify(&small_robot, &small, &auto).expect("auto fit");
    let tables: Vec<usize> = a.curves.as_ref().map_or(vec![], |c| c.tables.iter().map(|t| t.curve.joint + 1).collect());
    eprintln!("tables bench: auto on {} points chose {:?}, tables on {tables:?}", small.point_count(), a.terms.map(|t| t.set.describe()));

    let mut g = c.benchmark_group("tables");
    g.sample_size(10);
    g.bench_function("fit_2800", |b| b.iter(|| identify(&robot, &ds, &fit).expect("fit")));
    g.bench_function("auto_400", |b| b.iter(|| identify(&small_robot, &small, &auto).expect("auto")));
    // (the closure runs only when the filter selects it: its 2,800-pose fit is not paid otherwise)
    g.bench_function("auto_2800", |b| b.iter(|| identify(&robot, &ds, &auto).expect("auto on 2,800 poses")));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
