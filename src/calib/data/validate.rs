//! The rules a [`Dataset`] obeys, once, each failure at `FILE:LINE`: for
//! every use ([`Dataset::validate`]: rows, consistency with the robot,
//! limits, sweeps, units, target separation), for a fit
//! ([`Dataset::validate_for_fit`]) and for a prediction
//! ([`Dataset::validate_for_prediction`]); [`Dataset::locate`] places the
//! pipeline's own errors at a sweep's line.

use super::{Dataset, Robot, Sweep};
use crate::error::{quote, Error, Result};
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::limits;

impl Dataset {
    fn err(&self, line: usize, msg: String) -> Error {
        Error::input(&self.source, (line > 0).then_some(line), msg)
    }

    /// The rules every dataset obeys, whatever it is used for (FILE:LINE on
    /// failure): rows after the header; poses and points consistent with the
    /// robot and the target list; every coordinate, σ and reading inside
    /// [`crate::limits`]; every sweep at least 3 poses, consecutive poses
    /// sharing a target, its targets moving; free poses with readings; no two
    /// targets closer than a reflector's diameter.
    pub fn validate(&self, robot: &Robot) -> Result<()> {
        let n = robot.joints.len();
        let nt = self.targets.len();
        if self.poses.is_empty() {
            return Err(self.err(self.header_line, "no data rows after the header".into()));
        }
        for (pi, p) in self.poses.iter().enumerate() {
            if p.points.len() != nt || p.joint > n {
                return Err(self
                    .err(p.line, format!("pose {}: joint {} of {n}, {} points for {nt} targets", quote(&p.id), p.joint, p.points.len())));
            }
            if !p.points.iter().any(|x| x.is_some()) {
                return Err(self.err(p.line, format!("pose {} has no measured point", quote(&p.id))));
            }
            if let Some(c) = &self.commanded {
                match (c.get(pi), self.has_readings) {
                    (Some(c), true) if c.len() == n && c.iter().all(|v| v.is_finite()) => {}
                    (_, false) => {
                        return Err(self.err(
                            p.line,
                            format!("pose {}: commanded values c1..c{n} need the readings q1..q{n} beside them", quote(&p.id)),
                        ))
                    }
                    _ => return Err(self.err(p.line, format!("pose {}: commanded values are all c1..c{n} (finite) or none", quote(&p.id)))),
                }
            }
            match (&p.q, self.has_readings) {
                (Some(q), true) if q.len() == n => {
                    if let Some(k) = q.iter().position(|v| !v.is_finite()) {
                        return Err(self.err(p.line, format!("pose {}: q{} is not a usable joint value", quote(&p.id), k + 1)));
                    }
                }
                (None, false) => {}
                _ => return Err(self.err(p.line, format!("pose {}: joint readings are all q1..q{n} or none, for every row", quote(&p.id)))),
            }
            if p.joint == 0 && !self.has_readings {
                return Err(
                    self.err(p.line, format!("pose {} is a free pose (joint 0), which needs joint readings q1..q{n}", quote(&p.id)))
                );
            }
            for pt in p.points.iter().flatten() {
                let line = if pt.line > 0 { pt.line } else { p.line };
                for v in pt.pos.iter() {
                    limits::check_length(*v, *v, "a coordinate (mm)").map_err(|m| self.err(line, m))?;
                }
                if let Some(sg) = pt.sigma {
                    limits::check_sigma(sg, sg, "sigma (mm)").map_err(|m| self.err(line, m))?;
                }
            }
        }
        self.check_length_unit(robot)?;
        for sw in &self.sweeps {
            if sw.poses.len() < 3 {
                return Err(self.err(
                    sw.line,
                    format!("sweep {} (joint {}) has {} poses; a sweep needs at least 3", quote(&sw.label), sw.joint, sw.poses.len()),
                ));
            }
            for w in sw.poses.windows(2) {
                let (a, b) = (&self.poses[w[0]], &self.poses[w[1]]);
                if !a.points.iter().zip(&b.points).any(|(x, y)| x.is_some() && y.is_some()) {
                    return Err(self.err(
                        b.line,
                        format!(
                            "sweep {}: poses {} (line {}) and {} share no target, so the motion between them is unknown",
                            quote(&sw.label),
                            quote(&a.id),
                            a.line,
                            quote(&b.id)
                        ),
                    ));
                }
            }
            if let (true, Some(k)) = (self.has_readings, sw.joint.checked_sub(1)) {
                // The swept joint's reading must change: a sweep whose
                // targets move while its joint's reading stays put gives a
                // rotation with no angle (an infinite condition number).
                let q: Vec<f64> = sw.poses.iter().filter_map(|&p| self.poses[p].q.as_ref().and_then(|q| q.get(k).copied())).collect();
                if q.len() == sw.poses.len() && q.iter().all(|v| *v == q[0]) {
                    return Err(self.err(
                        self.poses[sw.poses[1]].line,
                        format!(
                            "sweep {} (joint {}): the reading q{} is the same in every pose of the sweep, so the sweep does not move its joint",
                            quote(&sw.label),
                            sw.joint,
                            sw.joint
                        ),
                    ));
                }
            }
            let spread = self.sweep_spread(sw);
            if spread < crate::tol::MIN_MOTION_MM {
                return Err(self.err(
                    sw.line,
                    format!(
                        "sweep {}: the targets move at most {spread:.3e} mm, too little to define joint {}'s axis (did the joint move?)",
                        quote(&sw.label),
                        sw.joint
                    ),
                ));
            }
        }
        self.check_target_separation()?;
        Ok(())
    }

