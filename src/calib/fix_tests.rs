//! Held coordinates (`[[fix]]`, `identify --fix`) against a reference
//! formed independently: the reduced problem fitted by a dense
//! Gauss–Newton written here (the problem's dense Jacobian, held columns
//! removed, normal equations solved by nalgebra's Cholesky, each block moved
//! on its manifold), not by the engine's LM, Schur or held-coordinate code.

use super::params::Family;
use super::refine::{inspect, refine, Estimate, RefineOptions, Scope};
use super::{Fix, HoldFrom};
use crate::geom::{AxisLine, Vec3};
use crate::nlls;
use crate::sim::{presets, simulate, Noise, SimOptions};
use nalgebra::{DMatrix, DVector};

/// The dense reduced fit from `est`: values of every block and the
/// covariance σ̂²(J_FᵀJ_F)⁻¹ over the free coordinates (held rows zero).
fn dense_reduced(problem: &mut nlls::Problem, held: &[bool]) -> (Vec<Vec<f64>>, DMatrix<f64>) {
    // every block global (axes and targets of a chain fit with readings): columns block after block
    let nb = problem.num_parameter_blocks();
    let off: Vec<usize> =
        (0..nb).scan(0, |o, b| Some(std::mem::replace(o, *o + problem.manifold(nlls::ParamId(b)).tangent_size()))).collect();
    let n = off[nb - 1] + problem.manifold(nlls::ParamId(nb - 1)).tangent_size();
    assert_eq!(held.len(), n);
    let free: Vec<usize> = (0..n).filter(|&c| !held[c]).collect();
    let m = problem.scalar_residual_count();
    let lin = |p: &nlls::Problem| {
        let (mut j, mut r, mut row) = (DMatrix::zeros(m, n), DVector::zeros(m), 0);
        for i in 0..p.residual_count() {
            let (ri, jac) = p.tangent_jacobian_at(i, &p.values).unwrap();
            for (q, jk) in p.residual_params(i).iter().zip(&jac) {
                let t = jk.len() / ri.len();
                for rr in 0..ri.len() {
                    for c in 0..t {
                        j[(row + rr, off[q.0] + c)] = jk[rr * t + c];
                    }
                }
            }
            ri.iter().enumerate().for_each(|(rr, v)| r[row + rr] = *v);
            row += ri.len();
        }
        (j.select_columns(&free), r)
    };
    for _ in 0..100 {
        let (jf, r) = lin(problem);
        let h = jf.transpose() * &jf;
        let d = h.cholesky().unwrap().solve(&(-jf.transpose() * &r));
        let mut full = vec![0.0; n];
        free.iter().zip(d.iter()).for_each(|(&c, v)| full[c] = *v);
        for b in 0..nb {
            let bi = nlls::ParamId(b);
            let man = problem.manifold(bi);
            let x = problem.values(bi).to_vec();
            let mut y = x.clone();
            man.plus(&x, &full[off[b]..off[b] + man.tangent_size()], &mut y);
            problem.set_values(bi, &y);
        }
        if d.norm() < 1e-15 {
            break;
        }
    }
    let (jf, r) = lin(problem);
    let sigma2 = r.norm_squared() / (m - free.len()) as f64;
    // (J_F D = Q R with D the column scaling: Cov = σ̂² D R⁻¹ R⁻ᵀ D, no squared condition number)
    let d = DVector::from_iterator(jf.ncols(), jf.column_iter().map(|c| 1.0 / c.norm()));
    let rr = (&jf * DMatrix::from_diagonal(&d)).qr().r();
    let rinv = rr.solve_upper_triangular(&DMatrix::identity(jf.ncols(), jf.ncols())).unwrap();
    let inv = DMatrix::from_diagonal(&d) * (&rinv * rinv.transpose()) * DMatrix::from_diagonal(&d) * sigma2;
    let mut cov = DMatrix::zeros(n, n);
    for (a, &fa) in free.iter().enumerate() {
        for (b, &fb) in free.iter().enumerate() {
            cov[(fa, fb)] = inv[(a, b)];
        }
    }
    let values = (0..problem.num_parameter_blocks()).map(|b| problem.values(nlls::ParamId(b)).to_vec()).collect();
    (values, cov)
}

