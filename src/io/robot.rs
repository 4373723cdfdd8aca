//! Robot file (TOML, INTERFACE.md "Robot file").

use super::text::{line_of_offset, read_text};
use crate::calib::{Coupling, JointLimit, LengthUnit, Robot, TrackerModel};
use crate::error::{Error, Result};
use crate::kin::{DhRow, JointKind};
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    name: Option<String>,
    length_unit: Option<String>,
    joints: Vec<String>,
    home_q: Option<Vec<f64>>,
    tracker: Option<RawTracker>,
    coupling: Option<Vec<RawCoupling>>,
    nominal: Option<Vec<RawDh>>,
    limits: Option<Vec<RawLimit>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimit {
    joint: usize,
    min: f64,
    max: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTracker {
    sigma_range: f64,
    sigma_angle_urad: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCoupling {
    joint: usize,
    with: usize,
    factor: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDh {
    theta: f64,
    d: f64,
    a: f64,
    alpha: f64,
    beta: Option<f64>,
}

/// First line whose text starts with `key` (for errors the TOML parser did not place).
fn key_line(text: &str, key: &str) -> Option<usize> {
    text.lines().position(|l| l.trim_start().starts_with(key)).map(|i| i + 1)
}

/// Reads and checks a robot file.
///
/// ```
/// let dir = std::env::temp_dir().join("axcal-doc-robot");
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("r.toml");
/// std::fs::write(&p, "joints = [\"R\", \"P\"]\nlength_unit = \"m\"\nhome_q = [90.0, 0.5]\n").unwrap();
/// let r = axcal::io::read_robot(&p).unwrap();
/// assert!((r.home_q[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// assert_eq!(r.home_q[1], 500.0); // mm inside
/// ```
pub fn read_robot(path: &Path) -> Result<Robot> {
    parse_robot(&read_text(path)?, path)
}

/// [`read_robot`] on text already in memory; `path` names it in errors
/// (the Python module builds robots from values this way).
pub fn parse_robot(text: &str, path: &Path) -> Result<Robot> {
    let raw: RawRobot = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of_offset(text, s.start));
        Error::input(path, line, e.message().trim().to_string())
    })?;
    let bad = |key: &str, msg: String| Error::input(path, key_line(text, key), msg);
    let length_unit = match raw.length_unit.as_deref().map(str::to_ascii_lowercase).as_deref() {
        None | Some("mm") => LengthUnit::Mm,
        Some("m") => LengthUnit::M,
        Some(other) => return Err(bad("length_unit", format!("length_unit must be \"mm\" or \"m\", not \"{other}\""))),
    };
    let s = length_unit.to_mm();
    if raw.joints.is_empty() {
        return Err(bad("joints", "joints is empty: list the joints base to tip, e.g. [\"R\", \"R\", \"P\"]".into()));
    }
    let mut joints = Vec::new();
    for (i, j) in raw.joints.iter().enumerate() {
        joints.push(match j.to_ascii_uppercase().as_str() {
            "R" => JointKind::Revolute,
            "P" => JointKind::Prismatic,
            _ => return Err(bad("joints", format!("joint {} is \"{j}\": use \"R\" (revolute) or \"P\" (prismatic)", i + 1))),
        });
    }
    let n = joints.len();
    let to_internal = |q: &[f64]| -> Vec<f64> { q.iter().zip(&joints).map(|(v, k)| k.value_from_file(*v, s)).collect() };
    let mut couplings = Vec::new();
    for c in raw.coupling.unwrap_or_default() {
        if c.joint < 1 || c.joint > n || c.with < 1 || c.with > n || c.joint == c.with || !c.factor.is_finite() {
            return Err(bad(
                "[[coupling]]",
                format!("coupling joint = {}, with = {}: both must be distinct joints 1..{n} and factor finite", c.joint, c.with),
            ));
        }
        couplings.push(Coupling { joint: c.joint - 1, with: c.with - 1, factor: c.factor });
    }
    let mut robot = Robot {
        name: raw.name.unwrap_or_default(),
        length_unit,
        joints: joints.clone(),
        home_q: vec![0.0; n],
        tracker: None,
        couplings,
        nominal: None,
        limits: vec![],
    };
    if let Some(ls) = raw.limits {
        let mut limits = vec![None; n];
        for l in ls {
            if l.joint < 1 || l.joint > n {
                return Err(bad("[[limits]]", format!("[[limits]] joint = {}: joints are 1..{n}", l.joint)));
            }
            if !(l.min.is_finite() && l.max.is_finite() && l.min < l.max) {
                return Err(bad("[[limits]]", format!("[[limits]] joint = {}: min and max must be finite with min < max", l.joint)));
            }
            if limits[l.joint - 1].is_some() {
                return Err(bad("[[limits]]", format!("[[limits]] joint = {} is given twice", l.joint)));
            }
            let k = joints[l.joint - 1];
            limits[l.joint - 1] = Some(JointLimit { min: k.value_from_file(l.min, s), max: k.value_from_file(l.max, s) });
        }
        robot.limits = limits;
    }
    if let Some(h) = raw.home_q {
        if h.len() != n {
            return Err(bad("home_q", format!("home_q has {} values for {n} joints", h.len())));
        }
        if h.iter().any(|v| !v.is_finite()) {
            return Err(bad("home_q", "home_q holds a value that is not finite".into()));
        }
        robot.home_q = robot.apply_coupling(&to_internal(&h));
    }
    if let Some(t) = raw.tracker {
        if !(t.sigma_range.is_finite() && t.sigma_range > 0.0 && t.sigma_angle_urad.is_finite() && t.sigma_angle_urad > 0.0) {
            return Err(bad("sigma_range", "[tracker] sigma_range and sigma_angle_urad must be positive numbers".into()));
        }
        robot.tracker = Some(TrackerModel { sigma_range: t.sigma_range * s, sigma_angle: t.sigma_angle_urad * 1e-6 });
    }
    if let Some(rows) = raw.nominal {
        if rows.len() != n {
            return Err(bad("[[nominal]]", format!("{} [[nominal]] rows for {n} joints", rows.len())));
        }
        let mut out = Vec::new();
        for r in rows {
            if ![r.theta, r.d, r.a, r.alpha, r.beta.unwrap_or(0.0)].iter().all(|v| v.is_finite()) {
                return Err(bad("[[nominal]]", "a [[nominal]] row holds a value that is not finite".into()));
            }
            out.push(DhRow {
                theta: r.theta.to_radians(),
                d: r.d * s,
                a: r.a * s,
                alpha: r.alpha.to_radians(),
                beta: r.beta.map(f64::to_radians),
            });
        }
        robot.nominal = Some(out);
    }
    Ok(robot)
}

