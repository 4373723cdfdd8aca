//! axcal: geometric calibration of serial robots from laser-tracker data.
//!
//! Layers, lowest first. A module uses only its own layer and those before it
//! (tests/architecture.rs fails on a `crate::` path that climbs; the map and
//! each layer's invariants: docs/architecture.md):
//!
//! 1. [`error`]: the error type and its exit codes
//! 2. [`choice`]: closed choices from one table (variants, their words, every-variant list)
//! 3. [`tol`]: every named threshold, each with its reason
//! 4. [`io`]: bytes in and out (bounded reads, atomic writes, records, JSON writer, hashes, XML escaping)
//! 5. [`geom`]: points, lines, rotations, motions
//! 6. [`linalg`]: small dense helpers over nalgebra/faer
//! 7. [`nlls`]: the one least-squares engine (problems, manifolds, LM, covariance)
//! 8. [`fit`]: circle, plane and two-pose fits on nlls
//! 9. [`kin`]: chains of joints, DH/MDH, forward kinematics
//! 10. [`limits`]: the ranges every input number is checked against
//! 11. [`calib`]: robots, datasets and the identification (methods, terms, verify, compensate)
//! 12. [`sim`]: the simulator and Monte Carlo studies
//! 13. [`plan`]: experiment design against the Cramér–Rao bound
//! 14. [`iso9283`]: ISO 9283 pose accuracy and repeatability
//! 15. [`formats`]: the files (robot, measurements, importers, result, URDF, study, a plan's files and its one library call)
//! 16. [`plot`]: SVG charts
//! 17. [`report`]: the HTML report
//!
//! The `axcal` binary (`src/main.rs`, `src/cli/`) is glue over these.

// Index loops over joints and parameters mirror the equations; iterator
// chains would hide which index is which.
#![allow(clippy::needless_range_loop)]
// SHA-256 is the sha2 crate's (with its own CPU dispatch): no unsafe here.
#![forbid(unsafe_code)]

pub mod calib;
pub mod choice;
pub mod error;
pub mod fit;
pub mod formats;
pub mod geom;
pub mod io;
pub mod iso9283;
pub mod kin;
pub mod limits;
pub mod linalg;
pub mod nlls;
pub mod plan;
pub mod plot;
pub mod report;
pub mod sim;
pub mod tol;

pub use error::{Error, Result};
