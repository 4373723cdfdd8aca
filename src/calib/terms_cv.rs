//! `--terms auto`'s linearised problem and its cross-validation statistics
//! ([`super::terms_auto`] owns the selection that uses them): the chain
//! linearised at a fit ([`Linear`]: per inlier point the residual and its
//! Jacobian over the geometry and every candidate coefficient, raw and
//! whitened), the per-fold normal equations ([`Folds`], folds by pose from a
//! seeded shuffle), and what a step asks of a set of columns: its held-out
//! errors, its correlations and observability, and the significance of its
//! new coefficients in the full-data fit.

use super::chain_jac::{axis_tangent, ChainFrames};
use super::refine::{whitening, Estimate};
use super::terms::{TermKind, TermSet};
use super::terms_auto::term_fit;
use super::{Dataset, Robot};
use crate::geom::{Mat3, Vec3};
use crate::kin::{Chain, Joint};
use crate::tol;
use nalgebra::{DMatrix, DVector};
use rand::rngs::ChaCha8Rng;
use rand::seq::SliceRandom;
use rand::SeedableRng;

/// The linearised problem: per inlier point, raw residual and Jacobian
/// (3 rows each), the whitened ones, and its pose.
pub(super) struct Linear {
    pub(super) pose: Vec<usize>,
    pub(super) e: Vec<[f64; 3]>,
    pub(super) j: Vec<DMatrix<f64>>,
    pub(super) ew: Vec<[f64; 3]>,
    pub(super) jw: Vec<DMatrix<f64>>,
    pub(super) geometry: usize,
    /// (joint, kind) of each candidate group, its first column (after the geometry) and width.
    pub(super) groups: Vec<(usize, TermKind, usize, usize)>,
    /// Per point: every joint's screw column (raw, through the drift's
    /// rotation), the whitening matrix, and the chain's point before the drift.
    pub(super) screws: Vec<Vec<Vec3>>,
    pub(super) wm: Vec<Mat3>,
    pub(super) y: Vec<Vec3>,
    /// Per joint the calibrated range of its reading.
    pub(super) ranges: Vec<(f64, f64)>,
}

