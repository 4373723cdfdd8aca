//! A small fixed noise study (printed as a table) and the speed of the
//! 720-point case: 1,000 trials of 6 joints × 60 poses × 2 targets with the
//! chain estimator, simulation and bound included, median of 3 runs.
//! `cargo bench --bench noise_study`; figures in docs/benchmarks.md. The two
//! study files are docs/studies/quick/study.toml and docs/studies/speed/study.toml.

use axcal::sim::study::{merge, run, to_markdown, StudyConfig};
use std::time::Instant;

fn main() {
    let small: StudyConfig = toml::from_str(include_str!("../docs/studies/quick/study.toml")).unwrap();
    let parts = run(&small, None, (0, 1), &|_| {}).unwrap();
    print!("{}", to_markdown(&small, &merge(&small, &[parts]).unwrap(), 6));
    let speed: StudyConfig = toml::from_str(include_str!("../docs/studies/speed/study.toml")).unwrap();
    let mut times = Vec::new();
    for _ in 0..3 {
        let t = Instant::now();
        let p = run(&speed, None, (0, 1), &|_| {}).unwrap();
        times.push(t.elapsed().as_secs_f64());
        std::hint::black_box(p);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "\nspeed: 1,000 trials of the 720-point case, chain estimator, {} threads: median {:.2} s (runs: {:?})",
        rayon::current_num_threads(),
        times[1],
        times
    );
}
