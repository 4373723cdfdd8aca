//! The one error type of the library.
//!
//! Every variant carries what a user needs to fix the problem. Not converging
//! is *not* an error: it is the solver summary's termination reason.

use std::path::PathBuf;

/// Errors of axcal. [`Error::exit_code`] maps them to the CLI's exit status.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input file: names the file, the line (1-based) and what is wrong.
    #[error("{}{}: {msg}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Input { file: PathBuf, line: Option<usize>, msg: String },

    /// A sweep whose targets do not move enough to define an axis.
    #[error(
        "sweep '{sweep}': the targets move at most {spread_mm:.4} mm, too little to define joint {joint}'s axis (did the joint move?)"
    )]
    DegenerateSweep { sweep: String, joint: usize, spread_mm: f64 },

    /// Two targets and the axis are (nearly) coplanar: the closed form's
    /// chords are parallel (ERRATA eq. 17) and the direction is undefined.
    #[error("sweep '{sweep}': the chords of the two targets are parallel (sin beta = {sin_beta:.2e}): both targets lie in one plane with the axis, or one is on it; use targets off that plane or the circle fit")]
    ParallelChords { sweep: String, sin_beta: f64 },

    /// The rotation between the only usable poses is too close to 180 degrees
    /// for the sense of the axis to be defined.
    #[error("sweep '{sweep}': every usable pair of poses is {angle_deg:.1} deg apart, too close to 180 deg to tell the axis' sense; add intermediate poses")]
    RotationNear180 { sweep: String, angle_deg: f64 },

    /// Something the data cannot give at all.
    #[error("{0}")]
    Unidentifiable(String),

    /// Coincident targets, or other degenerate layout.
    #[error("{0}")]
    Degenerate(String),

    /// An option out of its range.
    #[error("invalid option: {0}")]
    Options(String),

    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

impl Error {
    /// Exit status of the CLI: 2 for bad input or data that cannot give the
    /// answer, 1 for anything else.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Io { .. } => 1,
            _ => 2,
        }
    }

    pub fn input(file: impl Into<PathBuf>, line: Option<usize>, msg: impl Into<String>) -> Self {
        Error::Input { file: file.into(), line, msg: msg.into() }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
