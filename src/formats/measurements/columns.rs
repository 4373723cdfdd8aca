//! The measurement file's columns, found from the header, and one row read
//! through them.

use crate::calib::Robot;
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::limits;
use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;

/// Where each column is (header names are case-insensitive, in any order).
pub(super) struct Columns {
    /// Fields a row must have.
    pub(super) count: usize,
    pub(super) pose: usize,
    pub(super) joint: usize,
    pub(super) target: usize,
    pub(super) xyz: [usize; 3],
    /// Row σ (an empty cell: the tracker's model).
    pub(super) sigma: Option<usize>,
    pub(super) sweep: Option<usize>,
    /// Measurement order (the "direction" term): a `time` or an `order`
    /// column, and its name.
    pub(super) time: Option<(usize, &'static str)>,
    /// Joint readings q1..qN: all or none.
    pub(super) q: Vec<usize>,
    /// "qK" and "column 'qK'" of every reading column, formatted once per file.
    pub(super) q_names: Vec<(String, String)>,
    /// Approach directions dir1..dirN (the `direction` term at prediction):
    /// all or none, each −1, 0 or +1.
    pub(super) dir: Vec<usize>,
    pub(super) dir_names: Vec<(String, String)>,
    /// Commanded joint values c1..cN (the `commanded` term): all or none,
    /// beside the readings.
    pub(super) cmd: Vec<usize>,
    pub(super) cmd_names: Vec<(String, String)>,
}

impl Columns {
    /// Reads the header (line `hline`) for a robot of `n` joints.
    pub(super) fn of(header: &[Cow<str>], hline: usize, n: usize, path: &Path) -> Result<Columns> {
        let err = |msg: String| Error::input(path, Some(hline), msg);
        let mut col: HashMap<String, usize> = HashMap::new();
        for (i, name) in header.iter().map(|f| f.trim()).enumerate() {
            let key = name.to_ascii_lowercase();
            if key.is_empty() {
                continue;
            }
            if col.insert(key.clone(), i).is_some() {
                return Err(err(format!("column '{name}' appears twice in the header")));
            }
        }
        for req in ["pose", "joint", "target", "x", "y", "z"] {
            if !col.contains_key(req) {
                return Err(err(format!("missing column '{req}' (header must name pose, joint, target, x, y, z)")));
            }
        }
        let q = numbered(&col, "q", n, "joint readings").map_err(err)?;
        let dir = numbered(&col, "dir", n, "approach directions").map_err(err)?;
        let cmd = numbered(&col, "c", n, "commanded joint values").map_err(err)?;
        if !cmd.is_empty() && q.is_empty() {
            return Err(err(format!("columns c1..c{n} (commanded joint values) need the readings q1..q{n} beside them")));
        }
        let idx = |k: &str| col.get(k).copied();
        let time = match (idx("time"), idx("order")) {
            (Some(_), Some(_)) => return Err(err("columns 'time' and 'order' both give the measurement order: keep one".into())),
            (t, o) => t.map(|c| (c, "time")).or(o.map(|c| (c, "order"))),
        };
        let names = |prefix: &str, count: usize| -> Vec<(String, String)> {
            (1..=count).map(|k| (format!("{prefix}{k}"), format!("column '{prefix}{k}'"))).collect()
        };
        Ok(Columns {
            count: header.len(),
            pose: col["pose"],
            joint: col["joint"],
            target: col["target"],
            xyz: [col["x"], col["y"], col["z"]],
            sigma: idx("sigma"),
            sweep: idx("sweep"),
            time,
            q_names: names("q", q.len()),
            dir_names: names("dir", dir.len()),
            cmd_names: names("c", cmd.len()),
            q,
            dir,
            cmd,
        })
    }
}

/// The columns `{prefix}1..{prefix}N` in joint order: all of them or none
/// (`Err` is the message: a number beyond the robot's joints, or one missing).
fn numbered(col: &HashMap<String, usize>, prefix: &str, n: usize, what: &str) -> std::result::Result<Vec<usize>, String> {
    let given: Vec<usize> = col.keys().filter_map(|k| k.strip_prefix(prefix).and_then(|d| d.parse::<usize>().ok())).collect();
    if given.is_empty() {
        return Ok(vec![]);
    }
    if let Some(bad) = given.iter().find(|&&k| k < 1 || k > n) {
        return Err(format!("column '{prefix}{bad}': the robot has {n} joints ({prefix}1..{prefix}{n})"));
    }
    (1..=n)
        .map(|k| {
            col.get(&format!("{prefix}{k}"))
                .copied()
                .ok_or_else(|| format!("missing column '{prefix}{k}': {what} are all ({prefix}1..{prefix}{n}) or none"))
        })
        .collect()
}

/// One row, checked alone (numbers finite and in range, the joint known);
/// lengths still in the file's unit, joint readings as written.
pub(super) struct Row<'r> {
    pub(super) pose: &'r str,
    pub(super) joint: usize,
    pub(super) target: &'r str,
    pub(super) pos: Vec3,
    pub(super) sigma: Option<f64>,
    /// `None` for a free pose (joint 0).
    pub(super) sweep: Option<&'r str>,
    pub(super) time: Option<f64>,
    pub(super) dir: Vec<f64>,
    /// Commanded values as written (empty without c columns).
    pub(super) cmd: Vec<f64>,
    pub(super) q: Option<Vec<f64>>,
}

