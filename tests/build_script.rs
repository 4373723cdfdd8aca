//! The repository's build.rs, on a throwaway crate (a "hello" binary, no
//! dependencies: a few seconds a build): by default on Linux with glibc it
//! links the binary position-dependent (an `ET_EXEC` image), and under a
//! user's `+crt-static` (RUSTFLAGS or CARGO_ENCODED_RUSTFLAGS, with
//! `--target`, as a static build needs) it leaves the link to rustc's
//! static PIE, whose binary runs. With `-no-pie` added to that static PIE
//! the binary crashed at start (SIGSEGV, exit 139: the build.rs of session
//! 14).
//!
//! A static build needs glibc's static library (libc.a, Debian's
//! libc6-dev): where the C compiler finds none, the two `+crt-static` cases
//! are skipped, saying so on standard error (the default case still runs); any
//! other failure fails the test.

/// The throwaway crate's folder, removed when the test ends, passed or
/// failed (it holds three target folders: the test once left them behind
/// on every failed assertion).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
struct Scratch(std::path::PathBuf);

#[cfg(all(target_os = "linux", target_env = "gnu"))]
impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Where the C compiler (`$CC`, else `cc`: rustc's default linker) finds
/// glibc's static library, or why it finds none. `-print-file-name` prints
/// the bare name back when the file is on none of its paths.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn static_libc() -> Result<std::path::PathBuf, String> {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = std::process::Command::new(&cc).arg("-print-file-name=libc.a").output().map_err(|e| format!("{cc} did not run: {e}"))?;
    let p = std::path::PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    if out.status.success() && p.is_absolute() && p.is_file() {
        Ok(p)
    } else {
        Err(format!("{cc} -print-file-name=libc.a finds no libc.a (printed '{}'): static glibc is not installed", p.display()))
    }
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn build_script_links_no_pie_except_under_crt_static() {
    use std::io::Write as _;
    use std::path::Path;
    use std::process::Command;
    let dir = Scratch(std::env::temp_dir().join(format!("axcal-build-script-{}", std::process::id())));
    let dir = &dir.0;
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir.join("src")).unwrap();
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("build.rs"), dir.join("build.rs")).unwrap();
    std::fs::write(dir.join("Cargo.toml"), "[package]\nname = \"hello\"\nversion = \"0.1.0\"\nedition = \"2021\"\n\n[workspace]\n")
        .unwrap();
    std::fs::write(dir.join("src/main.rs"), "fn main() { println!(\"hello {}\", std::env::args().count()); }\n").unwrap();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let triple = format!("{}-unknown-linux-gnu", std::env::consts::ARCH);
    let libc = static_libc();
    // (what, extra environment, --target, the binary's ELF type: 2 ET_EXEC, 3 ET_DYN)
    type Case<'a> = (&'a str, Option<(&'a str, &'a str)>, bool, u16);
    let cases: [Case; 3] = [
        ("default", None, false, 2),
        ("RUSTFLAGS +crt-static", Some(("RUSTFLAGS", "-C target-feature=+crt-static")), true, 3),
        ("CARGO_ENCODED_RUSTFLAGS +crt-static", Some(("CARGO_ENCODED_RUSTFLAGS", "-C\u{1f}target-feature=+crt-static")), true, 3),
    ];
    for (k, (what, env, target, elf_type)) in cases.into_iter().enumerate() {
        if let (true, Err(why)) = (target, &libc) {
            // straight to standard error: the test harness captures println!
            // and eprintln! of a passing test, so the skip would not be seen
            let _ = writeln!(std::io::stderr(), "build_script: SKIPPED the case {what}: {why}");
            continue;
        }
        let target_dir = dir.join(format!("target{k}"));
        let mut cmd = Command::new(&cargo);
        cmd.current_dir(dir).args(["build", "--quiet", "--release"]).env("CARGO_TARGET_DIR", &target_dir);
        for v in ["RUSTFLAGS", "CARGO_ENCODED_RUSTFLAGS", "CARGO_BUILD_RUSTFLAGS", "CARGO_BUILD_TARGET"] {
            cmd.env_remove(v);
        }
        if let Some((k, v)) = env {
            cmd.env(k, v);
        }
        if target {
            cmd.args(["--target", &triple]);
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{what}: cargo build failed: {}", String::from_utf8_lossy(&out.stderr));
        let bin = if target { target_dir.join(&triple).join("release/hello") } else { target_dir.join("release/hello") };
        let image = std::fs::read(&bin).unwrap();
        assert_eq!(&image[..4], b"\x7fELF", "{what}: not an ELF file");
        assert_eq!(u16::from_le_bytes([image[16], image[17]]), elf_type, "{what}: ELF type (2 position-dependent, 3 PIE)");
        let run = Command::new(&bin).arg("x").output().unwrap();
        assert!(run.status.success(), "{what}: the binary did not run: {:?}", run.status);
        assert_eq!(String::from_utf8_lossy(&run.stdout), "hello 2\n", "{what}");
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
#[test]
fn build_script_links_no_pie_except_under_crt_static() {
    println!("build.rs adds -no-pie on Linux with glibc only: nothing to check on this target");
}
