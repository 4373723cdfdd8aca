//! `--format` and the other import options of every command that reads
//! tracker points (docs/formats.md "Importers"). Each closed choice is a
//! clap `ValueEnum` mapped onto the library's type by an exhaustive `From`
//! (a new variant there is a compile error here).

use axcal::error::Result;
use axcal::formats::import::{import_options, parse_columns, AngleUnit, Delimiter, FileLength, Format, ImportOptions, SaPose};
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug, Default)]
pub struct ImportArgs {
    /// Layout of the points file: axcal (native CSV), sa (SpatialAnalyzer
    /// ASCII point export), delimited (any delimited file with --columns).
    /// Default: sniffed when unambiguous.
    #[arg(long = "format", value_enum)]
    pub format: Option<FormatArg>,
    /// delimited: field=Column pairs, e.g. pose=Point,target=SMR,x=X,y=Y,z=Z
    /// (fields pose, joint, sweep, target, x, y, z, sigma, q1..qN).
    #[arg(long)]
    pub columns: Option<String>,
    /// delimited: the field separator: ',', ';', tab or space (default: sniffed).
    #[arg(long, value_enum)]
    pub delimiter: Option<DelimiterArg>,
    /// delimited: numbers use a decimal comma (1,5 = 1.5).
    #[arg(long)]
    pub decimal_comma: bool,
    /// Length unit of the points file (mm, m, in; default: the robot's).
    #[arg(long, value_enum, ignore_case = true)]
    pub length_unit: Option<LengthUnitArg>,
    /// Angle unit of revolute joint values in the points file or joint log (deg, rad).
    /// Default deg; without it, readings that all lie within ±2π are refused as radians read as degrees.
    #[arg(long, value_enum)]
    pub angle_unit: Option<AngleUnitArg>,
    /// Controller joint log joined by pose id (delimited, header pose,joint[,sweep][,q1..qN]).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// sa: which SA name is the robot pose: group (default; the target is the SMR) or target.
    #[arg(long, value_enum, default_value = "group")]
    pub sa_pose: SaPoseArg,
    /// sa, exports with one name per point: the SMR's name (default S1; the name is the pose).
    #[arg(long)]
    pub sa_target: Option<String>,
    /// sa, exports with one name per point: cut each name at the last of this character into group and target (e.g. "_": j1p000_S1).
    #[arg(long)]
    pub sa_split: Option<char>,
}

/// `--format`: the library's [`Format`].
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    Axcal,
    Sa,
    Delimited,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Format {
        match f {
            FormatArg::Axcal => Format::Axcal,
            FormatArg::Sa => Format::Sa,
            FormatArg::Delimited => Format::Delimited,
        }
    }
}

/// `--delimiter`: the library's [`Delimiter`], by name or as the character.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DelimiterArg {
    #[value(alias = ",")]
    Comma,
    #[value(alias = ";")]
    Semicolon,
    #[value(alias = "\\t", alias = "\t")]
    Tab,
    #[value(alias = " ")]
    Space,
}

impl From<DelimiterArg> for Delimiter {
    fn from(d: DelimiterArg) -> Delimiter {
        match d {
            DelimiterArg::Comma => Delimiter::Comma,
            DelimiterArg::Semicolon => Delimiter::Semicolon,
            DelimiterArg::Tab => Delimiter::Tab,
            DelimiterArg::Space => Delimiter::Space,
        }
    }
}

/// `--length-unit`: the library's [`FileLength`] (any case; `inch` for `in`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthUnitArg {
    Mm,
    M,
    #[value(alias = "inch")]
    In,
}

impl From<LengthUnitArg> for FileLength {
    fn from(u: LengthUnitArg) -> FileLength {
        match u {
            LengthUnitArg::Mm => FileLength::Mm,
            LengthUnitArg::M => FileLength::M,
            LengthUnitArg::In => FileLength::In,
        }
    }
}

/// `--angle-unit`: the library's [`AngleUnit`].
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AngleUnitArg {
    Deg,
    Rad,
}

impl From<AngleUnitArg> for AngleUnit {
    fn from(u: AngleUnitArg) -> AngleUnit {
        match u {
            AngleUnitArg::Deg => AngleUnit::Deg,
            AngleUnitArg::Rad => AngleUnit::Rad,
        }
    }
}

/// `--sa-pose`: the library's [`SaPose`].
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SaPoseArg {
    #[default]
    Group,
    Target,
}

impl From<SaPoseArg> for SaPose {
    fn from(p: SaPoseArg) -> SaPose {
        match p {
            SaPoseArg::Group => SaPose::Group,
            SaPoseArg::Target => SaPose::Target,
        }
    }
}

impl ImportArgs {
    pub fn options(&self) -> Result<ImportOptions> {
        let columns = match &self.columns {
            Some(c) => Some(parse_columns(c).map_err(|e| axcal::Error::Options(format!("--columns: {e}")))?),
            None => None,
        };
        let mut o = import_options(
            self.format.map(Format::from),
            columns,
            self.delimiter.map(Delimiter::from),
            self.decimal_comma,
            self.length_unit.map(FileLength::from),
            self.angle_unit(),
            self.poses.clone(),
            self.sa_pose.into(),
            self.sa_target.as_deref(),
            self.sa_split,
        )?;
        o.angle_unit_given = self.angle_unit.is_some();
        Ok(o)
    }

    /// `--angle-unit`, deg when not given.
    pub fn angle_unit(&self) -> AngleUnit {
        self.angle_unit.map_or(AngleUnit::Deg, AngleUnit::from)
    }
}
