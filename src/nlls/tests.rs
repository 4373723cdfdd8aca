//! The engine's linear algebra against references formed independently:
//! the Schur complement, its right-hand side and the back-substituted step
//! against dense `R − QᵀP⁻¹Q` (Ceres' schur_eliminator_test), and the
//! Triggs-corrected normal matrix against `Jᵀ(ρ′I + 2ρ″rrᵀ)J` for every loss;
//! both through the dynamic and the sized path.

use super::schur::{back_substitute, eliminate, Damping};
use super::*;
use nalgebra::{DMatrix, DVector};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

const M: usize = 3;

/// `r = Σ_k A_k x_k − b`: a linear residual with known Jacobians.
#[derive(Clone)]
struct Linear {
    a: Vec<DMatrix<f64>>,
    b: [f64; M],
}

impl Linear {
    fn r(&self, x: &[&[f64]]) -> [f64; M] {
        let mut r = self.b.map(|v| -v);
        for (a, xk) in self.a.iter().zip(x) {
            let v = a * DVector::from_column_slice(xk);
            for i in 0..M {
                r[i] += v[i];
            }
        }
        r
    }
}

impl CostFunction for Linear {
    fn num_residuals(&self) -> usize {
        M
    }
    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        r.copy_from_slice(&self.r(p));
        if let Some(j) = jac {
            for (k, a) in self.a.iter().enumerate() {
                for i in 0..M {
                    for c in 0..a.ncols() {
                        j[k][i * a.ncols() + c] = a[(i, c)];
                    }
                }
            }
        }
        true
    }
}

impl SizedCostFunction<M> for Linear {
    type Scratch = ();
    fn evaluate(&self, x: &Blocks<'_>, _: &mut (), r: &mut [f64; M], jac: Option<&mut [[f64; M]]>) -> bool {
        let xs: Vec<&[f64]> = (0..x.len()).map(|k| x.value(k)).collect();
        *r = self.r(&xs);
        if let Some(j) = jac {
            let mut at = 0;
            for a in &self.a {
                for c in 0..a.ncols() {
                    j[at] = [a[(0, c)], a[(1, c)], a[(2, c)]];
                    at += 1;
                }
            }
        }
        true
    }
}

/// A problem of global blocks (sizes 2, 4, 5 and 6: the accumulation's
/// fixed-size kernels and its generic loop) and eliminated blocks of sizes 1
/// and 3, every residual touching one eliminated block and some global
/// ones; returns it, its residuals and, per residual, the blocks it touches.
/// Each residual with the blocks (indices) it touches.
type Residuals = Vec<(Linear, Vec<usize>)>;

fn random_problem(seed: u64, sized: bool, loss: Loss) -> (Problem, Residuals, Vec<usize>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut p = Problem::new();
    let sizes = [2usize, 4, 5, 6, 1, 3, 1, 3, 1];
    let mut ids = Vec::new();
    for (k, &t) in sizes.iter().enumerate() {
        let v: Vec<f64> = (0..t).map(|_| rng.random_range(-1.0..1.0)).collect();
        let id = p.add_parameter_block(&v, Manifold::Euclidean(t));
        p.set_eliminated(id, k >= 4);
        ids.push(id);
    }
    let mut res = Vec::new();
    for i in 0..12 {
        let e = 4 + i % 5;
        let blocks: Vec<usize> = if i % 3 == 0 {
            vec![0, e, 3, 2]
        } else if i % 3 == 1 {
            vec![e, 1]
        } else {
            vec![1, e, 0]
        };
        let a = blocks.iter().map(|&k| DMatrix::from_fn(M, sizes[k], |_, _| rng.random_range(-2.0..2.0))).collect();
        let lin = Linear { a, b: [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)] };
        let params: Vec<ParamId> = blocks.iter().map(|&k| ids[k]).collect();
        if sized {
            p.add_sized_residual_block(lin.clone(), &params, loss, Whitening::Sigma(0.5));
        } else {
            p.add_residual_block(Box::new(lin.clone()), &params, loss, Whitening::Sigma(0.5));
        }
        res.push((lin, blocks));
    }
    (p, res, sizes.to_vec())
}

