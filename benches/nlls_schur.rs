//! nlls: dense vs Schur as the number of per-point nuisance angles grows
//! (a circle in 3-D: line 4 DOF + target 3 + one angle per point). The Schur
//! path must grow linearly in the points. Figures: docs/benchmarks.md.

use axcal::fit::residuals::RotatedPoint;
use axcal::geom::{rotation_about_line, Vec3};
use axcal::nlls::{solve, LinearSolver, Loss, Manifold, Options, Problem, Whitening};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::Point3;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use std::time::Duration;

fn problem(n: usize) -> Problem {
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let c = Vec3::new(1200.0, -300.0, 800.0);
    let dir = Vec3::new(0.2, -0.4, 0.9).normalize();
    let target = c + Vec3::new(150.0, 80.0, 40.0);
    let mut p = Problem::new();
    let d0 = (dir + Vec3::new(0.01, -0.01, 0.0)).normalize();
    let line = p.add_parameter_block(&[c.x + 1.0, c.y, c.z, d0.x, d0.y, d0.z], Manifold::Line);
    let t = p.add_parameter_block(&[target.x + 0.5, target.y, target.z], Manifold::Euclidean(3));
    for i in 0..n {
        let a = -1.2 + 2.4 * i as f64 / (n - 1) as f64;
        let m = (rotation_about_line(&c, &dir, a) * Point3::from(target)).coords
            + Vec3::new(r.sample(StandardNormal), r.sample(StandardNormal), r.sample(StandardNormal)) * 0.01;
        let ab = p.add_parameter_block(&[a + 0.01 * r.random::<f64>()], Manifold::Euclidean(1));
        if i == 0 {
            p.set_constant(ab, true);
        } else {
            p.set_eliminated(ab, true);
        }
        p.add_residual_block(
            Box::new(RotatedPoint { measured: m, fixed_angle: None }),
            &[line, t, ab],
            Loss::Trivial,
            Whitening::Sigma(0.01),
        );
    }
    p
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("nlls");
    g.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(300));
    for n in [100usize, 1000, 10000] {
        for ls in [LinearSolver::Schur, LinearSolver::Dense] {
            if ls == LinearSolver::Dense && n > 1000 {
                continue; // a 10,007² dense system: minutes per iteration
            }
            let opts = Options { linear_solver: ls, ..Default::default() };
            g.bench_with_input(BenchmarkId::new(format!("{ls:?}_solve"), n), &n, |b, &n| {
                b.iter_batched(|| problem(n), |mut p| solve(&mut p, &opts).unwrap(), criterion::BatchSize::LargeInput)
            });
        }
    }
    // The same solver driven by argmin's Executor (its overhead, measured).
    for n in [100usize, 1000] {
        g.bench_with_input(BenchmarkId::new("Schur_via_argmin", n), &n, |b, &n| {
            b.iter_batched(
                || problem(n),
                |p| {
                    let res = argmin::core::Executor::new(p, axcal::nlls::ArgminLm::new(Options::default()))
                        .configure(|s| s.max_iters(100))
                        .run()
                        .unwrap();
                    let mut q = res.problem.problem.unwrap();
                    res.solver.finish(&mut q).unwrap()
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
    // Iterations per solve, for time per iteration.
    for n in [100usize, 1000, 10000] {
        let mut p = problem(n);
        let s = solve(&mut p, &Options::default()).unwrap();
        println!(
            "nlls Schur n={n}: {} iterations ({} Jacobian evaluations), {:?}",
            s.iterations.len() - 1,
            s.jacobian_evaluations,
            s.termination
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
