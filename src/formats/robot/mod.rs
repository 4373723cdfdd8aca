//! Robot file (TOML, INTERFACE.md "Robot file"): the serde layout
//! ([`RawRobot`], one `Raw*` struct per table), the reader ([`parse_robot`],
//! which calls one check per table or key in [`tables`]), the `[[target]]`
//! tables also read alone as a targets file ([`targets`]) and the writer
//! ([`write`]).

mod tables;
mod targets;
mod write;

pub use targets::read_targets;
use targets::RawTarget;
pub use write::robot_to_toml;

use crate::calib::Robot;
use crate::error::{Error, Result};
use crate::io::text::{line_of_offset, read_text_with, MAX_LINE_BYTES, MAX_TOML_BYTES};
use crate::kin::JointKind;
use serde::Deserialize;
use std::path::Path;
use tables::{
    couplings, fix, gravity, home_q, joint_kinds, joint_limits, length_unit, link_mass, nominal_rows, nominal_urdf, prior, terms, tracker,
};
use targets::targets_from;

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
    nominal_urdf: Option<RawNominalUrdf>,
    limits: Option<Vec<RawLimit>>,
    target: Option<Vec<toml::Spanned<RawTarget>>>,
    terms: Option<Vec<RawTerms>>,
    mass: Option<Vec<RawMass>>,
    gravity: Option<Vec<f64>>,
    fix: Option<Vec<RawFix>>,
    tool: Option<Vec<super::tool::RawTool>>,
    /// `[report]`: the report's title block (checked here, read by `report`: formats::report_meta).
    report: Option<super::report_meta::RawReport>,
    prior: Option<Vec<RawPrior>>,
}

/// `[[prior]]`: a Gaussian prior on a coordinate of the chain fit (docs/formats.md).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPrior {
    parameter: String,
    value: Option<f64>,
    sigma: f64,
}

/// `[[fix]]`: a coordinate of the chain fit held (docs/formats.md).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFix {
    name: String,
    from: Option<String>,
}

