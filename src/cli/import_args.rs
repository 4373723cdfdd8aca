//! `--format` and the other import options of every command that reads
//! tracker points (docs/formats.md "Importers"). Each closed choice is the
//! library's type, parsed from its own table ([`choice`]): no second enum.

use super::choice_arg::choice;
use axcal::error::Result;
use axcal::formats::import::{import_options, parse_columns, AngleUnit, Delimiter, FileLength, Format, ImportOptions, SaPose};
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug, Default)]
pub struct ImportArgs {
    /// Layout of the points file: axcal (native CSV), sa (SpatialAnalyzer
    /// ASCII point export), delimited (any delimited file with --columns).
    /// Default: sniffed when unambiguous.
    #[arg(long = "format", value_parser = choice::<Format>())]
    pub format: Option<Format>,
    /// delimited: field=Column pairs, e.g. pose=Point,target=SMR,x=X,y=Y,z=Z
    /// (fields pose, joint, sweep, target, x, y, z, sigma, q1..qN).
    #[arg(long)]
    pub columns: Option<String>,
    /// delimited: the field separator: ',', ';', tab or space (default: sniffed).
    #[arg(long, value_parser = choice::<Delimiter>())]
    pub delimiter: Option<Delimiter>,
    /// delimited: numbers use a decimal comma (1,5 = 1.5).
    #[arg(long)]
    pub decimal_comma: bool,
    /// Length unit of the points file (mm, m, in; default: the robot's).
    #[arg(long, value_parser = choice::<FileLength>(), ignore_case = true)]
    pub length_unit: Option<FileLength>,
    /// Angle unit of revolute joint values in the points file or joint log (deg, rad).
    /// Default deg; without it, readings that all lie within ±2π are refused as radians read as degrees.
    #[arg(long, value_parser = choice::<AngleUnit>())]
    pub angle_unit: Option<AngleUnit>,
    /// Controller joint log joined by pose id (delimited, header pose,joint[,sweep][,q1..qN]).
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// sa: which SA name is the robot pose: group (default; the target is the SMR) or target.
    #[arg(long, value_parser = choice::<SaPose>(), default_value = "group")]
    pub sa_pose: SaPose,
    /// sa, exports with one name per point: the SMR's name (default S1; the name is the pose).
    #[arg(long)]
    pub sa_target: Option<String>,
    /// sa, exports with one name per point: cut each name at the last of this character into group and target (e.g. "_": j1p000_S1).
    #[arg(long)]
    pub sa_split: Option<char>,
}

impl ImportArgs {
    pub fn options(&self) -> Result<ImportOptions> {
        let columns = match &self.columns {
            Some(c) => Some(parse_columns(c).map_err(|e| axcal::Error::Options(format!("--columns: {e}")))?),
            None => None,
        };
        let mut o = import_options(
            self.format,
            columns,
            self.delimiter,
            self.decimal_comma,
            self.length_unit,
            self.angle_unit(),
            self.poses.clone(),
            self.sa_pose,
            self.sa_target.as_deref(),
            self.sa_split,
        )?;
        o.angle_unit_given = self.angle_unit.is_some();
        Ok(o)
    }

    /// `--angle-unit`, deg when not given.
    pub fn angle_unit(&self) -> AngleUnit {
        self.angle_unit.unwrap_or(AngleUnit::Deg)
    }
}
