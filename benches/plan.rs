//! `axcal plan`: planning a 6R (the industrial preset with its planning
//! cell) with 360 poses, per mode; the issue asks ≤ 2 s on this machine.
//! One design evaluation (the information of 360 poses and the
//! I-criterion) separately. Figures: docs/benchmarks.md.

use axcal::plan::search::{plan, PlanOptions};
use axcal::plan::{information, Criterion as Crit, Mode, Region, Setup};
use axcal::sim::presets;
use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let robot = presets::with_planning_cell(presets::industrial6());
    let setup = Setup::new(&robot, std::path::Path::new("industrial6")).unwrap();
    let region = Region { bounds: setup.limits.clone(), poses: 200, seed: 1 }.sample();
    let mut g = c.benchmark_group("plan");
    g.sample_size(10).measurement_time(Duration::from_secs(20)).warm_up_time(Duration::from_secs(1));
    for mode in [Mode::Sweeps, Mode::SweepsReadings, Mode::Free] {
        let opts = PlanOptions { mode, budget: 360, criterion: Crit::I, seed: 1, region: region.clone(), iterations: 150, candidates: 32 };
        g.bench_function(format!("industrial6 360 poses {}", mode.name()), |b| b.iter(|| plan(&setup, &opts).unwrap()));
    }
    let opts = PlanOptions { mode: Mode::Sweeps, budget: 360, criterion: Crit::I, seed: 1, region, iterations: 150, candidates: 32 };
    let design = plan(&setup, &opts).unwrap().design;
    g.bench_function("information of 360 poses (sweeps)", |b| b.iter(|| information(&setup, &design)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