/// Writes a robot file (used by `axcal simulate`); inverse of [`read_robot`].
/// Coupling is not inverted into readings: `home_q` is written as physical values.
pub fn robot_to_toml(r: &Robot) -> String {
    let s = r.length_unit.to_mm();
    // Degrees and lengths back from radians and mm, rounded to 1e-12 so that
    // 15° does not come out as 14.999999999999998.
    let clean = |v: f64| (v * 1e12).round() / 1e12;
    let mut t = String::new();
    let q_out = |q: &[f64]| -> Vec<String> { q.iter().zip(&r.joints).map(|(v, k)| format!("{}", clean(k.value_to_file(*v, s)))).collect() };
    let _ = writeln!(t, "name = {:?}", r.name);
    let _ = writeln!(t, "length_unit = \"{}\"", r.length_unit.name());
    let joints: Vec<String> = r.joints.iter().map(|k| format!("\"{}\"", k.letter())).collect();
    let _ = writeln!(t, "joints = [{}]", joints.join(", "));
    let _ = writeln!(t, "home_q = [{}]", q_out(&r.home_q).join(", "));
    if let Some(tr) = r.tracker {
        let _ = writeln!(t, "\n[tracker]\nsigma_range = {}\nsigma_angle_urad = {}", tr.sigma_range / s, tr.sigma_angle * 1e6);
    }
    for c in &r.couplings {
        let _ = writeln!(t, "\n[[coupling]]\njoint = {}\nwith = {}\nfactor = {}", c.joint + 1, c.with + 1, c.factor);
    }
    for (j, l) in r.limits.iter().enumerate() {
        if let Some(l) = l {
            let k = r.joints[j];
            let _ = writeln!(
                t,
                "\n[[limits]]\njoint = {}\nmin = {}\nmax = {}",
                j + 1,
                clean(k.value_to_file(l.min, s)),
                clean(k.value_to_file(l.max, s))
            );
        }
    }
    if let Some(rows) = &r.nominal {
        for row in rows {
            let _ = writeln!(
                t,
                "\n[[nominal]]\ntheta = {}\nd = {}\na = {}\nalpha = {}",
                clean(row.theta.to_degrees()),
                clean(row.d / s),
                clean(row.a / s),
                clean(row.alpha.to_degrees())
            );
            if let Some(b) = row.beta {
                let _ = writeln!(t, "beta = {}", clean(b.to_degrees()));
            }
        }
    }
    t
}
