//! Tracker data in other layouts (`--format axcal|sa|delimited`): a
//! SpatialAnalyzer ASCII point export, a generic delimited file with a
//! column map, and a join of tracker points with a separate controller
//! joint log by pose id (docs/formats.md "Importers").
//!
//! Every importer produces the native measurement records, one per point,
//! in the robot's length unit and degrees, and hands them to the one
//! validation every measurement file goes through
//! ([`super::parse_measurements`]): the dataset rules (sweeps of at least 3
//! poses, free poses needing readings, a pose's rows agreeing, …) are
//! applied identically, and every line a message or the dataset names is
//! mapped back to the source file's line.

use super::measurements::parse_measurements;
use super::InputOut;
use crate::calib::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::io::text::{read_bytes, read_text, text_of, MAX_FILE_BYTES, MAX_LINE_BYTES};
use crate::kin::JointKind;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Which layout a points file has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Axcal,
    Sa,
    Delimited,
}

/// How to read a points file (the CLI's import options).
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// None: sniffed from the file when unambiguous.
    pub format: Option<Format>,
    /// Delimited: `field=Column` pairs (fields pose, joint, sweep, target, x, y, z, sigma, q1..qN).
    pub columns: Vec<(String, String)>,
    /// Delimited: the separator (None: sniffed among tab, ';', ',').
    pub delimiter: Option<u8>,
    /// Delimited: numbers written with a decimal comma (1,5 = 1.5).
    pub decimal_comma: bool,
    /// Length unit of the file's coordinates, sigma and prismatic values (None: the robot's).
    pub length_unit: Option<FileLength>,
    /// Angle unit of revolute joint values (default degrees).
    pub radians: bool,
    /// The angle unit was said (`--angle-unit`): readings that look like
    /// radians read as degrees are then taken as given
    /// ([`crate::calib::Dataset::check_angle_unit`] is skipped).
    pub angle_unit_given: bool,
    /// A controller joint log joined by pose id: pose, joint, [sweep], [q1..qN].
    pub poses: Option<PathBuf>,
    /// SA: which name field is the pose (the other named one is the target).
    pub sa_pose: SaPose,
    /// SA, one name field: the SMR's name (default [`DEFAULT_SA_TARGET`]).
    pub sa_target: Option<String>,
    /// SA, one name field: cut each name at the last of this character into
    /// group and target (then `sa_pose` applies).
    pub sa_split: Option<char>,
}

/// The import options from the CLI's words (`--format`, `--columns`,
/// `--delimiter`, `--decimal-comma`, `--length-unit`, `--angle-unit`,
/// `--poses`, `--sa-pose`, `--sa-target`, `--sa-split`; None where not given), checked, with the CLI's
/// messages (the CLI and the Python module).
#[allow(clippy::too_many_arguments)]
pub fn import_options(
    format: Option<&str>,
    columns: Option<&str>,
    delimiter: Option<&str>,
    decimal_comma: bool,
    length_unit: Option<&str>,
    angle_unit: &str,
    poses: Option<PathBuf>,
    sa_pose: &str,
    sa_target: Option<&str>,
    sa_split: Option<char>,
) -> Result<ImportOptions> {
    let columns_given = columns.is_some();
    let format = match format {
        None => None,
        Some("axcal") => Some(Format::Axcal),
        Some("sa") => Some(Format::Sa),
        Some("delimited") => Some(Format::Delimited),
        Some(o) => return Err(Error::Options(format!("--format '{o}': use axcal, sa or delimited"))),
    };
    let columns = match columns {
        Some(c) => parse_columns(c).map_err(|e| Error::Options(format!("--columns: {e}")))?,
        None => vec![],
    };
    let delimiter = match delimiter {
        None => None,
        Some(",") | Some("comma") => Some(b','),
        Some(";") | Some("semicolon") => Some(b';'),
        Some("\\t") | Some("\t") | Some("tab") => Some(b'\t'),
        Some(" ") | Some("space") => Some(b' '),
        Some(o) => return Err(Error::Options(format!("--delimiter '{o}': use ',', ';', tab or space"))),
    };
    let length_unit = match length_unit {
        None => None,
        Some(u) => Some(FileLength::parse(u).ok_or_else(|| Error::Options(format!("--length-unit '{u}': use mm, m or in")))?),
    };
    let radians = match angle_unit {
        "deg" => false,
        "rad" => true,
        o => return Err(Error::Options(format!("--angle-unit '{o}': use deg or rad"))),
    };
    let sa_pose = match sa_pose {
        "group" => SaPose::Group,
        "target" => SaPose::Target,
        o => return Err(Error::Options(format!("--sa-pose '{o}': use group or target"))),
    };
    let sa_target = match sa_target.map(str::trim) {
        Some(t) if t.is_empty() || t.contains(',') => {
            return Err(Error::Options(format!("--sa-target '{t}': a non-empty name without commas")))
        }
        t => t.map(str::to_string),
    };
    if format == Some(Format::Delimited) && columns.is_empty() && columns_given {
        return Err(Error::Options("--columns is empty".into()));
    }
    Ok(ImportOptions {
        format,
        columns,
        delimiter,
        decimal_comma,
        length_unit,
        radians,
        angle_unit_given: false,
        poses,
        sa_pose,
        sa_target,
        sa_split,
    })
}

