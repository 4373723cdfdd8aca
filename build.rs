//! Links the `axcal` executable (only the binary targets: not the library,
//! its tests, the proc-macros or the Python module) as a position-dependent
//! executable on Linux: no run-time relocation of its image by the dynamic
//! loader (≈ 11,000 relative relocations, and the copy-on-write page faults
//! of the pages they touch, on every start). Measured on its own against the
//! same code linked PIE (docs/benchmarks.md, session 15): 7-11 % less CPU
//! on a 720-point identify, 78 fewer page faults, `axcal --version` 1.55 →
//! 1.27 ms. The code is still compiled position-independent, as every crate
//! is by default: PIC code links into a fixed-address executable unchanged
//! (the linker resolves its GOT entries statically), so this changes where
//! the image is loaded, not what it computes. ASLR of the heap, stack and
//! shared libraries is unaffected; the executable's own image is not
//! randomised.
//!
//! Not with `+crt-static` (a user's RUSTFLAGS, CARGO_ENCODED_RUSTFLAGS or a
//! `[target]` rustflags): rustc then links a static PIE (its rcrt1.o start
//! file relocates the image itself), and `-no-pie` on top of that gives a
//! binary that crashes at start (tests/build_script.rs). `cargo dist` passes
//! `+crt-static` to the final rustc only, with `relocation-model=static`: a
//! static non-PIE link, which `-no-pie` agrees with.

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=CARGO_ENCODED_RUSTFLAGS");
    let var = |k: &str| std::env::var(k).unwrap_or_default();
    let (os, env) = (var("CARGO_CFG_TARGET_OS"), var("CARGO_CFG_TARGET_ENV"));
    // the target's features as rustc reports them (every source of rustflags), and the flags themselves
    let features = var("CARGO_CFG_TARGET_FEATURE");
    let crt_static =
        features.split(',').any(|f| f == "crt-static") || var("CARGO_ENCODED_RUSTFLAGS").split('\u{1f}').any(|f| f.contains("+crt-static"));
    if os == "linux" && env == "gnu" && !crt_static {
        println!("cargo::rustc-link-arg-bins=-no-pie");
    }
}
