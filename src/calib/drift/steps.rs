//! Steps of the drift as candidates of `--terms auto`'s default drift
//! (issue #21 item 4; docs/theory.md §9): at each step of the forward
//! selection the residuals of the current fit (its linearisation, the
//! points the selection sees) are scanned for a rigid-motion step in time
//! ([`super::scan_sides`]) within each segment of the model's drift; the
//! best one that passes the scan's threshold (χ²₆ at [`super::BREAK_ALPHA`]
//! over the segment's splits) is offered as a drift with that break added,
//! at every admissible interval count, scored by the same cross-validation
//! as the smooth drift (`terms_extra::drift_scores`). It joins only by the
//! selection's own rules (a fall of the CV error above twice its standard
//! error; beside a smooth drift offered at the same step, a fall beyond it
//! by more than the paired standard error), and the whole selection, the
//! scan included, is scored on held-out poses by the nested
//! cross-validation, which keeps the geometric model unless it gains more
//! than its standard error. One break per selection step (binary
//! segmentation), at most [`super::MAX_DETECTED_BREAKS`].

use super::*;
use crate::calib::terms_cv::{Folds, Linear};
use crate::calib::terms_extra::{drift_scores, ExtraScore};

/// The step candidates of one selection step: the break found (its time,
/// statistic and threshold; its size is the fit's, [`step_sizes`]) and
/// the drift with it at each admissible interval count.
pub(in crate::calib) struct StepCandidates {
    pub found: DetectedBreak,
    pub scores: Vec<ExtraScore>,
}

/// `opts` with `steps` among its breaks (sorted, each once).
pub fn with_steps(opts: &DriftOptions, steps: &[f64]) -> DriftOptions {
    let mut o = opts.clone();
    o.breaks.extend(steps.iter().copied().filter(|t| !opts.breaks.contains(t)));
    o.breaks.sort_by(f64::total_cmp);
    o
}

/// A drift's item of a model label: `drift:L`, and `+step@T` per step
/// found by the selection (`drift:1+step@203`).
pub fn label(intervals: usize, steps: &[f64]) -> String {
    let mut s = format!("drift:{intervals}");
    for t in steps {
        s.push_str(&format!("+step@{t}"));
    }
    s
}

/// [`label`] read back: the intervals and the steps' times (None: not a drift item).
pub fn parse_label(item: &str) -> Option<(usize, Vec<f64>)> {
    let mut parts = item.strip_prefix("drift:")?.split('+');
    let l = parts.next()?.trim().parse::<usize>().ok().filter(|&l| l >= 1)?;
    let mut steps = Vec::new();
    for p in parts {
        let t = p.trim().strip_prefix("step@")?.parse::<f64>().ok().filter(|t| t.is_finite())?;
        steps.push(t);
    }
    steps.windows(2).all(|w| w[0] < w[1]).then_some((l, steps))
}

