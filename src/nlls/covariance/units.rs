//! The rank decision in the problem's units (docs/theory.md §5.4a): which
//! directions of the information `S` the data do not determine, decided
//! on `D S D` (`D = diag(1/unit)`, an angle's unit its lever over 1 m, a
//! length's 1: [`super::CovarianceOptions::units`]), so that no change of
//! a coordinate's unit (or of the robot's size) changes the verdict, and
//! the normals a gauge holds those directions by
//! ([`super::Covariance::gauge_normals`]). Where `S`'s own null space is
//! the same decision it is kept, bit for bit; the eigenvalues of `D S D`
//! decide before its eigenvectors are computed ([`own_certain`]).

use super::super::layout::{global_blocks, Layout};
use super::null_count;
use crate::linalg;
use nalgebra::{DMatrix, DVector};

/// `1/unit` of every global coordinate (the layout's order) from `units`
/// ([`super::CovarianceOptions::units`]; a missing entry, or one that is no
/// positive finite number, is 1); None when every one is 1: the decision
/// is then on `S` itself, bit for bit as without units.
pub(super) fn inverse_units(layout: &Layout, units: &[Vec<f64>]) -> Option<Vec<f64>> {
    if units.is_empty() {
        return None;
    }
    let mut d = vec![1.0; layout.n_global];
    for (id, off, t) in global_blocks(layout) {
        for (k, &u) in units.get(id.0).map_or(&[][..], |u| &u[..]).iter().enumerate().take(t) {
            if u > 0.0 && u.is_finite() {
                d[off + k] = 1.0 / u;
            }
        }
    }
    if d.iter().all(|&v| v == 1.0) {
        None
    } else {
        Some(d)
    }
}

/// `D S D`, `D = diag(d)`.
pub(super) fn scaled(s: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(s.nrows(), s.ncols(), |r, c| s[(r, c)] * d[r] * d[c])
}

/// Whether `D S D` certainly has no null space, from the eigenvalues
/// `vals` of `S`: `λ_min(DSD) ≥ λ_min(S)·min dᵢ²` and `λ_max(DSD) ≤
/// tr(DSD)`, so a ratio of those bounds above `rel_tol` proves it (a well
/// conditioned fit is then not decomposed again).
pub(super) fn scaled_full_rank(s: &DMatrix<f64>, vals: &DVector<f64>, d: &[f64], rel_tol: f64) -> bool {
    let min = vals.iter().fold(f64::INFINITY, |m, v| m.min(*v));
    let d2 = d.iter().fold(f64::INFINITY, |m, v| m.min(v * v));
    let trace: f64 = (0..s.nrows()).map(|i| s[(i, i)] * d[i] * d[i]).sum();
    min > 0.0 && min * d2 > rel_tol * trace
}

