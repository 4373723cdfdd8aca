//! Drift of the tracker over the measuring run (issue #21 item 4,
//! docs/theory.md §9): the tracker-to-base transform as a smooth function
//! of the measurement time, with steps at given break points.
//!
//! A measured point is `x = c₀ + R(ρ(t)) (y − c₀) + p(t)` with `y` the
//! chain's point, `c₀` a fixed centre (the centroid of the measured
//! points: rotation and translation then barely correlate, and `p` is the
//! drift at the data),
//! `R(ρ) = Rz(ρz) Ry(ρy) Rx(ρx)` and the six components
//! `d(t) = (p, ρ)` a clamped uniform cubic B-spline in `t` per segment:
//! `d(t) = Σ_i b_i B_i(t)`. Break points split the run into segments, each
//! with its own spline (so a step at a break). The chain absorbs a constant
//! transform, so the run's first coefficient is held at zero (not a block):
//! `d(t_start) = 0`, the chain is in the tracker frame at the run's start.
//! Each coefficient block `b_i` (Euclidean(6), family
//! [`super::params::Family::Drift`]) touches only the poses whose time lies
//! in its basis function's support (4 knot intervals).
//!
//! A time before the run's start or after its end is clamped to it (the
//! transform at the run's end is the prediction for later poses).

use crate::geom::{Mat3, Vec3};

/// The unit of a rotation coordinate: mm of arc at this lever (the
/// rotation's coordinates are ρ × 1000 mm, the size of their effect on a
/// point a metre from the centre: the normal matrix then weighs them like
/// the translations, and the covariance's relative eigenvalue cut sees
/// comparable columns).
pub const DRIFT_LEVER_MM: f64 = 1000.0;

/// What the fit of a drift needs: the basis and each calibration pose's
/// time (its `time`/`order` value, else its place in the file).
#[derive(Clone, Debug, PartialEq)]
pub struct DriftFit {
    pub basis: DriftBasis,
    pub times: Vec<f64>,
    /// The spline's stiffness: the prior σ (mm, the fit's coordinates: a
    /// rotation as its arc at [`DRIFT_LEVER_MM`]) of a second difference of
    /// consecutive coefficients within a segment ([`DriftPenalty`]); None:
    /// unpenalised.
    pub stiffness: Option<f64>,
}

impl DriftFit {
    /// The six components `(p mm, ρ rad)` at pose `p` from coefficient blocks `b`.
    pub fn at_pose(&self, b: &[[f64; 6]], p: usize) -> [f64; 6] {
        physical(self.basis.value(b, self.times[p]))
    }
}

/// How `identify --drift` models the run: knot intervals per segment
/// (None: chosen by cross-validation) and the break points (times).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DriftOptions {
    pub intervals: Option<usize>,
    pub breaks: Vec<f64>,
    /// The centre of rotation (tracker frame, mm); None: the centroid of
    /// the measured points.
    pub centre: Option<Vec3>,
}

/// The intervals `--drift auto` tries (each segment's; capped so that an
/// interval holds at least [`MIN_POSES_PER_INTERVAL`] poses).
pub const AUTO_INTERVALS: [usize; 6] = [1, 2, 4, 8, 16, 32];

/// Most knot intervals `--drift N` takes (a spline piece per few poses
/// would follow the noise; runs of 10⁵ poses still get 100 each).
pub const MAX_INTERVALS: usize = 1000;

/// Fewest calibration poses per knot interval `--drift auto` allows: a
/// spline piece fitted to fewer follows the noise (6 coefficients per
/// function against a few poses' 3-D points).
pub const MIN_POSES_PER_INTERVAL: usize = 20;