/// A length unit of an imported file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FileLength {
    Mm,
    M,
    In,
}

impl FileLength {
    pub fn parse(s: &str) -> Option<FileLength> {
        match s.to_ascii_lowercase().as_str() {
            "mm" => Some(FileLength::Mm),
            "m" => Some(FileLength::M),
            "in" | "inch" => Some(FileLength::In),
            _ => None,
        }
    }
    /// The unit's `--length-unit` word.
    pub fn name(self) -> &'static str {
        match self {
            FileLength::Mm => "mm",
            FileLength::M => "m",
            FileLength::In => "in",
        }
    }
    fn mm(self) -> f64 {
        match self {
            FileLength::Mm => 1.0,
            FileLength::M => 1000.0,
            FileLength::In => 25.4,
        }
    }
}

/// In a SpatialAnalyzer `Collection Group Target` name, which part is the pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SaPose {
    /// Group = pose, Target = SMR (one group per robot pose).
    #[default]
    Group,
    /// Target = pose, Group = SMR (one group per SMR).
    Target,
}

/// Parses `pose=Point,x=X,...`.
pub fn parse_columns(s: &str) -> std::result::Result<Vec<(String, String)>, String> {
    s.split(',')
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').ok_or_else(|| format!("'{p}' is not field=Column"))?;
            Ok((k.trim().to_ascii_lowercase(), v.trim().to_string()))
        })
        .collect()
}

/// One native record and the line it came from.
struct Rec {
    pose: String,
    joint: Option<String>,
    sweep: Option<String>,
    target: String,
    xyz: [f64; 3],
    sigma: Option<f64>,
    q: Option<Vec<f64>>,
    line: usize,
}

/// Reads a points file in any supported layout into a checked dataset.
pub fn read_points(path: &Path, robot: &Robot, o: &ImportOptions) -> Result<Dataset> {
    read_points_text(path, &read_text(path)?, robot, o)
}

/// [`read_points`] and the file's provenance record (role "measurements":
/// size and SHA-256 of the bytes parsed), from one read of the file.
pub fn read_points_hashed(path: &Path, robot: &Robot, o: &ImportOptions) -> Result<(Dataset, InputOut)> {
    let bytes = read_bytes(path, MAX_FILE_BYTES)?;
    let input = InputOut::of_bytes("measurements", path, &bytes);
    Ok((read_points_text(path, &text_of(path, bytes, Some(MAX_LINE_BYTES))?, robot, o)?, input))
}

/// [`read_points`] on the file's text already in memory; then, unless the
/// angle unit was given, the radians-read-as-degrees check.
fn read_points_text(path: &Path, text: &str, robot: &Robot, o: &ImportOptions) -> Result<Dataset> {
    let ds = read_points_any(path, text, robot, o)?;
    if !o.radians && !o.angle_unit_given {
        ds.check_angle_unit(robot)?;
    }
    Ok(ds)
}