impl<'r> Row<'r> {
    pub(super) fn read(
        rec: &'r [Cow<'r, str>],
        line: usize,
        cols: &Columns,
        robot: &Robot,
        joint_labels: &'r [String],
        path: &Path,
    ) -> Result<Row<'r>> {
        let err = |msg: String| Error::input(path, Some(line), msg);
        let n = robot.joints.len();
        let s = robot.length_unit.to_mm();
        if rec.len() != cols.count {
            return Err(err(format!("{} fields, but the header has {}", rec.len(), cols.count)));
        }
        let cell = |c: usize| rec.get(c).map_or("", |f| f.trim());
        let field = |c: usize, name: &str| -> Result<&'r str> {
            let f = rec.get(c).map_or("", |f| f.trim());
            if f.is_empty() {
                Err(err(format!("column '{name}' is empty")))
            } else {
                Ok(f)
            }
        };
        let number = |c: usize, name: &str| -> Result<f64> {
            let f = field(c, name)?;
            match f.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(err(format!("column '{name}': {} is not a finite number", crate::error::quote(f)))),
                Err(_) => Err(err(format!("column '{name}': {} is not a number", crate::error::quote(f)))),
            }
        };
        let pose = field(cols.pose, "pose")?;
        let jtxt = field(cols.joint, "joint")?;
        let joint: usize = match jtxt.parse::<usize>() {
            Ok(j) if j <= n => j,
            Ok(j) => return Err(err(format!("column 'joint': joint {j} does not exist (the robot has {n} joints; 0 = free pose)"))),
            Err(_) => {
                return Err(err(format!(
                    "column 'joint': {} is not a joint number (1..{n}, or 0 for a free pose)",
                    crate::error::quote(jtxt)
                )))
            }
        };
        let target = field(cols.target, "target")?;
        // `what` is the message's "column 'x'", spelled out: no string is formatted per value.
        let coord = |c: usize, name: &str, what: &str| -> Result<f64> {
            let v = number(c, name)?;
            limits::check_length(v * s, v, what).map_err(err)
        };
        let [cx, cy, cz] = cols.xyz;
        let pos = Vec3::new(coord(cx, "x", "column 'x'")?, coord(cy, "y", "column 'y'")?, coord(cz, "z", "column 'z'")?);
        let sigma = match cols.sigma {
            Some(c) if !cell(c).is_empty() => {
                let v = number(c, "sigma")?;
                Some(limits::check_sigma(v * s, v, "column 'sigma'").map_err(err)?)
            }
            _ => None,
        };
        let sweep = if joint == 0 {
            None
        } else {
            Some(match cols.sweep.map(cell) {
                Some(l) if !l.is_empty() => l,
                _ => joint_labels[joint].as_str(),
            })
        };
        let time = match cols.time {
            Some((c, name)) => Some(number(c, name)?),
            None => None,
        };
        let mut dir = Vec::with_capacity(cols.dir.len());
        for (&c, (name, what)) in cols.dir.iter().zip(&cols.dir_names) {
            let v = number(c, name)?;
            if v != -1.0 && v != 0.0 && v != 1.0 {
                return Err(err(format!("{what}: {v} is not an approach direction (-1, 0 before any motion, or +1)")));
            }
            dir.push(v);
        }
        let mut cmd = Vec::with_capacity(cols.cmd.len());
        for (k, (&c, (name, what))) in cols.cmd.iter().zip(&cols.cmd_names).enumerate() {
            let v = number(c, name)?;
            cmd.push(limits::check_joint_value(robot.joints[k], v, s, what).map_err(err)?);
        }
        let q = if cols.q.is_empty() {
            None
        } else {
            let mut q = Vec::with_capacity(n);
            for (k, (&c, (name, what))) in cols.q.iter().zip(&cols.q_names).enumerate() {
                let v = number(c, name)?;
                q.push(limits::check_joint_value(robot.joints[k], v, s, what).map_err(err)?);
            }
            Some(q)
        };
        Ok(Row { pose, joint, target, pos, sigma, sweep, time, dir, cmd, q })
    }
}