/// A fitted drift: the basis, each function's coefficients `(p mm, ρ rad)`
/// (the first zero: held), their 1σ, and how the intervals were chosen.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedDrift {
    pub basis: DriftBasis,
    pub coefficients: Vec<[f64; 6]>,
    pub std: Vec<[f64; 6]>,
    /// "given" or "cross-validated".
    pub source: String,
    /// `--drift auto`: (intervals, stiffness, CV mean held-out point error
    /// mm) of every candidate (0 intervals: no drift; stiffness None:
    /// unpenalised).
    pub cv: Vec<(usize, Option<f64>, f64)>,
    /// The stiffness the drift was fitted with ([`DriftFit::stiffness`]).
    pub stiffness: Option<f64>,
    /// `--drift-breaks auto`: the steps found in the data (their breaks are
    /// among the segments' starts).
    pub detected: Vec<DetectedBreak>,
}

impl FittedDrift {
    /// `(p mm, ρ rad)` at time `t` (clamped to the run).
    pub fn at(&self, t: f64) -> [f64; 6] {
        self.basis.value(&self.coefficients, t)
    }

    /// The run's span (first start, last end).
    pub fn span(&self) -> (f64, f64) {
        let s = self.basis.segments.first().map_or(0.0, |s| s.start);
        let e = self.basis.segments.last().map_or(0.0, |s| s.end);
        (s, e)
    }

    /// Chain point `y` as the tracker saw it at time `t` (None: the run's end).
    pub fn apply(&self, t: Option<f64>, y: &Vec3) -> Vec3 {
        apply(&self.at(t.unwrap_or(self.span().1)), &self.basis.centre, y)
    }

    /// Over the run (sampled at 50 points per knot interval): the largest
    /// translation (mm) and rotation (rad) of the drift from the run's
    /// start, and both at the run's end.
    pub fn magnitude(&self) -> DriftMagnitude {
        let mut m = DriftMagnitude::default();
        for s in &self.basis.segments {
            let k = 50 * s.intervals;
            for i in 0..=k {
                let d = self.at(s.start + (s.end - s.start) * i as f64 / k as f64);
                m.max_translation = m.max_translation.max(Vec3::new(d[0], d[1], d[2]).norm());
                m.max_rotation = m.max_rotation.max(Vec3::new(d[3], d[4], d[5]).norm());
            }
        }
        let d = self.at(self.span().1);
        m.end_translation = Vec3::new(d[0], d[1], d[2]).norm();
        m.end_rotation = Vec3::new(d[3], d[4], d[5]).norm();
        m
    }
}

/// The drift's size over the run ([`FittedDrift::magnitude`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriftMagnitude {
    pub max_translation: f64,
    pub max_rotation: f64,
    pub end_translation: f64,
    pub end_rotation: f64,
}

/// Fitted coordinates `(p, ρ · lever)` as `(p mm, ρ rad)`.
pub fn physical(mut d: [f64; 6]) -> [f64; 6] {
    for v in d[3..].iter_mut() {
        *v /= DRIFT_LEVER_MM;
    }
    d
}

/// Each pose's measurement time: its `time`/`order` value where the file
/// has the column (every row then has one), else its index (the file's order).
pub fn pose_times(ds: &super::Dataset) -> Vec<f64> {
    ds.poses.iter().enumerate().map(|(i, p)| p.time.unwrap_or(i as f64)).collect()
}

/// Each segment of the run: its time span and knot intervals, and its first
/// basis function's index (instance).
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub start: f64,
    pub end: f64,
    pub intervals: usize,
    pub first: usize,
}

/// The drift's basis: segments split at the break points, the centre of
/// rotation.
#[derive(Clone, Debug, PartialEq)]
pub struct DriftBasis {
    pub segments: Vec<Segment>,
    /// Centre of rotation (tracker frame, mm).
    pub centre: Vec3,
}

