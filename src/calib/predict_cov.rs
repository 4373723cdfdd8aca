//! The calibration's own uncertainty at held-out points (`axcal verify`'s
//! error/σ ratio, issue #21 item 6): the result's covariance of its fitted
//! coordinates `Σ_p` propagated to each predicted point, `J Σ_p Jᵀ`, with
//! `J` the prediction's derivative in every coordinate the covariance names
//! (the axes' tangents, the targets, the joint-angle terms' coefficients,
//! the drift's coefficients, the curve tables' free coefficients), by central differences of
//! [`Model::predict_continued`] through the drift at the pose's time, so the
//! columns are those of the prediction verify scores, whatever it holds.
//!
//! What verify needs is the factor `B = J L` (`Σ_p = L Lᵀ`, from the
//! eigen-decomposition, negative eigenvalues of the file's rounded
//! correlation clipped to zero): with it the covariance of all held-out
//! errors, `V + B Bᵀ`, is inverted by Woodbury without a 3N × 3N matrix
//! ([`super::variance::noise_ratio`]).

use super::params::{axis_coordinates, nudge_axis, target_coordinates, Coord, Family};
use super::{Dataset, Model};
use crate::geom::Vec3;
use nalgebra::DMatrix;

/// Central-difference step of a coordinate, as a fraction of its 1σ: the
/// prediction is smooth on that scale (truncation ~1e-6² of the column),
/// and the round-off of a 1e3 mm point over a step of 1e-3 σ stays below
/// 1e-10 σ-units.
const FD_STEP_OF_SIGMA: f64 = 1e-3;

/// The result's covariance of its fitted coordinates (internal units: mm, rad).
#[derive(Clone, Debug)]
pub struct ParameterCovariance {
    /// The coordinates, as the result's `identifiability.parameter_names`
    /// then its curve tables' free coefficients.
    pub names: Vec<Coord>,
    pub std: Vec<f64>,
    /// Correlation, row-major over `names`.
    pub correlation: Vec<Vec<f64>>,
}

/// Where a coordinate lives in a [`Model`].
#[derive(Clone, Copy, Debug)]
enum Handle {
    Axis { joint: usize, k: usize },
    Target { t: usize, c: usize },
    Term { i: usize },
    Drift { function: usize, c: usize },
    Curve { table: usize, k: usize },
}

/// Every coordinate of `model` the fit can name, with its handle: every
/// family says what of it the result's model holds (the compiler lists
/// this match).
fn handles(model: &Model) -> Vec<(Coord, Handle)> {
    let mut out = Vec::new();
    for f in Family::ALL {
        match f {
            Family::Axis => {
                for (j, joint) in model.chain.joints.iter().enumerate() {
                    let mut cs = Vec::new();
                    axis_coordinates(j, joint.kind, &mut cs);
                    out.extend(cs.into_iter().enumerate().map(|(k, c)| (c, Handle::Axis { joint: j, k })));
                }
            }
            Family::Target => {
                for (t, (name, _)) in model.targets.iter().enumerate() {
                    let mut cs = Vec::new();
                    target_coordinates(name, &mut cs);
                    out.extend(cs.into_iter().enumerate().map(|(c, n)| (n, Handle::Target { t, c })));
                }
            }
            // eliminated: never in the covariance
            Family::Value => {}
            Family::Terms => {
                if let Some(m) = &model.terms {
                    for (i, (joint, kind, k)) in super::terms::layout(&m.set).into_iter().enumerate() {
                        let c = Coord::Term { joint, kind, part: (kind.width() == 2).then_some(k) };
                        out.push((c, Handle::Term { i }));
                    }
                }
            }
            Family::Drift => {
                if let Some(d) = &model.drift {
                    for function in 0..d.coefficients.len() {
                        out.extend((0..6).map(|c| (Coord::Drift { function, c }, Handle::Drift { function, c })));
                    }
                }
            }
            Family::Curve => {
                if let Some(c) = &model.curves {
                    out.extend(
                        super::curve::CurveCovariance::names_of(&c.tables).into_iter().map(|(table, k, n)| (n, Handle::Curve { table, k })),
                    );
                }
            }
        }
    }
    out
}

/// Moves coordinate `h` of `model` by `delta` along its tangent.
fn nudge(model: &mut Model, h: Handle, delta: f64) {
    match h {
        Handle::Axis { joint, k } => nudge_axis(&mut model.chain.joints[joint], k, delta),
        Handle::Target { t, c } => model.targets[t].1[c] += delta,
        Handle::Term { i } => {
            if let Some(m) = model.terms.as_mut() {
                m.coefficients[i] += delta;
            }
        }
        Handle::Drift { function, c } => {
            if let Some(d) = model.drift.as_mut() {
                d.coefficients[function][c] += delta;
            }
        }
        Handle::Curve { table, k } => {
            if let Some(c) = model.curves.as_mut() {
                c.tables[table].coefficients[k] += delta;
            }
        }
    }
}

