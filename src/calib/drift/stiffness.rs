//! The drift spline's stiffness (issue #21 item 4): the second-difference
//! penalty of its coefficients and `--drift auto`'s choice of it by
//! cross-validation by pose.

use super::*;

/// The second-difference rows of a drift's coefficients: per segment, every
/// three consecutive basis functions `(i, i+1, i+2)` with weights
/// `(1, −2, 1)` (the run's first function is held at zero: the caller
/// leaves it out of the row).
pub fn penalty_triples(basis: &DriftBasis) -> Vec<[usize; 3]> {
    let mut out = Vec::new();
    for s in &basis.segments {
        for i in s.first..s.first + s.intervals + 1 {
            out.push([i, i + 1, i + 2]);
        }
    }
    out
}

/// One second difference of the drift's coefficient blocks (Euclidean(6)
/// each) as a prior-like row per coordinate: `r_c = Σ_k w_k b_k[c]`, the
/// weights already divided by the stiffness.
#[derive(Clone, Debug)]
pub struct DriftPenalty {
    pub w: Vec<f64>,
}

impl crate::nlls::CostFunction for DriftPenalty {
    fn num_residuals(&self) -> usize {
        6
    }

    fn evaluate(&self, params: &[&[f64]], residuals: &mut [f64], jacobians: Option<&mut [Vec<f64>]>) -> bool {
        for (c, r) in residuals.iter_mut().enumerate() {
            *r = self.w.iter().zip(params).map(|(w, x)| w * x[c]).sum();
        }
        if let Some(j) = jacobians {
            for (jk, w) in j.iter_mut().zip(&self.w) {
                jk.iter_mut().for_each(|v| *v = 0.0);
                for c in 0..6 {
                    jk[c * 6 + c] = *w;
                }
            }
        }
        true
    }
}

/// `--drift auto`'s stiffnesses, in units of the residuals' σ per
/// coordinate without drift (the second difference's prior σ; stiffest
/// first): five decades, a near-straight line per segment to nearly free,
/// then unpenalised. Relative to the data's own σ: no constant in mm.
pub const STIFFNESS_GRID: [f64; 5] = [1e-4, 1e-3, 1e-2, 1e-1, 1.0];

/// Separates the drift's fold shuffle from the terms' (same user seed).
const DRIFT_SEED: u64 = 0x6472_6966_7400_0001;

/// One candidate of `--drift auto`'s CV: (intervals, stiffness, CV mean held-out point error mm).
pub type CvRow = (usize, Option<f64>, f64);

/// `--drift auto`'s candidates, least flexible first: no drift, then the
/// spline with the most knot intervals the run allows (at most the last of
/// [`AUTO_INTERVALS`], each interval keeping [`MIN_POSES_PER_INTERVAL`]
/// poses) at each stiffness of [`STIFFNESS_GRID`] × `sigma` (the residuals'
/// σ per coordinate without drift over their whitened σ: the prior σ
/// `K·σ̂` of a second difference is then the grid × the residuals' σ in
/// the data's own length), then unpenalised.
pub fn candidates(ds: &super::super::Dataset, opts: &DriftOptions, sigma: f64) -> Vec<(usize, Option<f64>)> {
    let segments = fit_for(ds, opts, 1).basis.segments.len().max(1);
    let per_segment = ds.poses.len() / segments;
    let mut out = vec![(0usize, None)];
    if let Some(l) = AUTO_INTERVALS.iter().copied().filter(|&l| per_segment >= l * MIN_POSES_PER_INTERVAL).max() {
        if l > 1 && sigma.is_finite() && sigma > 0.0 {
            out.extend(STIFFNESS_GRID.iter().map(|k| (l, Some(k * sigma))));
        }
        out.push((l, None));
    }
    out
}

