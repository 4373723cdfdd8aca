//! The nlls engine: axioms of manifolds and losses, Schur = dense,
//! covariance, the gradient checker, a robust 3-D circle, NIST StRD.
mod common;

mod nist_data;

use axcal::fit::residuals::RotatedPoint;
use axcal::geom::{rotation_about_line, Vec3};
use axcal::nlls::*;
use nalgebra::{DMatrix, Point3};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn random_point(m: Manifold, r: &mut ChaCha8Rng) -> Vec<f64> {
    let mut v: Vec<f64> = (0..m.ambient_size()).map(|_| r.sample(StandardNormal)).collect();
    match m {
        Manifold::UnitVector3 => {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.iter_mut().for_each(|x| *x /= n);
        }
        Manifold::Line => {
            let n = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5]).sqrt();
            v[3..].iter_mut().for_each(|x| *x /= n);
        }
        Manifold::Rotation => {
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.iter_mut().for_each(|x| *x /= n);
        }
        Manifold::Euclidean(_) => {}
    }
    v
}

/// x ⊞ 0 = x, (x ⊞ δ) ⊟ x = δ, and ∂(x ⊞ δ)/∂δ at 0 by central differences.
#[test]
fn manifold_axioms() {
    let mut r = rng(1);
    for m in Manifold::ALL {
        for _ in 0..50 {
            let x = random_point(m, &mut r);
            let (a, t) = (m.ambient_size(), m.tangent_size());
            let mut y = vec![0.0; a];
            m.plus(&x, &vec![0.0; t], &mut y);
            let same = x.iter().zip(&y).all(|(p, q)| (p - q).abs() < 1e-15)
                || (m == Manifold::Rotation && x.iter().zip(&y).all(|(p, q)| (p + q).abs() < 1e-15));
            assert!(same, "{m:?}: x ⊞ 0 = {y:?} ≠ {x:?}");
            let d: Vec<f64> = (0..t).map(|_| 0.3 * r.sample::<f64, _>(StandardNormal)).collect();
            m.plus(&x, &d, &mut y);
            let mut back = vec![0.0; t];
            m.minus(&y, &x, &mut back);
            for (p, q) in d.iter().zip(&back) {
                assert!((p - q).abs() < 1e-12, "{m:?}: (x ⊞ δ) ⊟ x = {back:?} ≠ {d:?}");
            }
            let mut j = vec![0.0; a * t];
            m.plus_jacobian(&x, &mut j);
            let h = 1e-6;
            for c in 0..t {
                let mut e = vec![0.0; t];
                e[c] = h;
                let (mut yp, mut ym) = (vec![0.0; a], vec![0.0; a]);
                m.plus(&x, &e, &mut yp);
                e[c] = -h;
                m.plus(&x, &e, &mut ym);
                for row in 0..a {
                    let num = (yp[row] - ym[row]) / (2.0 * h);
                    assert!((num - j[row * t + c]).abs() < 1e-8, "{m:?} plus-Jacobian ({row},{c}): {num} vs {}", j[row * t + c]);
                }
            }
            // project_jacobian(ja) = ja · plus_jacobian · scale, for a random 3 × ambient ja
            let rows = 3;
            let ja: Vec<f64> = (0..rows * a).map(|_| r.sample(StandardNormal)).collect();
            let scale = 0.7;
            let mut out = vec![0.0; rows * t];
            m.project_jacobian(&x, &ja, rows, scale, &mut out);
            for row in 0..rows {
                for c in 0..t {
                    let want: f64 = (0..a).map(|k| ja[row * a + k] * j[k * t + c]).sum::<f64>() * scale;
                    assert!((out[row * t + c] - want).abs() < 1e-13, "{m:?} project_jacobian ({row},{c}): {} vs {want}", out[row * t + c]);
                }
            }
        }
    }
}

/// Every loss: ρ(0) = 0, ρ′(0) = 1, and ρ′, ρ″ by central differences.
#[test]
fn loss_axioms() {
    for l in Loss::ALL {
        let [r0, d0, _] = l.evaluate(0.0);
        assert_eq!(r0, 0.0, "{l:?}");
        assert_eq!(d0, 1.0, "{l:?}");
        for s in [0.01f64, 0.5, 1.0, 2.0, 4.0, 8.9, 9.5, 30.0] {
            let h = 1e-6 * s.max(1.0);
            let [_, d1, d2] = l.evaluate(s);
            let num1 = (l.evaluate(s + h)[0] - l.evaluate(s - h)[0]) / (2.0 * h);
            let num2 = (l.evaluate(s + h)[1] - l.evaluate(s - h)[1]) / (2.0 * h);
            assert!((num1 - d1).abs() < 1e-6, "{l:?} ρ′({s}): {num1} vs {d1}");
            assert!((num2 - d2).abs() < 1e-6, "{l:?} ρ″({s}): {num2} vs {d2}");
        }
    }
}

struct Circle {
    line: (Vec3, Vec3),
    target: Vec3,
    angles: Vec<f64>,
    points: Vec<Vec3>,
}

