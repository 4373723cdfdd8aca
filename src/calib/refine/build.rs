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
    /// The identifiability decision's units of each block's tangent
    /// coordinates ([`CovarianceOptions::units`], [`decision_units`]).
    pub(super) units: Vec<Vec<f64>>,
    /// The gauge's directions as the warnings name them ([`Gauge::named`]),
    /// beside the normals the problem holds (`Problem::held_directions`).
    pub(super) named: Vec<Vec<(nlls::ParamId, usize, f64)>>,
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

    /// The covariance at the last solve (reusing its final linearisation),
    /// its null space decided in the fit's units ([`decision_units`]).
    pub(super) fn covariance(&self, opts: &CovarianceOptions) -> Result<Covariance> {
        let opts = CovarianceOptions { units: self.units.clone(), ..opts.clone() };
        nlls::covariance_with(&self.problem, self.solved.as_ref(), &opts)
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
    let over = |dirs: &[Direction]| -> Vec<Vec<(nlls::ParamId, usize, f64)>> {
        dirs.iter().map(|d| d.iter().map(|&(f, i, k, w)| (blocks.get(f, i).expect("a gauge block"), k, w)).collect()).collect()
    };
    let named = over(&gauge.named);
    if !gauge.is_empty() {
        problem.set_held_directions(over(&gauge.held));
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
    let units = decision_units(cx, est, &blocks, problem.num_parameter_blocks());
    Built { problem, solved: None, blocks, latent: latent_ids, units, named }
}

/// The calibration points' RMS distance (mm) from `centre` (a point) or,
/// with `dir` (unit), from the line through `centre` along it; over every
/// point of the calibration poses (the same for every problem of a
/// refinement). None where it is no positive finite length (every point on
/// the line, or all coinciding: no lever to measure by).
fn rms_lever(cx: &Context, centre: &Vec3, dir: Option<&Vec3>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for pt in cx.poses().iter().flat_map(|&p| cx.ds.poses[p].points.iter().flatten()) {
        let r = pt.pos - centre;
        sum += match dir {
            Some(d) => r.cross(d).norm_squared(),
            None => r.norm_squared(),
        };
        n += 1;
    }
    let l = (sum / n.max(1) as f64).sqrt();
    (n > 0 && l > 0.0 && l.is_finite()).then_some(l)
}

/// The data's spread: the RMS distance of the calibration points from
/// their centroid (mm; [`rms_lever`]); None for no points or all coinciding.
fn spread(cx: &Context) -> Option<f64> {
    let (mut sum, mut n) = (Vec3::zeros(), 0usize);
    for pt in cx.poses().iter().flat_map(|&p| cx.ds.poses[p].points.iter().flatten()) {
        sum += pt.pos;
        n += 1;
    }
    if n == 0 {
        return None;
    }
    rms_lever(cx, &(sum / n as f64), None)
}

/// The units in which the fit's identifiability is decided
/// ([`CovarianceOptions::units`], docs/theory.md §5.4a): per block (by its
/// index), what one unit of each tangent coordinate amounts to at the
/// reference lever [`crate::tol::RANK_SPREAD_MM`] (1 m, where the rule
/// `rel_tol` of the largest eigenvalue was set in mm and rad). An angle's
/// unit is its own lever over that metre: an axis tilt's and a revolute
/// joint's term or curve correction's, the RMS distance of the calibration
/// points from that axis line (what the angle moves them by, per rad); a
/// drift rotation's, the points' RMS distance from their centroid (the
/// tracker's rotation moves them about it). A length (a move across, a
/// target coordinate, a drift translation, a prismatic joint's correction)
/// is 1. An angle whose own lever is shorter than the spread is measured
/// at the spread: a lever small against the data's extent (a target near
/// the axis) is what leaves that angle weakly determined, the very thing
/// the decision is to see, and scaling it out would call a column that
/// barely moves the points determined (the Jacobi scaling's failure,
/// f2950b1). A change of the unit of length (or the robot and its data
/// built k times larger) multiplies every lever and the spread by k and
/// leaves the angles: every column of `J D` then changes by one factor,
/// which a relative cut does not see. No spread (no points, or all
/// coinciding) leaves every unit at 1, as without units. Eliminated blocks
/// are none of the covariance's (no entry).
fn decision_units(cx: &Context, est: &Estimate, blocks: &Table, n_blocks: usize) -> Vec<Vec<f64>> {
    use crate::calib::params::Coord;
    let Some(spread) = spread(cx) else { return Vec::new() };
    let unit = |lever: Option<f64>| lever.map_or(spread, |l| l.max(spread)) / crate::tol::RANK_SPREAD_MM;
    let levers: Vec<f64> = (0..cx.robot.joints.len())
        .map(|j| match (cx.robot.joints[j], est.lines.get(j)) {
            (JointKind::Revolute, Some(line)) => unit(rms_lever(cx, &line.point, Some(&line.dir))),
            (JointKind::Revolute, None) => unit(None),
            (JointKind::Prismatic, _) => 1.0,
        })
        .collect();
    let lever = |joint: usize| levers.get(joint).copied().unwrap_or(1.0);
    let drift = spread / crate::tol::RANK_SPREAD_MM;
    let mut units = vec![Vec::new(); n_blocks];
    let mut coords = Vec::new();
    for f in Family::ALL.into_iter().filter(|f| !f.eliminated()) {
        for (i, id) in blocks.of(f).iter().enumerate() {
            let Some(id) = id else { continue };
            coords.clear();
            f.coordinates(cx, est, i, &mut coords);
            units[id.0] = coords
                .iter()
                .map(|c| match c {
                    Coord::AxisTilt { joint, .. } => lever(*joint),
                    Coord::AxisAcross { .. } | Coord::Target { .. } => 1.0,
                    Coord::Drift { c, .. } if *c < 3 => 1.0,
                    Coord::Drift { .. } => drift,
                    Coord::Term { joint, .. } | Coord::Curve { joint, .. } => lever(*joint),
                    // (eliminated: never in the covariance)
                    Coord::Value { .. } => 1.0,
                })
                .collect();
        }
    }
    units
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

/// A direction over the fit's coordinates as (family, instance, tangent
/// coordinate, weight): the same for every problem a refinement builds.
pub type Direction = Vec<(Family, usize, usize, f64)>;

/// The gauge of a refinement ([`gauge_of`]): what each problem is held
/// orthogonal to, and the directions that holds, as the warnings name them.
#[derive(Clone, Debug, Default)]
pub struct Gauge {
    /// The normals the fit is held orthogonal to
    /// ([`crate::nlls::Covariance::gauge_normals`]).
    pub held: Vec<Direction>,
    /// The directions the data do not determine, as the warnings name
    /// them (as many as `held`): S's own null vectors where the decision's
    /// units do not change them (then `held` too); else `U`, the null
    /// vectors of `D S D` (the null space is `D U`, held by `D⁻¹ U`;
    /// docs/theory.md §5.4a): their shares are the same at every unit of
    /// length, where `D U`'s in mm and rad move to the lengths as the robot
    /// grows and `D⁻¹ U`'s name lengths for an angle's direction.
    pub named: Vec<Direction>,
}

impl Gauge {
    /// How many directions are held.
    pub fn len(&self) -> usize {
        self.held.len()
    }

    pub fn is_empty(&self) -> bool {
        self.held.is_empty()
    }
}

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
    // (held by the normals that keep the fit orthogonal to the null space
    // in the decision's units: Covariance::gauge_normals)
    if cov.gauge_normals.is_empty() {
        return Ok(Gauge::default());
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
    let over = |vs: &[nalgebra::DVector<f64>]| -> Vec<Direction> {
        vs.iter()
            .map(|v| {
                let mut d = Vec::new();
                for &(id, off, t) in &cov.blocks {
                    let (f, i) = owner[&id];
                    d.extend((0..t).filter(|&k| v[off + k] != 0.0).map(|k| (f, i, k, v[off + k])));
                }
                d
            })
            .collect()
    };
    // Named in the decision's units: where the units changed the decision
    // (the null space `D U`, held by `D⁻¹ U`) by `U` itself, the same
    // directions at every unit of length (shares in mm and rad of `D U`
    // would move to the lengths as the robot grows); else by S's own.
    let named = if cov.null_space == cov.gauge_normals {
        over(&cov.null_space)
    } else {
        let mut inv = Vec::new();
        for &(id, _, t) in &cov.blocks {
            let u = b.units.get(id.0).map_or(&[][..], |u| &u[..]);
            inv.extend((0..t).map(|k| u.get(k).copied().filter(|u| *u > 0.0 && u.is_finite()).unwrap_or(1.0)));
        }
        let dinv = nalgebra::DVector::from_vec(inv);
        let mut basis: Vec<nalgebra::DVector<f64>> = Vec::new();
        for v in &cov.null_space {
            let mut w = v.component_mul(&dinv);
            for _ in 0..2 {
                for e in &basis {
                    let c = e.dot(&w);
                    w.axpy(-c, e, 1.0);
                }
            }
            let n = w.norm();
            if n > 0.0 && n.is_finite() {
                basis.push(w / n);
            }
        }
        over(&basis)
    };
    Ok(Gauge { held: over(&cov.gauge_normals), named })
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