    /// The points' extent (bounding-box diagonal, mm) against the nominal
    /// reach (the sum of the links' lengths sqrt(a² + d²), mm): a file in
    /// metres read as millimetres (or the reverse) is refused before any fit,
    /// naming `--length-unit` (without a nominal model: no check). Bounds in
    /// [`limits::UNIT_REACH_FACTOR_SMALL`] and [`limits::UNIT_REACH_FACTOR_LARGE`].
    pub fn check_length_unit(&self, robot: &Robot) -> Result<()> {
        let Some(nominal) = robot.nominal.as_ref() else { return Ok(()) };
        let reach: f64 = nominal.iter().map(|r| r.a.hypot(r.d)).sum();
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        for pt in self.poses.iter().flat_map(|p| p.points.iter().flatten()) {
            lo = lo.inf(&pt.pos);
            hi = hi.sup(&pt.pos);
        }
        let extent = (hi - lo).norm();
        // (two or more points that coincide exactly, extent 0, are "small":
        // named below as coinciding; one point spans nothing and is no unit's sign)
        let several = self.poses.iter().flat_map(|p| p.points.iter().flatten()).nth(1).is_some();
        if !(reach > 0.0 && extent.is_finite() && (extent > 0.0 || several)) {
            return Ok(());
        }
        let (unit, per_mm) = (robot.length_unit.name(), 1.0 / robot.length_unit.to_mm());
        let show = |mm: f64| sig4(mm * per_mm);
        let line = self.header_line.max(1);
        let small = extent * limits::UNIT_REACH_FACTOR_SMALL < reach;
        if small || extent > limits::UNIT_REACH_FACTOR_LARGE * reach {
            // The other unit (×1000 or ÷1000) must explain the span: within the
            // factors of the reach, and no wider than a tracker measures (points
            // within its range span at most twice it). Else the reach is wrong:
            // the robot file that states it is named (a length of 1e5 mm was
            // blamed on the measurements as a unit mistake).
            let other = if small { extent * 1e3 } else { extent * 1e-3 };
            if small && other * limits::UNIT_REACH_FACTOR_SMALL < reach {
                // Too small even in metres: the points span nothing a robot of
                // any reach within limits::MAX_REACH_MM sweeps (under 1.6 mm
                // at most): they coincide, and the measurement file is named,
                // not the robot file's reach (session 17's review).
                return Err(self.err(
                    line,
                    format!(
                        "the points span {:.2e} {unit}, nothing near the nominal reach of {} {unit} in millimetres or metres: do they coincide (one position measured throughout, a target that never moved)?",
                        extent * per_mm,
                        show(reach)
                    ),
                ));
            }
            let explains = other * limits::UNIT_REACH_FACTOR_SMALL >= reach
                && other <= limits::UNIT_REACH_FACTOR_LARGE * reach
                && other <= 2.0 * limits::MAX_REACH_MM;
            if let (false, Some((file, at, what))) = (explains, &robot.nominal_at) {
                return Err(Error::input(
                    file,
                    *at,
                    format!(
                        "{what}: the nominal reach is {} {unit}, but the points of {} span {} {unit}, and no length unit of theirs explains it (read in {} they would span {} {unit}{}): is a length of this model mistyped or in the wrong unit?",
                        show(reach),
                        self.source.display(),
                        show(extent),
                        if small { "metres" } else { "millimetres" },
                        show(other),
                        if other > 2.0 * limits::MAX_REACH_MM { ", beyond any tracker's range: limits::MAX_REACH_MM" } else { "" }
                    ),
                ));
            }
        }
        if small {
            return Err(self.err(
                line,
                format!(
                    "the points span {} {unit} but the nominal reach is {} {unit}: is the file in metres? use `--length-unit m`",
                    show(extent),
                    show(reach)
                ),
            ));
        }
        if extent > limits::UNIT_REACH_FACTOR_LARGE * reach {
            return Err(self.err(
                line,
                format!(
                    "the points span {} {unit} but the nominal reach is {} {unit}: is the file in millimetres? use `--length-unit mm`",
                    show(extent),
                    show(reach)
                ),
            ));
        }
        Ok(())
    }

