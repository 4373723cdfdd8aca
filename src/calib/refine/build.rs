//! The refinement's least-squares problem: [`build_with`] assembles the
//! point residuals (chain or sweep), the repeatability and latent offsets,
//! the prior rows, the gauge's held directions and the curve/drift penalty
//! rows; [`gauge_of`] finds the held directions, [`read_back`] copies a
//! solve's values into an estimate, [`place_at_data`] moves axis points to
//! the targets' foot before a chain fit.

use super::{latent, Weights};
use crate::calib::chain_cost::{ChainExtra, ChainPoint};
use crate::calib::kernel::SweepPoint;
use crate::calib::params::{Context, Estimate, Family, Residual, Table};
use crate::error::Result;
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::nlls::{self, Covariance, CovarianceOptions, Loss, Problem, Summary, Whitening};
use std::sync::Arc;

pub(super) struct Built {
    pub(super) problem: Problem,
    /// What the last solve left for the covariance (layout, final linearisation).
    pub(super) solved: Option<nlls::Solved>,
    /// Each family instance's block.
    pub(super) blocks: Table,
    /// With latent joint angles: (pose, its offsets' block), in pose order.
    pub(super) latent: Vec<(usize, nlls::ParamId)>,
}

impl Built {
    pub(super) fn solve(&mut self, opts: &nlls::Options) -> Result<Summary> {
        nlls::solve_keeping(&mut self.problem, opts).map(|(summary, solved)| {
            if std::env::var("AXCAL_PROBE").is_ok() {
                eprintln!("PROBE solve");
                for it in &summary.iterations {
                    eprintln!(
                        "PROBE {} cost {:.6e} mu {:.3e} rho {:.3} acc {} step {:.3e}",
                        it.iteration, it.cost, it.mu, it.relative_decrease, it.accepted, it.step_norm
                    );
                }
            }
            self.solved = Some(solved);
            summary
        })
    }

    /// The covariance at the last solve (reusing its final linearisation).
    pub(super) fn covariance(&self, opts: &CovarianceOptions) -> Result<Covariance> {
        nlls::covariance_with(&self.problem, self.solved.as_ref(), opts)
    }
}

/// The fit's problem: sized residual blocks, [`ChainPoint`] for poses with
/// readings, [`SweepPoint`] otherwise.
///
/// `cx` (which instances exist) depends on `est` only through its term set,
/// fixed within a refinement. `gauge`: directions held ([`gauge`]).
pub(super) fn build(cx: &Context, wt: &Weights, est: &Estimate, excluded: &[(usize, usize)], loss: Loss, gauge: &Gauge) -> Built {
    build_with(cx, wt, est, excluded, loss, gauge, &Priors::default())
}

/// The priors of a refinement and the measurement rows' σ̂ that weighs
/// them (calib::priors; none: the rows as they are).
#[derive(Default)]
pub(super) struct Priors {
    pub(super) placed: Vec<crate::calib::priors::Placed>,
    pub(super) scale: f64,
    /// The repeatability σ (mm): an offset block per pose (eliminated) with
    /// its prior rows ([`crate::calib::variance`]).
    pub(super) repeat: Option<f64>,
}

