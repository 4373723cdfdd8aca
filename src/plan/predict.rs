//! A design's predicted figures (module doc of [`super`]): its noise-free
//! dataset at the nominal model, the library's Cramér–Rao bound on it, and
//! what the plan reports from that bound (per-parameter σ and inflation,
//! axis and DH σs, the validation region's predicted RMS and 95th
//! percentile).

use super::information::{information, inverse, point_jacobian};
use super::{Design, Layout, Setup};
use crate::calib::params::{axis_coordinates, target_coordinates, Coord, Family};
use crate::calib::refine::{cramer_rao, Estimate, Scope};
use crate::calib::uncertainty::{axis_std, dh_std_of};
use crate::calib::{AxisStd, Dataset, DhStd, Point, Pose, Sweep};
use crate::geom::Vec3;
use crate::kin::{Chain, JointKind};
use crate::tol;
use nalgebra::DMatrix;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use std::path::PathBuf;

/// A design's dataset as the fit would see it, measured without noise at
/// the nominal model (tracker-centred frame), and the nominal estimate.
pub fn design_dataset(setup: &Setup, design: &Design) -> (Dataset, Estimate) {
    let mut poses = Vec::new();
    let mut sweeps: Vec<Sweep> = Vec::new();
    let mut thetas = Vec::new();
    for (i, dp) in design.poses.iter().enumerate() {
        let line = i + 2;
        let pts = setup.predict(&dp.q);
        // labelled as the plan file labels them (s1, s2, …)
        let sweep = dp.sweep.map(|s| {
            let label = format!("s{}", s + 1);
            if let Some(k) = sweeps.iter().position(|w| w.label == label) {
                sweeps[k].poses.push(i);
                k
            } else {
                sweeps.push(Sweep { label, joint: dp.joint, poses: vec![i], line });
                sweeps.len() - 1
            }
        });
        poses.push(Pose {
            id: format!("p{:04}", i + 1),
            joint: dp.joint,
            sweep,
            q: design.mode.readings().then(|| dp.q.clone()),
            points: pts.iter().enumerate().map(|(t, p)| dp.visible[t].then_some(Point { pos: *p, sigma: None, line })).collect(),
            line,
            time: None,
        });
        thetas.push(dp.q.iter().zip(&design.reference).map(|(a, b)| a - b).collect::<Vec<f64>>());
    }
    let (chain, targets) = setup.model_at(&design.reference);
    let ds = Dataset {
        source: PathBuf::from("plan.csv"),
        targets: setup.names.clone(),
        poses,
        sweeps,
        has_readings: design.mode.readings(),
        approach: None,
        commanded: None,
        header_line: 1,
        sweeps_from: None,
    };
    (ds, Estimate { lines: chain.joints.iter().map(|j| j.line).collect(), targets, thetas, ..Default::default() })
}

/// One parameter's predicted 1σ and how well the design separates it.
#[derive(Clone, Debug)]
pub struct ParamReport {
    /// An axis' tilt (rad) or move across (mm), a target's x, y or z (mm).
    pub coord: Coord,
    pub sigma: f64,
    /// `Σᵢᵢ Fᵢᵢ`: 1 when uncorrelated with the rest.
    pub inflation: f64,
}

/// The predicted figures of a design.
#[derive(Clone, Debug)]
pub struct Prediction {
    pub identifiable: bool,
    pub unidentifiable: Vec<String>,
    pub axes: Vec<AxisStd>,
    pub targets: Vec<Vec3>,
    pub dh: Vec<DhStd>,
    pub params: Vec<ParamReport>,
    pub condition_number: f64,
    pub validation_rms: f64,
    pub validation_p95: f64,
    /// The covariance in the layout's coordinates (from the library's bound).
    pub covariance: Option<DMatrix<f64>>,
    pub poses: usize,
    pub points: usize,
}

/// The coordinates in the layout's order (the family table's axes, then targets).
pub fn coordinates(setup: &Setup) -> Vec<Coord> {
    let mut v = Vec::new();
    for (j, k) in setup.robot.joints.iter().enumerate() {
        axis_coordinates(j, *k, &mut v);
    }
    for n in &setup.names {
        target_coordinates(n, &mut v);
    }
    v
}

/// Where each axis' position σ is reported: the foot of the targets' centroid (as `axcal study`).
pub fn report_point(targets: &[Vec3]) -> Vec3 {
    targets.iter().sum::<Vec3>() / targets.len().max(1) as f64
}

