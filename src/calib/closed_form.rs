//! Per-sweep closed form (the seed paper, `fit::two_pose`): choosing the
//! targets and the pose pair, unwrapping every pose's angle, fixing the sense.

use super::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::fit::two_pose::{three_point_axis, two_pose_axis, TwoPoseError};
use crate::geom::{signed_angle, wrap_pi, AxisLine, Vec3};
use crate::kin::JointKind;

/// The axis of one sweep at the sweep's own configuration and every pose's
/// joint value relative to the sweep's first pose, in the positive sense of
/// INTERFACE.md (readings increase / first → last).
#[derive(Clone, Debug)]
pub struct SweepFit {
    pub sweep: usize,
    pub kind: JointKind,
    pub line: AxisLine,
    pub values: Vec<f64>,
    /// The closed form's conditioning: chord lengths of the pair used and
    /// sin β (ERRATA eq. 17; direction noise gain ≈ 1/sin β). None for the
    /// one-target circle and for prismatic joints.
    pub conditioning: Option<([f64; 2], f64)>,
}

pub(crate) fn pos(ds: &Dataset, pose: usize, t: usize) -> Option<Vec3> {
    ds.poses[pose].points[t].map(|p| p.pos)
}

/// Largest displacement of any target from its first sighting in the sweep.
pub(crate) fn sweep_spread(ds: &Dataset, si: usize) -> f64 {
    let sw = &ds.sweeps[si];
    let mut spread: f64 = 0.0;
    for t in 0..ds.targets.len() {
        let first = sw.poses.iter().find_map(|&p| pos(ds, p, t));
        if let Some(f) = first {
            for &p in &sw.poses {
                if let Some(x) = pos(ds, p, t) {
                    spread = spread.max((x - f).norm());
                }
            }
        }
    }
    spread
}

/// Angle of every pose of the sweep about `line`, relative to the first pose,
/// by summing wrapped consecutive steps (each under 180°, INTERFACE.md),
/// averaged over the targets seen in both poses of a step (ERRATA eqs. 29-31).
pub(crate) fn unwrapped_angles(ds: &Dataset, si: usize, line: &AxisLine) -> Result<Vec<f64>> {
    let sw = &ds.sweeps[si];
    let mut out = vec![0.0; sw.poses.len()];
    for k in 1..sw.poses.len() {
        let (a, b) = (sw.poses[k - 1], sw.poses[k]);
        let (mut s, mut c) = (0.0, 0.0);
        let mut seen = false;
        for t in 0..ds.targets.len() {
            if let (Some(x0), Some(x1)) = (pos(ds, a, t), pos(ds, b, t)) {
                let r0 = x0 - line.foot(&x0);
                let r1 = x1 - line.foot(&x1);
                let ang = signed_angle(&r0, &r1, &line.dir);
                // weight by radius so a target near the axis does not dominate
                let w = r0.norm() * r1.norm();
                s += w * ang.sin();
                c += w * ang.cos();
                seen = true;
            }
        }
        if !seen {
            return Err(Error::Degenerate(format!(
                "sweep '{}': poses '{}' and '{}' share no target, so the angle between them is unknown",
                sw.label, ds.poses[a].id, ds.poses[b].id
            )));
        }
        out[k] = out[k - 1] + wrap_pi(s.atan2(c));
    }
    Ok(out)
}

/// Linear position of every pose along `dir`, relative to the first pose.
fn linear_positions(ds: &Dataset, si: usize, dir: &Vec3) -> Result<Vec<f64>> {
    let sw = &ds.sweeps[si];
    let mut out = vec![0.0; sw.poses.len()];
    for k in 1..sw.poses.len() {
        let (a, b) = (sw.poses[k - 1], sw.poses[k]);
        let steps: Vec<f64> = (0..ds.targets.len()).filter_map(|t| Some(dir.dot(&(pos(ds, b, t)? - pos(ds, a, t)?)))).collect();
        if steps.is_empty() {
            return Err(Error::Degenerate(format!(
                "sweep '{}': poses '{}' and '{}' share no target",
                sw.label, ds.poses[a].id, ds.poses[b].id
            )));
        }
        out[k] = out[k - 1] + steps.iter().sum::<f64>() / steps.len() as f64;
    }
    Ok(out)
}