/// `--drift auto`: the spline's stiffness by `folds`-fold cross-validation
/// by pose (held-out poses stay in the run without points, so the basis and
/// every time are the run's): each candidate of [`candidates`] refitted
/// (nonlinear, from `start`) on the poses outside each fold and scored by
/// the mean held-out point error. The least flexible candidate whose CV
/// mean is within one standard error (poses as clusters) of the best is
/// chosen. Returns it (intervals, stiffness) and each candidate's CV mean.
pub fn choose_intervals(
    ds: &super::super::Dataset,
    robot: &super::super::Robot,
    start: &super::super::refine::Estimate,
    outliers: &[(usize, usize)],
    opts: &DriftOptions,
    ropts: &super::super::refine::RefineOptions,
    (folds, seed): (usize, u64),
) -> crate::error::Result<(usize, Option<f64>, Vec<CvRow>)> {
    use rand::seq::SliceRandom;
    use rand::SeedableRng;
    let chain_of = |est: &super::super::refine::Estimate| crate::kin::Chain {
        joints: est.lines.iter().zip(&robot.joints).map(|(l, k)| crate::kin::Joint { kind: *k, line: *l }).collect(),
    };
    // the residuals' σ per coordinate at the start (no drift), outliers left out: in mm (σ_r)
    // and whitened as the fit's rows are (σ_w, what the fit's σ̂ will be near)
    let (mut ss, mut sw, mut n) = (0.0, 0.0, 0usize);
    let chain = chain_of(start);
    for (p, pose) in ds.poses.iter().enumerate() {
        let m = chain.forward(&start.thetas[p]);
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            if outliers.binary_search(&(p, t)).is_ok() {
                continue;
            }
            let e = start.drifted(p, (m * nalgebra::Point3::from(start.targets[t])).coords) - pt.pos;
            let mut w = [e.x, e.y, e.z];
            super::super::refine::whitening(robot, pt).apply_to(&mut w);
            ss += e.norm_squared();
            sw += w.iter().map(|v| v * v).sum::<f64>();
            n += 3;
        }
    }
    let (sigma_r, sigma_w) = ((ss / n.max(1) as f64).sqrt(), (sw / n.max(1) as f64).sqrt());
    // K·σ̂ is a second difference's prior σ (docs/formats.md): K = g σ_r / σ_w makes it g σ_r
    // whatever the points' σs (before, K = g σ_r gave g σ_r² per mm for points without one:
    // stiffer than documented, and a number in mm)
    let candidates = candidates(ds, opts, sigma_r / sigma_w);
    let mut order: Vec<usize> = (0..ds.poses.len()).collect();
    order.shuffle(&mut rand::rngs::ChaCha8Rng::seed_from_u64(seed ^ DRIFT_SEED));
    let ropts = super::super::refine::RefineOptions { covariance: false, ..ropts.clone() };
    let mut scores: Vec<(usize, Option<f64>, f64, f64)> = Vec::new();
    for &(l, k) in &candidates {
        let (mut e, mut pose_of) = (Vec::new(), Vec::new());
        for fold in 0..folds {
            let held: Vec<usize> = order.iter().enumerate().filter(|(i, _)| i % folds == fold).map(|(_, p)| *p).collect();
            let mut train = ds.clone();
            for &p in &held {
                train.poses[p].points.iter_mut().for_each(|x| *x = None);
            }
            let s = with_drift_stiffness(start, ds, opts, l, k);
            let r = super::super::refine::refine(&train, robot, &s, super::super::refine::Scope::Chain, &ropts)?;
            let est = &r.estimate;
            let chain = chain_of(est);
            for &p in &held {
                let m = chain.forward(&est.thetas[p]);
                // every held-out point is scored, the start's outliers too:
                // the fit without drift rejects the warm-up's own points
                // (its largest residuals), and leaving them out made the CV
                // blind to what the drift is for (it then chose a stiff
                // spline: 1.064x the best fixed choice on fresh poses, 1.013x
                // scoring them; tests/drift_stiffness.rs)
                for (t, pt) in ds.poses[p].points.iter().enumerate() {
                    let Some(pt) = pt else { continue };
                    let y = (m * nalgebra::Point3::from(est.targets[t])).coords;
                    e.push((est.drifted(p, y) - pt.pos).norm());
                    pose_of.push(p);
                }
            }
        }
        let (mean, se) = super::super::terms_nested::clustered_mean(&e, &pose_of);
        scores.push((l, k, mean, se));
    }
    let best = scores.iter().copied().min_by(|a, b| a.2.total_cmp(&b.2)).expect("a candidate");
    let chosen = scores.iter().find(|s| s.2 <= best.2 + best.3.max(0.0)).map_or((best.0, best.1), |s| (s.0, s.1));
    Ok((chosen.0, chosen.1, scores.iter().map(|s| (s.0, s.1, s.2)).collect()))
}