/// A target on a circle in 3-D, one angle per point, σ noise, a fraction of
/// gross outliers (1-5 mm).
fn circle(seed: u64, n: usize, sigma: f64, outliers: f64) -> (Circle, Vec<usize>) {
    let mut r = rng(seed);
    let c = Vec3::new(1200.0, -300.0, 800.0);
    let dir = Vec3::new(0.2, -0.4, 0.9).normalize();
    let target = c + Vec3::new(150.0, 80.0, 40.0);
    let mut angles = Vec::new();
    let mut points = Vec::new();
    let mut bad = Vec::new();
    for i in 0..n {
        let a = -1.2 + 2.4 * i as f64 / (n - 1) as f64;
        let p = (rotation_about_line(&c, &dir, a) * Point3::from(target)).coords;
        let mut m = p + Vec3::new(r.sample(StandardNormal), r.sample(StandardNormal), r.sample(StandardNormal)) * sigma;
        if i > 0 && r.random::<f64>() < outliers {
            let d = Vec3::new(r.sample(StandardNormal), r.sample(StandardNormal), r.sample(StandardNormal)).normalize();
            m += d * r.random_range(1.0..5.0);
            bad.push(i);
        }
        angles.push(a);
        points.push(m);
    }
    (Circle { line: (c, dir), target, angles, points }, bad)
}

/// The circle problem: line and target global, one eliminated angle per
/// point, the first angle held at its true value (the gauge).
fn circle_problem(c: &Circle, start_err: f64, loss: Loss, sigma: f64) -> (Problem, ParamId, ParamId, Vec<ParamId>) {
    let mut p = Problem::new();
    let (cc, n) = c.line;
    let n0 = (n + Vec3::new(start_err, -start_err, 0.5 * start_err)).normalize();
    let line = p.add_parameter_block(&[cc.x + 2.0, cc.y - 1.0, cc.z, n0.x, n0.y, n0.z], Manifold::Line);
    let t = p.add_parameter_block(&[c.target.x + 1.0, c.target.y, c.target.z - 1.0], Manifold::Euclidean(3));
    let mut ang = Vec::new();
    for (i, m) in c.points.iter().enumerate() {
        let a = p.add_parameter_block(&[c.angles[i] + if i == 0 { 0.0 } else { start_err }], Manifold::Euclidean(1));
        if i == 0 {
            p.set_constant(a, true);
        } else {
            p.set_eliminated(a, true);
        }
        p.add_residual_block(Box::new(RotatedPoint { measured: *m, fixed_angle: None }), &[line, t, a], loss, Whitening::Sigma(sigma));
        ang.push(a);
    }
    (p, line, t, ang)
}

/// Schur elimination gives the dense solution: one step and the converged answer, 1e-10 relative.
#[test]
fn schur_equals_dense() {
    for seed in 0..5 {
        let (c, _) = circle(seed, 40, 0.01, 0.0);
        for iters in [1, 100] {
            let run = |ls: LinearSolver| {
                let (mut p, line, t, ang) = circle_problem(&c, 0.02, Loss::Huber(3.0), 0.01);
                // Converged runs compared at a tight stop: with the default (1e-8) the
                // two paths may stop an iteration apart; the linear solves are equal.
                let s =
                    solve(&mut p, &Options { linear_solver: ls, max_iterations: iters, function_tolerance: 1e-15, ..Default::default() })
                        .unwrap();
                // The line, not the stored point on it, is the invariant: compare
                // its point closest to the origin and its direction.
                let l = p.values(line);
                let ln = axcal::geom::AxisLine::new(Vec3::new(l[0], l[1], l[2]), Vec3::new(l[3], l[4], l[5]));
                let mut v: Vec<f64> = ln.closest_to_origin().iter().chain(ln.dir.iter()).copied().collect();
                v.extend_from_slice(p.values(t));
                // Angles modulo 2π: a converged run may land a full turn away.
                v.extend(ang.iter().map(|a| if iters == 1 { p.values(*a)[0] } else { axcal::geom::wrap_pi(p.values(*a)[0]) }));
                (v, s)
            };
            let (a, sa) = run(LinearSolver::Schur);
            let (b, sb) = run(LinearSolver::Dense);
            assert_eq!(sa.num_parameters, sb.num_parameters);
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-10 * x.abs().max(1.0), "seed {seed} iters {iters}: {x} vs {y}");
            }
        }
    }
}

