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

mod breaks;
mod steps;
mod stiffness;
pub use breaks::{
    chi2_6_isf, chi2_6_sf, detect_breaks, scan, scan_points, scan_sides, DetectedBreak, ScanPoint, BREAK_ALPHA, MAX_DETECTED_BREAKS,
    MIN_POSES_PER_SIDE,
};
pub(in crate::calib) use steps::step_candidates;
pub use steps::{label, parse_label, step_sizes, with_steps};
pub use stiffness::{candidates, choose_intervals, penalty_triples, CvRow, DriftPenalty, STIFFNESS_GRID};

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
    /// The spline's stiffness K (mm, the fit's coordinates: a rotation as
    /// its arc at [`DRIFT_LEVER_MM`]): a row Δ/K per second difference of
    /// consecutive coefficients within a segment ([`DriftPenalty`]), beside
    /// the measurement rows whitened by their assumed σ, so the effective
    /// prior σ is K·σ̂ (σ̂ the fit's; relative to the noise, as a P-spline's
    /// λ = σ²/τ²); None: unpenalised.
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

/// `--drift auto|N` and `--drift-breaks T1,T2,...` (or `auto` among them:
/// find steps in the data) checked; and whether to find steps. `none` is
/// the caller's ([`crate::calib::IdentifyOptions::set_drift`]).
pub fn parse_options(spec: Option<&str>, breaks: Option<&str>) -> Result<(Option<DriftOptions>, bool), String> {
    let Some(spec) = spec.map(str::trim) else { return Ok((None, false)) };
    let intervals = match spec {
        "auto" => None,
        n => match n.parse::<usize>() {
            Ok(k) if (1..=MAX_INTERVALS).contains(&k) => Some(k),
            _ => return Err(format!("--drift '{n}': use auto, none or a number of knot intervals in 1..{MAX_INTERVALS}")),
        },
    };
    let mut b = Vec::new();
    let mut detect = false;
    for x in breaks.unwrap_or("").split(',').map(str::trim).filter(|x| !x.is_empty()) {
        if x == "auto" {
            detect = true;
            continue;
        }
        match x.parse::<f64>() {
            Ok(v) if v.is_finite() => b.push(v),
            _ => return Err(format!("--drift-breaks: '{x}' is not a finite number")),
        }
    }
    if b.windows(2).any(|w| w[1] <= w[0]) {
        return Err("--drift-breaks: the times must increase".into());
    }
    Ok((Some(DriftOptions { intervals, breaks: b, centre: None }), detect))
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

#[cfg(test)]
mod tests {
    use super::*;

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