/// A held axis direction, a held axis position, a held target: the held
/// values stay bit for bit, every other value and the covariance equal the
/// dense reduced fit to 1e-10 (values relative to their size; covariance
/// entries relative to √(C_aa C_bb)); the result names them held with σ 0.
#[test]
fn held_coordinates_equal_the_dense_reduced_fit() {
    let robot = presets::by_name("industrial6").unwrap();
    let opts = SimOptions { seed: 11, readings: true, free_poses: 60, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() };
    let s = simulate(&robot, &opts);
    let ds = &s.dataset;
    let t1 = ds.targets[1].clone();
    let mut robot = s.robot.clone();
    robot.fix = ["axis 2 direction", &format!("target {t1}"), "axis 4 position"]
        .iter()
        .map(|n| Fix { name: n.to_string(), from: HoldFrom::Seed, source: "test".into() })
        .collect();
    // the seed: the truth, every axis tilted 1e-3 rad and shifted 0.3 mm, every target moved 0.2 mm
    let mut seed = Estimate {
        lines: s.truth.chain.joints.iter().map(|j| j.line).collect(),
        targets: s.truth.targets.clone(),
        thetas: s.truth.thetas.clone(),
        ..Default::default()
    };
    for l in seed.lines.iter_mut() {
        let k = l.dir.cross(&Vec3::new(0.3, -0.5, 0.8)).normalize();
        *l = AxisLine::new(l.point + k * 0.3, l.dir + k * 1e-3);
    }
    seed.targets.iter_mut().for_each(|t| *t += Vec3::new(0.2, -0.1, 0.15));
    let tight = nlls::Options { function_tolerance: 1e-20, parameter_tolerance: 1e-16, gradient_tolerance: 0.0, ..Default::default() };
    let ropts = RefineOptions { robust: false, max_rounds: 1, seed_least_squares: false, solver: tight, ..Default::default() };
    let r = refine(ds, &robot, &seed, Scope::Chain, &ropts).unwrap();
    // held values, bit for bit
    assert_eq!(r.estimate.lines[1].dir.map(f64::to_bits), seed.lines[1].dir.map(f64::to_bits));
    assert_eq!(r.estimate.targets[1].map(f64::to_bits), seed.targets[1].map(f64::to_bits));
    // axis 4's position held, its direction free: the line turns about its point
    assert_eq!(r.estimate.lines[3].point.map(f64::to_bits), seed.lines[3].point.map(f64::to_bits));
    assert!((r.estimate.lines[3].dir - seed.lines[3].dir).norm() > 1e-4, "axis 4's direction is free");
    // the reference: the same problem without held coordinates, the names chosen here
    let mut free_robot = robot.clone();
    free_robot.fix.clear();
    let (mut problem, _, _, names, _) = inspect(ds, &free_robot, &seed, Scope::Chain);
    let held: Vec<bool> = names
        .iter()
        .map(|c| {
            let n = c.to_string();
            n.starts_with("axis 2 direction (") || n.starts_with(&format!("target {t1} ")) || n.starts_with("axis 4 position (")
        })
        .collect();
    assert_eq!(held.iter().filter(|h| **h).count(), 2 + 3 + 2);
    let (values, cov) = dense_reduced(&mut problem, &held);
    // The stored points of the two fits' lines differ along the lines (by
    // the paths taken): the reference's "across" coordinates moved to the
    // engine's points, a = a_ref + s·tilt with s the distance along the line.
    let mut tr = DMatrix::<f64>::identity(cov.nrows(), cov.nrows());
    let (_, blocks0, _, _, _) = inspect(ds, &free_robot, &seed, Scope::Chain);
    let at = |n: &str| names.iter().position(|c| c.to_string() == n).unwrap();
    for j in 0..6 {
        let v = &values[blocks0.get(Family::Axis, j).unwrap().0];
        let sj = r.estimate.lines[j].dir.dot(&(r.estimate.lines[j].point - Vec3::new(v[0], v[1], v[2])));
        for k in 1..=2 {
            tr[(at(&format!("axis {} position (across {k})", j + 1)), at(&format!("axis {} direction (tilt {k})", j + 1)))] = sj;
        }
    }
    let cov = &tr * cov * tr.transpose();
    let (_, blocks, _, _, _) = inspect(ds, &free_robot, &seed, Scope::Chain);
    for j in 0..6 {
        // (a line's stored point slides along it by the path taken: compared as lines)
        let v = &values[blocks.get(Family::Axis, j).unwrap().0];
        let want = AxisLine::new(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
        let l = &r.estimate.lines[j];
        let at = seed.lines[j].point;
        assert!((l.dir - want.dir).norm() <= 1e-10, "axis {} direction: {} vs {}", j + 1, l.dir, want.dir);
        assert!((l.foot(&at) - want.foot(&at)).norm() <= 1e-10 * at.norm(), "axis {} position", j + 1);
    }
    for t in 0..ds.targets.len() {
        let v = &values[blocks.get(Family::Target, t).unwrap().0];
        for (got, want) in r.estimate.targets[t].iter().zip(v) {
            assert!((got - want).abs() <= 1e-10 * (1.0 + want.abs()), "target {t}: {got} vs {want}");
        }
    }
    let c = &r.covariance.matrix;
    assert_eq!(c.nrows(), cov.nrows());
    for a in 0..c.nrows() {
        for b in 0..c.nrows() {
            let scale = (cov[(a, a)] * cov[(b, b)]).sqrt();
            if held[a] || held[b] {
                assert_eq!(c[(a, b)], 0.0, "held row ({a}, {b})");
            } else {
                assert!((c[(a, b)] - cov[(a, b)]).abs() <= 1e-10 * scale, "cov ({a}, {b}): {} vs {}", c[(a, b)], cov[(a, b)]);
            }
        }
    }
    // the result's view: held, σ 0, not among the unidentifiable
    let id = super::uncertainty::identifiability(&r, &robot);
    let held_names: Vec<&str> = id.held.iter().map(|h| h.name.as_str()).collect();
    let want: Vec<String> = names.iter().zip(&held).filter(|(_, h)| **h).map(|(n, _)| n.to_string()).collect();
    assert_eq!(held_names, want.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(id.held.iter().all(|h| h.from == super::HoldFrom::Seed));
    for (n, sd) in id.coordinates.iter().zip(&id.parameter_std) {
        assert_eq!(*sd == 0.0, want.contains(&n.to_string()), "{n}: σ {sd}");
    }
    assert!(id.unidentifiable.is_empty(), "{:?}", id.unidentifiable);
    assert_eq!(id.num_parameters, names.len() - 7);
    assert!(id.condition_number.is_finite());
}
