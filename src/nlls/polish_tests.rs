//! [`polish`] against closed forms: on a linear least-squares problem the
//! Gauss–Newton model is the cost itself, so one undamped step from any
//! point reaches the minimiser `x* = argmin ‖A x − b‖` exactly (up to the
//! rounding of the solve); the reference here is a dense SVD solve of the
//! assembled `A`, formed without nlls. Then the two gates: a point that is
//! not converged (model decrease above [`POLISH_MODEL_REL`] of the cost) is
//! left bit for bit, and a step whose measured cost rises by more than
//! [`POLISH_COST_REL`] of the cost (a wrong model: a Jacobian 100× too small
//! overshoots) is refused, one that rises by less is kept.

use super::*;
use nalgebra::{DMatrix, DVector};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// `r = Σ_k A_k x_k − b` (dynamic path, ambient = tangent: Euclidean blocks).
struct Lin {
    a: Vec<DMatrix<f64>>,
    b: DVector<f64>,
}

impl CostFunction for Lin {
    fn num_residuals(&self) -> usize {
        self.b.len()
    }
    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let mut v = -self.b.clone();
        for (a, x) in self.a.iter().zip(p) {
            v += a * DVector::from_column_slice(x);
        }
        r.copy_from_slice(v.as_slice());
        if let Some(j) = jac {
            for (k, a) in self.a.iter().enumerate() {
                for i in 0..a.nrows() {
                    for c in 0..a.ncols() {
                        j[k][i * a.ncols() + c] = a[(i, c)];
                    }
                }
            }
        }
        true
    }
}

const G: usize = 3; // global block size
const E: usize = 2; // eliminated block size
const NE: usize = 6; // eliminated blocks
const ROWS: usize = 5; // rows per residual block (one per eliminated block)
const N: usize = G + NE * E;

/// A linear problem over a global block and `NE` eliminated ones (both of
/// polish's value paths), each residual block on the global block and one
/// eliminated block, with a non-zero residual at the minimum; returns it
/// with the dense `A` (ROWS·NE × N, columns global first, then the
/// eliminated blocks in order) and `b`, and the block ids.
fn linear_problem(seed: u64) -> (Problem, DMatrix<f64>, DVector<f64>, Vec<ParamId>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut u = || rng.random_range(-1.0..1.0);
    let mut p = Problem::new();
    let mut ids = vec![p.add_parameter_block(&[0.0; G], Manifold::Euclidean(G))];
    for _ in 0..NE {
        let id = p.add_parameter_block(&[0.0; E], Manifold::Euclidean(E));
        p.set_eliminated(id, true);
        ids.push(id);
    }
    let mut a = DMatrix::zeros(ROWS * NE, N);
    let mut b = DVector::zeros(ROWS * NE);
    for k in 0..NE {
        let ag = DMatrix::from_fn(ROWS, G, |_, _| u());
        let ae = DMatrix::from_fn(ROWS, E, |_, _| u());
        let bk = DVector::from_fn(ROWS, |_, _| 3.0 * u());
        a.view_mut((ROWS * k, 0), (ROWS, G)).copy_from(&ag);
        a.view_mut((ROWS * k, G + E * k), (ROWS, E)).copy_from(&ae);
        b.rows_mut(ROWS * k, ROWS).copy_from(&bk);
        p.add_residual_block(Box::new(Lin { a: vec![ag, ae], b: bk }), &[ids[0], ids[1 + k]], Loss::Trivial, Whitening::None);
    }
    (p, a, b, ids)
}

fn set_all(p: &mut Problem, ids: &[ParamId], x: &DVector<f64>) {
    p.set_values(ids[0], &x.as_slice()[..G]);
    for k in 0..NE {
        p.set_values(ids[1 + k], &x.as_slice()[G + E * k..G + E * (k + 1)]);
    }
}

fn get_all(p: &Problem, ids: &[ParamId]) -> DVector<f64> {
    DVector::from_iterator(N, ids.iter().flat_map(|&id| p.values(id).to_vec()))
}

/// The closed-form minimiser over the columns `free` (the others held at
/// `x0`'s values): a dense SVD solve, no nlls.
fn closed_form(a: &DMatrix<f64>, b: &DVector<f64>, x0: &DVector<f64>, free: &[usize]) -> DVector<f64> {
    let held: Vec<usize> = (0..N).filter(|i| !free.contains(i)).collect();
    let mut rhs = b.clone();
    for &h in &held {
        rhs -= a.column(h) * x0[h];
    }
    let af = a.select_columns(free);
    let xf = af.svd(true, true).solve(&rhs, 1e-14).unwrap();
    let mut x = x0.clone();
    for (k, &i) in free.iter().enumerate() {
        x[i] = xf[k];
    }
    x
}

/// Rounding floor of the comparison: the solve's relative error is
/// ~κ(A)·ε on a well-conditioned random A (κ ~ 10 here), the residual
/// ~3 per row; 1e-13 absolute is 100× that, and 1e7× below the start's
/// distance from the minimum (so a polish that did not move fails).
const AT_MINIMUM: f64 = 1e-13;