    /// Joint readings in radians read as degrees: every revolute reading
    /// within ±2π "degrees" while a sweep turns a revolute joint. A calibration's
    /// sweeps turn a joint by tens of degrees (a sweep of a few degrees
    /// determines no axis), and a reading in radians never exceeds 2π (one
    /// turn) on a joint without multi-turn range. The importer calls this
    /// unless `--angle-unit` was given (then the user said which it is).
    pub fn check_angle_unit(&self, robot: &Robot) -> Result<()> {
        if !self.has_readings {
            return Ok(());
        }
        // Internal values are radians: a reading r read as degrees is r·π/180.
        let bound = std::f64::consts::TAU.to_radians() * (1.0 + 1e-9);
        let mut largest: Option<(f64, usize)> = None;
        let mut moved = false;
        for (k, kind) in robot.joints.iter().enumerate() {
            if *kind != JointKind::Revolute {
                continue;
            }
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for p in &self.poses {
                let Some(v) = p.q.as_ref().map(|q| q[k]) else { continue };
                if v.abs() > bound {
                    return Ok(());
                }
                lo = lo.min(v);
                hi = hi.max(v);
                if largest.is_none_or(|(l, _)| v.abs() > l) {
                    largest = Some((v.abs(), p.line));
                }
            }
            // A sweep of this joint that turns it (free poses alone say nothing).
            moved |= hi > lo && self.sweeps_of(k + 1).next().is_some();
        }
        match largest {
            Some((l, line)) if moved => Err(self.err(
                line,
                format!(
                    "every revolute joint reading lies within ±6.28 (largest {}): are they radians? use `--angle-unit rad` (or `--angle-unit deg` if they are degrees)",
                    sig4(l.to_degrees())
                ),
            )),
            _ => Ok(()),
        }
    }

    /// Largest displacement of any target from its first sighting in a sweep (mm).
    pub fn sweep_spread(&self, sw: &Sweep) -> f64 {
        let mut spread: f64 = 0.0;
        for t in 0..self.targets.len() {
            let mut first = None;
            for &p in &sw.poses {
                if let Some(x) = self.poses[p].points[t] {
                    let f = *first.get_or_insert(x.pos);
                    spread = spread.max((x.pos - f).norm());
                }
            }
        }
        spread
    }