/// The null space of the symmetric `S` decided in the problem's units:
/// the eigenvectors of `D S D` (`D = diag(d)`, `d` the inverse units of
/// [`super::CovarianceOptions::units`]) below `rel_tol` of its largest
/// eigenvalue, mapped back (`x = D y`: `S D u = D⁻¹ (D S D) u = 0`) and
/// orthonormalised. A coordinate's unit scales its column of the
/// Jacobian and `S`'s eigenvalues with it, so `rel_tol` of `S`'s largest
/// eigenvalue alone is no rank decision (a tilt's column is the lever
/// times a move across's: the example ×300 held four "across"
/// combinations below 1e-12 of a tilt's eigenvalue, every one
/// determined). `D` depends on each coordinate's kind only, never on its
/// column, so a coordinate that barely moves any residual keeps a tiny
/// column (unlike the Jacobi scaling's unit diagonal, f2950b1, which
/// unheld a drift spline's gauge). `own`: `S`'s null eigenvectors by its
/// own threshold; they are the answer (the second value true) where they
/// are as many and each is null in the scaled metric too (`vᵀSv /
/// ‖D⁻¹v‖² ≤ rel_tol·λ_max(DSD)`), so a fit whose decision the units do
/// not change keeps its bits. `D S D`'s eigenvalues decide first
/// ([`own_certain`]; `scaled_vals`: those already at hand), its
/// eigenvectors only where they do not.
pub(super) fn units_null(
    s: &DMatrix<f64>,
    own: Vec<DVector<f64>>,
    vals: &DVector<f64>,
    d: &[f64],
    rel_tol: f64,
    scaled_vals: Option<DVector<f64>>,
) -> (NullAndNormals, bool) {
    if own.is_empty() && scaled_full_rank(s, vals, d, rel_tol) {
        return ((Vec::new(), own), true);
    }
    let dsd = scaled(s, d);
    if scaled_vals.or_else(|| linalg::sym_eigenvalues_large(&dsd)).is_some_and(|cv| own_certain(s, &own, &cv, d, rel_tol)) {
        return ((own.clone(), own), true);
    }
    let (cv, cvecs) = linalg::sym_eigen(&dsd);
    let found = linalg::null_from_eigen(&cv, &cvecs, rel_tol);
    if same_null(s, &own, &found, &cv, d, rel_tol) {
        return ((own.clone(), own), true);
    }
    (mapped(&found, d), false)
}

/// A null space and its gauge's normals ([`super::Covariance::gauge_normals`]).
pub(super) type NullAndNormals = (Vec<DVector<f64>>, Vec<DVector<f64>>);

/// The directions `D u` of the scaled null vectors `found` (`D =
/// diag(d)`), and the normals `D⁻¹ u` a gauge holds them by, each set
/// orthonormalised.
pub(super) fn mapped(found: &[DVector<f64>], d: &[f64]) -> NullAndNormals {
    let dv = DVector::from_column_slice(d);
    (orthonormal(found.iter().map(|u| u.component_mul(&dv))), orthonormal(found.iter().map(|u| u.component_div(&dv))))
}

/// Whether `own` (unit null vectors over `S`'s coordinates) is as many as
/// `found` (the scaled decision's, eigenvalues `cv` of the scaled matrix)
/// and each of them is null in the scaled metric.
pub(super) fn same_null(
    s: &DMatrix<f64>,
    own: &[DVector<f64>],
    found: &[DVector<f64>],
    cv: &DVector<f64>,
    d: &[f64],
    rel_tol: f64,
) -> bool {
    let max = cv.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    own.len() == found.len()
        && own.iter().all(|v| {
            let w2: f64 = v.iter().zip(d).map(|(x, di)| (x / di) * (x / di)).sum();
            v.dot(&(s * v)) <= rel_tol * max * w2
        })
}

/// Whether [`same_null`] would certainly hold, from eigenvalues `cv` of
/// the scaled matrix computed without its eigenvectors
/// ([`linalg::sym_eigenvalues_large`]): `own` is then the answer and the
/// full decomposition is not needed (on a full-rank 738-coefficient table
/// and drift fit it was a second n³ eigen-decomposition with vectors for
/// a verdict the eigenvalues give). Those eigenvalues are not the full
/// decomposition's: it answers only when every eigenvalue is farther from
/// the cut than they can differ ([`EIGEN_ROUNDING`] `·n·ε·λ_max`, and
/// [`CUT_ROUNDING`] of the cut, which moves with `λ_max`), so the count is
/// the full decomposition's, and each of `own` is null with that margin;
/// otherwise false (decompose fully: the decision as before, bit for bit).
pub(super) fn own_certain(s: &DMatrix<f64>, own: &[DVector<f64>], cv: &DVector<f64>, d: &[f64], rel_tol: f64) -> bool {
    let max = cv.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let cut = rel_tol * max;
    let band = EIGEN_ROUNDING * cv.len() as f64 * f64::EPSILON * max + CUT_ROUNDING * cut;
    max > 0.0
        && cv.iter().all(|&v| (v - cut).abs() > band)
        && null_count(cv, rel_tol) == own.len()
        && own.iter().all(|v| {
            let w2: f64 = v.iter().zip(d).map(|(x, di)| (x / di) * (x / di)).sum();
            v.dot(&(s * v)) <= (1.0 - CUT_ROUNDING) * cut * w2
        })
}

