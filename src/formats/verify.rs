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
    /// The errors in units of their predicted 1σ, where the result holds
    /// variance components (docs/formats.md "Variance components").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_ratio: Option<NoiseRatioOut>,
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

/// `calib::variance::NoiseRatio`: the RMS of the errors over their
/// predicted 1σ (the result's variance components; not the calibration's
/// own parameter uncertainty), its points and poses, and its 95 % band
/// were the noise as estimated (χ² of 3 × points degrees of freedom).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct NoiseRatioOut {
    pub rms_error_over_sigma: f64,
    /// The same with the measurement noise alone (the calibration's own
    /// uncertainty left out); absent in files written before it was added.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_only: Option<f64>,
    /// Whether the result's parameter covariance is in `rms_error_over_sigma`.
    #[serde(default)]
    pub with_parameter_covariance: bool,
    pub points: usize,
    pub poses: usize,
    pub band_95: [f64; 2],
    /// Whether a σ in the ratio is the upper bound of one held at its
    /// boundary (the ratio is then conservative: below the band is
    /// expected, only its top judges the σs); absent when false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub upper_bounds: bool,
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
    /// The error as a vector, measured − predicted, in the measurements'
    /// (tracker) frame; absent in files written before it was added.
    #[serde(default)]
    pub after_xyz: Option<[f64; 3]>,
    #[serde(default)]
    pub before_xyz: Option<[f64; 3]>,
    /// A reading of the pose is outside a curve table's calibrated range:
    /// predicted with the table held at the range's nearer end (written only
    /// when true).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub outside_range: bool,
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
        let k = mm_per_unit;
        VerifyPoint {
            pose: &p.pose,
            target: &p.target,
            after: p.after / k,
            before: p.before.map(|b| b / k),
            after_xyz: Some(p.after_xyz.map(|x| x / k)),
            before_xyz: p.before_xyz.map(|b| b.map(|x| x / k)),
            outside_range: p.outside_range,
        }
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
                    VerifyPoint {
                        pose: q.pose.to_string(),
                        target: q.target.to_string(),
                        after: q.after,
                        before: q.before,
                        after_xyz: q.after_xyz,
                        before_xyz: q.before_xyz,
                        outside_range: q.outside_range,
                    }
                })
                .collect(),
            noise_ratio: None,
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

/// A result checked on held-out poses, as `axcal verify` does it (the CLI
/// and the Python module both call [`verify_result`]).
pub struct Checked {
    pub verification: Verification,
    /// Said when the result's `direction` terms meet a file without
    /// `dir1..dirN` columns (the first pose is predicted as before any
    /// motion), and when its `commanded` terms meet one without `c1..cN`.
    pub warnings: Vec<String>,
    /// Errors over their predicted 1σ, where the result holds variance components.
    pub noise_ratio: Option<crate::calib::variance::NoiseRatio>,
}

