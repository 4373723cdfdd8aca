//! The plan's design model (module doc of [`super`]): per pose the whitened
//! Jacobian rows of its points over the fit's tangent coordinates (the
//! swept joint's nuisance column projected out without readings), the
//! Fisher information `F = Σ ÃᵀÃ` they sum to, the validation region's
//! moment `M`, and the I- and D-criteria of a design.

use super::{Criterion, Design, Layout, Setup};
use crate::calib::chain_jac::ChainFrames;
use crate::geom::{Mat3, Vec3};
use crate::kin::Chain;
use crate::tol;
use nalgebra::DMatrix;

/// Position of target `t` (at the reference) at `theta`, its Jacobian with
/// respect to the layout's coordinates (3 × total, written into `jac` at
/// row offset `row`), and its derivative with respect to each joint value
/// (the chain's columns: [`ChainFrames`]).
pub fn point_jacobian(
    chain: &Chain,
    lay: &Layout,
    t_index: usize,
    t: &Vec3,
    theta: &[f64],
    jac: &mut DMatrix<f64>,
    row: usize,
) -> (Vec3, Vec<Vec3>) {
    let f = ChainFrames::of_chain(chain, theta, true);
    let mut s = Vec::new();
    let x = f.point(t, &mut s);
    let off = lay.axis.first().map_or(0, |a| a.0);
    f.axis_columns(&s, |c, v| {
        for r in 0..3 {
            jac[(row + r, off + c)] = v[r];
        }
    });
    let pre = f.target_columns();
    let off = lay.target[t_index];
    for r in 0..3 {
        for c in 0..3 {
            jac[(row + r, off + c)] = pre[(r, c)];
        }
    }
    (x, (0..f.joints()).map(|k| f.screw(&s, k)).collect())
}

/// The nuisance-profiled whitened rows of one pose (`Ã`, visible targets × 3 rows).
pub fn pose_rows(setup: &Setup, chain: &Chain, targets: &[Vec3], lay: &Layout, design: &Design, pose: usize) -> DMatrix<f64> {
    let nuisance = !design.mode.readings() && !first_of_sweep(design, pose);
    rows_of(setup, chain, targets, lay, design, pose, nuisance)
}

/// [`pose_rows`] with whether the swept joint's value is a nuisance of
/// this pose given ([`information`] finds every sweep's first pose once:
/// asked pose by pose, [`first_of_sweep`]'s scan made a design's
/// information quadratic in its poses, most of `plan --budget 20000`).
fn rows_of(setup: &Setup, chain: &Chain, targets: &[Vec3], lay: &Layout, design: &Design, pose: usize, nuisance: bool) -> DMatrix<f64> {
    let dp = &design.poses[pose];
    let theta: Vec<f64> = dp.q.iter().zip(&design.reference).map(|(a, b)| a - b).collect();
    let vis: Vec<usize> = (0..targets.len()).filter(|&t| dp.visible[t]).collect();
    let mut a = DMatrix::zeros(3 * vis.len(), lay.total);
    let mut b = nalgebra::DVector::zeros(3 * vis.len());
    let mut raw = DMatrix::zeros(3, lay.total);
    for (i, &t) in vis.iter().enumerate() {
        raw.fill(0.0);
        let (p, dth) = point_jacobian(chain, lay, t, &targets[t], &theta, &mut raw, 0);
        let w = Mat3::from_row_slice(&setup.tracker.sqrt_information(&p));
        let wj = w * &raw;
        a.rows_mut(3 * i, 3).copy_from(&wj);
        if nuisance {
            let j = dp.joint - 1;
            b.rows_mut(3 * i, 3).copy_from(&(w * dth[j]));
        }
    }
    if nuisance {
        let bb = b.norm_squared();
        if bb > 0.0 {
            let bta = b.transpose() * &a;
            a -= &b * (bta / bb);
        }
    }
    a
}

/// Whether pose `i` is its sweep's first (its joint value is fixed at home).
pub fn first_of_sweep(d: &Design, i: usize) -> bool {
    match d.poses[i].sweep {
        Some(s) => d.poses.iter().position(|p| p.sweep == Some(s)) == Some(i),
        None => false,
    }
}

/// `M = mean JᵀJ` over the validation configurations and every target.
pub fn validation_moment(
    setup: &Setup,
    chain: &Chain,
    targets: &[Vec3],
    lay: &Layout,
    reference: &[f64],
    region: &[Vec<f64>],
) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(lay.total, lay.total);
    let mut raw = DMatrix::zeros(3, lay.total);
    for q in region {
        let theta: Vec<f64> = q.iter().zip(reference).map(|(a, b)| a - b).collect();
        for (t, tv) in targets.iter().enumerate() {
            raw.fill(0.0);
            point_jacobian(chain, lay, t, tv, &theta, &mut raw, 0);
            m.gemm_tr(1.0, &raw, &raw, 1.0);
        }
    }
    let count = (region.len() * setup.targets_zero.len()).max(1) as f64;
    m / count
}

/// The information `F = Σ ÃᵀÃ` of a design.
pub fn information(setup: &Setup, design: &Design) -> DMatrix<f64> {
    let (chain, targets) = setup.model_at(&design.reference);
    let lay = setup.layout();
    let mut f = DMatrix::zeros(lay.total, lay.total);
    let mut seen = std::collections::HashSet::new();
    for (i, p) in design.poses.iter().enumerate() {
        // a sweep's first pose is where its joint's value is fixed (first_of_sweep)
        let first = p.sweep.is_some_and(|s| seen.insert(s));
        let a = rows_of(setup, &chain, &targets, &lay, design, i, !design.mode.readings() && !first);
        f.gemm_tr(1.0, &a, &a, 1.0);
    }
    f
}

/// `F⁻¹` by Cholesky, None when `F` is not positive definite (a parameter
/// the design cannot identify).
pub fn inverse(f: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    // Scale to unit diagonal first: the coordinates mix µrad and mm.
    let d: Vec<f64> = (0..f.nrows()).map(|i| f[(i, i)]).collect();
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    let s: Vec<f64> = d.iter().map(|v| 1.0 / v.sqrt()).collect();
    let c = DMatrix::from_fn(f.nrows(), f.ncols(), |i, j| f[(i, j)] * s[i] * s[j]);
    let ch = c.cholesky()?;
    // reject numerically singular designs (condition of the correlation beyond tol::PLAN_MAX_CONDITION)
    let l = ch.l();
    let (mn, mx) = (0..l.nrows()).fold((f64::INFINITY, 0.0f64), |(a, b), i| (a.min(l[(i, i)]), b.max(l[(i, i)])));
    if mn <= 0.0 || (mx / mn).powi(2) > tol::PLAN_MAX_CONDITION {
        return None;
    }
    let ci = ch.inverse();
    Some(DMatrix::from_fn(f.nrows(), f.ncols(), |i, j| ci[(i, j)] * s[i] * s[j]))
}

/// A criterion value of an information matrix (smaller is better; +∞ when singular).
pub fn criterion_value(f: &DMatrix<f64>, m: &DMatrix<f64>, c: Criterion) -> f64 {
    match inverse(f) {
        None => f64::INFINITY,
        Some(sig) => match c {
            Criterion::I => (sig.component_mul(m)).sum().max(0.0).sqrt(),
            Criterion::D => {
                let p = f.nrows() as f64;
                match f.clone().cholesky() {
                    Some(ch) => -2.0 * ch.l().diagonal().iter().map(|v| v.ln()).sum::<f64>() / p,
                    None => f64::INFINITY,
                }
            }
        },
    }
}
