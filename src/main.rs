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

/// glibc raises its mmap threshold each time a mapped block is freed (up to
/// 32 MiB), after which big buffers come from the arenas, where a freed one
/// stays resident until the arena's top is trimmed. Which buffers stay then
/// depends on the threads' timing: `identify` on 500,000 rows peaked at
/// 3.93x its file on most runs and 4.17x on one in six (tests/memory.rs).
/// Setting the threshold turns the raise off: every buffer of 1 MiB or more
/// is mapped, and unmapped when freed, so the peak is the live set (3.73x on
/// every run). Smaller buffers, all of a typical fit's (7,200 points), stay
/// in the arenas: their cost is within noise (docs/benchmarks.md, peak memory).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn fix_mmap_threshold() {
    extern "C" {
        fn mallopt(param: i32, value: i32) -> i32;
    }
    // glibc's malloc.h
    const M_MMAP_THRESHOLD: i32 = -3;
    // 1 MiB: above every per-iteration buffer of a 7,200-point fit
    const THRESHOLD: i32 = 1 << 20;
    // SAFETY: mallopt only sets an allocator parameter; it runs before any
    // thread is started.
    unsafe {
        mallopt(M_MMAP_THRESHOLD, THRESHOLD);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn fix_mmap_threshold() {}

fn main() -> std::process::ExitCode {
    fix_mmap_threshold();
    ignore_sigxfsz();
    std::process::ExitCode::from(cli::entry::main_code(std::env::args_os().collect()))
}
