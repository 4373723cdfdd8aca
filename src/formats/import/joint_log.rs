//! A controller joint log joined to the points by pose id (`--poses`).

use super::delimited::sniff_delimiter;
use super::{number, ImportOptions, Rec};
use crate::calib::Robot;
use crate::error::{Error, Result};
use crate::io::text::read_text;
use std::collections::HashMap;
use std::path::Path;

/// A joint log row: joint, sweep, readings, line.
type LogRow = (String, Option<String>, Option<Vec<f64>>, usize);

/// What a joint log gave the records: a refusal about these fields names
/// the log, at the pose's line there (campaign seed 15: a mutated log was
/// blamed on the points file's line).
pub(super) struct LogSource {
    pub(super) path: std::path::PathBuf,
    /// The log has q1..qN (the records' readings are the log's).
    pub(super) readings: bool,
    /// The log has a sweep column.
    pub(super) sweeps: bool,
}

/// Joins a controller joint log (delimited, header with pose, joint,
/// optional sweep, optional q1..qN; same delimiter/decimal options) to the
/// points by pose id. Every point's pose must be in the log; log rows
/// without points are ignored.
pub(super) fn join_log(points: &Path, recs: &mut [Rec], log: &Path, robot: &Robot, o: &ImportOptions) -> Result<LogSource> {
    let n = robot.joints.len();
    let text = read_text(log)?;
    let lo = ImportOptions { columns: vec![], poses: None, ..o.clone() };
    let hl = text.lines().find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#')).unwrap_or("");
    let delim = o.delimiter.unwrap_or_else(|| sniff_delimiter(hl));
    let mut rdr =
        csv::ReaderBuilder::new().has_headers(false).delimiter(delim).comment(Some(b'#')).flexible(true).from_reader(text.as_bytes());
    let mut lines = crate::io::CsvLines::new(&text);
    let mut header = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut header) {
            Ok(false) => return Err(Error::input(log, Some(1), "empty joint log: expected a header pose,joint[,sweep][,q1..qN]")),
            Err(e) => return Err(Error::input(log, e.position().map(|p| lines.line(p)), format!("CSV: {e}"))),
            Ok(true) if header.iter().all(|f| f.trim().is_empty()) => continue,
            Ok(true) => break,
        }
    }
    let hline = header.position().map_or(1, |p| lines.line(p));
    let names: Vec<String> = header.iter().map(|h| h.trim().to_ascii_lowercase()).collect();
    let col = |k: &str| names.iter().position(|h| h == k);
    let (cp, cj) = (
        col("pose").ok_or_else(|| Error::input(log, Some(hline), "joint log: missing column 'pose'"))?,
        col("joint").ok_or_else(|| Error::input(log, Some(hline), "joint log: missing column 'joint'"))?,
    );
    let cs = col("sweep");
    let cq: Vec<Option<usize>> = (1..=n).map(|k| col(&format!("q{k}"))).collect();
    let has_q = cq.iter().all(|c| c.is_some());
    if !has_q && cq.iter().any(|c| c.is_some()) {
        return Err(Error::input(log, Some(hline), format!("joint log: readings are all of q1..q{n} or none")));
    }
    let mut by_pose: HashMap<String, LogRow> = HashMap::new();
    let mut rec = csv::StringRecord::new();
    while rdr.read_record(&mut rec).map_err(|e| Error::input(log, e.position().map(|p| lines.line(p)), format!("CSV: {e}")))? {
        let line = rec.position().map_or(0, |p| lines.line(p));
        if rec.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        if rec.len() != names.len() {
            return Err(Error::input(log, Some(line), format!("{} fields, but the header has {}", rec.len(), names.len())));
        }
        let g = |i: usize| rec.get(i).unwrap_or("").trim().to_string();
        let q = if has_q {
            Some(
                cq.iter()
                    .enumerate()
                    .map(|(k, c)| number(log, line, &format!("column 'q{}'", k + 1), &g(c.expect("all")), lo.decimal_comma))
                    .collect::<Result<Vec<_>>>()?,
            )
        } else {
            None
        };
        let pose = g(cp);
        if let Some(prev) = by_pose.get(&pose) {
            return Err(Error::input(log, Some(line), format!("pose '{pose}' is logged twice (first on line {})", prev.3)));
        }
        by_pose.insert(pose, (g(cj), cs.map(g).filter(|s| !s.is_empty()), q, line));
    }
    for r in recs.iter_mut() {
        let (j, s, q, line) = by_pose
            .get(&r.pose)
            .ok_or_else(|| Error::input(points, Some(r.line), format!("pose '{}' is not in the joint log {}", r.pose, log.display())))?;
        r.joint = Some(j.clone());
        if s.is_some() {
            r.sweep = s.clone();
        }
        if q.is_some() {
            r.q = q.clone();
        }
        r.log_line = Some(*line);
    }
    Ok(LogSource { path: log.to_path_buf(), readings: has_q, sweeps: cs.is_some() })
}