/// The Schur (profiled) covariance of the line and target equals the
/// corresponding block of σ²(JᵀJ)⁻¹ formed independently: J stacked densely
/// from the cost functions' own Jacobians times the manifolds'
/// plus-Jacobians, every free parameter (angles too) as a column, inverted
/// by nalgebra; and on a problem so ill-conditioned (a 0.01° arc, κ > 1e6)
/// that the singular values come from the profiled Jacobian, those equal
/// the singular values of `(I − J_E J_E⁺) J_G` formed the same way.
#[test]
fn covariance_is_the_inverse_fisher_information() {
    // J dense over [line (4), target (3), free angles (1 each)], whitened by 1/σ.
    let dense = |p: &Problem, c: &Circle, line: ParamId, t: ParamId, ang: &[ParamId], sigma: f64| {
        let n = 7 + ang.len() - 1;
        let mut j = DMatrix::zeros(3 * c.points.len(), n);
        let (mut pl, mut pt) = (vec![0.0; 6 * 4], vec![0.0; 9]);
        Manifold::Line.plus_jacobian(p.values(line), &mut pl);
        Manifold::Euclidean(3).plus_jacobian(p.values(t), &mut pt);
        for (i, m) in c.points.iter().enumerate() {
            let cost = RotatedPoint { measured: *m, fixed_angle: None };
            let mut jac = vec![vec![0.0; 18], vec![0.0; 9], vec![0.0; 3]];
            let mut r = [0.0; 3];
            assert!(cost.evaluate(&[p.values(line), p.values(t), p.values(ang[i])], &mut r, Some(&mut jac)));
            for row in 0..3 {
                for col in 0..4 {
                    j[(3 * i + row, col)] = (0..6).map(|k| jac[0][row * 6 + k] * pl[k * 4 + col]).sum::<f64>() / sigma;
                }
                for col in 0..3 {
                    j[(3 * i + row, 4 + col)] = (0..3).map(|k| jac[1][row * 3 + k] * pt[k * 3 + col]).sum::<f64>() / sigma;
                }
                if i > 0 {
                    j[(3 * i + row, 7 + i - 1)] = jac[2][row] / sigma;
                }
            }
        }
        j
    };
    let (c, _) = circle(3, 30, 0.02, 0.0);
    let (mut p, line, t, ang) = circle_problem(&c, 0.0, Loss::Trivial, 0.02);
    solve(&mut p, &Options::default()).unwrap();
    let cov = covariance(&p, &CovarianceOptions { sigma2: Some(1.0), ..Default::default() }).unwrap();
    let j = dense(&p, &c, line, t, &ang, 0.02);
    let full = (j.transpose() * &j).try_inverse().expect("JᵀJ invertible");
    let want = full.view((0, 0), (7, 7)).into_owned();
    let (ol, _) = cov.offset(line).unwrap();
    let (ot, _) = cov.offset(t).unwrap();
    assert_eq!((ol, ot), (0, 4));
    let got = &cov.matrix;
    assert!((got - &want).norm() <= 1e-9 * want.norm(), "covariance\n{got}\nvs σ²(JᵀJ)⁻¹\n{want}");
    assert!(cov.null_space.is_empty());
    assert_eq!(cov.singular_values.len(), 7);
    // Without elimination (every angle a global block): the whole of
    // σ²(JᵀJ)⁻¹, every block at its offset, against the same reference.
    let mut q = circle_problem(&c, 0.0, Loss::Trivial, 0.02).0;
    q.set_values(line, p.values(line));
    q.set_values(t, p.values(t));
    for a in &ang {
        q.set_values(*a, p.values(*a));
        q.set_eliminated(*a, false);
    }
    let cov_g = covariance(&q, &CovarianceOptions { sigma2: Some(1.0), ..Default::default() }).unwrap();
    let (ol, wl) = cov_g.offset(line).unwrap();
    let (ot, wt) = cov_g.offset(t).unwrap();
    assert_eq!((wl, wt), (4, 3));
    let mut idx: Vec<usize> = (0..4).map(|k| ol + k).chain((0..3).map(|k| ot + k)).collect();
    for a in &ang[1..] {
        let (o, w) = cov_g.offset(*a).unwrap();
        assert_eq!(w, 1);
        idx.push(o);
    }
    assert_eq!(cov_g.matrix.nrows(), full.nrows(), "every free parameter in the covariance");
    let got_g = DMatrix::from_fn(full.nrows(), full.ncols(), |r, k| cov_g.matrix[(idx[r], idx[k])]);
    assert!(
        (&got_g - &full).norm() <= 1e-9 * full.norm(),
        "no elimination: covariance vs σ²(JᵀJ)⁻¹ differ by {:e}",
        (&got_g - &full).norm()
    );
    // σ² = 4: the covariance scales by it
    let cov4 = covariance(&p, &CovarianceOptions { sigma2: Some(4.0), ..Default::default() }).unwrap();
    assert!((&cov4.matrix - &want * 4.0).norm() <= 4e-9 * want.norm());
    // Estimated σ² from whitened residuals at the right noise level: ≈ 1.
    let est = covariance(&p, &CovarianceOptions::default()).unwrap();
    let dof = (est.num_residuals - est.num_parameters) as f64;
    assert!((est.sigma2 - 1.0).abs() < 4.0 * (2.0 / dof).sqrt(), "σ² = {} with {dof} dof", est.sigma2);

    // Ill-conditioned: a 0.01° arc.
    let mut c = circle(4, 30, 0.0, 0.0).0;
    let (cc, dir) = c.line;
    for (i, a) in c.angles.iter_mut().enumerate() {
        *a = (i as f64 / 29.0 - 0.5) * 1e-2f64.to_radians();
        c.points[i] = (rotation_about_line(&cc, &dir, *a) * Point3::from(c.target)).coords;
    }
    let (p, line, t, ang) = circle_problem(&c, 0.0, Loss::Trivial, 0.02);
    let mut p = p;
    for (i, a) in ang.iter().enumerate() {
        p.set_values(*a, &[c.angles[i]]);
    }
    p.set_values(line, &[cc.x, cc.y, cc.z, dir.x, dir.y, dir.z]);
    p.set_values(t, c.target.as_slice());
    let cov = covariance(&p, &CovarianceOptions { sigma2: Some(1.0), ..Default::default() }).unwrap();
    assert!(cov.condition_number() > 1e6, "the profiled path is exercised: κ = {:e}", cov.condition_number());
    let j = dense(&p, &c, line, t, &ang, 0.02);
    let (jg, je) = (j.columns(0, 7).into_owned(), j.columns(7, j.ncols() - 7).into_owned());
    // J_E's columns are disjoint per point: J_E⁺ = (J_EᵀJ_E)⁻¹J_Eᵀ directly
    let proj = &je * (je.transpose() * &je).try_inverse().unwrap() * je.transpose();
    let red = &jg - proj * &jg;
    let mut sv: Vec<f64> = red.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    for (x, y) in cov.singular_values.iter().zip(&sv) {
        assert!((x - y).abs() <= 1e-9 * sv[0], "singular values {:?} vs {sv:?}", cov.singular_values);
    }
}