/// Per point of `ds` (poses in order, their present targets in order: the
/// order of [`super::verify`]'s points) the 3 × r factor `B = J L` of its
/// prediction's covariance `J Σ_p Jᵀ = B Bᵀ` (rows of all points stacked:
/// 3N × r). Err names a coordinate of the covariance the model does not
/// hold (the result and its covariance disagree), or a prediction that
/// fails.
pub fn prediction_factor(model: &Model, ds: &Dataset, pc: &ParameterCovariance) -> Result<DMatrix<f64>, String> {
    let p = pc.names.len();
    if pc.std.len() != p || pc.correlation.len() != p || pc.correlation.iter().any(|r| r.len() != p) {
        return Err(format!("the parameter covariance has {} names, {} σ and {} correlation rows", p, pc.std.len(), pc.correlation.len()));
    }
    let all = handles(model);
    let hs: Vec<Handle> = pc
        .names
        .iter()
        .map(|n| {
            all.iter().find(|(m, _)| m == n).map(|x| x.1).ok_or_else(|| format!("the covariance's coordinate '{n}' is not in the model"))
        })
        .collect::<Result<_, _>>()?;
    let dirs = super::last_motion_signs(ds);
    // the points, in verify's order
    let mut pts: Vec<(usize, &str)> = Vec::new();
    for (pi, pose) in ds.poses.iter().enumerate() {
        for (t, pt) in pose.points.iter().enumerate() {
            if pt.is_some() {
                pts.push((pi, ds.targets[t].as_str()));
            }
        }
    }
    let predict = |m: &Model, out: &mut Vec<Vec3>| -> Result<(), String> {
        out.clear();
        for &(pi, name) in &pts {
            let pose = &ds.poses[pi];
            let q = pose.q.as_ref().ok_or("a pose without joint readings")?;
            let y = m
                .predict_continued(q, &dirs[pi], ds.commanded_of(pi), name)
                .ok_or_else(|| format!("target '{name}' is not in the result"))?;
            out.push(m.drifted(pose.time, y));
        }
        Ok(())
    };
    let mut j = DMatrix::<f64>::zeros(3 * pts.len(), p);
    let (mut plus, mut minus) = (Vec::new(), Vec::new());
    let mut m = model.clone();
    for (k, h) in hs.iter().enumerate() {
        let s = pc.std[k];
        if !(s.is_finite() && s > 0.0) {
            continue; // held (σ 0): no share
        }
        let step = FD_STEP_OF_SIGMA * s;
        nudge(&mut m, *h, step);
        predict(&m, &mut plus)?;
        m = model.clone();
        nudge(&mut m, *h, -step);
        predict(&m, &mut minus)?;
        m = model.clone();
        for (i, (a, b)) in plus.iter().zip(&minus).enumerate() {
            let col = (a - b) / (2.0 * step);
            for r in 0..3 {
                j[(3 * i + r, k)] = col[r];
            }
        }
    }
    // Σ_p = U D Uᵀ, L = U √D⁺
    let cov = DMatrix::from_fn(p, p, |r, c| pc.std[r] * pc.std[c] * if r == c { 1.0 } else { pc.correlation[r][c] });
    let eig = nalgebra::SymmetricEigen::new(cov);
    let top = eig.eigenvalues.iter().fold(0.0f64, |a, v| a.max(*v));
    let keep: Vec<usize> = (0..p).filter(|&i| eig.eigenvalues[i] > top * f64::EPSILON * p as f64).collect();
    let l = DMatrix::from_fn(p, keep.len(), |r, c| eig.eigenvectors[(r, keep[c])] * eig.eigenvalues[keep[c]].sqrt());
    Ok(j * l)
}

/// Per point of `ds` (verify's order, as [`prediction_factor`]) the 3 × L
/// factor `F = J_θ diag(σ_eff)` of the latent joint angles' share of its
/// error's covariance, `F Fᵀ`: `J_θ` the point's derivative in the chain's
/// angle of each latent joint of `sigmas` (central differences at the
/// predicted angles, through the drift at the pose's time) and `σ_eff` the
/// σ of that angle's error at the prediction
/// ([`super::latent::AngleSigma::effective`]: with the
/// pose's command or without). A pose's points share its angles: the
/// factor's rows of one pose are correlated, those of two poses are not
/// (3N × L; zero columns without latent joints). Err as [`prediction_factor`].
pub fn latent_factor(model: &Model, ds: &Dataset, sigmas: &[super::latent::AngleSigma]) -> Result<DMatrix<f64>, String> {
    let dirs = super::last_motion_signs(ds);
    let l = sigmas.len();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (pi, pose) in ds.poses.iter().enumerate() {
        let q = pose.q.as_ref().ok_or("a pose without joint readings")?;
        let cmd = ds.commanded_of(pi);
        let theta = model.thetas(q, &dirs[pi], cmd, true).ok_or("a prediction outside a curve table's range")?;
        for (t, pt) in pose.points.iter().enumerate() {
            if pt.is_none() {
                continue;
            }
            let name = ds.targets[t].as_str();
            let target = model.targets.iter().find(|(n, _)| n == name).ok_or_else(|| format!("target '{name}' is not in the result"))?.1;
            let at = |th: &[f64]| model.drifted(pose.time, model.chain.predict(th, &target));
            let base = rows.len();
            rows.extend(std::iter::repeat_n(vec![0.0; l], 3));
            for (k, s) in sigmas.iter().enumerate() {
                if s.joint >= theta.len() {
                    return Err(format!("the latent joint {} is not in the model", s.joint + 1));
                }
                let sigma = s.effective(cmd.is_some());
                let step = FD_STEP_OF_SIGMA * sigma;
                let (mut a, mut b) = (theta.clone(), theta.clone());
                a[s.joint] += step;
                b[s.joint] -= step;
                let col = (at(&a) - at(&b)) / (2.0 * step) * sigma;
                for r in 0..3 {
                    rows[base + r][k] = col[r];
                }
            }
        }
    }
    Ok(DMatrix::from_fn(rows.len(), l, |r, c| rows[r][c]))
}