fn map_err(ds: &Dataset, si: usize, e: TwoPoseError) -> Error {
    let sw = &ds.sweeps[si];
    match e {
        TwoPoseError::NoMotion { chord } => Error::DegenerateSweep { sweep: sw.label.clone(), joint: sw.joint, spread_mm: chord },
        TwoPoseError::ParallelChords { sin_beta } => Error::ParallelChords { sweep: sw.label.clone(), sin_beta },
        TwoPoseError::Collinear => Error::Degenerate(format!(
            "sweep '{}': the target's positions are collinear, not on a circle (is joint {} prismatic?)",
            sw.label, sw.joint
        )),
    }
}

/// Fixes the sense: with readings, the joint value must grow with the reading;
/// without, the sweep moves positively from its first pose to its last.
fn fix_sense(ds: &Dataset, si: usize, line: &mut AxisLine, values: &mut [f64]) {
    let sw = &ds.sweeps[si];
    let j = sw.joint - 1;
    let flip = match ds.poses[sw.poses[0]].q.as_ref() {
        Some(q0) => {
            let corr: f64 =
                sw.poses.iter().zip(values.iter()).map(|(&p, v)| v * (ds.poses[p].q.as_ref().expect("all or none")[j] - q0[j])).sum();
            corr < 0.0
        }
        None => values.last().copied().unwrap_or(0.0) < 0.0,
    };
    if flip {
        line.dir = -line.dir;
        values.iter_mut().for_each(|v| *v = -*v);
    }
}

/// The pose pair of largest rotation `d = |angles[k] − angles[i]|` within
/// `max_pair`, over `idx` (i before k): the first such pair in the order
/// (i, then k) when several have the same `d` (`(d, i, k)`, None when
/// every pair is beyond), and the smallest `d` beyond `max_pair` (for the
/// error). Every pair: n²/2 of them (80,000 a sweep of 400 poses).
fn widest_pair_all(angles: &[f64], idx: &[usize], max_pair: f64) -> (Option<(f64, usize, usize)>, f64) {
    let mut pair: Option<(f64, usize, usize)> = None;
    let mut smallest_over = f64::INFINITY;
    for (ii, &i) in idx.iter().enumerate() {
        for &k in &idx[ii + 1..] {
            let d = (angles[k] - angles[i]).abs();
            if d <= max_pair {
                if pair.is_none_or(|(b, _, _)| d > b) {
                    pair = Some((d, i, k));
                }
            } else {
                smallest_over = smallest_over.min(d);
            }
        }
    }
    (pair, smallest_over)
}

/// [`widest_pair_all`]'s pair when the angles over `idx` are monotone (a
/// sweep that turns one way, the usual case), in n log n: for each i the
/// rounded `d` grows with k (rounding is monotone, and `x − y = −(y − x)`
/// exactly, so `|·|` changes nothing), so its largest `d` within
/// `max_pair` and the first k reaching it are binary searches; the pairs
/// of the largest `d` over i, the first i. The same pair, bit for bit
/// (tests). None when the angles are not monotone (or not comparable) or
/// no pair is within `max_pair`: the caller then takes [`widest_pair_all`].
fn widest_pair_monotone(angles: &[f64], idx: &[usize], max_pair: f64) -> Option<(f64, usize, usize)> {
    let a: Vec<f64> = idx.iter().map(|&i| angles[i]).collect();
    let up = a.windows(2).all(|w| w[0] <= w[1]);
    if !a.iter().all(|x| x.is_finite()) || (!up && !a.windows(2).all(|w| w[0] >= w[1])) {
        return None;
    }
    let mut pair: Option<(f64, usize, usize)> = None;
    for ii in 0..a.len() {
        let d = |kk: usize| (a[kk] - a[ii]).abs();
        let rest = ii + 1..a.len();
        // positions ii+1.. with d ≤ max_pair come first
        let n_within = partition(rest.clone(), |kk| d(kk) <= max_pair);
        if n_within == 0 {
            continue;
        }
        let best = d(rest.start + n_within - 1);
        let first = rest.start + partition(rest.start..rest.start + n_within, |kk| d(kk) < best);
        if pair.is_none_or(|(b, _, _)| best > b) {
            pair = Some((best, idx[ii], idx[first]));
        }
    }
    pair
}

/// How many of `range` (in order) satisfy `pred`, for a `pred` true on a
/// prefix and false after it (a binary search).
fn partition(range: std::ops::Range<usize>, pred: impl Fn(usize) -> bool) -> usize {
    let (mut lo, mut hi) = (range.start, range.end);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if pred(mid) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo - range.start
}

