//! The dataset grown row by row: targets, poses and sweeps found or added,
//! later rows of a pose checked against its first.

use super::columns::Row;
use crate::calib::{Point, Pose, Robot, Sweep};
use crate::error::{quote, Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// The dataset as it grows row by row, with the indexes that find a row's
/// target, pose and sweep.
#[derive(Default)]
pub(super) struct Builder {
    pub(super) targets: Vec<String>,
    pub(super) target_idx: HashMap<String, usize>,
    pub(super) poses: Vec<Pose>,
    pub(super) pose_idx: HashMap<String, usize>,
    /// Per pose, as its first row gave them: sweep label and raw readings.
    pub(super) pose_meta: Vec<(Option<String>, Option<Vec<f64>>)>,
    pub(super) sweeps: Vec<Sweep>,
    pub(super) sweep_idx: HashMap<String, usize>,
    /// Per pose, its approach directions (empty without dir columns).
    pub(super) approach: Vec<Vec<f64>>,
    /// Per pose, its commanded values (mm, rad, coupled) and as written
    /// (both empty without c columns).
    pub(super) commanded: Vec<Vec<f64>>,
    pub(super) commanded_raw: Vec<Vec<f64>>,
}

impl Builder {
    /// Places a row: its target and pose found or added, its point stored
    /// (a pose's target twice is refused).
    pub(super) fn add(&mut self, row: Row, line: usize, robot: &Robot, path: &Path) -> Result<()> {
        let ti = self.target(row.target);
        let (pose, target, pos, sigma) = (row.pose, row.target, row.pos, row.sigma);
        let pi = self.pose(row, line, robot, path)?;
        if let Some(prev) = &self.poses[pi].points[ti] {
            return Err(Error::input(
                path,
                Some(line),
                format!("pose {} has target {} twice (first on line {})", quote(pose), quote(target), prev.line),
            ));
        }
        self.poses[pi].points[ti] = Some(Point { pos, sigma, line });
        Ok(())
    }

    /// The target's index, added (a column in every pose) when new.
    fn target(&mut self, target: &str) -> usize {
        // Few targets: a scan beats hashing.
        let found =
            if self.targets.len() <= 8 { self.targets.iter().position(|t| t == target) } else { self.target_idx.get(target).copied() };
        match found {
            Some(ti) => ti,
            None => {
                self.targets.push(target.to_string());
                self.target_idx.insert(target.to_string(), self.targets.len() - 1);
                for p in self.poses.iter_mut() {
                    p.points.push(None);
                }
                self.targets.len() - 1
            }
        }
    }

    /// The row's pose: a known one (its joint, sweep, readings and
    /// directions must agree with its first row) or a new one.
    fn pose(&mut self, row: Row, line: usize, robot: &Robot, path: &Path) -> Result<usize> {
        // A pose's rows are usually adjacent: the previous row's pose is tried before the map.
        let known = match self.poses.last() {
            Some(p) if p.id == row.pose => Some(self.poses.len() - 1),
            _ => self.pose_idx.get(row.pose).copied(),
        };
        match known {
            Some(pi) => self.same_pose(pi, &row).map_err(|m| Error::input(path, Some(line), m)).map(|()| pi),
            None => self.new_pose(row, line, robot, path),
        }
    }

    /// A later row of pose `pi` agrees with its first (`Err` is the message).
    fn same_pose(&self, pi: usize, row: &Row) -> std::result::Result<(), String> {
        let (ps, pq) = &self.pose_meta[pi];
        let (pose, joint, first) = (row.pose, row.joint, self.poses[pi].line);
        let pj = self.poses[pi].joint;
        if pj != joint {
            return Err(format!("pose {} has joint {joint} here but joint {pj} on line {first}", quote(pose)));
        }
        if ps.as_deref() != row.sweep {
            return Err(format!(
                "pose {} has sweep {} here but {} on line {first}",
                quote(pose),
                quote(row.sweep.unwrap_or("")),
                quote(ps.as_deref().unwrap_or(""))
            ));
        }
        if let (Some(a), Some(b)) = (pq, &row.q) {
            if let Some(k) = (0..a.len()).find(|&k| a[k] != b[k]) {
                return Err(format!("pose {} has q{} = {} here but {} on line {first}", quote(pose), k + 1, b[k], a[k]));
            }
        }
        // Every pose has commanded values when the file has c columns.
        let cmd = &row.cmd;
        if let Some(k) = (0..cmd.len()).find(|&k| self.commanded_raw[pi][k] != cmd[k]) {
            return Err(format!("pose {} has c{} = {} here but {} on line {first}", quote(pose), k + 1, cmd[k], self.commanded_raw[pi][k]));
        }
        let (before, dir) = (&self.approach[pi], &row.dir);
        if let Some(k) = (0..dir.len()).find(|&k| before[k] != dir[k]) {
            return Err(format!("pose {} has dir{} = {} here but {} on line {first}", quote(pose), k + 1, dir[k], before[k]));
        }
        Ok(())
    }

    /// A pose first seen on this row (its sweep found or added).
    fn new_pose(&mut self, row: Row, line: usize, robot: &Robot, path: &Path) -> Result<usize> {
        let sweep = match row.sweep {
            None => None,
            Some(l) => Some(self.sweep(l, row.joint, line).map_err(|m| Error::input(path, Some(line), m))?),
        };
        let s = robot.length_unit.to_mm();
        let q = row.q.as_ref().map(|raw| {
            let internal: Vec<f64> = raw.iter().zip(&robot.joints).map(|(v, k)| k.value_from_file(*v, s)).collect();
            robot.apply_coupling(&internal)
        });
        let points = vec![None; self.targets.len()];
        self.poses.push(Pose { id: row.pose.to_string(), joint: row.joint, sweep, q, points, line, time: row.time });
        self.approach.push(row.dir);
        if !row.cmd.is_empty() {
            let internal: Vec<f64> = row.cmd.iter().zip(&robot.joints).map(|(v, k)| k.value_from_file(*v, s)).collect();
            self.commanded.push(robot.apply_coupling(&internal));
            self.commanded_raw.push(row.cmd);
        }
        self.pose_meta.push((row.sweep.map(str::to_string), row.q));
        self.pose_idx.insert(row.pose.to_string(), self.poses.len() - 1);
        if let Some(si) = sweep {
            self.sweeps[si].poses.push(self.poses.len() - 1);
        }
        Ok(self.poses.len() - 1)
    }

    /// Sweep `label`'s index, added when new; a sweep moves one joint.
    fn sweep(&mut self, label: &str, joint: usize, line: usize) -> std::result::Result<usize, String> {
        match self.sweep_idx.get(label) {
            Some(&si) => {
                let w = &self.sweeps[si];
                if w.joint != joint {
                    return Err(format!("sweep {} moves joint {} (line {}), not joint {joint}", quote(label), w.joint, w.line));
                }
                Ok(si)
            }
            None => {
                self.sweeps.push(Sweep { label: label.to_string(), joint, poses: vec![], line });
                self.sweep_idx.insert(label.to_string(), self.sweeps.len() - 1);
                Ok(self.sweeps.len() - 1)
            }
        }
    }
}