/// Predicts every point of `ds` by the result `res` for `robot` (its
/// joint-angle terms included, [`crate::formats::ResultFile::model_for`]) and
/// by the registered nominal model; refuses poses outside what prediction
/// accepts and a prediction that is not finite, at the file's line.
pub fn verify_result(res: &crate::formats::ResultFile, robot: &crate::calib::Robot, ds: &crate::calib::Dataset) -> Result<Checked> {
    ds.validate_for_prediction(robot)?;
    let reg = res.registration(robot);
    let model = res.model_for(robot)?;
    let v = crate::calib::verify(&model, reg.as_ref(), ds).map_err(|e| ds.locate(e))?;
    let has_direction =
        model.terms.as_ref().is_some_and(|t| t.set.per_joint.iter().flatten().any(|k| *k == crate::calib::TermKind::Direction));
    let mut warnings = Vec::new();
    if has_direction && ds.approach.is_none() {
        let first = ds
            .poses
            .iter()
            .filter(|p| p.q.is_some())
            .min_by(|a, b| a.time.unwrap_or(f64::NEG_INFINITY).total_cmp(&b.time.unwrap_or(f64::NEG_INFINITY)));
        if let Some(p) = first {
            warnings.push(format!(
                "the direction terms take each joint's approach from this file's measuring order: pose '{}' comes first and is predicted as before any motion (give dir1..dirN columns, -1/0/+1, to state the approach)",
                p.id
            ));
        }
    }
    let has_blend = model.terms.as_ref().is_some_and(|t| t.set.per_joint.iter().flatten().any(|k| *k == crate::calib::TermKind::Commanded));
    if model.drift.is_some() && ds.poses.iter().all(|p| p.time.is_none()) {
        warnings.push(format!(
            "the result models the tracker's drift over its run, but {} has no time (or order) column: every pose is predicted through the transform at the run's end",
            ds.source.display()
        ));
    }
    if !model.latent.is_empty() && ds.commanded.is_none() {
        warnings.push(format!(
            "the result's joint angles are latent (the precision-weighted mean of reading and command), but {} has no commanded columns c1..cN: predicted at the readings",
            ds.source.display()
        ));
    }
    if has_blend && ds.commanded.is_none() {
        warnings.push(format!(
            "the result blends each reading toward its commanded value (commanded terms), but {} has no commanded columns c1..cN: the blend is not applied (predicted at the readings)",
            ds.source.display()
        ));
    }
    if let Some((n, first)) = &v.outside_range {
        warnings.push(format!(
            "{n} pose(s) have a reading outside a curve table's calibrated range (first: {first}): predicted with the table held at the range's nearer end, not extrapolated; those points are flagged outside_range in the verify file"
        ));
    }
    if let Some(p) = v.points.iter().find(|p| !p.after.is_finite() || p.before.is_some_and(|b| !b.is_finite())) {
        let line = ds.poses.iter().find(|q| q.id == p.pose).map(|q| q.line);
        return Err(Error::input(&ds.source, line, format!("the prediction of pose '{}' target '{}' is not finite", p.pose, p.target)));
    }
    let noise_ratio = match res.variance_components() {
        Some(vc) => {
            let errors: Vec<[f64; 3]> = v.points.iter().map(|p| p.after_xyz).collect();
            let factor = match parameter_covariance(res) {
                Some(pc) => match crate::calib::predict_cov::prediction_factor(&model, ds, &pc) {
                    Ok(b) => Some(b),
                    Err(e) => {
                        warnings.push(format!("the calibration's own uncertainty is not in the error/σ ratio: {e}"));
                        None
                    }
                },
                None => {
                    warnings.push(
                        "the result holds no parameter covariance: the error/σ ratio leaves the calibration's own uncertainty out".into(),
                    );
                    None
                }
            };
            if model.curves.as_ref().is_some_and(|c| c.covariance.is_none()) && factor.is_some() {
                warnings.push("the curve tables' uncertainty is not in the error/σ ratio (this result keeps only their band, not their covariance with the geometry: identify again to write it)".into());
            }
            // the latent joint angles' noise at the prediction (per pose); without it
            // the ratio would be mostly that noise (11.8 against 1.09 in tests/latent_cli.rs),
            // so a latent result whose share cannot be formed gets no ratio (review of 0da9055)
            let latent = match res.latent_sigmas().map_err(Error::Options)? {
                s if s.is_empty() => Ok(None),
                s => crate::calib::predict_cov::latent_factor(&model, ds, &s).map(Some),
            };
            // a σ held at its boundary is one the data could not tell from zero, though its
            // true value may be several arcseconds (tests/latent_mc.rs: 3 of 600 command σs
            // of a true 10″ held at ~0.02″): the predicted σ uses its upper bound where the
            // result has one (else the held value, a lower bound), said here
            let mut held: Vec<String> = Vec::new();
            let mut unbounded: Vec<String> = Vec::new();
            if let Some(j) = &res.joint_angles {
                for j in &j.joints {
                    for (at, upper, which) in [
                        (j.reading_at_boundary, j.sigma_reading_upper, "reading σ"),
                        (j.command_at_boundary, j.sigma_command_upper, "command σ"),
                    ] {
                        match (at, upper) {
                            (true, Some(u)) => {
                                held.push(format!("joint {}'s {which} (upper bound {} {})", j.joint, crate::limits::show(u), j.unit))
                            }
                            (true, None) => unbounded.push(format!("joint {}'s {which}", j.joint)),
                            _ => {}
                        }
                    }
                }
            }
            if let Some(v) = &res.variance_components {
                for c in v.components.iter().filter(|c| c.at_boundary) {
                    match c.upper {
                        Some(u) => held.push(format!("the {} σ (upper bound {} {})", c.component, crate::limits::show(u), c.unit)),
                        None => unbounded.push(format!("the {} σ", c.component)),
                    }
                }
            }
            if !held.is_empty() {
                warnings.push(format!(
                    "{} held at the boundary in the fit (the data could not tell it from zero): the predicted σ uses its one-sided 95 % upper bound (it can still fall short where such a hold was rare), so the error/σ ratio is conservative for it",
                    held.join(", ")
                ));
            }
            if !unbounded.is_empty() {
                warnings.push(format!(
                    "{} held at the boundary in the fit (the data could not tell it from zero) and the result has no upper bound of it (written before bounds were, or the fit's statistics gave none): the predicted σ uses the held value, a lower bound, and the error/σ ratio may exceed 1 for it",
                    unbounded.join(", ")
                ));
            }
            let r = match latent {
                Ok(latent) => {
                    crate::calib::variance::noise_ratio_with(&vc?.bounded(), robot, ds, &errors, factor.as_ref(), latent.as_ref())
                }
                Err(e) => {
                    warnings.push(format!("the latent joint angles' noise at these poses cannot be formed ({e}): no error/σ ratio"));
                    return Ok(Checked { verification: v, warnings, noise_ratio: None });
                }
            };
            if r.is_none() {
                warnings.push(
                    "the result's variance components give no positive-definite covariance for these points: no error/σ ratio".into(),
                );
            }
            r.map(|r| crate::calib::variance::NoiseRatio { upper_bounds: !held.is_empty(), ..r })
        }
        None => None,
    };
    Ok(Checked { verification: v, warnings, noise_ratio })
}

