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
//!
//! Each layout is one [`Importer`] in its own file: `sa.rs` (the SA
//! export), `delimited.rs` (the delimited file, and the native CSV when
//! its units or delimiter differ from the robot's); `joint_log.rs` joins a
//! controller joint log, `records.rs` hands the records to the native
//! validation, `options.rs` holds the options. [`read_points`] does the
//! rest once for every importer: the unit the file states, the joint log,
//! the units, the one validation.
//!
//! **Adding an importer**: a [`Format`] variant (`options.rs`), a file here
//! with a type implementing [`Importer`], its arm in [`importer`] (the
//! match is exhaustive: the compiler points to it), and the CLI's
//! `--format` value (`src/cli/import_args.rs`, whose `From` is exhaustive too).

mod delimited;
mod joint_log;
mod options;
mod records;
mod sa;

pub use options::{
    import_options, import_options_words, parse_columns, AngleUnit, Choice, Delimiter, FileLength, Format, ImportOptions, SaPose,
};
pub use sa::DEFAULT_SA_TARGET;

use super::measurements::parse_measurements;
use super::InputOut;
use crate::calib::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::io::text::{read_bytes, read_text, text_of, MAX_FILE_BYTES, MAX_LINE_BYTES};
use crate::kin::JointKind;
use std::path::Path;

/// One layout of tracker points (`--format`): how its rows become native
/// records. [`read_points`] does the rest the same way for every layout.
pub(crate) trait Importer {
    /// The file's points as native records, each with its source line, in
    /// the file's units.
    fn records(&self, path: &Path, text: &str, o: &ImportOptions, robot: &Robot) -> Result<Vec<Rec>>;

    /// The length unit the file itself states, and its line (None: it states none).
    fn stated_unit(&self, _path: &Path, _text: &str) -> Result<Option<(FileLength, usize)>> {
        Ok(None)
    }

    /// What to add to a later error about poses when the records look
    /// misread (None: nothing).
    fn hint(&self, _recs: &[Rec], _o: &ImportOptions) -> Option<String> {
        None
    }
}

/// The importer of a layout.
fn importer(f: Format) -> &'static dyn Importer {
    match f {
        Format::Axcal => &delimited::Delimited { native: true },
        Format::Sa => &sa::Sa,
        Format::Delimited => &delimited::Delimited { native: false },
    }
}

/// One native record and the line it came from.
pub(crate) struct Rec {
    pose: String,
    joint: Option<String>,
    sweep: Option<String>,
    target: String,
    xyz: [f64; 3],
    sigma: Option<f64>,
    q: Option<Vec<f64>>,
    line: usize,
    /// The joint log's line of the pose (`--poses`), None without a log.
    log_line: Option<usize>,
}

/// Reads a points file in any supported layout into a checked dataset.
pub fn read_points(path: &Path, robot: &Robot, o: &ImportOptions) -> Result<Dataset> {
    read_points_any(path, &read_text(path)?, robot, o)
}

/// [`read_points`] and the file's provenance record (role "measurements":
/// size and SHA-256 of the bytes parsed), from one read of the file.
pub fn read_points_hashed(path: &Path, robot: &Robot, o: &ImportOptions) -> Result<(Dataset, InputOut)> {
    let bytes = read_bytes(path, MAX_FILE_BYTES)?;
    let input = InputOut::of_bytes("measurements", path, &bytes);
    Ok((read_points_any(path, &text_of(path, bytes, Some(MAX_LINE_BYTES))?, robot, o)?, input))
}

/// Unless the angle unit was given, the radians-read-as-degrees check
/// ([`Dataset::check_angle_unit`]); its refusal names the joint log at the
/// pose's line there when the readings are the log's (`--poses` with
/// q1..qN), not the points file that holds none.
fn angle_unit(ds: Dataset, robot: &Robot, o: &ImportOptions, recs: &[Rec], log: Option<&joint_log::LogSource>) -> Result<Dataset> {
    if o.radians || o.angle_unit_given {
        return Ok(ds);
    }
    ds.check_angle_unit(robot).map_err(|e| match (e, log) {
        (Error::Input { line: Some(l), msg, .. }, Some(log)) if log.readings => {
            let at = recs.iter().find(|r| r.line == l).and_then(|r| r.log_line);
            Error::Input { file: log.path.clone(), line: at, msg }
        }
        (e, _) => e,
    })?;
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

/// [`read_points`] on the file's text already in memory; then, unless the
/// angle unit was given, the radians-read-as-degrees check ([`angle_unit`]).
fn read_points_any(path: &Path, text: &str, robot: &Robot, o: &ImportOptions) -> Result<Dataset> {
    looks_like_toml(path, text)?;
    let format = o.format.unwrap_or_else(|| sniff(text));
    let imp = importer(format);
    // A file that states its unit (an SA export): taken when --length-unit
    // is not given, and a --length-unit that contradicts it is refused.
    let mut length_unit = o.length_unit;
    if let Some((u, line)) = imp.stated_unit(path, text)? {
        match o.length_unit {
            Some(given) if given != u => {
                return Err(Error::input(
                    path,
                    Some(line),
                    format!("the export says its unit is {} but --length-unit {} was given: drop --length-unit", u.name(), given.name()),
                ))
            }
            _ => length_unit = Some(u),
        }
    }
    let to_robot = length_unit.map_or(1.0, |u| u.mm() / robot.length_unit.to_mm());
    if format == Format::Axcal && o.poses.is_none() && to_robot == 1.0 && !o.radians && !o.decimal_comma && o.delimiter.is_none() {
        let ds = parse_measurements(text, path, robot).map_err(|e| match e {
            // A file taken as native by default: say what else it could be.
            Error::Input { file, line, msg } if o.format.is_none() && msg.starts_with("missing column") => {
                Error::Input { file, line, msg: format!("{msg}; for another layout give --format sa, or delimited with --columns") }
            }
            other => other,
        })?;
        return angle_unit(ds, robot, o, &[], None);
    }
    let mut recs = imp.records(path, text, o, robot)?;
    // A misread of the names (SA: pose and SMR swapped, or joined in one
    // name) makes later errors about poses: each then names the option.
    let hint = imp.hint(&recs, o);
    let with_hint = |e: Error| match (e, &hint) {
        (Error::Input { file, line, msg }, Some(h)) => Error::Input { file, line, msg: format!("{msg}; {h}") },
        (e, _) => e,
    };
    let log = match &o.poses {
        Some(log) => Some(joint_log::join_log(path, &mut recs, log, robot, o).map_err(with_hint)?),
        None => None,
    };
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
    let ds = records::validate(path, robot, &recs, log.as_ref()).map_err(with_hint)?;
    angle_unit(ds, robot, o, &recs, log.as_ref())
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

pub(crate) fn number(path: &Path, line: usize, what: &str, f: &str, decimal_comma: bool) -> Result<f64> {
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