/// Dense whitened J (rows: residuals; columns: blocks in order) and r.
fn dense_j(p: &Problem, res: &[(Linear, Vec<usize>)], sizes: &[usize]) -> (DMatrix<f64>, DVector<f64>) {
    let off: Vec<usize> = sizes.iter().scan(0, |s, t| Some(std::mem::replace(s, *s + t))).collect();
    let n: usize = sizes.iter().sum();
    let mut j = DMatrix::zeros(M * res.len(), n);
    let mut r = DVector::zeros(M * res.len());
    for (i, (lin, blocks)) in res.iter().enumerate() {
        let xs: Vec<&[f64]> = blocks.iter().map(|&k| p.values(ParamId(k))).collect();
        let ri = lin.r(&xs);
        for row in 0..M {
            r[i * M + row] = ri[row] / 0.5;
            for (a, &k) in lin.a.iter().zip(blocks) {
                for c in 0..sizes[k] {
                    j[(i * M + row, off[k] + c)] = a[(row, c)] / 0.5;
                }
            }
        }
    }
    (j, r)
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// S, its right-hand side and the back-substituted step equal the dense
/// `R − QᵀP⁻¹Q` reduction of the damped `H = JᵀJ + μD` and the dense solve,
/// to 1e-12 of their largest entry, on both paths.
#[test]
fn schur_complement_matches_dense_reduction() {
    for sized in [false, true] {
        for seed in 0..4 {
            let (p, res, sizes) = random_problem(seed, sized, Loss::Trivial);
            let layout = p.layout(true).unwrap();
            let (_, n) = p.normal(&layout, &p.values).unwrap();
            let (mu, lo, hi) = (0.3, 1e-6, 1e32);
            let red = eliminate(&n, &layout, Damping::Lm { mu, min_diagonal: lo, max_diagonal: hi }).unwrap();
            // the reference: dense, global columns first (blocks 0 to 3: 17 columns)
            let (j, r) = dense_j(&p, &res, &sizes);
            let mut h = j.transpose() * &j;
            let g = j.transpose() * &r;
            for k in 0..h.nrows() {
                h[(k, k)] += mu * h[(k, k)].clamp(lo, hi);
            }
            let ng = 17;
            let ne = h.nrows() - ng;
            let rm = h.view((0, 0), (ng, ng)).into_owned();
            let q = h.view((ng, 0), (ne, ng)).into_owned();
            let pm = h.view((ng, ng), (ne, ne)).into_owned();
            let pinv = pm.clone().try_inverse().unwrap();
            let s_ref = &rm - q.transpose() * &pinv * &q;
            let ge = g.rows(ng, ne).into_owned();
            let rhs_ref = -g.rows(0, ng).into_owned() + q.transpose() * &pinv * &ge;
            let scale = max_abs(&s_ref);
            assert!(max_abs(&(&red.s - &s_ref)) <= 1e-12 * scale, "sized {sized} seed {seed}: S\n{}\nvs\n{s_ref}", red.s);
            let rs = rhs_ref.amax();
            assert!((&red.rhs - &rhs_ref).amax() <= 1e-12 * rs, "sized {sized} seed {seed}: rhs");
            // the step: dense solve of the whole damped system
            let full = h.clone().lu().solve(&(-&g)).unwrap();
            let dg = red.s.clone().lu().solve(&red.rhs).unwrap();
            let de = back_substitute(&n, &layout, &red, &dg);
            let fs = full.amax();
            assert!((&dg - full.rows(0, ng)).amax() <= 1e-12 * fs, "sized {sized} seed {seed}: δ_G");
            // eliminated blocks in layout order are the problem's order here (blocks 4..)
            let mut col = ng;
            for (e, blk) in layout.elim.iter().enumerate() {
                for c in 0..blk.t {
                    let got = de[n.ge_off[e] + c];
                    assert!((got - full[col]).abs() <= 1e-12 * fs, "sized {sized} seed {seed}: δ_e {e}[{c}] {got} vs {}", full[col]);
                    col += 1;
                }
            }
            assert!(layout.elim.iter().any(|b| b.t == 1) && layout.elim.iter().any(|b| b.t == 3));
        }
    }
}

/// For every loss, at residuals in each of its regimes, the normal matrix
/// and gradient are `Jᵀ(ρ′I + 2ρ″rrᵀ)J` and `ρ′Jᵀr` per residual block
/// (plain `ρ′JᵀJ` where Triggs' discriminant `1 + 2sρ″/ρ′` is not above
/// `tol::TRIGGS_MIN_D`), summed directly; the cost is `½Σρ`.
#[test]
fn triggs_corrected_normal_matrix_for_every_loss() {
    for loss in Loss::ALL {
        for sized in [false, true] {
            for (seed, spread) in [(1u64, 0.05), (2, 1.0), (3, 4.0)] {
                let (mut p, res, sizes) = random_problem(seed, sized, loss);
                // scale the point so that residuals span small to large s
                for k in 0..sizes.len() {
                    let v: Vec<f64> = p.values(ParamId(k)).iter().map(|x| x * spread).collect();
                    p.set_values(ParamId(k), &v);
                }
                let layout = p.layout(false).unwrap();
                let (cost, n) = p.normal(&layout, &p.values).unwrap();
                let (j, r) = dense_j(&p, &res, &sizes);
                let nn = j.ncols();
                let (mut h, mut g, mut c_ref) = (DMatrix::zeros(nn, nn), DVector::zeros(nn), 0.0);
                for i in 0..res.len() {
                    let ji = j.rows(i * M, M).into_owned();
                    let ri = r.rows(i * M, M).into_owned();
                    let s = ri.norm_squared();
                    let [rho, d1, d2] = loss.evaluate(s);
                    c_ref += 0.5 * rho;
                    let w = if d1 > 0.0 && d2 != 0.0 && 1.0 + 2.0 * s * d2 / d1 > crate::tol::TRIGGS_MIN_D {
                        DMatrix::identity(M, M) * d1 + &ri * ri.transpose() * (2.0 * d2)
                    } else {
                        DMatrix::identity(M, M) * d1.max(0.0)
                    };
                    h += ji.transpose() * w * &ji;
                    g += ji.transpose() * &ri * d1;
                }
                let a = DMatrix::from_row_slice(nn, nn, &n.a);
                let scale = max_abs(&h).max(1e-300);
                assert!(
                    max_abs(&(&a - &h)) <= 1e-12 * scale,
                    "{loss:?} sized {sized} spread {spread}: A differs by {:e} of {scale:e}",
                    max_abs(&(&a - &h))
                );
                let gv = DVector::from_column_slice(&n.g);
                assert!((&gv - &g).amax() <= 1e-12 * g.amax().max(1e-300), "{loss:?} sized {sized} spread {spread}: g");
                assert!((cost - c_ref).abs() <= 1e-12 * c_ref.abs().max(1e-300), "{loss:?}: cost {cost} vs {c_ref}");
            }
        }
    }
}

/// Held coordinates (`Problem::set_held`, a subset manifold): on the
/// linear problem above, with some coordinates of two global blocks held
/// and a third block held whole, the held values stay bit for bit, and the
/// free values and the covariance of the global coordinates equal the dense
/// least-squares fit of the reduced problem (held columns removed, their
/// contribution moved into the right-hand side) to 1e-10: x = x₀ −
/// (J_FᵀJ_F)⁻¹J_Fᵀr₀, Cov = σ̂² [(J_FᵀJ_F)⁻¹]_GG with σ̂² = ‖r‖²/(m − n_F),
/// the held rows and columns zero. Both residual paths, Schur and not.
#[test]
fn held_coordinates_equal_the_reduced_dense_fit() {
    let held: [(usize, &[usize]); 3] = [(0, &[1]), (3, &[0, 2, 5]), (2, &[0, 1, 2, 3, 4])];
    for sized in [false, true] {
        for schur in [true, false] {
            for seed in 0..3 {
                let (mut p, res, sizes) = random_problem(seed, sized, Loss::Trivial);
                for (b, h) in held {
                    p.set_held(ParamId(b), h);
                }
                let before: Vec<Vec<f64>> = (0..sizes.len()).map(|k| p.values(ParamId(k)).to_vec()).collect();
                let (j, r0) = dense_j(&p, &res, &sizes);
                let off: Vec<usize> = sizes.iter().scan(0, |s, t| Some(std::mem::replace(s, *s + t))).collect();
                let is_held = |col: usize| held.iter().any(|(b, h)| h.iter().any(|&k| off[*b] + k == col));
                let free: Vec<usize> = (0..j.ncols()).filter(|&c| !is_held(c)).collect();
                let jf = j.select_columns(&free);
                let h_inv = (jf.transpose() * &jf).try_inverse().expect("the reduced problem has full rank");
                let delta = -&h_inv * jf.transpose() * &r0;
                let r = &r0 + &jf * &delta;
                let sigma2 = r.norm_squared() / (j.nrows() - free.len()) as f64;
                let opts = Options {
                    function_tolerance: 1e-15,
                    linear_solver: if schur { LinearSolver::Schur } else { LinearSolver::Dense },
                    ..Options::default()
                };
                let summary = solve(&mut p, &opts).unwrap();
                assert!(summary.converged(), "{summary:?}");
                assert_eq!(summary.num_parameters, free.len());
                let x_all: Vec<f64> = (0..sizes.len()).flat_map(|k| p.values(ParamId(k)).to_vec()).collect();
                let x0: Vec<f64> = before.concat();
                for c in 0..x_all.len() {
                    if is_held(c) {
                        assert_eq!(x_all[c].to_bits(), x0[c].to_bits(), "held coordinate {c} moved");
                    } else {
                        let want = x0[c] + delta[free.iter().position(|&f| f == c).unwrap()];
                        assert!((x_all[c] - want).abs() <= 1e-10 * (1.0 + want.abs()), "coordinate {c}: {} vs {want}", x_all[c]);
                    }
                }
                let cov = covariance(&p, &CovarianceOptions::default()).unwrap();
                assert_eq!(cov.num_parameters, free.len());
                // the engine's covariance is over the global blocks (0..4: 17 coordinates)
                assert_eq!(cov.matrix.nrows(), 17);
                for a in 0..17 {
                    for b in 0..17 {
                        let want = match (free.iter().position(|&f| f == a), free.iter().position(|&f| f == b)) {
                            (Some(fa), Some(fb)) => sigma2 * h_inv[(fa, fb)],
                            _ => 0.0,
                        };
                        let got = cov.matrix[(a, b)];
                        assert!((got - want).abs() <= 1e-10 * (sigma2 * h_inv.amax()), "cov ({a}, {b}): {got} vs {want}");
                    }
                }
                assert_eq!(cov.singular_values.len(), 17 - 9, "singular values of the free global coordinates only");
            }
        }
    }
}

/// A Gaussian prior as residual rows ([`Prior`]): on a linear toy model
/// (40 blocks of 3 rows over two global blocks, a quadratic in t and a
/// line, whitened by σ = 0.5) with priors on some coordinates of both
/// blocks, the solve and the covariance (σ² = 1) equal the closed-form
/// Bayesian posterior, mean `(JᵀJ + P)⁻¹(Jᵀb + P μ)` and covariance
/// `(JᵀJ + P)⁻¹` (P = diag(1/σ₀²) on the prior coordinates), to 1e-12
/// (relative to the coordinate's size and the posterior's σ's); Schur and
/// dense solves, three seeds.
#[test]
fn prior_rows_give_the_closed_form_posterior() {
    for schur in [true, false] {
        for seed in 0..3u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let mut p = Problem::new();
            let q = p.add_parameter_block(&[0.1, -0.2, 0.3], Manifold::Euclidean(3));
            let l = p.add_parameter_block(&[1.0, 0.5], Manifold::Euclidean(2));
            let (mut j, mut b) = (DMatrix::zeros(120, 5), DVector::zeros(120));
            for i in 0..40 {
                let mut a = [DMatrix::zeros(M, 3), DMatrix::zeros(M, 2)];
                let mut bi = [0.0; M];
                for row in 0..M {
                    let t: f64 = rng.random_range(-1.0..1.0);
                    let u: f64 = rng.random_range(-1.0..1.0);
                    a[0][(row, 0)] = 1.0;
                    a[0][(row, 1)] = t;
                    a[0][(row, 2)] = t * t;
                    a[1][(row, 0)] = u;
                    a[1][(row, 1)] = 1.0 - u * t;
                    bi[row] = 0.4 + 0.1 * t - 0.3 * t * t + 0.2 * u + rng.random_range(-0.5..0.5);
                    for c in 0..3 {
                        j[(3 * i + row, c)] = a[0][(row, c)] / 0.5;
                    }
                    for c in 0..2 {
                        j[(3 * i + row, 3 + c)] = a[1][(row, c)] / 0.5;
                    }
                    b[3 * i + row] = bi[row] / 0.5;
                }
                p.add_sized_residual_block(Linear { a: a.to_vec(), b: bi }, &[q, l], Loss::Trivial, Whitening::Sigma(0.5));
            }
            type PriorRows = Vec<(usize, f64, f64)>;
            let priors: [(ParamId, usize, PriorRows); 2] = [(q, 0, vec![(1, 0.3, 0.05), (2, -0.2, 0.5)]), (l, 3, vec![(0, 0.1, 0.02)])];
            let mut info = j.transpose() * &j;
            let mut rhs = j.transpose() * &b;
            for (id, off, rows) in &priors {
                for &(k, m, s) in rows {
                    info[(off + k, off + k)] += 1.0 / (s * s);
                    rhs[off + k] += m / (s * s);
                }
                let size = p.manifold(*id).ambient_size();
                p.add_residual_block(Box::new(Prior::new(size, rows.clone()).unwrap()), &[*id], Loss::Trivial, Whitening::None);
            }
            let post = info.clone().try_inverse().unwrap();
            let mean = &post * rhs;
            let opts = Options {
                function_tolerance: 0.0,
                gradient_tolerance: 1e-15,
                parameter_tolerance: 1e-16,
                // (μ ≈ 0: the first step is the Gauss–Newton solve, exact for a
                // linear model; a damped LM stops ~1e-10 short, where the cost no
                // longer resolves its steps)
                initial_trust_radius: 1e16,
                linear_solver: if schur { LinearSolver::Schur } else { LinearSolver::Dense },
                ..Options::default()
            };
            let sm = solve(&mut p, &opts).unwrap();
            assert!(sm.converged());
            let x: Vec<f64> = [p.values(q), p.values(l)].concat();
            for c in 0..5 {
                let tol = 1e-12 * (mean[c].abs() + post[(c, c)].sqrt());
                assert!((x[c] - mean[c]).abs() <= tol, "coordinate {c}: {} vs {}", x[c], mean[c]);
            }
            let cov = covariance(&p, &CovarianceOptions { sigma2: Some(1.0), ..Default::default() }).unwrap();
            for a in 0..5 {
                for c in 0..5 {
                    let scale = (post[(a, a)] * post[(c, c)]).sqrt();
                    assert!((cov.matrix[(a, c)] - post[(a, c)]).abs() <= 1e-12 * scale, "cov ({a}, {c})");
                }
            }
            // the prior moved the fit: the data alone give another answer
            assert!((post[(1, 1)].sqrt() - 0.05).abs() < 0.05 * 0.5 && post[(1, 1)] < 0.05 * 0.05);
        }
    }
    assert!(Prior::new(2, vec![(2, 0.0, 1.0)]).is_none() && Prior::new(2, vec![(0, 0.0, 0.0)]).is_none());
}