/// [`build`] with the prior rows, the measurement rows whitened by `priors.scale`.
pub(super) fn build_with(
    cx: &Context,
    wt: &Weights,
    est: &Estimate,
    excluded: &[(usize, usize)],
    loss: Loss,
    gauge: &Gauge,
    priors: &Priors,
) -> Built {
    let (ds, robot) = (cx.ds, cx.robot);
    let n = robot.joints.len();
    let mut problem = Problem::new();
    let points: usize = cx.poses().iter().map(|&p| ds.poses[p].points.iter().flatten().count()).sum();
    problem.reserve(n + ds.targets.len() + ds.poses.len(), points);
    let blocks = Table::add(&mut problem, cx, est);
    // With terms the cost adds Σ c φ to the base values itself.
    let term_fit = est.terms.as_ref().filter(|_| blocks.get(Family::Terms, 0).is_some());
    let prismatic = crate::calib::chain_cost::prismatic_mask(&robot.joints);
    let mut ids = Vec::with_capacity(n + Family::COUNT);
    match cx.residual {
        Residual::Chain => problem.reserve_sized::<3, ChainPoint>(points, n + 1),
        Residual::Sweep => problem.reserve_sized::<3, SweepPoint>(points, 3),
    }
    let mut offsets = Vec::new();
    let latent_joints: Option<Arc<[usize]>> =
        est.latent.as_ref().filter(|_| cx.residual == Residual::Chain).map(|l| l.joints.clone().into());
    let mut latent_ids = Vec::new();
    for &pi in cx.poses() {
        let pose = &ds.poses[pi];
        // (the chain residual's joint values, shared by the pose's points; none for a sweep point)
        let curve = est.curve.as_ref().filter(|_| cx.residual == Residual::Chain);
        let theta: Option<Arc<[f64]>> = match (cx.residual, term_fit) {
            (Residual::Chain, _) if curve.is_some() => curve.map(|c| c.base[pi].clone().into()),
            (Residual::Chain, Some(f)) => Some(f.base[pi].clone().into()),
            // (with latent offsets the values before them: the cost adds δ itself)
            (Residual::Chain, None) => match &est.latent {
                Some(l) => Some(l.base[pi].clone().into()),
                None => Some(est.thetas[pi].clone().into()),
            },
            (Residual::Sweep, _) => None,
        };
        // the pose's drift blocks' weights (the run's first function is held: no block)
        let drift = match (&est.drift, cx.residual) {
            (Some(d), Residual::Chain) => {
                let (first, w) = d.basis.at(d.times[pi]);
                let weights = if first == 0 { [w[1], w[2], w[3], 0.0] } else { w };
                Some(crate::calib::chain_cost::DriftAt { weights, centre: d.basis.centre })
            }
            _ => None,
        };
        // (terms, drift and curves shared by the pose's points; none for the geometric model)
        let extra = match cx.residual {
            Residual::Chain => {
                ChainExtra::with_latent(term_fit.map(|f| f.phi_of(pi)), drift, curve.map(|c| c.rows[pi].to_vec()), latent_joints.clone())
            }
            Residual::Sweep => None,
        };
        // the pose's repeatability offset (poses with a point in the fit; their prior rows after every point)
        let offset = match (priors.repeat, &theta) {
            (Some(_), Some(_)) if pose.points.iter().enumerate().any(|(t, p)| p.is_some() && excluded.binary_search(&(pi, t)).is_err()) => {
                let id = problem.add_parameter_block(&[0.0; 3], crate::nlls::Manifold::Euclidean(3));
                problem.set_eliminated(id, true);
                offsets.push(id);
                Some(id)
            }
            _ => None,
        };
        // the pose's latent offsets (one eliminated block; its prior rows after every point)
        let latent = match (&latent_joints, &theta) {
            (Some(_), Some(_)) if pose.points.iter().enumerate().any(|(t, p)| p.is_some() && excluded.binary_search(&(pi, t)).is_err()) => {
                let id = latent::add_block(&mut problem, est, pi);
                latent_ids.push((pi, id));
                Some(id)
            }
            _ => None,
        };
        assert!(
            !(offset.is_some() && latent.is_some()),
            "latent joint angles with a repeatability offset (refused where the options are read)"
        );
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            if excluded.binary_search(&(pi, t)).is_ok() {
                continue;
            }
            let w = wt.at(pi, t);
            let w = if priors.placed.is_empty() { w } else { crate::calib::priors::scaled(w, priors.scale) };
            let slots = blocks.for_point(cx, pi, t, &mut ids);
            // (the family table's walk holds this in every case: params/tests.rs)
            debug_assert!(Family::ALL.into_iter().all(|f| slots.blocks(f) == 0
                || match cx.residual {
                    Residual::Chain => crate::calib::chain_cost::reads(f),
                    Residual::Sweep => crate::calib::kernel::reads(f),
                }));
            ids.extend(offset);
            ids.extend(latent);
            match &theta {
                Some(theta) => {
                    let cost = ChainPoint {
                        theta: theta.clone(),
                        measured: pt.pos,
                        extra: extra.clone(),
                        slots,
                        prismatic,
                        offset: offset.is_some(),
                    };
                    problem.add_sized_residual_block(cost, &ids, loss, w);
                }
                None => {
                    let revolute = robot.joints[pose.joint.saturating_sub(1)] == JointKind::Revolute;
                    problem.add_sized_residual_block(SweepPoint { revolute, measured: pt.pos, slots }, &ids, loss, w);
                }
            }
        }
    }
    if let Some(s) = priors.repeat {
        for id in offsets {
            let prior = crate::nlls::Prior::new(3, (0..3).map(|k| (k, 0.0, s)).collect()).expect("a positive repeatability σ");
            problem.add_residual_block(Box::new(prior), &[id], Loss::Trivial, Whitening::None);
        }
    }
    if let Some(l) = est.latent.as_ref().filter(|_| cx.residual == Residual::Chain) {
        latent::add_priors(&mut problem, l, &latent_ids);
    }
    crate::calib::priors::add(&mut problem, &blocks, &priors.placed);
    if !gauge.is_empty() {
        let dirs = gauge.iter().map(|d| d.iter().map(|&(f, i, k, w)| (blocks.get(f, i).expect("a gauge block"), k, w)).collect()).collect();
        problem.set_held_directions(dirs);
    }
    // each family's rows of its own beyond the residuals' (the compiler
    // lists this match); in reverse table order, the curves' rows before
    // the drift's as they always were (the rows' order is the sums')
    for f in Family::ALL.into_iter().rev() {
        match f {
            Family::Curve => {
                if let Some(c) = est.curve.as_ref().filter(|_| cx.residual == Residual::Chain) {
                    add_curve_penalties(&mut problem, &blocks, c);
                }
            }
            Family::Drift => {
                if let Some(d) = est.drift.as_ref().filter(|_| cx.residual == Residual::Chain) {
                    add_drift_penalties(&mut problem, &blocks, d);
                }
            }
            // none (a `[[prior]]`'s rows are calib::priors')
            Family::Axis | Family::Target | Family::Value | Family::Terms => {}
        }
    }
    Built { problem, solved: None, blocks, latent: latent_ids }
}

