//! The calibration pipeline: dataset → closed form → circle fits → chain
//! refinement → result (docs/theory.md §6).

mod assemble;
mod chain_cost;
mod closed_form;
mod data;
mod methods;
pub mod refine;
pub mod register;
mod result;
pub mod uncertainty;

pub use assemble::assemble;
pub use chain_cost::ChainPoint;
pub use closed_form::{closed_form_sweep, SweepFit};
pub use data::{Coupling, Dataset, LengthUnit, Point, Pose, Robot, Sweep, TrackerModel};
pub use methods::{circle_sweep, identify_chain, identify_circle};
pub use result::{AxisStd, Calibration, DhStd, Identifiability, Method, Residuals, SweepReport};

use crate::error::Result;

/// Options of [`identify`].
#[derive(Clone, Debug)]
pub struct IdentifyOptions {
    pub method: Method,
    /// Consecutive axes within this angle (deg) of parallel get Hayati's β.
    pub parallel_deg: f64,
    /// Robust refinement (circle and chain).
    pub refine: refine::RefineOptions,
    /// Without readings: refuse (instead of warning) when a sweep's home moved.
    pub refuse_moved_home: bool,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            method: Method::Chain,
            parallel_deg: crate::tol::PARALLEL_AXES_DEG,
            refine: refine::RefineOptions::default(),
            refuse_moved_home: false,
        }
    }
}

/// Identifies the robot's axes and targets from a dataset.
pub fn identify(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions) -> Result<Calibration> {
    match opts.method {
        Method::ClosedForm => {
            let fits = (0..ds.sweeps.len()).map(|si| closed_form_sweep(ds, robot, si)).collect::<Result<Vec<_>>>()?;
            assemble(robot, ds, &fits, Method::ClosedForm)
        }
        Method::Circle => identify_circle(robot, ds, opts),
        Method::Chain => identify_chain(robot, ds, opts),
    }
}
