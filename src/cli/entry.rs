//! The command line's entry: parse, run, and the exit status with its
//! one-line message (the `axcal` binary, and the Python wheel's `axcal`
//! console command, which runs this same code: python/src/handover.rs).

use clap::Parser;
use std::ffi::OsString;

/// The arguments the run was started with (argv[0] first), for the result
/// file's provenance: the process's own arguments would name the Python
/// interpreter when the wheel's console command runs. Set by every
/// [`main_code`] call, not only the first: a process may run several
/// (the wheel's `axcal.main`, the fuzz test's workers).
static ARGV: std::sync::Mutex<Option<Vec<String>>> = std::sync::Mutex::new(None);

/// The command line of this run, as given to [`main_code`].
pub fn argv() -> Vec<String> {
    ARGV.lock().unwrap_or_else(|p| p.into_inner()).clone().unwrap_or_else(|| std::env::args().collect())
}

/// Runs `axcal` on `args` (argv[0] first) and returns the exit status: 0
/// done, 2 bad input or usage (one line `FILE:LINE: problem`), 1 anything else.
pub fn main_code(args: Vec<OsString>) -> u8 {
    *ARGV.lock().unwrap_or_else(|p| p.into_inner()) = Some(args.iter().map(|a| a.to_string_lossy().into_owned()).collect());
    super::reset_stdout(); // a closed standard output of an earlier run in this process is not this run's
    let args = match super::Cli::try_parse_from(args) {
        Ok(a) => a,
        Err(e) => {
            if !e.use_stderr() {
                let _ = e.print(); // --help, --version (a write error is ignored)
                return 0;
            }
            eprintln!("axcal: {} (see --help)", usage_line(&e.render().to_string()));
            return 2;
        }
    };
    match super::run(args) {
        Ok(()) => match super::stdout_error() {
            Some(e) => {
                eprintln!("axcal: error: standard output: {e}");
                1
            }
            None => 0,
        },
        // The reader of standard output has gone (`| head`): quiet, exit 0
        // (cli::out says why).
        Err(e) if super::is_closed_pipe(&e) => 0,
        Err(e) => {
            // An error about a file begins with FILE:LINE (editors and CI
            // annotators jump there); anything else says it is axcal's.
            match e {
                axcal::Error::Input { .. } => eprintln!("{e}"),
                _ => eprintln!("axcal: error: {}", axcal::error::cut(&e.to_string(), axcal::error::MAX_MESSAGE_CHARS)),
            }
            e.exit_code()
        }
    }
}

/// The parser's whole message on one line: everything before its usage
/// block, so the missing argument is named (`--out <OUT>`) and a typo keeps
/// the parser's "a similar argument exists: '--measurements'" tip.
pub fn usage_line(text: &str) -> String {
    let parts: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect();
    let mut line = String::new();
    // After a line ending in ':' ("...not provided:") come the names it lists.
    let mut listing = false;
    for p in parts {
        let p = p.trim_start_matches("error: ");
        let item = listing && !p.starts_with("tip:");
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') {
                " "
            } else if item {
                ", "
            } else {
                "; "
            });
        }
        line.push_str(p);
        listing = p.ends_with(':') || item;
    }
    if line.is_empty() {
        "bad usage".into()
    } else {
        line
    }
}
