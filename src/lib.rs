//! axcal: geometric calibration of serial robots from laser-tracker data.
//!
//! Layers, lowest first (each imports only from those above it in this list):
//! [`geom`] → [`linalg`] → [`nlls`] → [`fit`] → [`kin`] → [`calib`] → [`sim`] → [`iso9283`] → [`io`].
//! The `axcal` binary (`src/main.rs`, `src/cli/`) is glue over these.

// Index loops over joints and parameters mirror the equations; iterator
// chains would hide which index is which.
#![allow(clippy::needless_range_loop)]

pub mod calib;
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
