//! The importers' records through the one native validation: written as
//! the native CSV, parsed by [`parse_measurements`], every line a message or
//! the dataset names mapped back to the source file's.

use super::joint_log::LogSource;
use super::Rec;
use crate::calib::{Dataset, Robot, SweepsFrom};
use crate::error::{Error, Result};
use crate::formats::measurements::parse_measurements;
use std::fmt::Write as _;
use std::path::Path;

/// Whether a refusal of the native validation is about a field the joint
/// log gave (the joint, and the sweep and readings when the log has them).
fn about_log(msg: &str, log: &LogSource) -> bool {
    msg.starts_with("column 'joint'")
        || (log.sweeps && msg.starts_with("column 'sweep'"))
        || (log.readings && (msg.starts_with("column 'q") || msg.contains("the reading q")))
}

/// The native validation over the records, lines mapped back; a refusal
/// about what the joint log gave names the log at the pose's line there.
pub(super) fn validate(path: &Path, robot: &Robot, recs: &[Rec], log: Option<&LogSource>) -> Result<Dataset> {
    let n = robot.joints.len();
    let has_q = recs.iter().any(|r| r.q.is_some());
    if let Some(r) = recs.iter().find(|r| r.q.is_some() != has_q) {
        return Err(Error::input(path, Some(r.line), "joint readings are given for some poses but not this one: all or none"));
    }
    if let Some(r) = recs.iter().find(|r| r.joint.is_none()) {
        return Err(Error::input(
            path,
            Some(r.line),
            format!("pose '{}': no joint number (give a joint column, or a joint log with --poses)", r.pose),
        ));
    }
    let mut t = String::from("pose,joint,sweep,target,x,y,z,sigma");
    if has_q {
        for k in 1..=n {
            let _ = write!(t, ",q{k}");
        }
    }
    t.push('\n');
    let mut lines = vec![0usize, 1]; // canonical line → source line (1-based; 0 unused)
    let clean = |s: &str| -> String { s.replace([',', '"', '\n', '\r'], "_") };
    for r in recs {
        let _ = write!(
            t,
            "{},{},{},{},{:?},{:?},{:?},{}",
            clean(&r.pose),
            clean(r.joint.as_deref().unwrap_or("")),
            clean(r.sweep.as_deref().unwrap_or("")),
            clean(&r.target),
            r.xyz[0],
            r.xyz[1],
            r.xyz[2],
            r.sigma.map_or(String::new(), |s| format!("{s:?}"))
        );
        if let Some(q) = &r.q {
            for v in q {
                let _ = write!(t, ",{v:?}");
            }
        }
        t.push('\n');
        lines.push(r.line);
    }
    let map = |l: usize| lines.get(l).copied().unwrap_or(l);
    // the record of a canonical line (the header is line 1)
    let rec_of = |l: usize| l.checked_sub(2).and_then(|i| recs.get(i));
    let mut ds = parse_measurements(&t, path, robot).map_err(|e| match e {
        Error::Input { line: Some(l), msg, .. }
            if log.is_some_and(|g| about_log(&msg, g)) && rec_of(l).and_then(|r| r.log_line).is_some() =>
        {
            let log = log.expect("checked");
            Error::Input { file: log.path.clone(), line: rec_of(l).and_then(|r| r.log_line), msg: remap_lines(&msg, &map) }
        }
        Error::Input { file, line, msg } => Error::Input {
            file,
            line: line.map(|l| if l <= 1 { recs.first().map_or(1, |r| r.line) } else { map(l) }),
            msg: remap_lines(&msg, &map),
        },
        other => other,
    })?;
    // Messages name other lines as "line N" of the canonical text: map those too.
    for p in ds.poses.iter_mut() {
        p.line = map(p.line);
        for pt in p.points.iter_mut().flatten() {
            pt.line = map(pt.line);
        }
    }
    for s in ds.sweeps.iter_mut() {
        s.line = map(s.line);
    }
    if let Some(log) = log {
        // the log made the sweeps: a sweep's refusal names it, at its first pose's line there
        let log_line = |l: usize| recs.iter().find(|r| r.line == l).and_then(|r| r.log_line).unwrap_or(0);
        let lines = ds.sweeps.iter().map(|s| s.poses.first().map_or(0, |&p| log_line(ds.poses[p].line))).collect();
        ds.sweeps_from = Some(SweepsFrom { path: log.path.clone(), lines, readings: log.readings });
    }
    Ok(ds)
}

/// "line N" in a message of the native validation, N mapped to the source line.
fn remap_lines(msg: &str, map: &dyn Fn(usize) -> usize) -> String {
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg;
    while let Some(i) = rest.find("line ") {
        out.push_str(&rest[..i + 5]);
        rest = &rest[i + 5..];
        let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
        if digits > 0 {
            let n: usize = rest[..digits].parse().unwrap_or(0);
            let _ = write!(out, "{}", map(n));
            rest = &rest[digits..];
        }
    }
    out.push_str(rest);
    out
}