impl DriftBasis {
    /// The basis over times `times` (the calibration poses', any order):
    /// `breaks` (sorted, inside the run) start new segments, each with
    /// `intervals` knot intervals, reaching to the next break (the last to
    /// the run's end). A break whose segment would hold no pose is dropped
    /// (nothing could fit it).
    pub fn new(times: &[f64], breaks: &[f64], intervals: usize, centre: Vec3) -> DriftBasis {
        let (lo, hi) = times.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| (a.min(t), b.max(t)));
        let mut bounds = vec![lo];
        bounds.extend(breaks.iter().copied().filter(|&b| b > lo && b <= hi));
        // a break whose segment holds no pose is dropped (nothing could fit it)
        let holds = |s: f64, next: Option<f64>| times.iter().any(|&t| t >= s && next.is_none_or(|n| t < n));
        let mut k = 1;
        while k < bounds.len() {
            if holds(bounds[k], bounds.get(k + 1).copied()) {
                k += 1;
            } else {
                bounds.remove(k);
            }
        }
        let mut segments = Vec::new();
        let mut first = 0;
        for (k, &s) in bounds.iter().enumerate() {
            let next = bounds.get(k + 1).copied();
            let inside: Vec<f64> = times.iter().copied().filter(|&t| t >= s && next.is_none_or(|n| t < n)).collect();
            // a segment reaches to the next break (a time between its last pose
            // and the break is on its spline), the last one to the run's end
            let e = next.unwrap_or_else(|| inside.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            let seg = Segment { start: s, end: e, intervals: intervals.max(1), first };
            first += seg.intervals + 3;
            segments.push(seg);
        }
        DriftBasis { segments, centre }
    }

    /// Number of basis functions (instances, the first one held at zero).
    pub fn count(&self) -> usize {
        self.segments.last().map_or(0, |s| s.first + s.intervals + 3)
    }

    /// The segment of time `t`: the last whose start is at or before it (the
    /// first for an earlier time).
    fn segment(&self, t: f64) -> &Segment {
        let k = self.segments.iter().rposition(|s| s.start <= t).unwrap_or(0);
        &self.segments[k]
    }

    /// The four basis functions nonzero at `t` (clamped to its segment):
    /// the first one's index and their values (summing to one).
    pub fn at(&self, t: f64) -> (usize, [f64; 4]) {
        let s = self.segment(t);
        let l = s.intervals;
        let span = s.end - s.start;
        // parameter in knot-interval units, clamped to the segment
        let u = if span > 0.0 { ((t - s.start) / span * l as f64).clamp(0.0, l as f64) } else { 0.0 };
        let k = (u.floor() as usize).min(l - 1);
        (s.first + k, cubic_basis(l, k, u))
    }

    /// The six components `(p, ρ)` at `t` from the coefficients `b`
    /// (one per basis function).
    pub fn value(&self, b: &[[f64; 6]], t: f64) -> [f64; 6] {
        let (first, w) = self.at(t);
        let mut d = [0.0; 6];
        for (k, wk) in w.iter().enumerate() {
            for c in 0..6 {
                d[c] += wk * b[first + k][c];
            }
        }
        d
    }
}

