//! Speed of each stage as the problem grows: (a) 6 joints × 60 poses × 2
//! targets (720 points) and (b) 6 joints × 400 poses × 3 targets (7,200
//! points), σ = 0.02 mm, no readings; (c) controller data: a UR5-like arm,
//! 1,000 free poses with joint readings, one target (1,000 points); and the
//! whole `axcal identify` process on the same cases (spawned: parse, every
//! stage, JSON, atomic write). Figures: docs/benchmarks.md.

use axcal::calib::refine::{refine, Estimate, RefineOptions, Scope};
use axcal::calib::{circle_sweep, closed_form_sweep, identify, identify_circle, IdentifyOptions, Method};
use axcal::sim::{presets, simulate, Noise, SimOptions};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::process::Command;
use std::time::Duration;

fn cases() -> Vec<(&'static str, axcal::sim::Simulation)> {
    [("a_720", 60, 2), ("b_7200", 400, 3)]
        .into_iter()
        .map(|(name, poses, targets)| {
            let s = simulate(
                &presets::industrial6(),
                &SimOptions { seed: 3, noise: Noise::Isotropic { sigma: 0.02 }, poses_per_sweep: poses, targets, ..Default::default() },
            );
            (name, s)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("stages");
    g.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for (name, s) in cases() {
        let (ds, robot) = (&s.dataset, &s.robot);
        g.bench_with_input(BenchmarkId::new("closed_form_all_sweeps", name), &(), |b, _| {
            b.iter(|| (0..ds.sweeps.len()).map(|si| closed_form_sweep(ds, robot, si).unwrap()).collect::<Vec<_>>())
        });
        g.bench_with_input(BenchmarkId::new("circle_fit_one_sweep", name), &(), |b, _| {
            b.iter(|| circle_sweep(ds, robot, 0, &RefineOptions::default()).unwrap())
        });
        let seed_opts = IdentifyOptions {
            refine: RefineOptions { robust: false, max_rounds: 1, covariance: false, ..Default::default() },
            ..Default::default()
        };
        let c0 = identify_circle(robot, ds, &seed_opts).unwrap();
        let est = Estimate {
            lines: c0.chain.joints.iter().map(|j| j.line).collect(),
            targets: c0.targets.iter().map(|t| t.1).collect(),
            thetas: c0.joint_values.iter().map(|v| v.1.clone()).collect(),
            ..Default::default()
        };
        g.bench_with_input(BenchmarkId::new("chain_refine_with_covariance", name), &(), |b, _| {
            b.iter(|| refine(ds, robot, &est, Scope::Chain, &RefineOptions { seed_least_squares: false, ..Default::default() }).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("identify_chain_end_to_end", name), &(), |b, _| {
            b.iter(|| identify(robot, ds, &IdentifyOptions { method: Method::Chain, ..Default::default() }).unwrap())
        });
    }
    // (c) controller data: free poses with readings (the validation poses of a simulation).
    let s = simulate(
        &presets::ur_like(),
        &SimOptions {
            seed: 5,
            noise: Noise::Isotropic { sigma: 0.02 },
            readings: true,
            validation_poses: 1000,
            targets: 1,
            ..Default::default()
        },
    );
    let (ds, robot) = (&s.validation, &s.robot);
    g.bench_with_input(BenchmarkId::new("identify_chain_end_to_end", "c_free1000"), &(), |b, _| {
        b.iter(|| identify(robot, ds, &IdentifyOptions { method: Method::Chain, ..Default::default() }).unwrap())
    });
    g.finish();
    whole_process(c);
}

/// `axcal identify` as a user runs it, on files `axcal simulate` wrote
/// (the same robot and sizes as above).
fn whole_process(c: &mut Criterion) {
    let exe = env!("CARGO_BIN_EXE_axcal");
    let dir = std::env::temp_dir().join(format!("axcal-bench-{}", std::process::id()));
    let mut g = c.benchmark_group("process");
    g.sample_size(30).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_millis(500));
    for (name, poses, targets) in [("a_720", 60, 2), ("b_7200", 400, 3)] {
        let d = dir.join(name);
        let ok = Command::new(exe)
            .args(["simulate", "--preset", "industrial6", "--seed", "3", "--noise", "0.02", "--poses", &poses.to_string()])
            .args(["--targets", &targets.to_string(), "--out-dir"])
            .arg(&d)
            .output()
            .expect("run axcal simulate")
            .status
            .success();
        assert!(ok, "axcal simulate failed");
        let run = || {
            let out = Command::new(exe)
                .args(["identify", "--quiet", "--robot"])
                .arg(d.join("robot.toml"))
                .arg("--measurements")
                .arg(d.join("measurements.csv"))
                .arg("--out")
                .arg(d.join("result.json"))
                .output()
                .expect("run axcal identify");
            assert!(out.status.success(), "identify failed: {}", String::from_utf8_lossy(&out.stderr));
        };
        g.bench_function(BenchmarkId::new("identify_whole_process", name), |b| b.iter(run));
    }
    // For scale: the same spawn of a process that does nothing.
    // (c): 1,000 free UR5-like poses with readings, one target, as the CLI reads them.
    let d = dir.join("c_free1000");
    let ok = Command::new(exe)
        .args(["simulate", "--preset", "ur-like", "--seed", "5", "--noise", "0.02", "--readings", "--validation", "1000", "--targets", "1"])
        .arg("--out-dir")
        .arg(&d)
        .output()
        .expect("run axcal simulate")
        .status
        .success();
    assert!(ok, "axcal simulate failed");
    g.bench_function(BenchmarkId::new("identify_whole_process", "c_free1000"), |b| {
        b.iter(|| {
            let out = Command::new(exe)
                .args(["identify", "--quiet", "--robot"])
                .arg(d.join("robot.toml"))
                .arg("--measurements")
                .arg(d.join("validation.csv"))
                .arg("--out")
                .arg(d.join("result.json"))
                .output()
                .expect("run axcal identify");
            assert!(out.status.success(), "identify failed: {}", String::from_utf8_lossy(&out.stderr));
        })
    });
    g.bench_function("spawn_axcal_version", |b| b.iter(|| assert!(Command::new(exe).arg("--version").output().unwrap().status.success())));
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