/// The seed paper's closed form on one sweep. For more than two poses the
/// pair with the largest rotation below 170° is used (first found from
/// consecutive poses); with one target, the circle through three poses.
pub fn closed_form_sweep(ds: &Dataset, robot: &Robot, si: usize) -> Result<SweepFit> {
    let sw = &ds.sweeps[si];
    let kind = robot.joints[sw.joint - 1];
    let spread = sweep_spread(ds, si);
    let min_motion = crate::tol::MIN_MOTION_MM;
    if spread < min_motion {
        return Err(Error::DegenerateSweep { sweep: sw.label.clone(), joint: sw.joint, spread_mm: spread });
    }
    if kind == JointKind::Prismatic {
        let (first, last) = (sw.poses[0], *sw.poses.last().expect("≥3 poses"));
        let d: Vec3 = (0..ds.targets.len()).filter_map(|t| Some(pos(ds, last, t)? - pos(ds, first, t)?)).sum();
        if d.norm() < min_motion {
            return Err(Error::DegenerateSweep { sweep: sw.label.clone(), joint: sw.joint, spread_mm: d.norm() });
        }
        let dir = d.normalize();
        let point = (0..ds.targets.len())
            .find_map(|t| pos(ds, first, t))
            .unwrap_or_else(|| (0..ds.targets.len()).find_map(|t| pos(ds, sw.poses[1], t)).expect("a visible target"));
        let mut line = AxisLine { point, dir };
        let mut values = linear_positions(ds, si, &dir)?;
        fix_sense(ds, si, &mut line, &mut values);
        return Ok(SweepFit { sweep: si, kind, line, values, conditioning: None });
    }

    // Pick the two targets whose chords are least parallel (largest sin β),
    // on the first consecutive pose pair where both are seen and move.
    let nt = ds.targets.len();
    let mut best: Option<(f64, usize, usize)> = None;
    let mut last_err = None;
    for a in 0..nt {
        for b in a + 1..nt {
            let common: Vec<usize> = sw.poses.iter().copied().filter(|&p| pos(ds, p, a).is_some() && pos(ds, p, b).is_some()).collect();
            for w in common.windows(2) {
                let (p0, p1) = (w[0], w[1]);
                match two_pose_axis(
                    &[pos(ds, p0, a).unwrap(), pos(ds, p1, a).unwrap()],
                    &[pos(ds, p0, b).unwrap(), pos(ds, p1, b).unwrap()],
                    min_motion,
                ) {
                    Ok(ax) => {
                        if best.is_none_or(|(s, _, _)| ax.sin_beta > s) {
                            best = Some((ax.sin_beta, a, b));
                        }
                        break;
                    }
                    Err(TwoPoseError::NoMotion { .. }) => continue,
                    Err(e) => {
                        last_err = Some(e);
                        break;
                    }
                }
            }
        }
    }
    let (mut line, pair_targets) = match best {
        Some((_, a, b)) => {
            let common: Vec<usize> = sw.poses.iter().copied().filter(|&p| pos(ds, p, a).is_some() && pos(ds, p, b).is_some()).collect();
            let ax = common
                .windows(2)
                .find_map(|w| {
                    two_pose_axis(
                        &[pos(ds, w[0], a).unwrap(), pos(ds, w[1], a).unwrap()],
                        &[pos(ds, w[0], b).unwrap(), pos(ds, w[1], b).unwrap()],
                        min_motion,
                    )
                    .ok()
                })
                .expect("found above");
            (ax.line, Some((a, b)))
        }
        None => {
            // One usable target: circle through three consecutive poses.
            let t = (0..nt).max_by_key(|&t| sw.poses.iter().filter(|&&p| pos(ds, p, t).is_some()).count()).expect("a target");
            let seen: Vec<usize> = sw.poses.iter().copied().filter(|&p| pos(ds, p, t).is_some()).collect();
            if seen.len() < 3 {
                return Err(last_err
                    .map(|e| map_err(ds, si, e))
                    .unwrap_or_else(|| Error::Degenerate(format!("sweep '{}': no target is seen in 3 poses", sw.label))));
            }
            let l = three_point_axis(&[pos(ds, seen[0], t).unwrap(), pos(ds, seen[1], t).unwrap(), pos(ds, seen[2], t).unwrap()])
                .map_err(|e| map_err(ds, si, last_err.unwrap_or(e)))?;
            (l, None)
        }
    };
    // Refine with the pair of largest rotation below the limit.
    let angles = unwrapped_angles(ds, si, &line)?;
    let max_pair = crate::tol::MAX_PAIR_ANGLE_DEG.to_radians();
    let idx: Vec<usize> = (0..sw.poses.len())
        .filter(|&k| match pair_targets {
            Some((a, b)) => pos(ds, sw.poses[k], a).is_some() && pos(ds, sw.poses[k], b).is_some(),
            None => true,
        })
        .collect();
    let pair = widest_pair_monotone(&angles, &idx, max_pair).or_else(|| widest_pair_all(&angles, &idx, max_pair).0);
    let Some((_, i, k)) = pair else {
        let smallest_over = widest_pair_all(&angles, &idx, max_pair).1;
        return Err(Error::RotationNear180 { sweep: sw.label.clone(), angle_deg: smallest_over.to_degrees() });
    };
    let mut conditioning = None;
    line = match pair_targets {
        Some((a, b)) => {
            let (pi, pk) = (sw.poses[i], sw.poses[k]);
            let (s0, s1) = (pos(ds, pi, a).unwrap(), pos(ds, pk, a).unwrap());
            let (t0, t1) = (pos(ds, pi, b).unwrap(), pos(ds, pk, b).unwrap());
            let ax = two_pose_axis(&[s0, s1], &[t0, t1], min_motion).map_err(|e| map_err(ds, si, e))?;
            conditioning = Some(([(s1 - s0).norm(), (t1 - t0).norm()], ax.sin_beta));
            ax.line
        }
        None => {
            let t = (0..nt).max_by_key(|&t| sw.poses.iter().filter(|&&p| pos(ds, p, t).is_some()).count()).expect("a target");
            let mid = (i + 1..k).filter(|&m| pos(ds, sw.poses[m], t).is_some()).min_by(|&m1, &m2| {
                let h = 0.5 * (angles[i] + angles[k]);
                (angles[m1] - h).abs().total_cmp(&(angles[m2] - h).abs())
            });
            match (mid, pos(ds, sw.poses[i], t), pos(ds, sw.poses[k], t)) {
                (Some(m), Some(x0), Some(x2)) => {
                    three_point_axis(&[x0, pos(ds, sw.poses[m], t).unwrap(), x2]).map_err(|e| map_err(ds, si, e))?
                }
                _ => line,
            }
        }
    };
    let mut values = unwrapped_angles(ds, si, &line)?;
    fix_sense(ds, si, &mut line, &mut values);
    Ok(SweepFit { sweep: si, kind, line, values, conditioning })
}