    /// Two targets are one reflector (or a target listed under two names)
    /// when their median distance over the poses that see both is below
    /// [`limits::MIN_TARGET_SEPARATION_MM`]: their data then carry the same
    /// point twice, and a fit would read noise as geometry.
    fn check_target_separation(&self) -> Result<()> {
        let nt = self.targets.len();
        for a in 0..nt {
            for b in a + 1..nt {
                // (distance, line, pose order): the median is the element a
                // stable sort by distance puts in the middle; selecting it by
                // (distance, pose order), a total order, finds the same one
                // without sorting (a sort was most of this check's time).
                let mut d: Vec<(f64, usize, usize)> = self
                    .poses
                    .iter()
                    .enumerate()
                    .filter_map(|(k, p)| Some(((p.points[a]?.pos - p.points[b]?.pos).norm(), p.points[b]?.line.max(p.line), k)))
                    .collect();
                if d.is_empty() {
                    continue;
                }
                let mid = d.len() / 2;
                let (med, line, _) = *d.select_nth_unstable_by(mid, |x, y| x.0.total_cmp(&y.0).then(x.2.cmp(&y.2))).1;
                if med < limits::MIN_TARGET_SEPARATION_MM {
                    return Err(self.err(
                        line,
                        format!(
                            "targets {} and {} are {med:.3} mm apart (median over {} poses): two reflectors cannot be closer than {} mm; is one target listed under two names?",
                            quote(&self.targets[a]),
                            quote(&self.targets[b]),
                            d.len(),
                            limits::MIN_TARGET_SEPARATION_MM
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// What an identification needs beyond [`Dataset::validate`]:
    /// `sweep_per_joint` for the sweep-based estimators (closed form, circle,
    /// and the chain without readings); free poses need a `[[nominal]]`
    /// model or a sweep of every joint to seed from; registering the nominal
    /// model needs 3 poses.
    pub fn validate_for_fit(&self, robot: &Robot, sweep_per_joint: bool, estimator: &str) -> Result<()> {
        let n = robot.joints.len();
        let all_swept = (1..=n).all(|j| self.sweeps_of(j).next().is_some());
        if let Some(free) = self.poses.iter().find(|p| p.joint == 0) {
            if robot.nominal.is_none() && !all_swept {
                return Err(self.err(
                    free.line,
                    format!(
                        "pose {} is a free pose, but the robot file has no [[nominal]] model and not every joint has a sweep to seed from",
                        quote(&free.id)
                    ),
                ));
            }
        }
        if !self.has_readings || sweep_per_joint {
            if let Some(j) = (1..=n).find(|&j| self.sweeps_of(j).next().is_none()) {
                return Err(self.err(
                    self.header_line,
                    if self.has_readings {
                        format!("joint {j} has no sweep: the {estimator} estimator needs one per joint (free poses need --method chain)")
                    } else {
                        format!("joint {j} has no sweep and the data has no joint readings: nothing about joint {j} can be identified (every joint needs a sweep)")
                    },
                ));
            }
            for (t, name) in self.targets.iter().enumerate() {
                let in_sweep = self.sweeps.iter().any(|sw| sw.poses.iter().any(|&p| self.poses[p].points[t].is_some()));
                if !in_sweep {
                    let line = self.poses.iter().find_map(|p| p.points[t].map(|x| x.line)).unwrap_or(self.header_line);
                    return Err(self.err(
                        line,
                        format!(
                            "target {} is seen in no sweep pose, so its position on the robot is unknown to the {estimator} estimator",
                            quote(name)
                        ),
                    ));
                }
            }
        }
        if !all_swept && self.has_readings {
            let with_points = self.poses.iter().filter(|p| p.points.iter().any(|x| x.is_some())).count();
            if with_points < 3 {
                return Err(self.err(
                    self.header_line,
                    format!("{with_points} poses: registering the nominal model to seed the chain needs at least 3"),
                ));
            }
        }
        Ok(())
    }

    /// What predicting the points (`verify`) needs: joint readings. Free
    /// poses need no `[[nominal]]` model here: nothing is seeded or fitted.
    pub fn validate_for_prediction(&self, robot: &Robot) -> Result<()> {
        if !self.has_readings {
            return Err(self.err(self.header_line, format!("verification poses need joint readings q1..q{}", robot.joints.len())));
        }
        Ok(())
    }

    /// The sweep (index into `sweeps`) an error of the pipeline names, if any.
    pub fn sweep_named(&self, e: &Error) -> Option<usize> {
        let sweep_of = |label: &str| self.sweeps.iter().position(|s| s.label == label);
        match e {
            Error::DegenerateSweep { sweep, .. } | Error::ParallelChords { sweep, .. } | Error::RotationNear180 { sweep, .. } => {
                sweep_of(sweep)
            }
            // "sweep 'S' …", or an estimator's "chain: sweep 'S' …"
            Error::Degenerate(m) | Error::Unidentifiable(m) => m
                .strip_prefix("sweep '")
                .or_else(|| m.split_once(": sweep '").filter(|(who, _)| !who.contains(' ')).map(|(_, r)| r))
                .and_then(|r| r.split_once('\''))
                .and_then(|(l, _)| sweep_of(l)),
            _ => None,
        }
    }

    /// Places an error of the pipeline in this dataset's file: at the line of
    /// the sweep it names, else the file alone. A sweep a joint log made
    /// ([`Dataset::sweeps_from`]) is placed at the log's line of its first
    /// pose, the points file named in the message: the log decides which
    /// poses the sweep holds (and their readings), the points file where
    /// they were.
    pub fn locate(&self, e: Error) -> Error {
        let sweep = self.sweep_named(&e);
        match (sweep, &self.sweeps_from) {
            (Some(k), Some(log)) if !matches!(e, Error::Input { .. } | Error::Options(_) | Error::Io { .. }) => {
                let sw = &self.sweeps[k];
                let name = self.source.file_name().map_or_else(|| self.source.display().to_string(), |n| n.to_string_lossy().into_owned());
                Error::input(
                    &log.path,
                    log.lines.get(k).copied().filter(|l| *l > 0),
                    format!(
                        "{e} (the sweep as this joint log makes it, its poses' joint{}; their points at {} line {})",
                        if log.readings { " and readings" } else { "" },
                        quote(&name),
                        sw.line
                    ),
                )
            }
            _ => e.located(&self.source, sweep.map(|k| self.sweeps[k].line)),
        }
    }
}

/// A length or angle for a message: four significant figures at most.
fn sig4(x: f64) -> String {
    let a = x.abs();
    let decimals = if a >= 1000.0 {
        0
    } else if a >= 100.0 {
        1
    } else if a >= 10.0 {
        2
    } else {
        3
    };
    format!("{x:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two names for one reflector are refused at the median pose's line,
    /// the one a stable sort by distance puts in the middle, also when every
    /// distance ties (3 mm exactly here: the pose order decides).
    #[test]
    fn target_separation_names_the_median_line() {
        let dir = std::env::temp_dir().join(format!("axcal-sep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rp = dir.join("r.toml");
        std::fs::write(&rp, "joints = [\"R\"]\n").unwrap();
        let robot = crate::formats::read_robot(&rp).unwrap();
        let xy = [(100.0, 0.0), (0.0, 100.0), (-100.0, 0.0), (0.0, -100.0), (64.0, 64.0)];
        // Rows: pose k's A on line 2 + 2k, its B on 3 + 2k (the line named).
        // All gaps 3 mm: the tie's middle is pose 2 (line 7); gaps 3, 1, 4, 2,
        // 0.5 sort as 0.5, 1, 2, 3, 4: the middle, 2 mm, is pose 3 (line 9).
        for (gap, want) in [([3.0; 5], 7), ([3.0, 1.0, 4.0, 2.0, 0.5], 9)] {
            let mut t = String::from("pose,joint,target,x,y,z\n");
            for (k, (x, y)) in xy.iter().enumerate() {
                t += &format!("p{k},1,A,{x},{y},0\np{k},1,B,{},{y},0\n", x + gap[k]);
            }
            match crate::formats::parse_measurements(&t, &dir.join("m.csv"), &robot) {
                Err(Error::Input { line, msg, .. }) => {
                    assert_eq!(line, Some(want), "{msg}");
                    assert!(msg.contains("apart"), "{msg}");
                }
                other => panic!("{other:?}"),
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