/// Moves each fitted axis line's stored point along the line to the foot of
/// the targets' centroid (the same line: every prediction is unchanged).
/// A line's tangent coordinates are tilts about its stored point and moves
/// across it: with the point far from the targets it moves, a tilt and a
/// move across nearly cancel (|ρ| → 1, one SMR near the last axis: 1 −
/// 1e-9), a direction only the LM's damping stops (26 iterations); at the
/// targets' foot the two decouple. An axis with a held coordinate keeps its
/// point (held values stay bit for bit).
pub(super) fn place_at_data(cx: &Context, est: &mut Estimate) {
    let seen: Vec<Vec3> = (0..est.targets.len()).filter(|&t| Family::Target.exists(cx, t)).map(|t| est.targets[t]).collect();
    if seen.is_empty() {
        return;
    }
    let centre = seen.iter().sum::<Vec3>() / seen.len() as f64;
    for j in 0..est.lines.len().min(cx.robot.joints.len()) {
        if cx.robot.joints[j] == JointKind::Revolute && cx.held(Family::Axis, j).is_empty() {
            est.lines[j] = crate::calib::uncertainty::relocate(&est.lines[j], &centre).0;
        }
    }
}

/// The curves' second-difference rows (`calib::curve`), prior-like rows of
/// the same problem over the coefficients' blocks (held ones absent).
fn add_curve_penalties(problem: &mut Problem, blocks: &Table, c: &crate::calib::curve::CurveFit) {
    for (curve, off) in c.curves.iter().zip(&c.offset) {
        if !(curve.sigma_d2.is_finite() && curve.sigma_d2 > 0.0) {
            continue;
        }
        for row in curve.penalty_rows() {
            let (mut w, mut ids) = (Vec::new(), Vec::new());
            for (k, a) in row {
                if let Some(id) = blocks.get(Family::Curve, off + k) {
                    w.push(a / curve.sigma_d2);
                    ids.push(id);
                }
            }
            if !ids.is_empty() {
                let cost = Box::new(crate::calib::curve::SecondDifference { w });
                problem.add_residual_block(cost, &ids, Loss::Trivial, Whitening::None);
            }
        }
    }
}