/// The Line manifold keeps the along-line slide out; a free target angle
/// gauge (nothing held) is reported as a null space.
#[test]
fn covariance_reports_the_null_space() {
    let (c, _) = circle(4, 20, 0.02, 0.0);
    let (mut p, _, _, ang) = circle_problem(&c, 0.0, Loss::Trivial, 0.02);
    solve(&mut p, &Options::default()).unwrap();
    p.set_constant(ang[0], false);
    p.set_eliminated(ang[0], true);
    let cov = covariance(&p, &CovarianceOptions { sigma2: Some(1.0), ..Default::default() }).unwrap();
    assert_eq!(cov.null_space.len(), 1, "rotating the target about the axis against all angles");
    assert!(cov.singular_values.last().unwrap() / cov.singular_values[0] < 1e-6);
}

/// The checker passes right Jacobians and catches a wrong one.
#[test]
fn gradient_checker_catches_wrong_jacobians() {
    let (c, _) = circle(5, 10, 0.01, 0.0);
    let (p, _, _, _) = circle_problem(&c, 0.05, Loss::Trivial, 0.01);
    for g in check_gradients(&p, 1e-6) {
        assert!(g.max_rel_error < 1e-6, "{g:?}");
    }
    struct Wrong;
    impl CostFunction for Wrong {
        fn num_residuals(&self) -> usize {
            1
        }
        fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
            r[0] = p[0][0].sin();
            if let Some(j) = j {
                j[0][0] = p[0][0].cos() * 1.01;
            }
            true
        }
    }
    let mut q = Problem::new();
    let x = q.add_parameter_block(&[0.3], Manifold::Euclidean(1));
    q.add_residual_block(Box::new(Wrong), &[x], Loss::Trivial, Whitening::None);
    let g = check_gradients(&q, 1e-6);
    assert!(g[0].max_rel_error > 5e-3, "{g:?}");
}

/// A circle with one angle per point and 5 % outliers: the robust fit
/// recovers the axis within a bound from σ and its own covariance; plain
/// least squares does not.
#[test]
fn robust_circle_rejects_outliers() {
    let sigma = 0.01;
    let (c, bad) = circle(7, 200, sigma, 0.05);
    assert!(bad.len() >= 5);
    let err = |loss: Loss| {
        let (mut p, line, _, _) = circle_problem(&c, 0.01, loss, sigma);
        let s = solve(&mut p, &Options::default()).unwrap();
        assert!(s.converged(), "{}", s.full_report());
        let v = p.values(line);
        let n = Vec3::new(v[3], v[4], v[5]);
        let ang = n.cross(&c.line.1).norm();
        let cov = covariance(&p, &CovarianceOptions { sigma2: Some(1.0), ..Default::default() }).unwrap();
        let sd = (cov.matrix[(0, 0)] + cov.matrix[(1, 1)]).sqrt();
        (ang, sd)
    };
    let (robust, sd) = err(Loss::Cauchy(3.0));
    let (plain, _) = err(Loss::Trivial);
    println!("direction error: robust {robust:.2e} rad (σ_dir {sd:.2e}), plain {plain:.2e} rad");
    // A 2-D Gaussian error exceeds 4× its RMS with probability e^(−16).
    assert!(robust < 4.0 * sd, "robust {robust} vs 4σ = {}", 4.0 * sd);
    assert!(plain > 4.0 * sd, "plain LS should break the bound the robust fit meets: {plain} vs 4σ = {}", 4.0 * sd);
}