/// Predicts a design's figures from the library's Cramér–Rao bound on its
/// noise-free dataset at the nominal model.
pub fn predict(setup: &Setup, design: &Design, region: &[Vec<f64>]) -> Prediction {
    let lay = setup.layout();
    let coords = coordinates(setup);
    let f = information(setup, design);
    let (ds, est) = design_dataset(setup, design);
    let mut robot = setup.robot.clone();
    robot.tracker = Some(setup.tracker);
    if !design.mode.readings() {
        robot.home_q = design.reference.clone();
    }
    let points = ds.point_count();
    let empty = |why: Vec<String>| Prediction {
        identifiable: false,
        unidentifiable: why,
        axes: vec![],
        targets: vec![],
        dh: vec![],
        params: vec![],
        condition_number: f64::INFINITY,
        validation_rms: f64::INFINITY,
        validation_p95: f64::INFINITY,
        covariance: None,
        poses: design.poses.len(),
        points,
    };
    // What the information cannot see, named from F's diagonal and its inverse.
    if inverse(&f).is_none() {
        let mut why: Vec<String> = (0..lay.total).filter(|&i| f[(i, i)] <= 0.0).map(|i| coords[i].to_string()).collect();
        if why.is_empty() {
            why.push("a combination of parameters (the information matrix is singular)".into());
        }
        return empty(why);
    }
    let seen_all = (0..setup.names.len()).all(|t| ds.poses.iter().any(|p| p.points[t].is_some()));
    let bound = if seen_all { cramer_rao(&ds, &robot, &est, Scope::Chain, 1.0).ok() } else { None };
    let Some((cov, blocks)) = bound else {
        return empty(vec!["the library's bound could not be formed (a target never seen)".into()]);
    };
    // The library's covariance in the layout's order: each axis and target by its block in the family table.
    let axis_blocks = blocks.of(Family::Axis);
    let mut idx = vec![0usize; lay.total];
    for (j, blk) in axis_blocks.iter().enumerate() {
        let (off, t) = cov.offset(blk.expect("every axis fitted")).expect("axis block in covariance");
        (0..t).for_each(|c| idx[lay.axis[j].0 + c] = off + c);
    }
    for (t, &at) in lay.target.iter().enumerate() {
        let id = blocks.get(Family::Target, t).expect("every target seen");
        let (off, _) = cov.offset(id).expect("target block in covariance");
        (0..3).for_each(|c| idx[at + c] = off + c);
    }
    let sig = DMatrix::from_fn(lay.total, lay.total, |a, b| cov.matrix[(idx[a], idx[b])]);
    let (chain, targets) = setup.model_at(&design.reference);
    let at = report_point(&targets);
    let axes = (0..setup.joints())
        .map(|j| {
            let (off, size) = lay.axis[j];
            let c = sig.view((off, off), (size, size)).into_owned();
            let l = chain.joints[j].line;
            axis_std(l_kind(setup, j), &c, l.dir.dot(&(at - l.point)))
        })
        .collect();
    let tstd = lay.target.iter().map(|&o| Vec3::new(sig[(o, o)].sqrt(), sig[(o + 1, o + 1)].sqrt(), sig[(o + 2, o + 2)].sqrt())).collect();
    let dh = dh_std_of(&chain, &cov, axis_blocks, crate::tol::PARALLEL_AXES_DEG);
    let params = (0..lay.total)
        .map(|i| ParamReport { coord: coords[i].clone(), sigma: sig[(i, i)].max(0.0).sqrt(), inflation: sig[(i, i)] * f[(i, i)] })
        .collect();
    // Condition number of the correlation-scaled information.
    let s: Vec<f64> = (0..lay.total).map(|i| 1.0 / f[(i, i)].sqrt()).collect();
    let c = DMatrix::from_fn(lay.total, lay.total, |i, j| f[(i, j)] * s[i] * s[j]);
    let ev = c.symmetric_eigenvalues();
    let (mn, mx) = ev.iter().fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
    let (rms, p95) = validation_figures(&chain, &targets, &lay, &design.reference, region, &sig);
    Prediction {
        identifiable: true,
        unidentifiable: vec![],
        axes,
        targets: tstd,
        dh,
        params,
        condition_number: (mx / mn.max(tol::TINY)).sqrt(),
        validation_rms: rms,
        validation_p95: p95,
        covariance: Some(sig),
        poses: design.poses.len(),
        points,
    }
}

fn l_kind(setup: &Setup, j: usize) -> JointKind {
    setup.robot.joints[j]
}

/// Predicted RMS and 95th percentile of the position error over the region:
/// per point `C = J Σ Jᵀ`; the RMS is `√mean tr C`, the percentile that of
/// the mixture of the points' error norms (each `‖L z‖`, `z ~ N(0, I₃)`),
/// evaluated by 64 fixed-seed draws per point.
pub fn validation_figures(
    chain: &Chain,
    targets: &[Vec3],
    lay: &Layout,
    reference: &[f64],
    region: &[Vec<f64>],
    sig: &DMatrix<f64>,
) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(95);
    let mut raw = DMatrix::zeros(3, lay.total);
    let (mut sum, mut count) = (0.0, 0usize);
    let mut norms = Vec::new();
    for q in region {
        let theta: Vec<f64> = q.iter().zip(reference).map(|(a, b)| a - b).collect();
        for (t, tv) in targets.iter().enumerate() {
            raw.fill(0.0);
            point_jacobian(chain, lay, t, tv, &theta, &mut raw, 0);
            let c = &raw * sig * raw.transpose();
            sum += c.trace();
            count += 1;
            let c3 = nalgebra::Matrix3::from_fn(|i, j| c[(i, j)]);
            let l = c3.cholesky().map(|ch| ch.l()).unwrap_or_else(|| {
                let e = c3.symmetric_eigen();
                e.eigenvectors * nalgebra::Matrix3::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()))
            });
            for _ in 0..64 {
                let z = Vec3::new(
                    rng.sample(rand_distr::StandardNormal),
                    rng.sample(rand_distr::StandardNormal),
                    rng.sample(rand_distr::StandardNormal),
                );
                norms.push((l * z).norm());
            }
        }
    }
    norms.sort_by(f64::total_cmp);
    let p95 = norms.get(((0.95 * norms.len() as f64).ceil() as usize).saturating_sub(1)).copied().unwrap_or(f64::NAN);
    ((sum / count.max(1) as f64).max(0.0).sqrt(), p95)
}
