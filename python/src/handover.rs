//! The wheel's `axcal` console command (pyproject `[project.scripts]`):
//! the CLI's own code (src/cli/, compiled into this module by
//! `#[path]` in lib.rs), so `pip install ./python` gives the same command
//! the Rust binary is, parsing, messages and exit status included.

use pyo3::prelude::*;

/// Runs the `axcal` command line on `argv` (argv[0] first) with the GIL
/// released; returns its exit status (0 done, 2 bad input or usage, 1 else).
#[pyfunction]
pub fn run_cli(py: Python<'_>, argv: Vec<String>) -> u8 {
    py.detach(|| crate::cli::entry::main_code(argv.into_iter().map(Into::into).collect()))
}