fn lre(est: f64, cert: f64) -> f64 {
    let rel = (est - cert).abs() / cert.abs();
    if rel == 0.0 {
        15.0
    } else {
        (-rel.log10()).min(15.0)
    }
}

struct NistCost {
    name: &'static str,
    x: f64,
    y: f64,
    n: usize,
}

impl CostFunction for NistCost {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
        let mut g = vec![0.0; self.n];
        r[0] = nist_data::model(self.name, p[0], self.x, &mut g) - self.y;
        if let Some(j) = j {
            j[0].copy_from_slice(&g);
        }
        r[0].is_finite()
    }
}

/// NIST StRD from both starts (the table Ceres' examples/nist.cc prints):
/// wherever the solver reaches the certified minimum it must agree with the
/// certified parameters to LRE ≥ 6; and most starts must get there.
#[test]
fn nist_strd() {
    let mut solved = 0;
    let mut total = 0;
    println!("{:<10} {:>5} {:>6} {:>10} {:>18}  termination", "problem", "start", "iters", "min LRE", "RSS");
    for prob in nist_data::problems() {
        for (k, start) in prob.starts.iter().enumerate() {
            total += 1;
            let mut p = Problem::new();
            let b = p.add_parameter_block(start, Manifold::Euclidean(start.len()));
            for (x, y) in prob.x.iter().zip(prob.y) {
                p.add_residual_block(
                    Box::new(NistCost { name: prob.name, x: *x, y: *y, n: start.len() }),
                    &[b],
                    Loss::Trivial,
                    Whitening::None,
                );
            }
            let opts = Options {
                max_iterations: 1000,
                function_tolerance: 1e-15,
                gradient_tolerance: 1e-16,
                parameter_tolerance: 1e-15,
                ..Default::default()
            };
            let s = solve(&mut p, &opts).unwrap();
            let est = p.values(b);
            let min_lre = est.iter().zip(prob.certified).map(|(e, c)| lre(*e, *c)).fold(f64::INFINITY, f64::min);
            let rss = 2.0 * s.final_cost;
            println!("{:<10} {:>5} {:>6} {:>10.1} {:>18.10e}  {:?}", prob.name, k + 1, s.iterations.len() - 1, min_lre, rss, s.termination);
            let at_minimum = (rss - prob.certified_rss).abs() <= 1e-8 * prob.certified_rss;
            if at_minimum {
                assert!(min_lre >= 6.0, "{} start {}: at the certified RSS but LRE {min_lre:.1}", prob.name, k + 1);
                solved += 1;
            }
        }
    }
    println!("solved {solved} of {total}");
    assert!(solved >= 12, "only {solved} of {total} NIST starts reached the certified minimum");
}

#[test]
fn options_are_validated_and_summary_reports() {
    let mut p = Problem::new();
    p.add_parameter_block(&[1.0], Manifold::Euclidean(1));
    assert!(solve(&mut p, &Options { max_iterations: 0, ..Default::default() }).is_err());
    assert!(solve(&mut p, &Options { min_diagonal: -1.0, ..Default::default() }).is_err());
    let (c, _) = circle(9, 20, 0.01, 0.0);
    let (mut p, _, _, _) = circle_problem(&c, 0.02, Loss::Huber(3.0), 0.01);
    let s = solve(&mut p, &Options::default()).unwrap();
    let rep = s.full_report();
    assert!(rep.contains("termination") && rep.contains("Schur"), "{rep}");
    let _ = DMatrix::<f64>::zeros(1, 1);
}

/// argmin's Executor drives the same iterations: identical values and
/// cost; its iteration limit stops the run with the last iterate kept.
#[test]
fn argmin_executor_runs_the_same_solver() {
    use argmin::core::{Executor, State};
    let (c, _) = circle(13, 200, 0.01, 0.0);
    let (mut p, line, _, _) = circle_problem(&c, 0.02, Loss::Huber(3.0), 0.01);
    let direct = solve(&mut p, &Options::default()).unwrap();
    let want = p.values(line).to_vec();
    let (q, line_q, _, _) = circle_problem(&c, 0.02, Loss::Huber(3.0), 0.01);
    let res = Executor::new(q, ArgminLm::new(Options::default())).configure(|s| s.max_iters(100)).run().unwrap();
    assert!(res.state.get_termination_status().terminated());
    let mut q = res.problem.problem.unwrap();
    let s = res.solver.finish(&mut q).unwrap();
    assert_eq!(s.final_cost.to_bits(), direct.final_cost.to_bits());
    assert_eq!(q.values(line_q), &want[..]);
    // max_iters(2): not converged, last iterate kept, no error
    let (q, _, _, _) = circle_problem(&c, 0.02, Loss::Huber(3.0), 0.01);
    let res = Executor::new(q, ArgminLm::new(Options::default())).configure(|s| s.max_iters(2)).run().unwrap();
    assert_eq!(res.state.get_iter(), 2);
    let mut q = res.problem.problem.unwrap();
    let s = res.solver.finish(&mut q).unwrap();
    assert_eq!(s.termination, Termination::MaxIterations);
    assert!(s.final_cost <= s.initial_cost);
}