/// The result's covariance of its fitted coordinates in internal units (mm,
/// rad; the file's positions are in its length unit), None without one.
pub fn parameter_covariance(res: &crate::formats::ResultFile) -> Option<crate::calib::predict_cov::ParameterCovariance> {
    let i = res.identifiability.as_ref()?;
    if i.parameter_names.is_empty() || i.correlation.len() != i.parameter_names.len() {
        return None;
    }
    let std = res.parameter_std_internal()?;
    let mut pc =
        crate::calib::predict_cov::ParameterCovariance { names: i.parameter_names.clone(), std, correlation: i.correlation.clone() };
    // the curve tables' coefficients, where the file keeps their covariance
    // (checked against the tables and the names where it is read)
    if let Some(cc) = res.curves().ok().flatten().and_then(|c| c.covariance) {
        let n = pc.names.len();
        if cc.leading != n {
            return None;
        }
        for row in &mut pc.correlation {
            row.extend(std::iter::repeat_n(0.0, cc.names.len()));
        }
        for (a, row) in cc.correlation.iter().enumerate() {
            for (k, v) in row[..n].iter().enumerate() {
                pc.correlation[k][n + a] = *v;
            }
        }
        pc.correlation.extend(cc.correlation);
        pc.names.extend(cc.names);
        pc.std.extend(cc.std);
    }
    Some(pc)
}

/// The `worst` largest errors after calibration, largest first (ties in file order).
pub fn worst_points(v: &Verification, worst: usize) -> Vec<&PointCheck> {
    let mut w: Vec<_> = v.points.iter().collect();
    w.sort_by(|x, y| y.after.total_cmp(&x.after));
    w.truncate(worst);
    w
}
