//! Dense linear algebra behind non-generic `f64` functions, so that faer is
//! monomorphised once. Inputs and outputs are nalgebra matrices (column-major).
//! Cholesky and the symmetric eigen-decomposition of matrices up to
//! [`SMALL`] rows use nalgebra's own (faster there, and no faer start-up);
//! larger ones, and every SVD, faer.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use nalgebra::{DMatrix, DVector};

fn to_faer(a: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

fn from_faer(a: faer::MatRef<'_, f64>) -> DMatrix<f64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// Up to this size nalgebra's decompositions are used: on matrices this small
/// they are faster than faer's, and a process that needs nothing larger
/// skips faer's one-time start-up (≈ 0.1-0.2 ms here).
pub const SMALL: usize = 64;

/// Solves `a x = b` for symmetric positive definite `a` by Cholesky.
/// Returns `None` when `a` is not numerically positive definite.
pub fn cholesky_solve(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    let n = a.nrows();
    if n == 0 {
        return Some(DVector::zeros(0));
    }
    if n <= SMALL {
        let out = a.clone().cholesky()?.solve(b);
        return out.iter().all(|v| v.is_finite()).then_some(out);
    }
    let llt = to_faer(a).llt(Side::Lower).ok()?;
    let mut x = Mat::from_fn(n, 1, |i, _| b[i]);
    llt.solve_in_place(x.as_mut());
    let out = DVector::from_fn(n, |i, _| x[(i, 0)]);
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// Eigen-decomposition of a symmetric matrix: eigenvalues ascending and the
/// eigenvectors as columns.
/// The inverse of a symmetric positive definite matrix by Cholesky of its
/// Jacobi-scaled form `D A D` (`D = diag(A)^-1/2`): accurate to about ε
/// times the scaled condition number, where an eigen-decomposition of `A`
/// itself loses ε·κ(A) (mm and rad coordinates make κ(A) large). None
/// when a diagonal entry is not positive or the factorisation fails.
pub fn spd_inverse_scaled(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let d: Vec<f64> = (0..n).map(|i| a[(i, i)]).collect();
    if d.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
        return None;
    }
    let d: Vec<f64> = d.iter().map(|v| 1.0 / v.sqrt()).collect();
    if n <= SMALL {
        let scaled = DMatrix::from_fn(n, n, |r, c| a[(r, c)] * d[r] * d[c]);
        let inv = scaled.cholesky()?.inverse();
        return Some(DMatrix::from_fn(n, n, |r, c| inv[(r, c)] * d[r] * d[c]));
    }
    // larger: faer's blocked factorisation and inverse (nalgebra's unblocked
    // triangular solves took most of a 680-parameter covariance)
    use faer::linalg::solvers::DenseSolveCore;
    let scaled = Mat::from_fn(n, n, |r, c| a[(r, c)] * d[r] * d[c]);
    let inv = scaled.llt(Side::Lower).ok()?.inverse();
    let out = DMatrix::from_fn(n, n, |r, c| inv[(r, c)] * d[r] * d[c]);
    out.iter().all(|v| v.is_finite()).then_some(out)
}

pub fn sym_eigen(a: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let n = a.nrows();
    if n == 0 {
        return (DVector::zeros(0), DMatrix::zeros(0, 0));
    }
    let dense = if n <= SMALL { Err(()) } else { to_faer(a).self_adjoint_eigen(Side::Lower).map_err(|_| ()) };
    match dense {
        Ok(e) => {
            let s = e.S().column_vector();
            (DVector::from_fn(n, |i, _| s[i]), from_faer(e.U()))
        }
        Err(_) => {
            let e = a.clone().symmetric_eigen();
            let mut idx: Vec<usize> = (0..n).collect();
            idx.sort_by(|&i, &j| e.eigenvalues[i].total_cmp(&e.eigenvalues[j]));
            let vals = DVector::from_fn(n, |i, _| e.eigenvalues[idx[i]]);
            let vecs = DMatrix::from_fn(n, n, |r, c| e.eigenvectors[(r, idx[c])]);
            (vals, vecs)
        }
    }
}

/// The eigenvalues alone (ascending) of a symmetric matrix larger than
/// [`SMALL`], by faer (no eigenvectors: about a fifth of [`sym_eigen`]'s
/// work); None at or below [`SMALL`] rows or when faer fails (the caller
/// then decomposes fully).
pub fn sym_eigenvalues_large(a: &DMatrix<f64>) -> Option<DVector<f64>> {
    if a.nrows() <= SMALL {
        return None;
    }
    let v = to_faer(a).self_adjoint_eigenvalues(Side::Lower).ok()?;
    Some(DVector::from_vec(v))
}

/// Singular values of `a`, descending.
pub fn singular_values(a: &DMatrix<f64>) -> Vec<f64> {
    if a.nrows() == 0 || a.ncols() == 0 {
        return Vec::new();
    }
    match to_faer(a).thin_svd() {
        Ok(s) => {
            let d = s.S().column_vector();
            (0..d.nrows()).map(|i| d[i]).collect()
        }
        Err(_) => {
            let mut v: Vec<f64> = a.clone().singular_values().iter().copied().collect();
            v.sort_by(|x, y| y.total_cmp(x));
            v
        }
    }
}

/// Thin SVD: (U, singular values descending, V).
pub fn svd(a: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>, DMatrix<f64>) {
    match to_faer(a).thin_svd() {
        Ok(s) => {
            let d = s.S().column_vector();
            (from_faer(s.U()), (0..d.nrows()).map(|i| d[i]).collect(), from_faer(s.V()))
        }
        Err(_) => {
            let s = a.clone().svd(true, true);
            let v_t = s.v_t.expect("requested");
            (s.u.expect("requested"), s.singular_values.iter().copied().collect(), v_t.transpose())
        }
    }
}

/// Minimum-norm least-squares solution of `a x = b` for symmetric `a`,
/// discarding eigen-directions with eigenvalue below `rel_tol * max`.
/// Returns the solution and the number of discarded directions.
pub fn sym_pinv_solve(a: &DMatrix<f64>, b: &DVector<f64>, rel_tol: f64) -> (DVector<f64>, usize) {
    let (vals, vecs) = sym_eigen(a);
    let max = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut x = DVector::zeros(a.nrows());
    let mut dropped = 0;
    for k in 0..vals.len() {
        if vals[k] > rel_tol * max && vals[k] > 0.0 {
            let v = vecs.column(k);
            x += v * (v.dot(b) / vals[k]);
        } else {
            dropped += 1;
        }
    }
    (x, dropped)
}

/// Pseudo-inverse of a symmetric positive semi-definite matrix, and the
/// eigenvectors of its null space (eigenvalue below `rel_tol * max`).
pub fn sym_pinv(a: &DMatrix<f64>, rel_tol: f64) -> (DMatrix<f64>, Vec<DVector<f64>>) {
    let (vals, vecs) = sym_eigen(a);
    pinv_from_eigen(&vals, &vecs, rel_tol)
}

/// The null space of [`pinv_from_eigen`] alone (the same vectors), without
/// forming the pseudo-inverse (an n³ product).
pub fn null_from_eigen(vals: &DVector<f64>, vecs: &DMatrix<f64>, rel_tol: f64) -> Vec<DVector<f64>> {
    let max = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (0..vals.len()).filter(|&k| !(vals[k] > rel_tol * max && vals[k] > 0.0)).map(|k| vecs.column(k).into_owned()).collect()
}

/// [`sym_pinv`] from a [`sym_eigen`] decomposition already at hand:
/// `V diag(1/λ) Vᵀ` over the eigenvalues above `rel_tol * max`.
pub fn pinv_from_eigen(vals: &DVector<f64>, vecs: &DMatrix<f64>, rel_tol: f64) -> (DMatrix<f64>, Vec<DVector<f64>>) {
    let n = vals.len();
    let max = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut scaled = vecs.clone();
    let mut null = Vec::new();
    for k in 0..n {
        let keep = vals[k] > rel_tol * max && vals[k] > 0.0;
        if !keep {
            null.push(vecs.column(k).into_owned());
        }
        let f = if keep { 1.0 / vals[k] } else { 0.0 };
        scaled.column_mut(k).iter_mut().for_each(|v| *v *= f);
    }
    (&scaled * vecs.transpose(), null)
}
