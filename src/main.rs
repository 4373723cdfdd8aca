//! The `axcal` command line: thin glue over the library (src/cli/).

mod cli;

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

fn main() -> std::process::ExitCode {
    ignore_sigxfsz();
    std::process::ExitCode::from(cli::entry::main_code(std::env::args_os().collect()))
}