/// What an argmin observer saw: (iteration, cost, μ from the key-value
/// store) per iteration; it fails the run at iteration `fail_at` (a caller's
/// abort or crash).
struct Recorder {
    seen: std::sync::Arc<std::sync::Mutex<Vec<(u64, f64, f64)>>>,
    fail_at: Option<u64>,
}

impl argmin::core::observers::Observe<LmState> for Recorder {
    fn observe_iter(&mut self, state: &LmState, kv: &argmin::core::KV) -> Result<(), argmin::core::Error> {
        use argmin::core::State;
        let mu = kv.get("mu").and_then(|v| v.get_float()).expect("the LM adapter reports mu");
        self.seen.lock().unwrap().push((state.get_iter(), state.get_cost(), mu));
        if self.fail_at == Some(state.get_iter()) {
            return Err(argmin::core::Error::msg("stopped by the observer"));
        }
        Ok(())
    }
}

/// argmin as an entry point: an observer sees every LM iteration (the same
/// sequence of costs and μ as `nlls::solve`'s own iteration log, formed by
/// the plain loop), and a run aborted after a checkpoint resumes from it to
/// the same values, bit for bit, as the uninterrupted `nlls::solve`.
#[test]
fn argmin_observer_and_checkpoint_resume() {
    use argmin::core::checkpointing::CheckpointingFrequency;
    use argmin::core::observers::ObserverMode;
    use argmin::core::{Executor, State};
    use std::sync::{Arc, Mutex};
    let (c, _) = circle(17, 200, 0.01, 0.05);
    let (mut p, line, _, _) = circle_problem(&c, 0.05, Loss::Cauchy(2.0), 0.01);
    let direct = solve(&mut p, &Options::default()).unwrap();
    let want = p.values(line).to_vec();
    // Summary.iterations[0] is the start; every later entry is one step.
    let steps = direct.iterations.len() - 1;
    assert!(steps >= 6, "the test needs a run of several iterations, got {steps}");
    let extra = usize::from(direct.termination == Termination::ParameterTolerance);
    let expect_seen = |seen: &[(u64, f64, f64)], from: usize| {
        for (k, &(it, cost, mu)) in seen.iter().enumerate() {
            let i = from + k;
            assert_eq!(it as usize, i, "iteration numbers");
            if let Some(d) = direct.iterations.get(i + 1) {
                assert_eq!(cost.to_bits(), d.cost.to_bits(), "cost of step {}", i + 1);
                assert_eq!(mu.to_bits(), d.mu.to_bits(), "mu of step {}", i + 1);
            }
        }
    };

    // 1. Observer only.
    let seen = Arc::new(Mutex::new(Vec::new()));
    let (q, line_q, _, _) = circle_problem(&c, 0.05, Loss::Cauchy(2.0), 0.01);
    let res = Executor::new(q, ArgminLm::new(Options::default()))
        .configure(|s| s.max_iters(100))
        .add_observer(Recorder { seen: seen.clone(), fail_at: None }, ObserverMode::Always)
        .run()
        .unwrap();
    let seen1 = seen.lock().unwrap().clone();
    assert_eq!(seen1.len(), steps + extra, "one observation per LM step");
    assert_eq!(res.state.get_iter() as usize, seen1.len());
    expect_seen(&seen1, 0);
    let mut q = res.problem.problem.unwrap();
    let s = res.solver.finish(&mut q).unwrap();
    assert_eq!(s.iterations.len(), direct.iterations.len());
    assert_eq!(q.values(line_q), &want[..]);

    // 2. Checkpoint every 3 iterations; the observer aborts at iteration 4.
    let ckpt = LmCheckpoint::new(CheckpointingFrequency::Every(3));
    let seen = Arc::new(Mutex::new(Vec::new()));
    let (q, _, _, _) = circle_problem(&c, 0.05, Loss::Cauchy(2.0), 0.01);
    let aborted = Executor::new(q, ArgminLm::new(Options::default()))
        .configure(|s| s.max_iters(100))
        .add_observer(Recorder { seen: seen.clone(), fail_at: Some(4) }, ObserverMode::Always)
        .checkpointing(ckpt.clone())
        .run();
    assert!(aborted.is_err(), "the observer's error ends the run");
    assert_eq!(seen.lock().unwrap().len(), 5, "iterations 0..=4 observed");
    assert_eq!(ckpt.saved_iteration(), Some(3), "saved after the third iteration");

    // 3. A new Executor on a fresh copy of the problem resumes from the
    //    checkpoint (argmin skips init) and repeats iterations 3, 4, ...
    let seen = Arc::new(Mutex::new(Vec::new()));
    let (q, line_q, _, _) = circle_problem(&c, 0.05, Loss::Cauchy(2.0), 0.01);
    let res = Executor::new(q, ArgminLm::new(Options::default()))
        .configure(|s| s.max_iters(100))
        .add_observer(Recorder { seen: seen.clone(), fail_at: None }, ObserverMode::Always)
        .checkpointing(ckpt.clone())
        .run()
        .unwrap();
    let seen3 = seen.lock().unwrap().clone();
    assert_eq!(seen3.len(), steps + extra - 3, "resumed after the saved iterations");
    expect_seen(&seen3, 3);
    let mut q = res.problem.problem.unwrap();
    let s = res.solver.finish(&mut q).unwrap();
    assert_eq!(s.termination, direct.termination);
    assert_eq!(s.final_cost.to_bits(), direct.final_cost.to_bits());
    assert_eq!(s.iterations.len(), direct.iterations.len());
    assert_eq!(q.values(line_q), &want[..], "resumed run ends where the uninterrupted one does");
}

