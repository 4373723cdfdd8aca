//! Steps of the tracker-to-base transform found in the data
//! (`--drift-breaks auto`): a likelihood-ratio scan of the residuals over
//! time, by binary segmentation.

use super::*;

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
    crate::calib::chi2::bisect(0.0, 2000.0, 0.0, |x| chi2_6_sf(x) > p)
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
    scan_sides(points, sigma2, centre, MIN_POSES_PER_SIDE)
}

/// [`scan`] with at least `min_side` poses (distinct times) on either side
/// of a split.
pub fn scan_sides(points: &[ScanPoint], sigma2: f64, centre: &Vec3, min_side: usize) -> Option<DetectedBreak> {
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
    let candidates: Vec<(usize, usize)> = splits.into_iter().filter(|&(_, b)| b >= min_side && poses - b >= min_side).collect();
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
    ds: &super::super::Dataset,
    robot: &super::super::Robot,
    est: &super::super::refine::Estimate,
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
    ds: &super::super::Dataset,
    robot: &super::super::Robot,
    start: &super::super::refine::Estimate,
    opts: &DriftOptions,
    ropts: &super::super::refine::RefineOptions,
    intervals: usize,
) -> crate::error::Result<Vec<DetectedBreak>> {
    let ropts = super::super::refine::RefineOptions { covariance: false, ..ropts.clone() };
    let mut o = opts.clone();
    let mut found: Vec<DetectedBreak> = Vec::new();
    let last = loop {
        let s = with_drift(start, ds, &o, intervals.max(1));
        let r = super::super::refine::refine(ds, robot, &s, super::super::refine::Scope::Chain, &ropts)?;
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
}