/// A robot TOML given as the points file (`--robot` and `--measurements`
/// swapped): its first line is `key = value` or a `[table]`.
fn looks_like_toml(path: &Path, text: &str) -> Result<()> {
    let Some((i, first)) = text.lines().enumerate().map(|(i, l)| (i, l.trim())).find(|(_, l)| !l.is_empty() && !l.starts_with('#')) else {
        return Ok(());
    };
    let key = first.split_once('=').map(|(k, _)| k.trim());
    let is_key = key.is_some_and(|k| !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'));
    if is_key || (first.starts_with('[') && first.ends_with(']')) {
        return Err(Error::input(
            path,
            Some(i + 1),
            format!("'{}' is a TOML line, not tracker points: are --robot and --measurements swapped?", crate::error::cut(first, 60)),
        ));
    }
    Ok(())
}

/// The SA export's `// Units: Meters` line (SA writes the working units
/// there): the unit and its line, None without one.
fn sa_units(path: &Path, text: &str) -> Result<Option<(FileLength, usize)>> {
    for (i, l) in text.lines().enumerate() {
        let Some(c) = l.trim().strip_prefix("//") else { continue };
        let Some(u) = c.trim().strip_prefix("Units:").map(str::trim) else { continue };
        let unit = match u.to_ascii_lowercase().as_str() {
            "millimeters" | "millimetres" | "mm" => FileLength::Mm,
            "meters" | "metres" | "m" => FileLength::M,
            "inches" | "inch" | "in" => FileLength::In,
            _ => {
                return Err(Error::input(
                    path,
                    Some(i + 1),
                    format!(
                        "SA export in '{}': axcal reads millimeters, meters or inches (export in one of them, or give --length-unit)",
                        crate::error::cut(u, 40)
                    ),
                ))
            }
        };
        return Ok(Some((unit, i + 1)));
    }
    Ok(None)
}

fn read_points_any(path: &Path, text: &str, robot: &Robot, o: &ImportOptions) -> Result<Dataset> {
    looks_like_toml(path, text)?;
    let format = o.format.unwrap_or_else(|| sniff(text));
    // An SA export states its unit: taken when --length-unit is not given,
    // and a --length-unit that contradicts it is refused.
    let mut length_unit = o.length_unit;
    if format == Format::Sa {
        if let Some((u, line)) = sa_units(path, text)? {
            match o.length_unit {
                Some(given) if given != u => {
                    return Err(Error::input(
                        path,
                        Some(line),
                        format!(
                            "the export says its unit is {} but --length-unit {} was given: drop --length-unit",
                            u.name(),
                            given.name()
                        ),
                    ))
                }
                _ => length_unit = Some(u),
            }
        }
    }
    let to_robot = length_unit.map_or(1.0, |u| u.mm() / robot.length_unit.to_mm());
    if format == Format::Axcal && o.poses.is_none() && to_robot == 1.0 && !o.radians && !o.decimal_comma && o.delimiter.is_none() {
        return parse_measurements(text, path, robot).map_err(|e| match e {
            // A file taken as native by default: say what else it could be.
            Error::Input { file, line, msg } if o.format.is_none() && msg.starts_with("missing column") => {
                Error::Input { file, line, msg: format!("{msg}; for another layout give --format sa, or delimited with --columns") }
            }
            other => other,
        });
    }
    let mut recs = match format {
        Format::Sa => read_sa(path, text, o)?,
        Format::Delimited | Format::Axcal => read_delimited(path, text, o, robot, format == Format::Axcal)?,
    };
    // A misread of the SA names (pose and SMR swapped, or joined in one
    // name) makes later errors about poses: each then names the option.
    let hint = if format == Format::Sa { sa_name_hint(&recs, o) } else { None };
    let with_hint = |e: Error| match (e, &hint) {
        (Error::Input { file, line, msg }, Some(h)) => Error::Input { file, line, msg: format!("{msg}; {h}") },
        (e, _) => e,
    };
    if let Some(log) = &o.poses {
        join_log(path, &mut recs, log, robot, o).map_err(with_hint)?;
    }
    // Units: lengths to the robot's unit, revolute values to degrees.
    for r in recs.iter_mut() {
        for v in r.xyz.iter_mut() {
            *v *= to_robot;
        }
        r.sigma = r.sigma.map(|s| s * to_robot);
        if let Some(q) = r.q.as_mut() {
            for (v, k) in q.iter_mut().zip(&robot.joints) {
                match k {
                    JointKind::Revolute if o.radians => *v = v.to_degrees(),
                    JointKind::Prismatic => *v *= to_robot,
                    _ => {}
                }
            }
        }
    }
    validate(path, robot, &recs).map_err(with_hint)
}

/// What the SA names suggest when they look misread: one SMR and pose names
/// that all share a separator whose tail repeats across names
/// (`j1p000_S1`: `--sa-split _`), or fewer poses than targets (the SMR in
/// the group field: `--sa-pose target`). A robot's data have many poses and
/// a few SMRs, each SMR seen in many poses.
fn sa_name_hint(recs: &[Rec], o: &ImportOptions) -> Option<String> {
    use std::collections::HashSet;
    let poses: HashSet<&str> = recs.iter().map(|r| r.pose.as_str()).collect();
    let targets: HashSet<&str> = recs.iter().map(|r| r.target.as_str()).collect();
    if o.sa_split.is_none() && targets.len() == 1 {
        for c in ['_', '-', '.', ':', '/', '#'] {
            let tails: Option<HashSet<&str>> = poses.iter().map(|p| p.rsplit_once(c).map(|(_, t)| t)).collect();
            if tails.is_some_and(|t| !t.is_empty() && 2 * t.len() <= poses.len()) {
                return Some(format!("the point names look like pose{c}target: give --sa-split '{c}'"));
            }
        }
    }
    if poses.len() < targets.len() {
        let (now, other) = match o.sa_pose {
            SaPose::Group => ("group", "target"),
            SaPose::Target => ("target", "group"),
        };
        return Some(format!(
            "{} poses but {} targets: the poses look like the {other} names, not the {now} names: give --sa-pose {other}",
            poses.len(),
            targets.len()
        ));
    }
    None
}

/// The native validation over the records, lines mapped back.
fn validate(path: &Path, robot: &Robot, recs: &[Rec]) -> Result<Dataset> {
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
    let mut ds = parse_measurements(&t, path, robot).map_err(|e| match e {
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

/// The layout of a points file: SA when it has `//` comments or starts
/// header-less with 2-3 names and 3 or 6 numbers; otherwise the native CSV
/// (whose own messages then say what is missing).
pub fn sniff(text: &str) -> Format {
    let Some(first) = text.lines().map(str::trim).filter(|l| !l.is_empty()).find(|l| !l.starts_with('#') && !l.starts_with("//")) else {
        return Format::Axcal;
    };
    // (A file without "//" anywhere has no such line: one fast search first.)
    if text.contains("//") && text.lines().any(|l| l.trim_start().starts_with("//")) {
        return Format::Sa;
    }
    // No header and names followed by three or six numbers: an SA export.
    let toks: Vec<&str> = first.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()).collect();
    let nums = toks.iter().rev().take_while(|t| t.parse::<f64>().is_ok()).count();
    if (nums == 3 || nums == 6) && toks.len() > nums && toks.len() - nums <= 3 && !first.contains(';') && !first.contains('\t') {
        return Format::Sa;
    }
    Format::Axcal
}

fn number(path: &Path, line: usize, what: &str, f: &str, decimal_comma: bool) -> Result<f64> {
    let s = f.trim();
    let owned;
    let s = if decimal_comma {
        owned = s.replace('.', "").replace(',', ".");
        owned.as_str()
    } else {
        s
    };
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(Error::input(path, Some(line), format!("{what}: '{f}' is not a finite number"))),
        // "1,5" and "1.234,5": a number with a decimal comma.
        Err(_) if !decimal_comma && s.contains(',') && s.replace('.', "").replace(',', ".").parse::<f64>().is_ok() => {
            Err(Error::input(path, Some(line), format!("{what}: '{f}' is not a number; for a decimal comma give --decimal-comma")))
        }
        Err(_) => Err(Error::input(path, Some(line), format!("{what}: '{f}' is not a number"))),
    }
}

/// SpatialAnalyzer ASCII export (its "Export ASCII" options): `//`
/// comment lines, then per point 1-3 name fields (Collection Group Target,
/// Group Target, or Target), x y z, and whatever extra columns the export
/// was asked for (tolerance, coordinate uncertainties, time stamp,
/// offsets, comments, measurement details); space or comma separated.
///
/// Names: the tokens before x, their count fixed by a `//` column comment
/// naming `X Y Z` (SA's axis comment) or else by the first point. With
/// three names the collection is dropped; with two, `sa_pose` says which is
/// the pose; a single name is the pose with one SMR named `sa_target`, or,
/// with `sa_split`, is cut at the last such character into group and
/// target. Extras: with a column comment, `Ux Uy Uz` (any case; also `dX`,
/// `Unc X`-style single tokens starting with U) are the coordinate
/// uncertainties and every other column is read past; without one, exactly
/// three numbers after z are the uncertainties and any other extras are
/// read past. Every point must have the first point's number of fields.
/// Uncertainties give the point's isotropic σ (RMS of the three).
fn read_sa(path: &Path, text: &str, o: &ImportOptions) -> Result<Vec<Rec>> {
    let split = |l: &str| -> Vec<String> {
        if l.contains(',') {
            l.split(',').map(|t| t.trim().to_string()).filter(|t| !t.is_empty()).collect()
        } else {
            l.split_whitespace().map(str::to_string).collect()
        }
    };
    // SA's column comment, e.g. "// Collection Group Target X Y Z Ux Uy Uz Time".
    let header: Option<(usize, Vec<String>)> = text.lines().find_map(|l| {
        let c = l.trim().strip_prefix("//")?;
        let toks: Vec<String> = split(c).into_iter().map(|t| t.to_ascii_lowercase()).collect();
        let x = toks.windows(3).position(|w| w[0] == "x" && w[1] == "y" && w[2] == "z")?;
        Some((x, toks[x..].to_vec()))
    });
    let unc_cols: Option<[usize; 3]> = header.as_ref().and_then(|(_, cols)| {
        let u: Vec<usize> =
            cols.iter().enumerate().skip(3).filter(|(_, c)| c.starts_with('u') || c.starts_with("unc")).map(|(k, _)| k).collect();
        (u.len() == 3).then(|| [u[0], u[1], u[2]])
    });
    let mut out = Vec::new();
    let mut names_n = header.as_ref().map(|(x, _)| *x);
    let mut ntok = None;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with("//") || l.starts_with('#') {
            continue;
        }
        let toks = split(l);
        // Every point has the first's field count: a name (or comment) with a
        // space in a space-separated export would otherwise shift the columns.
        let want = *ntok.get_or_insert(toks.len());
        if toks.len() != want {
            return Err(Error::input(
                path,
                Some(line),
                format!(
                    "SA export: {} fields where the first point has {want} (names or comments with spaces need a comma-separated export)",
                    toks.len()
                ),
            ));
        }
        let first_num = toks.iter().position(|t| t.parse::<f64>().is_ok()).unwrap_or(toks.len());
        let nn = *names_n.get_or_insert(first_num);
        let numeric = |k: usize| toks.get(k).is_some_and(|t| t.parse::<f64>().is_ok());
        if toks.len() < nn + 3 || !(nn..nn + 3).all(numeric) || (nn > 0 && numeric(nn - 1) && nn != first_num) {
            return Err(Error::input(
                path,
                Some(line),
                format!(
                    "SA export: expected {nn} name field(s) then x y z (then any extra columns), found '{}' (names with spaces need a comma-separated export)",
                    crate::error::cut(l, 80)
                ),
            ));
        }
        if nn == 0 || nn > 3 {
            return Err(Error::input(path, Some(line), format!("SA export: {nn} name fields: export the point names as Collection Group Target, Group Target or Target (the names say which pose and which SMR)")));
        }
        let (group, target) = if nn >= 2 {
            (toks[nn - 2].clone(), toks[nn - 1].clone())
        } else {
            let name = &toks[0];
            match o.sa_split {
                Some(c) => match name.rsplit_once(c) {
                    Some((g, t)) if !g.is_empty() && !t.is_empty() => (g.to_string(), t.to_string()),
                    _ => {
                        return Err(Error::input(
                            path,
                            Some(line),
                            format!(
                                "SA export: point name '{}' has no '{c}' to split into pose and target (--sa-split)",
                                crate::error::cut(name, 80)
                            ),
                        ))
                    }
                },
                None => (name.clone(), o.sa_target.clone().unwrap_or_else(|| DEFAULT_SA_TARGET.to_string())),
            }
        };
        let (pose, smr) = match (nn, o.sa_pose) {
            (1, _) if o.sa_split.is_none() => (group, target),
            (_, SaPose::Group) => (group, target),
            (_, SaPose::Target) => (target, group),
        };
        let v = |k: usize, what: &str| number(path, line, what, &toks[nn + k], false);
        let xyz = [v(0, "x")?, v(1, "y")?, v(2, "z")?];
        let extras = toks.len() - nn - 3;
        let unc = match unc_cols {
            Some(c) => Some(c),
            None if header.is_none() && extras == 3 && (3..6).all(|k| numeric(nn + k)) => Some([3, 4, 5]),
            None => None,
        };
        let sigma = match unc {
            Some(c) => {
                let mut u = [0.0; 3];
                for (k, &col) in c.iter().enumerate() {
                    let f = toks.get(nn + col).ok_or_else(|| {
                        Error::input(path, Some(line), format!("SA export: the uncertainty column {} is missing", col + 1))
                    })?;
                    u[k] = number(path, line, "coordinate uncertainty", f, false)?;
                }
                if u.iter().any(|x| *x <= 0.0) {
                    return Err(Error::input(path, Some(line), "SA export: coordinate uncertainties must be positive"));
                }
                Some(((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) / 3.0).sqrt())
            }
            None => None,
        };
        out.push(Rec { pose, joint: None, sweep: None, target: smr, xyz, sigma, q: None, line });
    }
    if out.is_empty() {
        return Err(Error::input(path, Some(1), "SA export: no points"));
    }
    Ok(out)
}

/// The SMR's name in a one-name SA export without `--sa-split`.
pub const DEFAULT_SA_TARGET: &str = "S1";

fn sniff_delimiter(header: &str) -> u8 {
    for d in [b'\t', b';', b','] {
        if header.as_bytes().contains(&d) {
            return d;
        }
    }
    b','
}

/// A delimited file with a header: columns found by the map (`--columns`),
/// else by the native names; fields pose, joint, sweep, target, x, y, z,
/// sigma, q1..qN (joint may come from the joint log instead).
fn read_delimited(path: &Path, text: &str, o: &ImportOptions, robot: &Robot, native: bool) -> Result<Vec<Rec>> {
    let n = robot.joints.len();
    let header_line = text
        .lines()
        .position(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .ok_or_else(|| Error::input(path, Some(1), "empty file: expected a header row"))?
        + 1;
    let header_text = text.lines().nth(header_line - 1).unwrap_or("");
    let delim = o.delimiter.unwrap_or_else(|| if native { b',' } else { sniff_delimiter(header_text) });
    if o.decimal_comma && delim == b',' {
        if o.delimiter.is_none() {
            // sniffed from the header: the file's header is what to check
            return Err(Error::input(
                path,
                Some(header_line),
                "the header is separated by ',' but --decimal-comma needs another delimiter (give --delimiter ';' or tab)",
            ));
        }
        return Err(Error::Options("--decimal-comma needs a delimiter other than ',' (--delimiter ';' or tab)".into()));
    }
    let mut rdr =
        csv::ReaderBuilder::new().has_headers(false).delimiter(delim).comment(Some(b'#')).flexible(true).from_reader(text.as_bytes());
    let mut lines = crate::io::CsvLines::new(text);
    let mut header = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut header) {
            Ok(false) => return Err(Error::input(path, Some(1), "empty file: expected a header row")),
            Err(e) => return Err(Error::input(path, e.position().map(|p| lines.line(p)), format!("CSV: {e}"))),
            Ok(true) if header.iter().all(|f| f.trim().is_empty()) => continue,
            Ok(true) => break,
        }
    }
    let hline = header.position().map_or(1, |p| lines.line(p));
    let names: Vec<String> = header.iter().map(|h| h.trim().to_string()).collect();
    let mut fields: Vec<String> = ["pose", "joint", "sweep", "target", "x", "y", "z", "sigma"].iter().map(|s| s.to_string()).collect();
    fields.extend((1..=n).map(|k| format!("q{k}")));
    for (k, _) in &o.columns {
        if !fields.contains(k) {
            return Err(Error::Options(format!("--columns: unknown field '{k}' (use {})", fields.join(", "))));
        }
    }
    let find = |field: &str| -> Result<Option<usize>> {
        let want = o.columns.iter().find(|(k, _)| k == field).map(|(_, v)| v.as_str());
        match want {
            Some(col) => names.iter().position(|h| h.eq_ignore_ascii_case(col)).map(Some).ok_or_else(|| {
                Error::input(path, Some(hline), format!("--columns {field}={col}: no column '{col}' in the header ({})", names.join(", ")))
            }),
            None => Ok(names.iter().position(|h| h.eq_ignore_ascii_case(field))),
        }
    };
    let mut c = HashMap::new();
    for f in &fields {
        if let Some(i) = find(f)? {
            c.insert(f.clone(), i);
        }
    }
    for req in ["pose", "target", "x", "y", "z"] {
        if !c.contains_key(req) {
            return Err(Error::input(
                path,
                Some(hline),
                format!("missing column for '{req}' (map it with --columns {req}=NAME; header: {})", names.join(", ")),
            ));
        }
    }
    if !c.contains_key("joint") && o.poses.is_none() {
        return Err(Error::input(
            path,
            Some(hline),
            "missing column for 'joint' (map it with --columns joint=NAME, or join a joint log with --poses)",
        ));
    }
    let qc: Vec<Option<usize>> = (1..=n).map(|k| c.get(&format!("q{k}")).copied()).collect();
    if qc.iter().any(|x| x.is_some()) && qc.iter().any(|x| x.is_none()) {
        return Err(Error::input(path, Some(hline), format!("joint readings are all of q1..q{n} or none")));
    }
    let mut out = Vec::new();
    let mut rec = csv::StringRecord::new();
    while rdr.read_record(&mut rec).map_err(|e| Error::input(path, e.position().map(|p| lines.line(p)), format!("CSV: {e}")))? {
        let line = rec.position().map_or(0, |p| lines.line(p));
        if rec.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        if rec.len() != names.len() {
            return Err(Error::input(path, Some(line), format!("{} fields, but the header has {}", rec.len(), names.len())));
        }
        let get = |f: &str| c.get(f).map(|&i| rec.get(i).unwrap_or("").trim().to_string());
        let num = |f: &str| -> Result<f64> {
            let col = &names[c[f]];
            number(path, line, &format!("column '{col}'"), &get(f).unwrap_or_default(), o.decimal_comma)
        };
        let sigma = match get("sigma") {
            Some(s) if !s.is_empty() => Some(num("sigma")?),
            _ => None,
        };
        let q = if qc[0].is_some() { Some((1..=n).map(|k| num(&format!("q{k}"))).collect::<Result<Vec<_>>>()?) } else { None };
        out.push(Rec {
            pose: get("pose").unwrap_or_default(),
            joint: get("joint"),
            sweep: get("sweep").filter(|s| !s.is_empty()),
            target: get("target").unwrap_or_default(),
            xyz: [num("x")?, num("y")?, num("z")?],
            sigma,
            q,
            line,
        });
    }
    Ok(out)
}

/// A joint log row: joint, sweep, readings, line.
type LogRow = (String, Option<String>, Option<Vec<f64>>, usize);

/// Joins a controller joint log (delimited, header with pose, joint,
/// optional sweep, optional q1..qN; same delimiter/decimal options) to the
/// points by pose id. Every point's pose must be in the log; log rows
/// without points are ignored.
fn join_log(points: &Path, recs: &mut [Rec], log: &Path, robot: &Robot, o: &ImportOptions) -> Result<()> {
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
        let (j, s, q, _) = by_pose
            .get(&r.pose)
            .ok_or_else(|| Error::input(points, Some(r.line), format!("pose '{}' is not in the joint log {}", r.pose, log.display())))?;
        r.joint = Some(j.clone());
        if s.is_some() {
            r.sweep = s.clone();
        }
        if q.is_some() {
            r.q = q.clone();
        }
    }
    Ok(())
}