/// Every field of two summaries but the times, bit for bit.
fn assert_same_summary(a: &Summary, b: &Summary) {
    let bits = |v: f64| v.to_bits();
    assert_eq!(bits(a.initial_cost), bits(b.initial_cost), "initial cost");
    assert_eq!(bits(a.final_cost), bits(b.final_cost), "final cost");
    assert_eq!(a.termination, b.termination);
    assert_eq!((a.residual_evaluations, a.jacobian_evaluations), (b.residual_evaluations, b.jacobian_evaluations), "evaluations");
    assert_eq!(
        (a.linear_solver_requested, a.linear_solver_used, a.rank_deficient_solves),
        (b.linear_solver_requested, b.linear_solver_used, b.rank_deficient_solves)
    );
    assert_eq!(
        (a.num_residuals, a.num_parameters, a.num_eliminated_parameters),
        (b.num_residuals, b.num_parameters, b.num_eliminated_parameters)
    );
    assert_eq!(a.iterations.len(), b.iterations.len(), "iterations");
    for (x, y) in a.iterations.iter().zip(&b.iterations) {
        let fx = [x.cost, x.cost_change, x.gradient_max_norm, x.step_norm, x.mu, x.relative_decrease].map(bits);
        let fy = [y.cost, y.cost_change, y.gradient_max_norm, y.step_norm, y.mu, y.relative_decrease].map(bits);
        assert_eq!((x.iteration, x.accepted, fx), (y.iteration, y.accepted, fy), "iteration {}", x.iteration);
    }
}

