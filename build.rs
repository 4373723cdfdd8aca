//! Links the `axcal` executable (only the binary targets: not the library,
//! its tests, the proc-macros or the Python module) as a position-dependent
//! executable on Linux: no run-time relocation of its image by the dynamic
//! loader (≈ 10,000 relative relocations, and the copy-on-write page faults
//! of the pages they touch, on every start; docs/benchmarks.md). The code is
//! still compiled position-independent, as every crate is by default: PIC
//! code links into a fixed-address executable unchanged (the linker
//! resolves its GOT entries statically), so this changes where the image is
//! loaded, not what it computes. ASLR of the heap, stack and shared
//! libraries is unaffected; the executable's own image is not randomised.

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let env = std::env::var("CARGO_CFG_TARGET_ENV").unwrap_or_default();
    if os == "linux" && env == "gnu" {
        println!("cargo::rustc-link-arg-bins=-no-pie");
    }
}