/// The drift's second-difference rows (`calib::drift::DriftPenalty`) when
/// it has a stiffness; the held first function left out of its rows.
fn add_drift_penalties(problem: &mut Problem, blocks: &Table, d: &crate::calib::drift::DriftFit) {
    let Some(k) = d.stiffness.filter(|k| k.is_finite() && *k > 0.0) else { return };
    for row in crate::calib::drift::penalty_triples(&d.basis) {
        let (mut w, mut ids) = (Vec::new(), Vec::new());
        for (i, a) in row.iter().zip([1.0, -2.0, 1.0]) {
            if let Some(id) = blocks.get(Family::Drift, *i) {
                w.push(a / k);
                ids.push(id);
            }
        }
        if !ids.is_empty() {
            problem.add_residual_block(Box::new(crate::calib::drift::DriftPenalty { w }), &ids, Loss::Trivial, Whitening::None);
        }
    }
}

/// Held directions as (family, instance, tangent coordinate, weight) lists:
/// the same for every problem a refinement builds.
pub type Gauge = Vec<Vec<(Family, usize, usize, f64)>>;

/// The gauge of a chain fit at the last solve of `b` (or at its values when
/// it was not solved): the directions the data cannot determine there, the
/// null space the identifiability analysis names
/// ([`CovarianceOptions::rel_tol`] of the largest eigenvalue of the
/// profiled information; docs/theory.md §5.4a), over every point of `b`.
/// Predictions do not move along them: holding them at their value leaves
/// the fit's determined part as it is and takes from the LM and the
/// covariance what only damping and a pseudo-inverse would settle.
pub(super) fn gauge_of(b: &Built) -> Result<Gauge> {
    let cov =
        b.covariance(&CovarianceOptions { sigma2: Some(1.0), singular_values: false, null_space_only: true, ..Default::default() })?;
    if cov.null_space.is_empty() {
        return Ok(Vec::new());
    }
    // (family, instance) of each block of the covariance
    let mut owner = std::collections::HashMap::new();
    for f in Family::ALL {
        for (i, id) in b.blocks.of(f).iter().enumerate() {
            if let Some(id) = id {
                owner.insert(*id, (f, i));
            }
        }
    }
    Ok(cov
        .null_space
        .iter()
        .map(|v| {
            let mut d = Vec::new();
            for &(id, off, t) in &cov.blocks {
                let (f, i) = owner[&id];
                d.extend((0..t).filter(|&k| v[off + k] != 0.0).map(|k| (f, i, k, v[off + k])));
            }
            d
        })
        .collect())
}

pub(super) fn read_back(b: &Built, cx: &Context, out: &mut Estimate) {
    if !b.latent.is_empty() {
        for &(pi, id) in &b.latent {
            out.latent_values[pi].copy_from_slice(b.problem.values(id));
        }
        out.refresh_thetas();
    }
    b.blocks.read_back(&b.problem, cx, out);
}
