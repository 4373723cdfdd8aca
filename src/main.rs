//! The `axcal` command line: thin glue over the library (src/cli/).

/// Text on standard error. These shadow std's `eprintln!`, which panics
/// (exit 101) when standard error refuses a write (`2>/dev/full`, or
/// `2>&1 | head -c 120` once the reader has gone): see [`cli::err`].
macro_rules! eprintln {
    ($($arg:tt)*) => {
        $crate::cli::err(format_args!("{}\n", format_args!($($arg)*)))
    };
}

mod cli;

use clap::Parser;
use std::process::ExitCode;

/// A write beyond the file-size limit (`ulimit -f`) raises SIGXFSZ, whose
/// default action kills the process before the atomic writer can remove its
/// temporary file (`.out.json.tmpPID` was left behind). Ignored, the write
/// fails with EFBIG instead, an error the writer cleans up after (exit 1).
#[cfg(all(unix, not(any(target_arch = "mips", target_arch = "mips64", target_arch = "sparc64"))))]
fn ignore_sigxfsz() {
    extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
    }
    const SIGXFSZ: i32 = 25; // Linux (x86, ARM, RISC-V, PowerPC), macOS and the BSDs
    const SIG_IGN: usize = 1;
    // SAFETY: signal(2) with SIG_IGN installs no handler code; it runs
    // before any thread is started.
    unsafe {
        signal(SIGXFSZ, SIG_IGN);
    }
}

#[cfg(not(all(unix, not(any(target_arch = "mips", target_arch = "mips64", target_arch = "sparc64")))))]
fn ignore_sigxfsz() {}

fn main() -> ExitCode {
    ignore_sigxfsz();
    let args = match cli::Cli::try_parse() {
        Ok(a) => a,
        Err(e) => {
            if !e.use_stderr() {
                let _ = e.print(); // --help, --version (a write error is ignored)
                return ExitCode::SUCCESS;
            }
            eprintln!("axcal: {} (see --help)", usage_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    match cli::run(args) {
        Ok(()) => match cli::stdout_error() {
            Some(e) => {
                eprintln!("axcal: error: standard output: {e}");
                ExitCode::from(1)
            }
            None => ExitCode::SUCCESS,
        },
        // The reader of standard output has gone (`| head`): quiet, exit 0
        // (cli::out says why).
        Err(e) if cli::is_closed_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            // An error about a file begins with FILE:LINE (editors and CI
            // annotators jump there); anything else says it is axcal's.
            match e {
                axcal::Error::Input { .. } => eprintln!("{e}"),
                _ => eprintln!("axcal: error: {}", axcal::error::cut(&e.to_string(), 2 * axcal::error::MAX_SHOWN_CHARS)),
            }
            ExitCode::from(e.exit_code())
        }
    }
}

/// The parser's whole message on one line: everything before its usage
/// block, so the missing argument is named (`--out <OUT>`) and a typo keeps
/// the parser's "a similar argument exists: '--measurements'" tip.
fn usage_line(text: &str) -> String {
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