#[test]
fn one_step_from_near_converged_reaches_the_closed_form_minimum() {
    for seed in 0..8 {
        let (mut p, a, b, ids) = linear_problem(seed);
        let all: Vec<usize> = (0..N).collect();
        let xs = closed_form(&a, &b, &DVector::zeros(N), &all);
        // a start 1e-6 off: the model decrease ½δᵀAᵀAδ ~ 1e-12 is below
        // POLISH_MODEL_REL of the cost (~10) — a converged run's last point
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let delta = DVector::from_fn(N, |_, _| 1e-6 * rng.random_range(-1.0..1.0));
        set_all(&mut p, &ids, &(&xs + &delta));
        let moved = polish(&mut p).unwrap().expect("a converged point is polished");
        let x = get_all(&p, &ids);
        let err = (&x - &xs).amax();
        assert!(err < AT_MINIMUM, "seed {seed}: {err:e} from the minimum after the polish");
        assert!((moved - delta.norm()).abs() < 1e-12, "seed {seed}: step norm {moved:e} vs {:e}", delta.norm());
    }
}

#[test]
fn held_coordinate_keeps_its_value_and_the_rest_reach_the_reduced_minimum() {
    let (mut p, a, b, ids) = linear_problem(11);
    let all: Vec<usize> = (0..N).collect();
    let mut x0 = closed_form(&a, &b, &DVector::zeros(N), &all);
    x0[1] += 0.37e-6; // held off the full minimum: the reduced one differs
    p.set_held(ids[0], &[1]);
    let free: Vec<usize> = (0..N).filter(|&i| i != 1).collect();
    let xs = closed_form(&a, &b, &x0, &free);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut start = &xs + DVector::from_fn(N, |_, _| 1e-6 * rng.random_range(-1.0..1.0));
    start[1] = x0[1];
    set_all(&mut p, &ids, &start);
    polish(&mut p).unwrap().expect("polished");
    let x = get_all(&p, &ids);
    assert_eq!(x[1].to_bits(), x0[1].to_bits(), "the held coordinate moved");
    assert!((&x - &xs).amax() < AT_MINIMUM, "{:e} from the reduced minimum", (&x - &xs).amax());
}

#[test]
fn a_point_that_is_not_converged_is_left_bit_for_bit() {
    let (mut p, a, b, ids) = linear_problem(3);
    let xs = closed_form(&a, &b, &DVector::zeros(N), &(0..N).collect::<Vec<_>>());
    // 1e-3 off: model decrease ~1e-6 ≫ POLISH_MODEL_REL · cost ~1e-9
    let start = xs.add_scalar(1e-3);
    set_all(&mut p, &ids, &start);
    assert_eq!(polish(&mut p).unwrap(), None);
    let x = get_all(&p, &ids);
    assert!(x.iter().zip(start.iter()).all(|(u, v)| u.to_bits() == v.to_bits()));
    // nothing free: nothing to do
    for &id in &ids {
        p.set_constant(id, true);
    }
    assert_eq!(polish(&mut p).unwrap(), None);
}

/// `r = [x − t, c]` with the Jacobian reported as `[j, 0]`: with j ≠ 1 the
/// model is wrong. Its step is −d/j (d = x − t); the model decrease is ½d²
/// whatever j, the measured cost change ½d²((1 − 1/j)² − 1).
struct Scaled {
    t: f64,
    c: f64,
    j: f64,
}

impl CostFunction for Scaled {
    fn num_residuals(&self) -> usize {
        2
    }
    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        r[0] = p[0][0] - self.t;
        r[1] = self.c;
        if let Some(j) = jac {
            j[0][0] = self.j;
            j[0][1] = 0.0;
        }
        true
    }
}

fn scaled_polish(j: f64, rise_rel: f64) -> (Option<f64>, f64, f64) {
    // cost C = ½(d² + c²) ≈ ½c² = 50; the measured rise ½d²((1−1/j)²−1) is
    // set to rise_rel·C, and the model decrease ½d² stays ≤ POLISH_MODEL_REL·C
    let (c, t) = (10.0, 0.25);
    let cost = 0.5 * c * c;
    let k = (1.0 - 1.0 / j).powi(2) - 1.0;
    let d = (2.0 * rise_rel * cost / k).sqrt();
    assert!(0.5 * d * d <= POLISH_MODEL_REL * cost, "the case must pass the model gate");
    let mut p = Problem::new();
    let id = p.add_parameter_block(&[t + d], Manifold::Euclidean(1));
    p.add_residual_block(Box::new(Scaled { t, c, j }), &[id], Loss::Trivial, Whitening::None);
    let r = polish(&mut p).unwrap();
    (r, p.values(id)[0], t + d)
}

#[test]
fn a_step_that_raises_the_cost_beyond_its_rounding_is_refused() {
    // a Jacobian 100× too small: the step overshoots by 99×, the cost rises
    // by 10× POLISH_COST_REL: refused, the value kept bit for bit
    let (r, x, x0) = scaled_polish(0.01, 10.0 * POLISH_COST_REL);
    assert_eq!(r, None);
    assert_eq!(x.to_bits(), x0.to_bits());
    // the same overshoot raising it by a tenth of POLISH_COST_REL: within
    // the cost's rounding, kept (the rule is the measured cost, not the model)
    let (r, x, x0) = scaled_polish(0.01, 0.1 * POLISH_COST_REL);
    assert!(r.is_some());
    let d = x0 - 0.25;
    assert!((x - (x0 - d / 0.01)).abs() < 1e-12 * d.abs() / 0.01 + 1e-15, "x {x} vs {}", x0 - d / 0.01);
}
