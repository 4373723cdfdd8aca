//! Runs a binary as a child with a watchdog, for the CLI regression tests
//! (tests/reliability_s*.rs): each names its own environment variable
//! that points it at another binary (to show by hand that a test fails on
//! an older one).

use super::TempDir;
use std::time::{Duration, Instant};

/// Runs `$env_var`'s binary, else this build's `axcal`, on `args` with
/// stdin closed: exit status (None when `watchdog` elapsed and the child
/// was killed), stdout, stderr. Output goes through files, so a child that
/// writes much cannot block on a full pipe while the watchdog polls.
pub fn run_bin(env_var: &str, watchdog: Duration, args: &[&str]) -> (Option<i32>, String, String) {
    let bin = std::env::var(env_var).unwrap_or_else(|_| env!("CARGO_BIN_EXE_axcal").to_string());
    let dir = TempDir::new(&format!("axcal-run-{}-{:?}", std::process::id(), std::thread::current().id()));
    let (so, se) = (dir.join("stdout"), dir.join("stderr"));
    let mut child = std::process::Command::new(bin)
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::fs::File::create(&so).unwrap())
        .stderr(std::fs::File::create(&se).unwrap())
        .spawn()
        .expect("run axcal");
    let t0 = Instant::now();
    let code = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s.code();
        }
        if t0.elapsed() > watchdog {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = |p: &std::path::Path| String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).into_owned();
    (code, text(&so), text(&se))
}

/// Exit 2 with one stderr line (warnings aside) beginning `begins` and
/// holding every one of `needles`, the message whole (not cut with '…');
/// the line.
pub fn assert_refused(env_var: &str, watchdog: Duration, args: &[&str], begins: &str, needles: &[&str]) -> String {
    let (code, _, err) = run_bin(env_var, watchdog, args);
    assert_eq!(code, Some(2), "{args:?} (None: still running after {} s): {err}", watchdog.as_secs());
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("axcal: warning:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with(begins), "begins '{begins}': {err}");
    for n in needles {
        assert!(lines[0].contains(n), "'{n}' in: {err}");
    }
    assert!(!lines[0].ends_with('…'), "cut: {err}");
    lines[0].to_string()
}