/// `[nominal_urdf]`: the nominal model from a URDF (docs/formats.md).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNominalUrdf {
    file: String,
    base_link: Option<String>,
    tip_link: Option<String>,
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
struct RawTerms {
    joint: usize,
    #[serde(rename = "use")]
    use_: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMass {
    link: usize,
    kg: f64,
    com: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTracker {
    sigma_range: f64,
    sigma_angle_urad: f64,
    position: Option<Vec<f64>>,
    max_range: Option<f64>,
    position_in_base: Option<Vec<f64>>,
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
    nth_key_line(text, key, 0)
}

/// The `k`-th (0-based) line whose text starts with `key` (the k-th `[[table]]`).
fn nth_key_line(text: &str, key: &str, k: usize) -> Option<usize> {
    text.lines().enumerate().filter(|(_, l)| l.trim_start().starts_with(key)).nth(k).map(|(i, _)| i + 1)
}

/// The line of `key` inside the `k`-th `[[table]]` (else the table's own line).
fn table_key_line(text: &str, table: &str, k: usize, key: &str) -> Option<usize> {
    let start = nth_key_line(text, table, k)?;
    let found = text.lines().skip(start).take_while(|l| !l.trim_start().starts_with('[')).position(|l| l.trim_start().starts_with(key));
    Some(found.map_or(start, |i| start + 1 + i))
}

/// Line of the `i`-th (0-based) `[[table]]` header, else of the first.
fn table_line(text: &str, table: &str, i: usize) -> Option<usize> {
    text.lines().enumerate().filter(|(_, l)| l.trim_start().starts_with(table)).nth(i).map(|(k, _)| k + 1).or_else(|| key_line(text, table))
}

/// Reads and checks a robot file.
///
/// ```
/// let dir = std::env::temp_dir().join("axcal-doc-robot");
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("r.toml");
/// std::fs::write(&p, "joints = [\"R\", \"P\"]\nlength_unit = \"m\"\nhome_q = [90.0, 0.5]\n").unwrap();
/// let r = axcal::formats::read_robot(&p).unwrap();
/// assert!((r.home_q[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// assert_eq!(r.home_q[1], 500.0); // mm inside
/// ```
pub fn read_robot(path: &Path) -> Result<Robot> {
    parse_robot(&read_text_with(path, MAX_TOML_BYTES, Some(MAX_LINE_BYTES))?, path)
}

/// [`read_robot`] and the file's provenance record (role "robot": size and
/// SHA-256 of the bytes parsed), from one read of the file.
pub fn read_robot_hashed(path: &Path) -> Result<(Robot, super::InputOut)> {
    let bytes = crate::io::text::read_bytes(path, MAX_TOML_BYTES)?;
    let input = super::InputOut::of_bytes("robot", path, &bytes);
    Ok((parse_robot(&crate::io::text::text_of(path, bytes, Some(MAX_LINE_BYTES))?, path)?, input))
}

/// A file that failed to parse as TOML and reads as tracker points: its
/// first line (not blank, not a `#` comment) is an SA `//` comment or a
/// delimited header or row (two or more separators, no `=`). The line and
/// what it is.
fn points_not_toml(text: &str) -> Option<(usize, &'static str)> {
    let (i, l) = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).find(|(_, l)| !l.is_empty() && !l.starts_with('#'))?;
    if l.starts_with("//") {
        return Some((i, "this is a SpatialAnalyzer export"));
    }
    let seps = l.bytes().filter(|b| matches!(b, b',' | b';' | b'\t')).count();
    (seps >= 2 && !l.contains('=') && !l.starts_with('[')).then_some((i, "this is a table of tracker points (delimited)"))
}

/// [`read_robot`] on text already in memory; `path` names it in errors
/// (the Python module builds robots from values this way).
///
/// One function per table or key below, called in the order their checks
/// have always run (a file with two faults names the same one): a new key
/// is a field of [`RawRobot`] and one more call here.
pub fn parse_robot(text: &str, path: &Path) -> Result<Robot> {
    let raw = raw_robot(text, path)?;
    let report = raw.report.as_ref().map(|rep| rep.check(text, path)).transpose()?;
    let length_unit = length_unit(text, path, raw.length_unit.as_deref())?;
    let joints = joint_kinds(text, path, &raw.joints)?;
    let cx = Ctx { text, path, joints: &joints, s: length_unit.to_mm() };
    let n = joints.len();
    let mut robot = Robot {
        name: raw.name.unwrap_or_default(),
        length_unit,
        joints: joints.clone(),
        joints_line: key_line(text, "joints"),
        home_q: vec![0.0; n],
        tracker: None,
        couplings: couplings(&cx, raw.coupling.unwrap_or_default())?,
        nominal: None,
        report,
        ..Default::default()
    };
    if let Some(ls) = raw.limits {
        robot.limits = joint_limits(&cx, ls)?;
    }
    if let Some(h) = raw.home_q {
        robot.home_q = robot.apply_coupling(&home_q(&cx, &h)?);
    }
    if let Some(t) = raw.tracker {
        tracker(&cx, t, &mut robot)?;
    }
    if let Some(ts) = raw.target {
        robot.cell.targets = targets_from(&ts, cx.s, text, path)?;
    }
    if let (Some(_), Some(_)) = (&raw.nominal, &raw.nominal_urdf) {
        return Err(cx.bad("[nominal_urdf]", "give the nominal model once: [[nominal]] rows or [nominal_urdf], not both".into()));
    }
    if let Some(u) = &raw.nominal_urdf {
        nominal_urdf(&cx, u, &mut robot)?;
    }
    if let Some(rows) = raw.nominal {
        let rows = nominal_rows(&cx, rows)?;
        robot.nominal_at = tables::longest_row(&rows)
            .map(|i| (path.to_path_buf(), table_line(text, "[[nominal]]", i), format!("[[nominal]] row {}", i + 1)));
        robot.nominal = Some(rows);
    }
    if let Some(g) = raw.gravity {
        robot.gravity = Some(gravity(&cx, &g)?);
    }
    for (k, m) in raw.mass.unwrap_or_default().into_iter().enumerate() {
        let mass = link_mass(&cx, k, m, &robot.masses)?;
        robot.masses.push(mass);
    }
    robot.terms = terms(&cx, raw.terms.unwrap_or_default(), &robot)?;
    for (k, f) in raw.fix.unwrap_or_default().into_iter().enumerate() {
        let fix = fix(&cx, k, f, &robot)?;
        robot.fix.push(fix);
    }
    robot.tools = super::tool::parse_tools(path, text, raw.tool, robot.length_unit.to_mm())?;
    for (k, p) in raw.prior.unwrap_or_default().into_iter().enumerate() {
        let prior = prior(&cx, k, p, &robot)?;
        robot.priors.push(prior);
    }
    Ok(robot)
}

/// What each table's check needs: the text (to name lines), the path, the
/// joint kinds and the length unit's scale to mm.
struct Ctx<'a> {
    text: &'a str,
    path: &'a Path,
    joints: &'a [JointKind],
    s: f64,
}

impl Ctx<'_> {
    fn n(&self) -> usize {
        self.joints.len()
    }

    /// An error at the first line starting with `key`.
    fn bad(&self, key: &str, msg: String) -> Error {
        Error::input(self.path, key_line(self.text, key), msg)
    }

    /// An error at the `i`-th `table` header.
    fn at_table(&self, table: &str, i: usize, msg: String) -> Error {
        Error::input(self.path, table_line(self.text, table, i), msg)
    }

    /// An error at `key` inside the `k`-th `table`.
    fn at_key(&self, table: &str, k: usize, key: &str, msg: String) -> Error {
        Error::input(self.path, table_key_line(self.text, table, k, key), msg)
    }
}

/// The TOML parsed into [`RawRobot`]; a file of tracker points is named as
/// such (the usual cause: --robot and --measurements swapped).
fn raw_robot(text: &str, path: &Path) -> Result<RawRobot> {
    toml::from_str(text).map_err(|e| {
        if let Some((line, what)) = points_not_toml(text) {
            return Error::input(path, Some(line), format!("{what}, not a robot TOML: are --robot and --measurements swapped?"));
        }
        let line = e.span().map(|s| line_of_offset(text, s.start));
        Error::input(path, line, e.message().trim().to_string())
    })
}
