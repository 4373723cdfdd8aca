//! What a calibration works on: the robot description and the measured
//! dataset, in internal units (mm, radians). `formats` fills these from files.
//!
//! The files: `robot.rs` the robot ([`Robot`], its units, couplings,
//! limits, cell); `tracker.rs` the tracker's noise model; `fix.rs` held
//! coordinates and priors; `dataset.rs` the measurements ([`Dataset`]);
//! `validate.rs` the rules a dataset obeys, each failure at `FILE:LINE`.

mod dataset;
mod fix;
mod robot;
mod tracker;
mod validate;

pub use dataset::{Dataset, Point, Pose, Sweep, SweepsFrom};
pub use fix::{fix_name, Fix, HoldFrom, PriorSpec};
pub use robot::{Cell, Coupling, JointLimit, LengthUnit, NominalUrdf, ReportMeta, Robot, TargetSpec, DEFAULT_CONE_DEG};
pub use tracker::TrackerModel;