/// How far apart faer's eigenvalues-only path and its full decomposition
/// may put one small eigenvalue of an n × n symmetric matrix, in `n·ε·λ_max`:
/// each backward stable (Weyl: within `p(n)·ε·‖A‖` of the truth);
/// measured on the 738-coefficient table + drift fit's `D S D` (n 714):
/// 0.7 at its smallest eigenvalues, so ten is the margin.
const EIGEN_ROUNDING: f64 = 10.0;

/// How far apart the two paths may put the largest eigenvalue, relative
/// (it sets the cut): measured 5e-7 on that fit.
const CUT_ROUNDING: f64 = 1e-3;

/// An orthonormal basis of the span of `vs` (modified Gram–Schmidt, twice).
pub(super) fn orthonormal(vs: impl Iterator<Item = DVector<f64>>) -> Vec<DVector<f64>> {
    let mut out: Vec<DVector<f64>> = Vec::new();
    for mut v in vs {
        let before = v.norm();
        for _ in 0..2 {
            for w in &out {
                let k = w.dot(&v);
                v.axpy(-k, w, 1.0);
            }
        }
        let n = v.norm();
        // (a vector in the span already: D is invertible, so never for D U)
        if n > crate::tol::TINY * before && n.is_finite() {
            out.push(v / n);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    //! The null space decided in the problem's units: the same decision
    //! under every change of the coordinates' units (random column
    //! scalings, the robot's size), and a drift spline function that moves
    //! no point by more than 2e-10 of its size held under every one of them
    //! (which the Jacobi scaling's unit diagonal does not hold).
    use super::super::{covariance, CovarianceOptions};
    use super::*;
    use crate::nlls::Loss;
    use crate::nlls::{CostFunction, Manifold, Problem, Whitening};
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    /// `r = J x`, each coordinate its own block of one.
    struct Dense(DMatrix<f64>);

    impl CostFunction for Dense {
        fn num_residuals(&self) -> usize {
            self.0.nrows()
        }
        fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
            let x = DVector::from_fn(p.len(), |i, _| p[i][0]);
            r.copy_from_slice((&self.0 * x).as_slice());
            if let Some(j) = jac {
                for (k, col) in j.iter_mut().enumerate() {
                    col.copy_from_slice(self.0.column(k).as_slice());
                }
            }
            true
        }
    }

    /// The null space `covariance` (or its gauge search, `only`) finds for
    /// `J` with the coordinates' `units` (empty: none).
    fn null_of(j: &DMatrix<f64>, units: &[f64], only: bool) -> Vec<DVector<f64>> {
        let mut p = Problem::new();
        let ids: Vec<_> = (0..j.ncols()).map(|_| p.add_parameter_block(&[0.0], Manifold::Euclidean(1))).collect();
        p.add_residual_block(Box::new(Dense(j.clone())), &ids, Loss::Trivial, Whitening::None);
        let units: Vec<Vec<f64>> = units.iter().map(|u| vec![*u]).collect();
        let o = CovarianceOptions { sigma2: Some(1.0), null_space_only: only, units, ..Default::default() };
        let c = covariance(&p, &o).unwrap();
        if !only {
            assert!(c.matrix.iter().all(|v| v.is_finite()));
        }
        c.null_space
    }

    fn gauss(r: &mut ChaCha8Rng) -> f64 {
        // Box–Muller
        let (a, b): (f64, f64) = (r.random_range(1e-12..1.0), r.random_range(0.0..1.0));
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }

    /// A chain-like fit: `n` coordinates, the first `angles` of them
    /// angles (their columns the lever, ~`reach`, times a random motion:
    /// unit `reach`), the rest lengths (unit 1); with `exact_null`, the last
    /// column is a combination of three others in the scaled columns.
    fn chain_like(rng: &mut ChaCha8Rng, rows: usize, n: usize, angles: usize, reach: f64, exact_null: bool) -> (DMatrix<f64>, Vec<f64>) {
        let mut g = DMatrix::from_fn(rows, n, |_, _| gauss(rng));
        if exact_null {
            for r in 0..rows {
                g[(r, n - 1)] = g[(r, 0)] - 2.0 * g[(r, angles)] + 0.5 * g[(r, 1)];
            }
        }
        let units: Vec<f64> = (0..n).map(|c| if c < angles { reach } else { 1.0 }).collect();
        let j = DMatrix::from_fn(rows, n, |r, c| g[(r, c)] * units[c]);
        (j, units)
    }

    /// Column `c` and its unit times `s[c]`: a change of the coordinate's
    /// unit (the decision must not see it).
    fn rescaled(j: &DMatrix<f64>, units: &[f64], s: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
        (DMatrix::from_fn(j.nrows(), j.ncols(), |r, c| j[(r, c)] * s[c]), units.iter().zip(s).map(|(u, k)| u * k).collect())
    }

    /// Random changes of every coordinate's unit (factors 1e-4 to 1e4, a
    /// spread of 1e16 in the information's diagonal) and of the robot's size
    /// (angles' columns and units ×k, k from 1e-3 to 1e3): full rank stays
    /// full rank, one exact null direction stays one and maps to the
    /// rescaled direction (`S v = 0`), in the covariance and in the gauge's
    /// search. The rule without units (rel_tol of S's own largest
    /// eigenvalue) names a false null at the widest spreads: the defect.
    #[test]
    fn the_decision_does_not_depend_on_the_units() {
        let mut rng = ChaCha8Rng::seed_from_u64(20261225);
        let mut unscaled_wrong = 0;
        for trial in 0..60 {
            let exact = trial % 2 == 1;
            let (j0, u0) = chain_like(&mut rng, 50, 9, 4, 500.0, exact);
            let size = 10f64.powf(rng.random_range(-3.0..3.0));
            let s: Vec<f64> = (0..9).map(|c| 10f64.powf(rng.random_range(-4.0..4.0)) * if c < 4 { size } else { 1.0 }).collect();
            let (j, u) = rescaled(&j0, &u0, &s);
            for only in [false, true] {
                let null = null_of(&j, &u, only);
                assert_eq!(null.len(), usize::from(exact), "trial {trial} (only {only}): {} null directions", null.len());
                if exact {
                    // the null direction of the rescaled columns: x with J x = 0
                    let mut want = DVector::from_fn(9, |i, _| match i {
                        0 => 1.0 / (u0[0] * s[0]),
                        1 => 0.5 / (u0[1] * s[1]),
                        4 => -2.0 / (u0[4] * s[4]),
                        8 => -1.0 / (u0[8] * s[8]),
                        _ => 0.0,
                    });
                    want /= want.norm();
                    let v = &null[0];
                    assert!((v.dot(&want).abs() - 1.0).abs() < 1e-6, "trial {trial}: {:?} vs {:?}", v.as_slice(), want.as_slice());
                }
            }
            if null_of(&j, &[], false).len() != usize::from(exact) {
                unscaled_wrong += 1;
            }
        }
        assert!(unscaled_wrong > 0, "the rule without units never failed: no test");
    }

    /// [`own_certain`] (the eigenvalues-only shortcut) answers only where
    /// the full decomposition's decision ([`same_null`]) is the same: `D S
    /// D = Q diag(λ) Qᵀ` of 90 coordinates (above linalg::SMALL: faer's
    /// two paths), the smallest eigenvalue log-uniform over 1e-15..1e-9 of
    /// the largest (the cut at 1e-12), `own` empty or the smallest's
    /// direction; where it says true, `same_null` on `sym_eigen` must too.
    /// It must answer in most trials (else no shortcut) and refuse an
    /// eigenvalue at the cut itself (1e-12·(1 ± 1e-6)).
    #[test]
    fn the_eigenvalues_decide_only_where_the_full_decomposition_agrees() {
        let mut rng = ChaCha8Rng::seed_from_u64(24);
        let n = 90;
        let rel = CovarianceOptions::default().rel_tol;
        let mut answered = 0;
        let case = |rng: &mut ChaCha8Rng, smallest: f64| -> [Option<bool>; 2] {
            let q = DMatrix::from_fn(n, n, |_, _| gauss(rng)).qr().q();
            let lambda: Vec<f64> = (0..n)
                .map(|i| match i {
                    0 => smallest,
                    1 => 1.0,
                    _ => 10f64.powf(rng.random_range(-8.0..0.0)),
                })
                .collect();
            let mut c = &q * DMatrix::from_diagonal(&DVector::from_vec(lambda)) * q.transpose();
            c = DMatrix::from_fn(n, n, |r, k| 0.5 * (c[(r, k)] + c[(k, r)]));
            let d: Vec<f64> = (0..n).map(|_| 10f64.powf(rng.random_range(-1.0..1.0))).collect();
            // S with D S D = C
            let s = DMatrix::from_fn(n, n, |r, k| c[(r, k)] / (d[r] * d[k]));
            let c = scaled(&s, &d);
            let dir = q.column(0).component_mul(&DVector::from_column_slice(&d));
            let (cv_full, cvecs) = linalg::sym_eigen(&c);
            let found = linalg::null_from_eigen(&cv_full, &cvecs, rel);
            let cv = linalg::sym_eigenvalues_large(&c).expect("faer's eigenvalues");
            [vec![], vec![dir.normalize()]].map(|own| {
                let certain = own_certain(&s, &own, &cv, &d, rel);
                if certain {
                    assert!(
                        same_null(&s, &own, &found, &cv_full, &d, rel),
                        "smallest {smallest:e}, own {}: the full decomposition differs",
                        own.len()
                    );
                }
                certain.then_some(true)
            })
        };
        for _ in 0..40 {
            let smallest = 10f64.powf(rng.random_range(-15.0..-9.0));
            answered += case(&mut rng, smallest).iter().flatten().count();
        }
        // (`own` empty is the answer wherever the smallest is clear above the cut: half the trials)
        assert!(answered >= 15, "the eigenvalues answered {answered} of 80: no shortcut");
        for at in [rel * (1.0 - 1e-6), rel * (1.0 + 1e-6)] {
            assert_eq!(case(&mut rng, at), [None, None], "an eigenvalue at the cut ({at:e}) decided by the eigenvalues alone");
        }
    }

    /// A uniform cubic B-spline's basis function at `x` (knot intervals from its support's start).
    fn bspline(x: f64) -> f64 {
        match x {
            x if !(0.0..4.0).contains(&x) => 0.0,
            x if x < 1.0 => x * x * x / 6.0,
            x if x < 2.0 => (-3.0 * x.powi(3) + 12.0 * x * x - 12.0 * x + 4.0) / 6.0,
            x if x < 3.0 => (3.0 * x.powi(3) - 24.0 * x * x + 60.0 * x - 44.0) / 6.0,
            x => (4.0 - x).powi(3) / 6.0,
        }
    }

    /// A chain fit with a drift spline (`calib::drift`'s layout: a
    /// translation and a rotation, the rotation as its arc at 1000 mm, the
    /// first function held): 4 chain coordinates (two tilts, two lengths),
    /// then per spline function its translation (unit 1) and rotation
    /// (unit L/1000, the point's lever `ℓ ≈ L` from the centre), `k` knot
    /// intervals, poses at random times up to 1e-3 of an interval into the
    /// last function's support: that function moves a point by at most
    /// (1e-3)³/6 ≈ 1.7e-10 of its value, an undetermined direction in any
    /// unit (its σ 6e9 times the others'). Returns J, the units, the tiny
    /// functions' coordinates.
    fn drift_like(rng: &mut ChaCha8Rng, k: usize, reach: f64) -> (DMatrix<f64>, Vec<f64>, [usize; 2]) {
        let funcs = k + 3;
        let n = 4 + 2 * (funcs - 1);
        let poses = 40 * k;
        let end = (k - 1) as f64 + 1e-3;
        let mut j = DMatrix::zeros(poses, n);
        for p in 0..poses {
            // (the last three poses at the data's end, levers apart: the tiny
            // columns are neither zero nor alike)
            let t = if p + 3 >= poses { end - 3e-4 * (poses - 1 - p) as f64 } else { rng.random_range(0.0..end) };
            let lever = reach * (1.0 + 0.5 * gauss(rng)).abs();
            j[(p, 0)] = reach * gauss(rng);
            j[(p, 1)] = reach * gauss(rng);
            j[(p, 2)] = gauss(rng);
            j[(p, 3)] = gauss(rng);
            for f in 1..funcs {
                // function f's support starts at knot f − 3
                let b = bspline(t - (f as f64 - 3.0));
                j[(p, 4 + 2 * (f - 1))] = b;
                j[(p, 5 + 2 * (f - 1))] = b * lever / 1000.0;
            }
        }
        let mut units = vec![reach, reach, 1.0, 1.0];
        for _ in 1..funcs {
            units.extend([1.0, reach / 1000.0]);
        }
        (j, units, [n - 2, n - 1])
    }

    /// The drift spline's tiny function is held (its two coordinates span
    /// the null space, nothing else in it) under every change of unit and
    /// robot size, in the covariance and the gauge's search, with 12 knot
    /// intervals (S of 30 coordinates) and 32 (70: the large-matrix path);
    /// on the Jacobi-scaled information (unit diagonal) it is no null
    /// direction at all: the rule that unheld the drift's gauge (f61f967).
    #[test]
    fn a_tiny_drift_function_stays_held_in_every_unit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for k in [12, 32] {
            for trial in 0..12 {
                let reach = 10f64.powf(rng.random_range(-1.0..4.0));
                let (j0, u0, tiny) = drift_like(&mut rng, k, reach);
                let n = j0.ncols();
                let s: Vec<f64> = (0..n).map(|_| 10f64.powf(rng.random_range(-3.0..3.0))).collect();
                let (j, u) = if trial == 0 { (j0.clone(), u0.clone()) } else { rescaled(&j0, &u0, &s) };
                for only in [false, true] {
                    let null = null_of(&j, &u, only);
                    assert_eq!(null.len(), 2, "k {k} trial {trial} (only {only}): {} null directions", null.len());
                    // In the scaled coordinates (y = u x) the null space is the
                    // same at every unit (D S D is), and it is the tiny
                    // function's two coordinates: their share of it to 1e-6
                    // (its eigenvalues ~1e-20 of the largest, the rest's
                    // smallest ~1e-7: rounding moves it by ~1e-9; in x a
                    // rescaled neighbour's share grows with its unit, so the
                    // share is not measured there).
                    let y = orthonormal(null.iter().map(|v| v.component_mul(&DVector::from_column_slice(&u))));
                    let inside: f64 = y.iter().map(|v| tiny.iter().map(|&c| v[c] * v[c]).sum::<f64>()).sum();
                    assert!((inside - 2.0).abs() < 1e-6, "k {k} trial {trial}: {inside}");
                }
                if trial == 0 {
                    let s = j.transpose() * &j;
                    let d: Vec<f64> = (0..n).map(|i| 1.0 / s[(i, i)].sqrt()).collect();
                    let (v, _) = linalg::sym_eigen(&scaled(&s, &d));
                    assert_eq!(null_count(&v, CovarianceOptions::default().rel_tol), 0, "k {k}: the Jacobi scaling holds it: no test");
                }
            }
        }
    }
}