/// The nonzero cubic B-spline basis functions of the clamped uniform knot
/// vector with `l` intervals (knots 0,0,0,0,1,…,l−1,l,l,l,l) at `u` in span
/// `k` (0 ≤ k < l): functions k..k+4 (Cox–de Boor, the NURBS Book A2.2).
pub fn cubic_basis(l: usize, k: usize, u: f64) -> [f64; 4] {
    // knot i of the clamped vector
    let knot = |i: isize| -> f64 { (i - 3).clamp(0, l as isize) as f64 };
    let span = k as isize + 3;
    let mut n = [0.0f64; 4];
    let (mut left, mut right) = ([0.0f64; 4], [0.0f64; 4]);
    n[0] = 1.0;
    for j in 1..=3 {
        left[j] = u - knot(span + 1 - j as isize);
        right[j] = knot(span + j as isize) - u;
        let mut saved = 0.0;
        for r in 0..j {
            let den = right[r + 1] + left[j - r];
            let temp = if den != 0.0 { n[r] / den } else { 0.0 };
            n[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        n[j] = saved;
    }
    n
}

/// The rotation `Rz(ρz) Ry(ρy) Rx(ρx)` and its three partial derivatives.
pub fn rotation(rho: &[f64]) -> (Mat3, [Mat3; 3]) {
    let (sx, cx) = rho[0].sin_cos();
    let (sy, cy) = rho[1].sin_cos();
    let (sz, cz) = rho[2].sin_cos();
    let rx = Mat3::new(1.0, 0.0, 0.0, 0.0, cx, -sx, 0.0, sx, cx);
    let ry = Mat3::new(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
    let rz = Mat3::new(cz, -sz, 0.0, sz, cz, 0.0, 0.0, 0.0, 1.0);
    let drx = Mat3::new(0.0, 0.0, 0.0, 0.0, -sx, -cx, 0.0, cx, -sx);
    let dry = Mat3::new(-sy, 0.0, cy, 0.0, 0.0, 0.0, -cy, 0.0, -sy);
    let drz = Mat3::new(-sz, -cz, 0.0, cz, -sz, 0.0, 0.0, 0.0, 0.0);
    (rz * ry * rx, [rz * ry * drx, rz * dry * rx, drz * ry * rx])
}

/// The drifted point `c₀ + R(ρ) (y − c₀) + p` of chain point `y` under
/// the six components `d = (p, ρ)`.
pub fn apply(d: &[f64; 6], centre: &Vec3, y: &Vec3) -> Vec3 {
    let (r, _) = rotation(&d[3..]);
    centre + r * (y - centre) + Vec3::new(d[0], d[1], d[2])
}

/// The drift's basis for `ds` with `intervals` knot intervals per segment:
/// times from [`pose_times`], the centre at the centroid of the measured
/// points (a rotation about it moves them by zero on average, so the
/// rotation and translation coordinates barely correlate, and the
/// translation is the drift at the data).
pub fn fit_for(ds: &super::Dataset, opts: &DriftOptions, intervals: usize) -> DriftFit {
    let times = pose_times(ds);
    let pts: Vec<Vec3> = ds.poses.iter().flat_map(|p| p.points.iter().flatten().map(|pt| pt.pos)).collect();
    let centre = opts.centre.unwrap_or_else(|| pts.iter().sum::<Vec3>() / pts.len().max(1) as f64);
    let breaks = &opts.breaks;
    DriftFit { basis: DriftBasis::new(&times, breaks, intervals, centre), times, stiffness: None }
}

/// `start` with a drift of `intervals` intervals (0: none) at zero.
pub fn with_drift(start: &super::refine::Estimate, ds: &super::Dataset, opts: &DriftOptions, intervals: usize) -> super::refine::Estimate {
    with_drift_stiffness(start, ds, opts, intervals, None)
}

/// [`with_drift`] with the spline's stiffness ([`DriftFit::stiffness`]).
pub fn with_drift_stiffness(
    start: &super::refine::Estimate,
    ds: &super::Dataset,
    opts: &DriftOptions,
    intervals: usize,
    stiffness: Option<f64>,
) -> super::refine::Estimate {
    let mut s = start.clone();
    if intervals == 0 {
        s.drift = None;
        s.drift_coefficients.clear();
    } else {
        let mut fit = fit_for(ds, opts, intervals);
        fit.stiffness = stiffness;
        s.drift_coefficients = vec![[0.0; 6]; fit.basis.count()];
        s.drift = Some(std::sync::Arc::new(fit));
    }
    s
}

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

/// `--drift auto`'s candidates, least flexible first: no drift, then the
/// spline with the most knot intervals the run allows (at most the last of
/// [`AUTO_INTERVALS`], each interval keeping [`MIN_POSES_PER_INTERVAL`]
/// poses) at each stiffness of [`STIFFNESS_GRID`] × `sigma` (the residuals'
/// σ per coordinate without drift), then unpenalised.
pub fn candidates(ds: &super::Dataset, opts: &DriftOptions, sigma: f64) -> Vec<(usize, Option<f64>)> {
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
    ds: &super::Dataset,
    robot: &super::Robot,
    start: &super::refine::Estimate,
    outliers: &[(usize, usize)],
    opts: &DriftOptions,
    ropts: &super::refine::RefineOptions,
    (folds, seed): (usize, u64),
) -> crate::error::Result<(usize, Option<f64>, Vec<(usize, Option<f64>, f64)>)> {
    use rand::seq::SliceRandom;
    use rand::SeedableRng;
    let chain_of = |est: &super::refine::Estimate| crate::kin::Chain {
        joints: est.lines.iter().zip(&robot.joints).map(|(l, k)| crate::kin::Joint { kind: *k, line: *l }).collect(),
    };
    // the residuals' σ per coordinate at the start (no drift), outliers left out
    let (mut ss, mut n) = (0.0, 0usize);
    let chain = chain_of(start);
    for (p, pose) in ds.poses.iter().enumerate() {
        let m = chain.forward(&start.thetas[p]);
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            if outliers.binary_search(&(p, t)).is_ok() {
                continue;
            }
            ss += (start.drifted(p, (m * nalgebra::Point3::from(start.targets[t])).coords) - pt.pos).norm_squared();
            n += 3;
        }
    }
    let sigma = (ss / n.max(1) as f64).sqrt();
    let candidates = candidates(ds, opts, sigma);
    let mut order: Vec<usize> = (0..ds.poses.len()).collect();
    order.shuffle(&mut rand::rngs::ChaCha8Rng::seed_from_u64(seed ^ DRIFT_SEED));
    let ropts = super::refine::RefineOptions { covariance: false, ..ropts.clone() };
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
            let r = super::refine::refine(&train, robot, &s, super::refine::Scope::Chain, &ropts)?;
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
        let (mean, se) = super::terms_nested::clustered_mean(&e, &pose_of);
        scores.push((l, k, mean, se));
    }
    let best = scores.iter().copied().min_by(|a, b| a.2.total_cmp(&b.2)).expect("a candidate");
    let chosen = scores.iter().find(|s| s.2 <= best.2 + best.3.max(0.0)).map_or((best.0, best.1), |s| (s.0, s.1));
    Ok((chosen.0, chosen.1, scores.iter().map(|s| (s.0, s.1, s.2)).collect()))
}

/// Family-wise probability that the break scan reports a step in data
/// without one (Bonferroni over every candidate split of one scan): each
/// split's likelihood-ratio statistic is χ²₆ under no step, and the scan
/// is conservative (neighbouring splits are strongly correlated).
pub const BREAK_ALPHA: f64 = 0.01;

/// Fewest poses on either side of a candidate break (6 rigid-motion
/// coordinates fitted on each side need a spread of points).
pub const MIN_POSES_PER_SIDE: usize = 10;

/// Most breaks `--drift-breaks auto` adds (binary segmentation, one per scan).
pub const MAX_DETECTED_BREAKS: usize = 4;

/// A step of the tracker-to-base transform found in the data
/// (`--drift-breaks auto`, [`detect_breaks`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DetectedBreak {
    /// The time of the first pose after the step (the new segment's start).
    pub time: f64,
    /// The likelihood-ratio statistic of a rigid-motion step there, and the
    /// threshold it passed (χ²₆ at [`BREAK_ALPHA`] / candidates).
    pub statistic: f64,
    pub threshold: f64,
    /// The step's size: translation at the centre (mm) and rotation (rad),
    /// from the fit with every break found ([`detect_breaks`]; the scan's
    /// own linearised estimate when [`scan`] alone made it).
    pub translation: f64,
    pub rotation: f64,
}