pub(super) fn linearise(
    ds: &Dataset,
    robot: &Robot,
    est: &Estimate,
    outliers: &[(usize, usize)],
    candidates: &[(usize, TermKind)],
) -> Linear {
    let kinds = &robot.joints;
    let n = kinds.len();
    let mut cset = TermSet::none(n);
    for &(j, k) in candidates {
        cset.insert(j, k);
    }
    // candidate groups in the order of the set's coefficient layout
    let mut groups = Vec::new();
    let mut col = 0;
    for (j, v) in cset.per_joint.iter().enumerate() {
        for t in v {
            groups.push((j, *t, col, t.width()));
            col += t.width();
        }
    }
    let fit = term_fit(robot, ds, &cset, &est.thetas);
    let seen: Vec<usize> = (0..ds.targets.len()).filter(|&t| ds.poses.iter().any(|p| p.points[t].is_some())).collect();
    let geometry: usize = kinds.iter().map(|k| axis_tangent(*k)).sum::<usize>() + 3 * seen.len();
    let total = geometry + col;
    let ranges = super::curve_fit::ranges(ds, n);
    let mut lin = Linear {
        pose: vec![],
        e: vec![],
        j: vec![],
        ew: vec![],
        jw: vec![],
        geometry,
        groups,
        screws: vec![],
        wm: vec![],
        y: vec![],
        ranges,
    };
    let chain = Chain { joints: est.lines.iter().zip(kinds).map(|(l, k)| Joint { kind: *k, line: *l }).collect() };
    let mut s = Vec::new();
    for (pi, pose) in ds.poses.iter().enumerate() {
        let frames = ChainFrames::of_chain(&chain, &est.thetas[pi], true);
        // the drift held at its fit: x = c + R (y − c) + p, every column turned by R
        let rot = est.drift.as_ref().map(|d| super::drift::rotation(&d.at_pose(&est.drift_coefficients, pi)[3..6]).0);
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            if outliers.binary_search(&(pi, t)).is_ok() {
                continue;
            }
            let tr = est.targets[t];
            let y = frames.point(&tr, &mut s);
            let e = est.drifted(pi, y) - pt.pos;
            let mut jm = DMatrix::zeros(3, total);
            let mut c = frames.axis_columns(&s, |c, v| jm.fixed_view_mut::<3, 1>(0, c).copy_from(&v));
            if let Some(k) = seen.iter().position(|&ts| ts == t) {
                jm.fixed_view_mut::<3, 3>(0, c + 3 * k).copy_from(frames.target_columns());
            }
            c += 3 * seen.len();
            for (i, (j, f)) in fit.phi[pi].iter().enumerate() {
                jm.fixed_view_mut::<3, 1>(0, c + i).copy_from(&(frames.screw(&s, *j) * *f));
            }
            let mut screws: Vec<Vec3> = (0..n).map(|j| frames.screw(&s, j)).collect();
            if let Some(r) = &rot {
                jm = DMatrix::from_fn(3, 3, |a, b| r[(a, b)]) * jm;
                screws.iter_mut().for_each(|v| *v = r * *v);
            }
            let w = whitening(robot, pt);
            let wm = Mat3::from_fn(|r, c| {
                let mut v = [0.0; 3];
                v[c] = 1.0;
                w.apply_to(&mut v);
                v[r]
            });
            let mut ew = [e.x, e.y, e.z];
            w.apply_to(&mut ew);
            let mut jw = jm.clone();
            for cc in 0..total {
                let mut v = [jw[(0, cc)], jw[(1, cc)], jw[(2, cc)]];
                w.apply_to(&mut v);
                for r in 0..3 {
                    jw[(r, cc)] = v[r];
                }
            }
            lin.pose.push(pi);
            lin.screws.push(screws);
            lin.wm.push(wm);
            lin.y.push(y);
            lin.e.push([e.x, e.y, e.z]);
            lin.j.push(jm);
            lin.ew.push(ew);
            lin.jw.push(jw);
        }
    }
    lin
}

/// Per-fold normal equations over every column.
pub(super) struct Folds {
    pub(super) of_point: Vec<usize>,
    pub(super) a: Vec<DMatrix<f64>>,
    pub(super) b: Vec<DVector<f64>>,
    pub(super) a_all: DMatrix<f64>,
    pub(super) b_all: DVector<f64>,
}

pub(super) fn folds(lin: &Linear, ds: &Dataset, k: usize, seed: u64) -> Folds {
    let mut poses: Vec<usize> = (0..ds.poses.len()).collect();
    poses.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let mut fold_of_pose = vec![0; ds.poses.len()];
    for (i, p) in poses.iter().enumerate() {
        fold_of_pose[*p] = i % k;
    }
    let total = lin.jw.first().map_or(0, |j| j.ncols());
    let mut a_f = vec![DMatrix::zeros(total, total); k];
    let mut b_f = vec![DVector::zeros(total); k];
    let mut of_point = Vec::with_capacity(lin.pose.len());
    for (i, jw) in lin.jw.iter().enumerate() {
        let f = fold_of_pose[lin.pose[i]];
        of_point.push(f);
        a_f[f] += jw.transpose() * jw;
        b_f[f] += jw.transpose() * DVector::from_column_slice(&lin.ew[i]);
    }
    let a_all: DMatrix<f64> = a_f.iter().fold(DMatrix::zeros(total, total), |s, a| s + a);
    let b_all: DVector<f64> = b_f.iter().fold(DVector::zeros(total), |s, b| s + b);
    // training = all − the fold's own
    let a = a_f.iter().map(|a| &a_all - a).collect();
    let b = b_f.iter().map(|b| &b_all - b).collect();
    Folds { of_point, a, b, a_all, b_all }
}

fn sub(a: &DMatrix<f64>, cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(cols.len(), cols.len(), |r, c| a[(cols[r], cols[c])])
}

