//! How to read a points file: the layout ([`Format`]), the options the CLI
//! and the Python module give ([`ImportOptions`], [`import_options`]), the
//! file's length unit ([`FileLength`]) and SA's pose field ([`SaPose`]).

use crate::error::{Error, Result};
use std::path::PathBuf;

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
    /// SA, one name field: the SMR's name (default [`super::DEFAULT_SA_TARGET`]).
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
    pub(super) fn mm(self) -> f64 {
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
