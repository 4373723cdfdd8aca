//! How to read a points file: the layout ([`Format`]), the options the CLI
//! and the Python module give ([`ImportOptions`], [`import_options`]), the
//! file's length unit ([`FileLength`]) and SA's pose field ([`SaPose`]).

use crate::error::{Error, Result};
use std::path::PathBuf;

pub use crate::choice::Choice;

crate::choice! {
    /// Which layout a points file has.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Format ("--format", "axcal, sa or delimited") {
        Axcal => ["axcal"],
        Sa => ["sa"],
        Delimited => ["delimited"],
    }
}

crate::choice! {
    /// The field separator of a delimited file (`--delimiter`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Delimiter ("--delimiter", "',', ';', tab or space") {
        Comma => ["comma", ","],
        Semicolon => ["semicolon", ";"],
        Tab => ["tab", "\\t", "\t"],
        Space => ["space", " "],
    }
}

impl Delimiter {
    pub fn byte(self) -> u8 {
        match self {
            Delimiter::Comma => b',',
            Delimiter::Semicolon => b';',
            Delimiter::Tab => b'\t',
            Delimiter::Space => b' ',
        }
    }
}

crate::choice! {
    /// The angle unit of revolute joint values (`--angle-unit`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
    pub enum AngleUnit ("--angle-unit", "deg or rad") {
        #[default]
        Deg => ["deg"],
        Rad => ["rad"],
    }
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
/// `--poses`, `--sa-pose`, `--sa-target`, `--sa-split`; None where not
/// given), each closed choice read by its [`Choice`] words (the Python
/// module), then [`import_options`].
#[allow(clippy::too_many_arguments)]
pub fn import_options_words(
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
    let format = format.map(Format::from_word).transpose()?;
    let columns_given = columns.is_some();
    let columns = match columns {
        Some(c) => parse_columns(c).map_err(|e| Error::Options(format!("--columns: {e}")))?,
        None => vec![],
    };
    let delimiter = delimiter.map(Delimiter::from_word).transpose()?;
    // (any case, as the CLI reads it)
    let length_unit = length_unit.map(|u| FileLength::from_word(&u.to_ascii_lowercase()).map_err(|_| unit_error(u))).transpose()?;
    let angle_unit = AngleUnit::from_word(angle_unit)?;
    let sa_pose = SaPose::from_word(sa_pose)?;
    import_options(
        format,
        columns_given.then_some(columns),
        delimiter,
        decimal_comma,
        length_unit,
        angle_unit,
        poses,
        sa_pose,
        sa_target,
        sa_split,
    )
}

/// `--length-unit`'s message (the word as given, not lower-cased).
fn unit_error(u: &str) -> Error {
    Error::Options(format!("--length-unit '{u}': use mm, m or in"))
}

/// The import options from their values (`columns`: the `--columns` pairs,
/// None where not given), checked, with the CLI's messages.
#[allow(clippy::too_many_arguments)]
pub fn import_options(
    format: Option<Format>,
    columns: Option<Vec<(String, String)>>,
    delimiter: Option<Delimiter>,
    decimal_comma: bool,
    length_unit: Option<FileLength>,
    angle_unit: AngleUnit,
    poses: Option<PathBuf>,
    sa_pose: SaPose,
    sa_target: Option<&str>,
    sa_split: Option<char>,
) -> Result<ImportOptions> {
    let columns_given = columns.is_some();
    let columns = columns.unwrap_or_default();
    let delimiter = delimiter.map(Delimiter::byte);
    let radians = match angle_unit {
        AngleUnit::Deg => false,
        AngleUnit::Rad => true,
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

crate::choice! {
    /// A length unit of an imported file.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum FileLength ("--length-unit", "mm, m or in") {
        Mm => ["mm"],
        M => ["m"],
        In => ["in", "inch"],
    }
}

impl FileLength {
    pub(super) fn mm(self) -> f64 {
        match self {
            FileLength::Mm => 1.0,
            FileLength::M => 1000.0,
            FileLength::In => 25.4,
        }
    }
}

crate::choice! {
    /// In a SpatialAnalyzer `Collection Group Target` name, which part is the pose.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
    pub enum SaPose ("--sa-pose", "group or target") {
        /// Group = pose, Target = SMR (one group per robot pose).
        #[default]
        Group => ["group"],
        /// Target = pose, Group = SMR (one group per SMR).
        Target => ["target"],
    }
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