/// Solves a symmetric positive (semi)definite system; a tiny relative ridge
/// where the geometry has a gauge direction.
pub(super) fn spd_solve(a: DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    let n = a.nrows();
    let scale = (0..n).map(|i| a[(i, i)]).fold(0.0f64, f64::max).max(tol::TINY);
    let ridge = DMatrix::identity(n, n) * (tol::TERMS_RIDGE_REL * scale);
    (a + ridge).cholesky().map(|c| c.solve(b))
}

/// Held-out error (mm) of every point for the model with the columns `cols`.
pub(super) fn cv_errors(lin: &Linear, f: &Folds, cols: &[usize]) -> Option<Vec<f64>> {
    let k = f.a.len();
    let mut steps = Vec::with_capacity(k);
    for fi in 0..k {
        let bsub = DVector::from_iterator(cols.len(), cols.iter().map(|&c| -f.b[fi][c]));
        steps.push(spd_solve(sub(&f.a[fi], cols), &bsub)?);
    }
    Some(
        (0..lin.e.len())
            .map(|i| {
                let d = &steps[f.of_point[i]];
                let mut r = Vec3::new(lin.e[i][0], lin.e[i][1], lin.e[i][2]);
                for (m, &c) in cols.iter().enumerate() {
                    r += Vec3::new(lin.j[i][(0, c)], lin.j[i][(1, c)], lin.j[i][(2, c)]) * d[m];
                }
                r.norm()
            })
            .collect(),
    )
}

/// Max |correlation| of the columns `new` with any other of `cols`, and their
/// smallest 1 − R² against all the others (from the full-data covariance).
pub(super) fn correlation(f: &Folds, cols: &[usize], new: &[usize]) -> (f64, f64, usize) {
    let a = sub(&f.a_all, cols);
    let n = a.nrows();
    let scale = (0..n).map(|i| a[(i, i)]).fold(0.0f64, f64::max).max(tol::TINY);
    let Some(inv) = (a.clone() + DMatrix::identity(n, n) * (tol::TERMS_RIDGE_REL * scale)).try_inverse() else { return (1.0, 0.0, 0) };
    let (mut worst, mut worst_with, mut min_free) = (0.0f64, 0, f64::INFINITY);
    for &c in new {
        let i = cols.iter().position(|&x| x == c).expect("new column in cols");
        min_free = min_free.min(1.0 / (a[(i, i)] * inv[(i, i)]).max(tol::TINY));
        for k in 0..n {
            if k != i {
                let r = (inv[(i, k)] / (inv[(i, i)] * inv[(k, k)]).sqrt()).abs();
                if r > worst {
                    worst = r;
                    worst_with = cols[k];
                }
            }
        }
    }
    (worst, min_free, worst_with)
}

/// The full-data fit of the model with columns `cols`: each of the columns
/// `new`'s coefficient over its 1σ (σ̂ from the fit's whitened residuals,
/// so a model that misfits the data widens it), the largest in magnitude.
pub(super) fn significance(lin: &Linear, f: &Folds, cols: &[usize], new: &[usize]) -> f64 {
    let a = sub(&f.a_all, cols);
    let n = a.nrows();
    let scale = (0..n).map(|i| a[(i, i)]).fold(0.0f64, f64::max).max(tol::TINY);
    let Some(inv) = (a + DMatrix::identity(n, n) * (tol::TERMS_RIDGE_REL * scale)).try_inverse() else { return 0.0 };
    let b = DVector::from_iterator(n, cols.iter().map(|&c| f.b_all[c]));
    let delta = -(&inv * &b);
    let ee: f64 = lin.ew.iter().map(|e| e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sum();
    let dof = (3 * lin.ew.len()).saturating_sub(n).max(1) as f64;
    let s2 = ((ee + b.dot(&delta)) / dof).max(0.0);
    new.iter()
        .map(|&c| {
            let i = cols.iter().position(|&x| x == c).expect("new column in cols");
            let sd = (s2 * inv[(i, i)]).max(0.0).sqrt();
            if sd > 0.0 {
                (delta[i] / sd).abs()
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max)
}

pub(super) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}