#[cfg(test)]
mod tests {
    use super::{widest_pair_all, widest_pair_monotone};

    /// The monotone search picks the quadratic loop's pair, bit for bit, on
    /// 3,000 random sweeps turning either way: steps of whole multiples of
    /// 2.5° (many pairs tie on the same rotation, so the first-pair rule is
    /// exercised) or of random size, some past 170° in all (pairs beyond
    /// the limit), a third with every step beyond it (no pair); subsets of poses (idx with
    /// gaps). Non-monotone angles are left to the loop (None).
    #[test]
    fn monotone_search_picks_the_loops_pair() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let max_pair = crate::tol::MAX_PAIR_ANGLE_DEG.to_radians();
        let (mut found, mut none) = (0, 0);
        for case in 0..3000 {
            let n = 2 + (next() % 60) as usize;
            let mut angles = vec![0.0f64];
            for _ in 1..n {
                let step = match case % 3 {
                    0 => (next() % 4) as f64 * 2.5f64.to_radians(),
                    1 => (next() % 1000) as f64 * 1e-3 * 0.3,
                    _ => 3.0 + (next() % 3) as f64,
                };
                angles.push(angles.last().unwrap() + step);
            }
            if case % 2 == 1 {
                angles.iter_mut().for_each(|a| *a = 0.7 - *a);
            }
            let idx: Vec<usize> = (0..n).filter(|_| next() % 5 != 0).collect();
            let fast = widest_pair_monotone(&angles, &idx, max_pair);
            let (all, _) = widest_pair_all(&angles, &idx, max_pair);
            assert_eq!(
                fast.map(|(d, i, k)| (d.to_bits(), i, k)),
                all.map(|(d, i, k)| (d.to_bits(), i, k)),
                "case {case}: {angles:?} {idx:?}"
            );
            if all.is_some() {
                found += 1;
            } else {
                none += 1;
            }
        }
        assert!(found > 1500 && none > 500, "{found} cases with a pair, {none} without");
        // turning back: not monotone, the loop's
        let angles = [0.0, 1.0, 0.5, 2.0];
        assert_eq!(widest_pair_monotone(&angles, &[0, 1, 2, 3], max_pair), None);
        assert_eq!(widest_pair_all(&angles, &[0, 1, 2, 3], max_pair).0, Some((2.0, 0, 3)));
    }
}