/// The survival function of χ² with 6 degrees of freedom (closed form for
/// even degrees: `e^{−x/2} (1 + x/2 + (x/2)²/2)`).
pub fn chi2_6_sf(x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let h = x / 2.0;
    (-h).exp() * (1.0 + h + h * h / 2.0)
}

/// The x with [`chi2_6_sf`]`(x) = p` (0 < p < 1), by bisection.
pub fn chi2_6_isf(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 2000.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_6_sf(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// One point of the scan: its pose's time, where the model puts it
/// (tracker frame, mm) and its residual (measured − predicted, mm).
#[derive(Clone, Copy, Debug)]
pub struct ScanPoint {
    pub time: f64,
    pub y: Vec3,
    pub e: Vec3,
}

/// The best single step of a rigid motion in the residuals: points in time
/// order, each residual modelled on either side of a split as `a + b × (y −
/// c)` (a small motion of the tracker frame: translation a at the centre
/// c, rotation b), separately before and after; the statistic is the drop
/// of the residual sum of squares against one common motion, over σ² (the
/// per-coordinate noise variance), χ²₆ at a fixed split when there is no
/// step. Splits lie between poses of different times with at least
/// [`MIN_POSES_PER_SIDE`] poses on each side; the best is reported when it
/// passes χ²₆'s quantile at [`BREAK_ALPHA`] over the number of splits.
pub fn scan(points: &[ScanPoint], sigma2: f64, centre: &Vec3) -> Option<DetectedBreak> {
    use nalgebra::{Matrix6, Vector6};
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a.time.total_cmp(&b.time));
    let row = |p: &ScanPoint| -> (Matrix6<f64>, Vector6<f64>) {
        // A = [I | −[v]×]: a + b × v
        let v = p.y - centre;
        let mut a = nalgebra::SMatrix::<f64, 3, 6>::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&crate::geom::Mat3::identity());
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-v.cross_matrix()));
        (a.transpose() * a, a.transpose() * p.e)
    };
    let (mut n_tot, mut g_tot) = (Matrix6::zeros(), Vector6::zeros());
    let rows: Vec<(Matrix6<f64>, Vector6<f64>)> = pts.iter().map(row).collect();
    for (n, g) in &rows {
        n_tot += n;
        g_tot += g;
    }
    let fit = |n: &Matrix6<f64>, g: &Vector6<f64>| -> Option<(f64, Vector6<f64>)> {
        let c = n.cholesky()?;
        let x = c.solve(g);
        Some((g.dot(&x), x))
    };
    let (q_tot, _) = fit(&n_tot, &g_tot)?;
    // candidate splits: before the first point of each new time, poses counted by distinct times
    let mut splits = Vec::new();
    let mut poses_before = 0usize;
    for i in 1..pts.len() {
        if pts[i].time != pts[i - 1].time {
            poses_before += 1;
            splits.push((i, poses_before));
        }
    }
    let poses = poses_before + 1;
    let candidates: Vec<(usize, usize)> =
        splits.into_iter().filter(|&(_, b)| b >= MIN_POSES_PER_SIDE && poses - b >= MIN_POSES_PER_SIDE).collect();
    let noise_known = sigma2 > 0.0;
    if candidates.is_empty() || !noise_known {
        return None;
    }
    let threshold = chi2_6_isf(BREAK_ALPHA / candidates.len() as f64);
    let (mut n_a, mut g_a) = (Matrix6::zeros(), Vector6::zeros());
    let mut at = 0;
    let mut best: Option<(f64, usize, Vector6<f64>)> = None;
    for &(i, _) in &candidates {
        while at < i {
            n_a += rows[at].0;
            g_a += rows[at].1;
            at += 1;
        }
        let (n_b, g_b) = (n_tot - n_a, g_tot - g_a);
        let (Some((qa, xa)), Some((qb, xb))) = (fit(&n_a, &g_a), fit(&n_b, &g_b)) else { continue };
        let stat = (qa + qb - q_tot) / sigma2;
        if best.as_ref().is_none_or(|b| stat > b.0) {
            best = Some((stat, i, xb - xa));
        }
    }
    let (statistic, i, jump) = best?;
    (statistic > threshold).then(|| DetectedBreak {
        time: pts[i].time,
        statistic,
        threshold,
        translation: Vec3::new(jump[0], jump[1], jump[2]).norm(),
        rotation: Vec3::new(jump[3], jump[4], jump[5]).norm(),
    })
}