/// The file checkpoint (`FileCheckpoint`): a run checkpointed to a file
/// every iteration and stopped by an observer's error after iteration 4 (a
/// kill: the file holds the state after iteration 4's predecessor) resumes
/// in a fresh Executor on a fresh copy of the problem to the uninterrupted
/// `nlls::solve`'s values and summary, bit for bit; the file of the finished
/// run resumes to the same result without an iteration. A corrupted file, a
/// file of another version, of another problem, of the same structure with
/// other data, or one whose values were cut give an error from `run`, not
/// a panic.
#[test]
fn argmin_file_checkpoint_resumes_bit_for_bit() {
    use argmin::core::checkpointing::CheckpointingFrequency;
    use argmin::core::observers::ObserverMode;
    use argmin::core::{Executor, State};
    use std::sync::{Arc, Mutex};
    let dir = common::TempDir::new(&format!("axcal-file-ckpt-{}", std::process::id()));
    let path = dir.join("lm.json");
    let _ = std::fs::remove_file(&path);
    let (c, _) = circle(17, 200, 0.01, 0.05);
    let problem = || circle_problem(&c, 0.05, Loss::Cauchy(2.0), 0.01);
    let all_values = |p: &Problem, line: ParamId, t: ParamId, ang: &[ParamId]| -> Vec<u64> {
        let mut v: Vec<f64> = p.values(line).to_vec();
        v.extend(p.values(t));
        ang.iter().for_each(|a| v.extend(p.values(*a)));
        v.into_iter().map(f64::to_bits).collect()
    };
    let (mut p, line, t, ang) = problem();
    let direct = solve(&mut p, &Options::default()).unwrap();
    let want = all_values(&p, line, t, &ang);
    let steps = direct.iterations.len() - 1;
    assert!(steps >= 6, "the test needs a run of several iterations, got {steps}");
    let run = |q: Problem, ckpt: FileCheckpoint, fail_at: Option<u64>| {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let res = Executor::new(q, ArgminLm::new(Options::default()))
            .configure(|s| s.max_iters(100))
            .add_observer(Recorder { seen: seen.clone(), fail_at }, ObserverMode::Always)
            .checkpointing(ckpt)
            .run();
        let seen: Vec<u64> = seen.lock().unwrap().iter().map(|s| s.0).collect();
        (res, seen)
    };

    // 1. Stopped after iteration 4 was observed: the file holds iterations 0..=3.
    let (q, _, _, _) = problem();
    let ckpt = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &q);
    let (res, seen) = run(q, ckpt, Some(4));
    assert!(res.is_err(), "the observer's error ends the run");
    assert_eq!(seen, vec![0, 1, 2, 3, 4]);
    let text = std::fs::read_to_string(&path).expect("the checkpoint file");
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(doc["version"], serde_json::json!(CHECKPOINT_VERSION));
    assert_eq!(doc["argmin"]["iter"], serde_json::json!(4), "saved after the fourth iteration");
    assert!(!dir.join("lm.json.tmp").exists(), "the temporary file is renamed over the checkpoint");
    let stopped = text.clone();

    // 2. A fresh Executor and problem resume from the file: iterations 4, 5, ...
    let (q, line_q, t_q, ang_q) = problem();
    let ckpt = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &q);
    let (res, seen) = run(q, ckpt, None);
    let res = res.expect("resumed run");
    assert_eq!(seen.first(), Some(&4), "resumed after the saved iterations");
    let iters = res.state.get_iter();
    let mut q = res.problem.problem.unwrap();
    let s = res.solver.finish(&mut q).expect("a summary");
    assert_same_summary(&s, &direct);
    assert_eq!(all_values(&q, line_q, t_q, &ang_q), want, "resumed run ends where the uninterrupted one does, bit for bit");

    // 3. The file now holds the finished run: resuming it runs no iteration.
    let (q, line_q, t_q, ang_q) = problem();
    let ckpt = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &q);
    let (res, seen) = run(q, ckpt, None);
    let res = res.expect("finished run loaded");
    assert!(seen.is_empty(), "no iteration after the last: {seen:?}");
    assert_eq!(res.state.get_iter(), iters);
    let mut q = res.problem.problem.unwrap();
    assert_same_summary(&res.solver.finish(&mut q).expect("a summary"), &direct);
    assert_eq!(all_values(&q, line_q, t_q, &ang_q), want);

    // 4. Refusals: each an error from run() naming the file.
    let refused = |content: &str, q: Problem| -> String {
        std::fs::write(&path, content).unwrap();
        let ckpt = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &q);
        let (res, seen) = run(q, ckpt, None);
        assert!(seen.is_empty(), "no iteration from a refused checkpoint");
        let e = res.err().expect("refused").to_string();
        assert!(e.contains("lm.json"), "{e}");
        e
    };
    let e = refused("not json at all", problem().0);
    assert!(e.contains("not a checkpoint file"), "{e}");
    let e = refused(&stopped[..stopped.len() / 2], problem().0);
    assert!(e.contains("not a checkpoint file"), "{e}");
    let e = refused(&stopped.replacen("\"version\":1", "\"version\":2", 1), problem().0);
    assert!(e.contains("format version 2"), "{e}");
    let (c_small, _) = circle(17, 150, 0.01, 0.05);
    let e = refused(&stopped, circle_problem(&c_small, 0.05, Loss::Cauchy(2.0), 0.01).0);
    assert!(e.contains("different problem") && e.contains("parameter blocks"), "{e}");
    let e = refused(&stopped, circle_problem(&c, 0.05, Loss::Huber(2.0), 0.01).0);
    assert!(e.contains("different problem") && e.contains("another structure"), "{e}");
    let (c_other, _) = circle(18, 200, 0.01, 0.05);
    let e = refused(&stopped, circle_problem(&c_other, 0.05, Loss::Cauchy(2.0), 0.01).0);
    assert!(e.contains("the data differ"), "{e}");
    let mut doc: serde_json::Value = serde_json::from_str(&stopped).unwrap();
    doc["run"]["x"].as_array_mut().unwrap().pop();
    let e = refused(&doc.to_string(), problem().0);
    assert!(e.contains("parameter values"), "{e}");
    let mut doc: serde_json::Value = serde_json::from_str(&stopped).unwrap();
    doc["run"]["mu"] = serde_json::json!("fast");
    let e = refused(&doc.to_string(), problem().0);
    // the section it is in, the value and what was expected
    assert!(e.contains("'run': ") && e.contains("\"fast\"") && e.contains("expected a float"), "{e}");
    // held coordinates and directions, and the values they are held at, are
    // part of the problem: a checkpoint of the free problem does not resume a
    // held one, nor one of a coordinate held at one value a problem held at another
    let held = |value: f64, direction: bool| {
        let (mut q, _, t, _) = problem();
        let mut v = q.values(t).to_vec();
        v[0] += value;
        q.set_values(t, &v);
        if direction {
            q.set_held_directions(vec![vec![(t, 0, 0.6), (t, 1, 0.8)]]);
        } else {
            q.set_held(t, &[0]);
        }
        q
    };
    let e = refused(&stopped, held(0.0, false));
    assert!(e.contains("different problem") && e.contains("another structure"), "{e}");
    let e = refused(&stopped, held(0.0, true));
    assert!(e.contains("different problem") && e.contains("another structure"), "{e}");
    for direction in [false, true] {
        let _ = std::fs::remove_file(&path);
        let q = held(1e-3, direction);
        let ckpt = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &q);
        let _ = run(q, ckpt, Some(2));
        let saved = std::fs::read_to_string(&path).expect("a checkpoint of the held problem");
        let e = refused(&saved, held(2e-3, direction));
        assert!(e.contains("different problem") && e.contains("another structure"), "held direction {direction}: {e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
