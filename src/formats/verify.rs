//! The verification file: written by `axcal verify --out`, read back by
//! `axcal report --verify`, both through [`VerifyFile`] (fields in the
//! order of the file's keys; serde_json keeps that order).
//!
//! The writer streams its `points` (1.6M in a 250 MB file are never held as
//! a second copy, issue #25 item 12): it serialises a
//! `VerifyFile<StreamedPoints>` whose points are formed one at a time from
//! the verification; the reader fills the default `VerifyFile` (points in a
//! `Vec`). The same struct, so the bytes one writes are the file the other
//! reads (tests/verify.rs checks a written file re-serialises byte for byte).

use crate::calib::{ErrorStats, PointCheck, Verification};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole file. `P` is the points' container: `Vec<VerifyPoint>` when
/// read, [`StreamedPoints`] when written.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct VerifyFile<P = Vec<VerifyPoint>> {
    /// The robot file's length unit; every length below is in it.
    pub length_unit: String,
    /// Statistics of the calibrated model's point errors.
    pub after: VerifyStats,
    /// The same for the registered nominal model (null without one).
    pub before: Option<VerifyStats>,
    /// Per target (in the order the verification gives them).
    pub per_target: Vec<VerifyTarget>,
    /// The worst points after calibration, largest first (`--worst`).
    pub worst: Vec<VerifyPoint>,
    /// Every point, in the measurement file's order.
    pub points: P,
}

/// Error statistics over a set of points (lengths in `length_unit`).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct VerifyStats {
    pub count: usize,
    pub mean: f64,
    pub rms: f64,
    pub p95: f64,
    pub max: f64,
}

/// One target's statistics.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct VerifyTarget {
    pub target: String,
    pub after: VerifyStats,
    pub before: Option<VerifyStats>,
}

/// One point's error after (and before) calibration. `S` is the string
/// type: `String` when read, `&str` borrowed from the verification when
/// streamed out.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct VerifyPoint<S = String> {
    pub pose: S,
    pub target: S,
    pub after: f64,
    pub before: Option<f64>,
}

impl VerifyStats {
    /// `s` (in mm) in the unit of `mm_per_unit` mm.
    pub fn of(s: &ErrorStats, mm_per_unit: f64) -> Self {
        let k = mm_per_unit;
        VerifyStats { count: s.count, mean: s.mean / k, rms: s.rms / k, p95: s.p95 / k, max: s.max / k }
    }
}

impl<'a> VerifyPoint<&'a str> {
    /// `p` (in mm) in the unit of `mm_per_unit` mm, borrowing its names.
    pub fn of(p: &'a PointCheck, mm_per_unit: f64) -> Self {
        VerifyPoint { pose: &p.pose, target: &p.target, after: p.after / mm_per_unit, before: p.before.map(|b| b / mm_per_unit) }
    }
}

/// The points of a verification, serialised one at a time (never built
/// as a whole).
pub struct StreamedPoints<'a> {
    points: &'a [PointCheck],
    mm_per_unit: f64,
}

impl Serialize for StreamedPoints<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.points.len()))?;
        for p in self.points {
            seq.serialize_element(&VerifyPoint::of(p, self.mm_per_unit))?;
        }
        seq.end()
    }
}

impl<'a> VerifyFile<StreamedPoints<'a>> {
    /// The file of `v` (lengths in mm) in unit `unit` of `mm_per_unit` mm,
    /// with `worst` (largest first) as its worst list.
    pub fn of(v: &'a Verification, unit: &str, mm_per_unit: f64, worst: &[&PointCheck]) -> Self {
        let k = mm_per_unit;
        VerifyFile {
            length_unit: unit.to_string(),
            after: VerifyStats::of(&v.after, k),
            before: v.before.as_ref().map(|b| VerifyStats::of(b, k)),
            per_target: v
                .per_target
                .iter()
                .map(|(n, a, b)| VerifyTarget {
                    target: n.clone(),
                    after: VerifyStats::of(a, k),
                    before: b.as_ref().map(|b| VerifyStats::of(b, k)),
                })
                .collect(),
            worst: worst
                .iter()
                .map(|p| {
                    let q = VerifyPoint::of(p, k);
                    VerifyPoint { pose: q.pose.to_string(), target: q.target.to_string(), after: q.after, before: q.before }
                })
                .collect(),
            points: StreamedPoints { points: &v.points, mm_per_unit: k },
        }
    }
}

/// Parses a verification file's text (`path` names it in errors: FILE:LINE
/// from the JSON parser, a missing or mistyped key included).
pub fn parse_verify(text: &str, path: &Path) -> Result<VerifyFile> {
    serde_json::from_str::<VerifyFile>(text).map_err(|e| {
        let hint = if e.is_data() { " (write it with axcal verify --out)" } else { "" };
        Error::input(path, Some(e.line()), format!("verification JSON: {e}{hint}"))
    })
}