/// The scan's points of a fitted estimate: every kept measured point
/// with its pose's time, where the model (drift included) puts it, and
/// its residual; and the per-coordinate noise variance `Σ‖e‖² / (3N − p)`
/// with p the estimate's coordinates (axes 4 each, targets 3, terms, curve
/// coefficients, drift blocks 6).
pub fn scan_points(
    ds: &super::Dataset,
    robot: &super::Robot,
    est: &super::refine::Estimate,
    outliers: &[(usize, usize)],
) -> (Vec<ScanPoint>, f64) {
    let times = pose_times(ds);
    let chain =
        crate::kin::Chain { joints: est.lines.iter().zip(&robot.joints).map(|(l, k)| crate::kin::Joint { kind: *k, line: *l }).collect() };
    let mut out = Vec::new();
    for (p, pose) in ds.poses.iter().enumerate() {
        let m = chain.forward(&est.thetas[p]);
        for (t, pt) in pose.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            if outliers.contains(&(p, t)) {
                continue;
            }
            let y = est.drifted(p, (m * nalgebra::Point3::from(est.targets[t])).coords);
            out.push(ScanPoint { time: times[p], y, e: pt.pos - y });
        }
    }
    let p = 4 * est.lines.len()
        + 3 * est.targets.len()
        + est.coefficients.len()
        + est.curve_coefficients.len()
        + 6 * est.drift_coefficients.len();
    let m = 3 * out.len();
    let rss: f64 = out.iter().map(|s| s.e.norm_squared()).sum();
    (out, if m > p { rss / (m - p) as f64 } else { f64::NAN })
}

