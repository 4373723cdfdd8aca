//! The one error type of the library.
//!
//! Every variant carries what a user needs to fix the problem. Not converging
//! is *not* an error: it is the solver summary's termination reason.

use std::path::PathBuf;

/// Errors of axcal. [`Error::exit_code`] maps them to the CLI's exit status.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input file: names the file, the line (1-based) and what is wrong.
    /// Every error about data that came from a file ends up here
    /// ([`Error::located`]), so that the user sees `FILE:LINE: problem`.
    #[error("{}{}: {}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default(), one_line(msg))]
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
    #[error("{}", one_line(.0))]
    Unidentifiable(String),

    /// Coincident targets, or other degenerate layout.
    #[error("{}", one_line(.0))]
    Degenerate(String),

    /// An option out of its range.
    #[error("invalid option: {}", one_line(.0))]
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

    /// The same error, placed in `file` at `line` where it has no place yet
    /// (an error already naming a file, an option error and an I/O error are
    /// kept as they are).
    pub fn located(self, file: &std::path::Path, line: Option<usize>) -> Self {
        match self {
            Error::Input { .. } | Error::Options(_) | Error::Io { .. } => self,
            other => Error::Input { file: file.to_path_buf(), line, msg: other.to_string() },
        }
    }
}

/// Longest message or quoted field shown (characters): a 1 MB field echoed
/// whole is no message.
pub const MAX_SHOWN_CHARS: usize = 200;

/// `s` on one line (control characters escaped) and cut to `max` characters.
pub fn cut(s: &str, max: usize) -> String {
    let mut out = String::new();
    for (n, c) in s.chars().enumerate() {
        if n >= max {
            out.push('…');
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// A field from a file, quoted for a message: `'S1'`, one line, at most 40 characters.
///
/// ```
/// assert_eq!(axcal::error::quote("a\nb"), "'a\\nb'");
/// assert_eq!(axcal::error::quote(&"x".repeat(100)).chars().count(), 43);
/// ```
pub fn quote(s: &str) -> String {
    format!("'{}'", cut(s, 40))
}

/// Longest whole message (characters): room for axcal's own text, a few
/// quoted fields and a second file's name (a joint log's sweep names the
/// points file: 380 characters of a short sweep's message and the note,
/// campaign seed 18), while a huge field echoed by a parser is still cut.
pub const MAX_MESSAGE_CHARS: usize = 3 * MAX_SHOWN_CHARS;

/// A whole message on one line, at most [`MAX_MESSAGE_CHARS`], its long
/// numbers in short form (the toml and serde crates echo 1e308 as 309
/// digits, 4.9e-324 as 324 zeros).
fn one_line(msg: &str) -> String {
    cut(&short_numbers(msg), MAX_MESSAGE_CHARS)
}

/// Digits a number may have in a message before it is shown with an exponent.
const MAX_NUMBER_DIGITS: usize = 20;

/// `msg` with every decimal number of more than [`MAX_NUMBER_DIGITS`]
/// digits written in exponent form (`1e308`, `5e-324`), and nothing else changed.
///
/// ```
/// let long = format!("x = {} and {}", 1e308f64, 5e-324f64);
/// assert_eq!(axcal::error::short_numbers(&long), "x = 1e308 and 5e-324");
/// assert_eq!(axcal::error::short_numbers("line 12: 0.25 mm"), "line 12: 0.25 mm");
/// ```
pub fn short_numbers(msg: &str) -> String {
    let b = msg.as_bytes();
    let mut out = String::with_capacity(msg.len());
    let mut i = 0;
    while i < b.len() {
        let start = i;
        let mut j = i;
        if b[j] == b'-' && j + 1 < b.len() && b[j + 1].is_ascii_digit() && (j == 0 || !b[j - 1].is_ascii_alphanumeric()) {
            j += 1;
        }
        if j < b.len() && b[j].is_ascii_digit() && (start == 0 || !(b[start - 1].is_ascii_alphanumeric() || b[start - 1] == b'.')) {
            let mut digits = 0;
            while j < b.len() && (b[j].is_ascii_digit() || (b[j] == b'.' && j + 1 < b.len() && b[j + 1].is_ascii_digit())) {
                digits += usize::from(b[j].is_ascii_digit());
                j += 1;
            }
            let token = &msg[start..j];
            if digits > MAX_NUMBER_DIGITS {
                if let Ok(v) = token.parse::<f64>() {
                    out.push_str(&format!("{v:e}"));
                    i = j;
                    continue;
                }
            }
            out.push_str(token);
            i = j;
            continue;
        }
        let ch = msg[i..].chars().next().expect("inside the text");
        out.push(ch);
        i += ch.len_utf8();
    }
    out
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
