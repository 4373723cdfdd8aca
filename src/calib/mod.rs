//! The calibration pipeline: dataset → closed form → circle fits → chain
//! refinement → result (docs/theory.md §6).

mod assemble;
mod closed_form;
mod data;
mod result;

pub use assemble::assemble;
pub use closed_form::{closed_form_sweep, SweepFit};
pub use data::{Coupling, Dataset, LengthUnit, Point, Pose, Robot, Sweep, TrackerModel};
pub use result::{AxisStd, Calibration, Method, Residuals, SweepReport};

use crate::error::Result;

/// Options of [`identify`].
#[derive(Clone, Debug)]
pub struct IdentifyOptions {
    pub method: Method,
    /// Consecutive axes within this angle (deg) of parallel get Hayati's β.
    pub parallel_deg: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions { method: Method::ClosedForm, parallel_deg: crate::tol::PARALLEL_AXES_DEG }
    }
}

/// Identifies the robot's axes and targets from a dataset.
pub fn identify(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions) -> Result<Calibration> {
    let fits = (0..ds.sweeps.len()).map(|si| closed_form_sweep(ds, robot, si)).collect::<Result<Vec<_>>>()?;
    match opts.method {
        Method::ClosedForm => assemble(robot, ds, &fits, Method::ClosedForm),
        other => Err(crate::Error::Options(format!("--method {} is not available in this build yet", other.name()))),
    }
}