/// The step candidates at the linearisation `lin` (model columns `cols`,
/// folds `f`) of a fit whose drift (`opts`, the user's or the default's)
/// has the selection's breaks `steps` so far; None when no split of any
/// segment passes the scan's threshold. Each side of a new break keeps
/// [`MIN_POSES_PER_INTERVAL`] poses, and an interval count is offered only
/// where every segment keeps as many per interval.
pub(in crate::calib) fn step_candidates(
    lin: &Linear,
    f: &Folds,
    cols: &[usize],
    ds: &crate::calib::Dataset,
    opts: &DriftOptions,
    steps: &[f64],
) -> Option<StepCandidates> {
    let times = pose_times(ds);
    let have = with_steps(opts, steps);
    let centre = fit_for(ds, &have, 1).basis.centre;
    let pts: Vec<ScanPoint> = (0..lin.e.len())
        .map(|i| ScanPoint { time: times[lin.pose[i]], y: lin.y[i], e: -Vec3::new(lin.e[i][0], lin.e[i][1], lin.e[i][2]) })
        .collect();
    let m = 3 * pts.len();
    if m <= cols.len() {
        return None;
    }
    let sigma2 = pts.iter().map(|p| p.e.norm_squared()).sum::<f64>() / (m - cols.len()) as f64;
    // each segment between the breaks so far scanned on its own (binary segmentation)
    let mut bounds: Vec<f64> = have.breaks.clone();
    bounds.insert(0, f64::NEG_INFINITY);
    bounds.push(f64::INFINITY);
    let mut best: Option<DetectedBreak> = None;
    for w in bounds.windows(2) {
        let inside: Vec<ScanPoint> = pts.iter().copied().filter(|p| p.time >= w[0] && p.time < w[1]).collect();
        if let Some(b) = scan_sides(&inside, sigma2, &centre, MIN_POSES_PER_INTERVAL) {
            if best.as_ref().is_none_or(|x| b.statistic > x.statistic) {
                best = Some(b);
            }
        }
    }
    let found = best?;
    let mut breaks = have.breaks.clone();
    breaks.push(found.time);
    breaks.sort_by(f64::total_cmp);
    let o = DriftOptions { breaks: breaks.clone(), ..opts.clone() };
    // the fewest poses of a segment (poses with a measured point the selection sees)
    let mut seen: Vec<f64> = lin.pose.iter().map(|&p| times[p]).collect();
    seen.sort_by(f64::total_cmp);
    seen.dedup();
    let mut edges = breaks.clone();
    edges.push(f64::INFINITY);
    let mut lo = f64::NEG_INFINITY;
    let mut fewest = usize::MAX;
    for &hi in &edges {
        fewest = fewest.min(seen.iter().filter(|&&t| t >= lo && t < hi).count());
        lo = hi;
    }
    let scores: Vec<ExtraScore> =
        drift_scores(lin, f, cols, ds, &o).into_iter().filter(|s| fewest >= s.intervals * MIN_POSES_PER_INTERVAL).collect();
    (!scores.is_empty()).then_some(StepCandidates { found, scores })
}

/// The size of each step of a fitted drift at its break `times` (a
/// segment's start): the new segment's first coefficient less the one
/// before's last, as (translation mm, rotation rad); None for a time that
/// starts no segment.
pub fn step_sizes(basis: &DriftBasis, coefficients: &[[f64; 6]], times: &[f64]) -> Vec<Option<(f64, f64)>> {
    times
        .iter()
        .map(|&t| {
            let k = basis.segments.iter().position(|g| g.start == t).filter(|&k| k > 0)?;
            let (a, z) = (basis.segments[k].first, basis.segments[k].first - 1);
            let (ca, cz) = (physical(*coefficients.get(a)?), physical(*coefficients.get(z)?));
            let j: Vec<f64> = (0..6).map(|c| ca[c] - cz[c]).collect();
            Some((Vec3::new(j[0], j[1], j[2]).norm(), Vec3::new(j[3], j[4], j[5]).norm()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The label round-trips, and what is not one is refused.
    #[test]
    fn label_round_trip() {
        assert_eq!(label(4, &[]), "drift:4");
        assert_eq!(label(1, &[203.0, 340.5]), "drift:1+step@203+step@340.5");
        assert_eq!(parse_label("drift:1+step@203+step@340.5"), Some((1, vec![203.0, 340.5])));
        assert_eq!(parse_label("drift:8"), Some((8, vec![])));
        for bad in ["drift:0", "drift:x", "drift:1+step@", "drift:1+stp@3", "drift:1+step@5+step@4", "drift:1+step@inf", "curve:2"] {
            assert_eq!(parse_label(bad), None, "{bad}");
        }
    }

    /// The breaks merge sorted, each once.
    #[test]
    fn steps_merge_into_the_breaks() {
        let o = DriftOptions { breaks: vec![50.0], ..Default::default() };
        assert_eq!(with_steps(&o, &[80.0, 20.0, 50.0]).breaks, vec![20.0, 50.0, 80.0]);
    }
}
