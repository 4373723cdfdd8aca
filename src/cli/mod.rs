//! Subcommands, one file each.

/// The subcommands' text on standard output. These shadow std's `println!`
/// and `print!`, which panic (exit 101) when the reader has gone
/// (`axcal identify … | head -1`: EPIPE, as Rust ignores SIGPIPE): see [`out`].
macro_rules! println {
    () => {
        $crate::cli::out(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cli::out(format_args!("{}\n", format_args!($($arg)*)))
    };
}

macro_rules! print {
    ($($arg:tt)*) => {
        $crate::cli::out(format_args!($($arg)*))
    };
}

/// Text on standard error. These shadow std's `eprintln!`, which panics
/// (exit 101) when standard error refuses a write (`2>/dev/full`, or
/// `2>&1 | head -c 120` once the reader has gone): see [`cli::err`].
macro_rules! eprintln {
    ($($arg:tt)*) => {
        $crate::cli::err(format_args!("{}\n", format_args!($($arg)*)))
    };
}

mod choice_arg;
mod compensate;
mod convert;
pub mod entry;
mod identify;
mod import_args;
mod iso9283;
mod plan;
mod report;
mod simulate;
mod study;
mod verify;

use axcal::error::{Error, Result};
use clap::{Parser, Subcommand};
use std::path::Path;

#[derive(Parser)]
#[command(name = "axcal", version, about = "Calibrate the joint axes of serial robots from laser-tracker measurements")]
pub struct Cli {
    #[command(subcommand)]
    cmd: Command,
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Leaf(Leaf),
    #[command(flatten)]
    Nested(Nested),
}

/// The subcommands without subcommands of their own, `defer`red: each
/// one's arguments are built only when it is invoked (or its help shown, or
/// completions generated), not all of them on every start (clap built and
/// dropped the whole tree again: 0.5 M of `axcal --version`'s 1.1 M
/// instructions). Help, error and completion text are unchanged: the
/// listing and `axcal help` read a subcommand's name and about, which are
/// not deferred.
#[derive(Subcommand)]
#[command(defer = true)]
enum Leaf {
    /// Identify axes, targets, joint values and DH parameters from tracker data.
    Identify(identify::Args),
    /// Design the sweeps or poses to measure and predict the accuracy they give.
    Plan(plan::Args),
    /// Print a result's DH or MDH table, or the result with every derived field.
    Convert(convert::Args),
    /// Simulate a robot with known errors and write a dataset with its truth.
    Simulate(simulate::Args),
    /// Check a result on poses the fit never saw, against the nominal model.
    Verify(verify::Args),
    /// Joint values and filtered Cartesian targets that reach desired positions.
    Compensate(compensate::Args),
    /// A self-contained HTML report with SVG plots.
    Report(report::Args),
}

/// Not deferred: `axcal help`'s tree (and the completion scripts built
/// from it) copies the nested subcommands as they stand before a deferred
/// subcommand is built, so a deferred `study` would lose `help study run`.
#[derive(Subcommand)]
enum Nested {
    /// Monte Carlo noise studies against the Cramér–Rao bound (and `study merge`).
    Study(study::Args),
    /// ISO 9283 acceptance: `iso9283 plan` the test cube, `iso9283 evaluate` AP and RP with uncertainties.
    Iso9283(iso9283::Args),
    /// Print a shell completion script: `axcal completions bash > /etc/bash_completion.d/axcal`.
    Completions {
        /// bash, zsh, fish, elvish or powershell
        shell: clap_complete::Shell,
    },
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Command::Leaf(Leaf::Identify(a)) => identify::run(a),
        Command::Leaf(Leaf::Plan(a)) => plan::run(a),
        Command::Leaf(Leaf::Convert(a)) => convert::run(a),
        Command::Leaf(Leaf::Simulate(a)) => simulate::run(a),
        Command::Leaf(Leaf::Verify(a)) => verify::run(a),
        Command::Leaf(Leaf::Compensate(a)) => compensate::run(a),
        Command::Leaf(Leaf::Report(a)) => report::run(a),
        Command::Nested(Nested::Study(a)) => study::run_cli(a),
        Command::Nested(Nested::Iso9283(a)) => iso9283::run(a),
        Command::Nested(Nested::Completions { shell }) => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut cmd, "axcal", &mut script);
            print!("{}", String::from_utf8_lossy(&script));
            Ok(())
        }
    }
}

/// Set once standard output refused a write: later text is dropped.
static STDOUT_CLOSED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// A write error of standard output other than a closed pipe, for main.
static STDOUT_ERROR: std::sync::Mutex<Option<std::io::Error>> = std::sync::Mutex::new(None);