/// `--drift-breaks auto`: steps of the tracker-to-base transform found by
/// binary segmentation: the drift of `intervals` per segment (with the
/// breaks given and found so far) refitted from `start`, its residuals
/// scanned ([`scan`]) and the best step added while one passes the
/// threshold, at most [`MAX_DETECTED_BREAKS`]. Returns the breaks found,
/// in the order found.
pub fn detect_breaks(
    ds: &super::Dataset,
    robot: &super::Robot,
    start: &super::refine::Estimate,
    opts: &DriftOptions,
    ropts: &super::refine::RefineOptions,
    intervals: usize,
) -> crate::error::Result<Vec<DetectedBreak>> {
    let ropts = super::refine::RefineOptions { covariance: false, ..ropts.clone() };
    let mut o = opts.clone();
    let mut found: Vec<DetectedBreak> = Vec::new();
    let last = loop {
        let s = with_drift(start, ds, &o, intervals.max(1));
        let r = super::refine::refine(ds, robot, &s, super::refine::Scope::Chain, &ropts)?;
        if found.len() == MAX_DETECTED_BREAKS {
            break r.estimate;
        }
        let (pts, sigma2) = scan_points(ds, robot, &r.estimate, &r.outliers);
        let centre = s.drift.as_ref().map_or_else(Vec3::zeros, |d| d.basis.centre);
        match scan(&pts, sigma2, &centre) {
            Some(b) if !o.breaks.contains(&b.time) => {
                o.breaks.push(b.time);
                o.breaks.sort_by(f64::total_cmp);
                found.push(b);
            }
            _ => break r.estimate,
        }
    };
    // each step's size from the fit with every break: the new segment's
    // first coefficient less the one before's last (its value at the break)
    if let Some(d) = &last.drift {
        for b in found.iter_mut() {
            let Some(k) = d.basis.segments.iter().position(|g| g.start == b.time).filter(|&k| k > 0) else { continue };
            let (a, z) = (d.basis.segments[k].first, d.basis.segments[k].first - 1);
            let jump: Vec<f64> =
                (0..6).map(|c| physical(last.drift_coefficients[a])[c] - physical(last.drift_coefficients[z])[c]).collect();
            b.translation = Vec3::new(jump[0], jump[1], jump[2]).norm();
            b.rotation = Vec3::new(jump[3], jump[4], jump[5]).norm();
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// χ²₆'s survival function at its tabulated quantiles (0.95: 12.5916,
    /// 0.99: 16.8119, 0.999: 22.4577) and the inverse back.
    #[test]
    fn chi2_6_tail() {
        for (x, p) in [(12.5916, 0.05), (16.8119, 0.01), (22.4577, 0.001)] {
            assert!((chi2_6_sf(x) - p).abs() < 1e-3 * p, "{x}: {}", chi2_6_sf(x));
            assert!((chi2_6_isf(p) - x).abs() < 1e-3, "{p}: {}", chi2_6_isf(p));
        }
        assert_eq!(chi2_6_sf(0.0), 1.0);
    }

    /// A translation step of 0.05 mm after the 60th of 100 poses (3 points
    /// each, noise σ = 0.005 mm written here with a fixed generator) is found
    /// there with its size; the same data without the step pass.
    #[test]
    fn scan_finds_a_step_and_passes_noise() {
        let mut seed = 7u64;
        let mut gauss = || {
            // Box–Muller from a 64-bit LCG
            let mut u = || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let sigma = 0.005;
        let step = Vec3::new(0.03, -0.03, 0.02);
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for p in 0..100 {
            for k in 0..3 {
                let y = Vec3::new(
                    800.0 * (p as f64 * 0.7 + k as f64).sin(),
                    600.0 * (p as f64 * 1.3 - k as f64).cos(),
                    300.0 + 100.0 * k as f64,
                );
                let e = Vec3::new(gauss(), gauss(), gauss()) * sigma;
                without.push(ScanPoint { time: p as f64, y, e });
                with.push(ScanPoint { time: p as f64, y, e: if p >= 60 { e + step } else { e } });
            }
        }
        let b = scan(&with, sigma * sigma, &Vec3::new(0.0, 0.0, 400.0)).expect("the step");
        assert_eq!(b.time, 60.0);
        assert!((b.translation - step.norm()).abs() < 0.005, "{b:?}");
        assert!(scan(&without, sigma * sigma, &Vec3::new(0.0, 0.0, 400.0)).is_none());
    }

    /// The basis sums to one, is nonnegative, and matches the closed form
    /// of the single-interval case (the Bernstein cubics).
    #[test]
    fn basis_partition_of_unity_and_bernstein() {
        for l in [1usize, 2, 5, 9] {
            for s in 0..=100 {
                let u = l as f64 * s as f64 / 100.0;
                let k = (u.floor() as usize).min(l - 1);
                let n = cubic_basis(l, k, u);
                assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-14, "l {l} u {u}: {n:?}");
                assert!(n.iter().all(|v| *v >= -1e-15));
            }
        }
        let u = 0.3f64;
        let b = cubic_basis(1, 0, u);
        let want = [(1.0 - u).powi(3), 3.0 * u * (1.0 - u).powi(2), 3.0 * u * u * (1.0 - u), u.powi(3)];
        for (a, w) in b.iter().zip(want) {
            assert!((a - w).abs() < 1e-15);
        }
        // the uniform interior value at a knot: 1/6, 2/3, 1/6
        let n = cubic_basis(9, 4, 4.0);
        assert!((n[0] - 1.0 / 6.0).abs() < 1e-15 && (n[1] - 2.0 / 3.0).abs() < 1e-15 && (n[2] - 1.0 / 6.0).abs() < 1e-15);
    }

    /// The rotation's partial derivatives against central differences.
    #[test]
    fn rotation_derivatives() {
        let rho = [0.3, -0.2, 0.7];
        let (_, d) = rotation(&rho);
        for k in 0..3 {
            let (mut a, mut b) = (rho, rho);
            a[k] += 1e-6;
            b[k] -= 1e-6;
            let fd = (rotation(&a).0 - rotation(&b).0) / 2e-6;
            assert!((fd - d[k]).norm() < 1e-9, "component {k}");
        }
    }

    /// Segments split at the breaks, each with its own functions; a time is
    /// placed in its own segment, clamped at the ends.
    #[test]
    fn segments_and_clamping() {
        let times: Vec<f64> = (0..100).map(f64::from).collect();
        let b = DriftBasis::new(&times, &[40.0], 2, Vec3::zeros());
        assert_eq!(b.segments.len(), 2);
        assert_eq!(b.count(), 10);
        assert_eq!(b.at(0.0), (0, [1.0, 0.0, 0.0, 0.0]));
        assert_eq!(b.at(40.0).0, 5);
        assert_eq!(b.at(40.0).1[0], 1.0);
        assert_eq!(b.at(1e9).0, 5 + 1);
        assert_eq!(b.at(1e9).1[3], 1.0);
        assert_eq!(b.at(-5.0), (0, [1.0, 0.0, 0.0, 0.0]));
    }
}