/// Writes text to standard output. When the reader has closed the pipe
/// (EPIPE) the text, and all later text, is dropped quietly and the run goes
/// on, so that the files it writes are still written: the reader chose to
/// stop reading, as `head` does, and axcal exits 0 (the shell's convention
/// of dying by SIGPIPE, 141, would fail `set -o pipefail` scripts for a
/// run that did its work). Any other write error is kept for [`stdout_error`].
pub fn out(args: std::fmt::Arguments) {
    use std::io::Write;
    if STDOUT_CLOSED.load(std::sync::atomic::Ordering::Relaxed) {
        return;
    }
    let mut o = std::io::stdout().lock();
    if let Err(e) = o.write_fmt(args).and_then(|_| o.flush()) {
        STDOUT_CLOSED.store(true, std::sync::atomic::Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            *STDOUT_ERROR.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
        }
    }
}

/// Writes text to standard error; a write that fails (a full disk, a pipe
/// whose reader has gone) drops the text quietly. Standard error is where
/// axcal would report that failure, so there is nowhere to say it: the run
/// goes on and exits with the status it would have had (0 done, 2 bad
/// input, 1 anything else), as when standard output closes early.
pub fn err(args: std::fmt::Arguments) {
    use std::io::Write;
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(args).and_then(|_| e.flush());
}

/// Forgets an earlier run's closed standard output (the start of a run:
/// [`entry::main_code`] may run several times in one process).
pub fn reset_stdout() {
    STDOUT_CLOSED.store(false, std::sync::atomic::Ordering::Relaxed);
    *STDOUT_ERROR.lock().unwrap_or_else(|p| p.into_inner()) = None;
}

/// The error that stopped standard output, unless it was a closed pipe.
pub fn stdout_error() -> Option<std::io::Error> {
    STDOUT_ERROR.lock().unwrap_or_else(|p| p.into_inner()).take()
}

/// A closed pipe on standard output (`--out -` read by `head`): not a failure.
pub fn is_closed_pipe(e: &Error) -> bool {
    matches!(e, Error::Io { source, .. } if source.kind() == std::io::ErrorKind::BrokenPipe)
}

/// `--parallel-deg`: strictly between 0 and 90 degrees (axcal::limits).
pub fn parallel_deg(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("'{}' is not a number", axcal::error::cut(s, 40)))?;
    axcal::limits::check_parallel_deg(v)
}

/// A finite, non-negative number.
pub fn non_negative(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("'{}' is not a number", axcal::error::cut(s, 40)))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{}: must be a finite number >= 0", axcal::limits::show(v)))
    }
}

/// A finite, positive number.
pub fn positive(s: &str) -> std::result::Result<f64, String> {
    let v = non_negative(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{}: must be > 0", axcal::limits::show(v)))
    }
}

/// At most one input may be standard input.
pub fn one_stdin(inputs: &[&Path]) -> Result<()> {
    if inputs.iter().filter(|p| axcal::io::is_stdio(p)).count() > 1 {
        return Err(Error::Options("only one input can be standard input ('-')".into()));
    }
    Ok(())
}

/// Refuses to write over an input file, and an `--out` that is not a
/// regular file or absent (axcal::io::check_out_path).
pub fn check_not_input(out: &Path, inputs: &[&Path]) -> Result<()> {
    axcal::io::check_out_path(out)?;
    check_not_input_path(out, inputs)
}

/// The path a file has after resolving links: the file's own canonical path
/// when it exists, else its folder's with the file name (None when the
/// folder does not exist either: no input is there).
pub fn resolved(p: &Path) -> Option<std::path::PathBuf> {
    if let Ok(c) = std::fs::canonicalize(p) {
        return Some(c);
    }
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Some(std::fs::canonicalize(dir).ok()?.join(p.file_name()?))
}

/// Refuses an output path that is one of `inputs`, however named: the
/// paths compared after resolving links (and, on Unix, the same device and
/// inode when both exist: a hard link). Standard input and output pass.
pub fn check_not_input_path(out: &Path, inputs: &[&Path]) -> Result<()> {
    if axcal::io::is_stdio(out) {
        return Ok(());
    }
    #[cfg(unix)]
    let id = |p: &Path| {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
    };
    #[cfg(not(unix))]
    let id = |_: &Path| None::<()>;
    let (o, oid) = (resolved(out), id(out));
    for i in inputs.iter().filter(|i| !axcal::io::is_stdio(i)) {
        let same = (o.is_some() && resolved(i) == o) || (oid.is_some() && id(i) == oid);
        if same {
            return Err(Error::Options(format!(
                "{} is an input file ({}); axcal never writes its inputs: choose another output",
                out.display(),
                i.display()
            )));
        }
    }
    Ok(())
}
