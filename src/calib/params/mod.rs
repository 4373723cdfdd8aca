//! The parameters of the circle and chain fits, declared in one place
//! (issue #10 item 3, docs/theory.md §5.5).
//!
//! Every unknown of a fit belongs to a [`Family`]: the axes, the targets,
//! each pose's value of the swept joint, the joint-angle terms'
//! coefficients. This file is the family table: one `match` arm per family
//! in each of the methods of `impl Family` says
//!
//! - which instances exist in a scope ([`Family::instances`], [`Family::exists`]):
//!   an axis per joint the scope fits, a target only where the scope sees it,
//!   a value at each pose of a sweep but its first (θ = 0 there), one
//!   coefficient block with readings and a term set;
//! - its block: manifold and so ambient and tangent size, per instance
//!   ([`Family::manifold`]: by the joint's kind for an axis), and whether the
//!   Schur complement eliminates it ([`Family::eliminated`]);
//! - how its values are taken from and written back to the [`Estimate`]
//!   ([`Family::take`], [`Family::put`]);
//! - how it enters a residual ([`Family::touched`]: the instances a point's
//!   residual depends on). A point's block list is the families in
//!   [`Family::ALL`]'s order, each with its existing touched instances; the
//!   cost functions ([`super::kernel::SweepPoint`],
//!   [`super::chain_cost::ChainPoint`]) find their blocks and Jacobian
//!   columns through the point's [`Slots`], not by fixed indices;
//! - the typed names of its tangent coordinates ([`Family::coordinates`],
//!   [`Coord`]) for identifiability and its messages;
//! - its 1σ for the result ([`Family::sigma`]).
//!
//! The generic code loops over the table: [`Table::add`] (the blocks of
//! `refine::build`), [`Table::for_point`] (a residual's blocks),
//! [`Table::read_back`], [`Table::coordinates`], [`parameter_count`] (the
//! degrees of freedom of the outlier tests' scale), [`Table::sigma`] (the
//! result's σ), and `Refined::blocks` ([`Table::get`]) for anyone who needs a
//! block of the covariance.
//!
//! **Adding a family** (a per-joint gear-ratio scale, say):
//!
//! 1. this folder: a `Family` variant (this file; in `ALL`, in declaration
//!    order) and its arm in each method of `impl Family` (`family.rs`: the
//!    compiler lists them, every match is exhaustive), its field in
//!    [`Estimate`] (this file), its [`Coord`] variant and name (`coord.rs`),
//!    its σ (`Family::sigma`, `family.rs`);
//! 2. the cost function of each residual it enters (`chain_cost.rs`
//!    and/or `kernel.rs`): its values at `slots.block(Family::…)`, its
//!    Jacobian columns at `slots.col(Family::…)`.
//!
//! That is all for a family the result reports through identifiability
//! (names, σ, correlations, null-space messages: from the table). Only an
//! output of its own (a new key of the result file) needs a third place,
//! the result: its `Calibration` field (`result.rs`), filled in
//! `identify_chain` from `Refined::sigma` (`method_chain.rs`), written by
//! `formats/result/`.
//!
//! The unit test (`tests.rs`) walks the table on simulated robots (revolute and
//! prismatic joints, with and without readings, with terms, chain and sweep
//! scopes) and fails for a family declared inconsistently: blocks against
//! the table, every residual's Jacobian (so its slots) against central
//! differences, the coordinate names against the covariance's size and
//! blocks, the outlier tests' degrees of freedom against nlls' count, values
//! taken and written back.
//!
//! The files: this one the types every family shares ([`Estimate`],
//! [`Family`], [`Residual`]); `context.rs` what decides which instances exist
//! ([`Context`]) and the result's [`Sigma`]; `family.rs` the table itself
//! (`impl Family`); `table.rs` the generic code over it ([`Table`],
//! [`Slots`], [`parameter_count`]); `coord.rs` the typed coordinate names
//! ([`Coord`], [`Block`]); `tests.rs` the walk.

mod context;
mod coord;
mod family;
mod table;
#[cfg(test)]
pub(crate) mod test_cases;
#[cfg(test)]
mod tests;

pub use context::{Context, Sigma};
pub use coord::{Block, Coord};
pub use family::{axis_coordinates, axis_manifold, nudge_axis, target_coordinates, Touched};
pub use table::{parameter_count, Slots, Table};

use super::curve::CurveFit;
use super::refine::Scope;
use super::terms_cost::TermFit;
use super::Dataset;
use crate::geom::{AxisLine, Vec3};
use std::sync::Arc;

/// Current values: axes, targets and per-pose θ (relative to the reference,
/// or for `Scope::Sweep` relative to the sweep's first pose).
///
/// With joint-angle terms (`terms`, readings only) `thetas` holds each
/// pose's effective values `base + Σ c φ` at the current `coefficients`.
#[derive(Clone, Debug, Default)]
pub struct Estimate {
    pub lines: Vec<AxisLine>,
    pub targets: Vec<Vec3>,
    pub thetas: Vec<Vec<f64>>,
    /// The term set being fitted, with each pose's base values and φ.
    pub terms: Option<Arc<TermFit>>,
    pub coefficients: Vec<f64>,
    /// The tracker's drift over the run (readings only): its basis and each
    /// pose's time, and one coefficient block per basis function
    /// (`(p mm, ρ · DRIFT_LEVER_MM)`; the first held at zero).
    pub drift: Option<Arc<super::drift::DriftFit>>,
    pub drift_coefficients: Vec<[f64; 6]>,
    /// The `curve` tables being fitted (per pose base values and basis rows)
    /// and their coefficients (global order, held ones zero).
    pub curve: Option<Arc<CurveFit>>,
    pub curve_coefficients: Vec<f64>,
    /// With latent joint angles (`identify --joint-angles latent`,
    /// [`super::latent`]): which joints, their priors' σs, and per pose the
    /// fitted offsets δ of those joints from their readings (added to
    /// `thetas`; each pose's δ an eliminated block).
    pub latent: Option<Arc<super::latent::LatentFit>>,
    pub latent_values: Vec<Vec<f64>>,
}

impl Estimate {
    /// Every pose's effective joint values from the base values, the terms'
    /// and the curves' coefficients (with neither, left as they are).
    pub fn refresh_thetas(&mut self) {
        let base = match (&self.curve, &self.terms, &self.latent) {
            (Some(c), _, _) => &c.base,
            (None, Some(t), _) => &t.base,
            (None, None, Some(l)) => &l.base,
            (None, None, None) => return,
        };
        for p in 0..base.len() {
            let mut th = base[p].clone();
            if let Some(t) = &self.terms {
                for ((j, f), ci) in t.phi[p].iter().zip(&self.coefficients) {
                    th[*j] += ci * f;
                }
            }
            if let Some(c) = &self.curve {
                c.add_to(p, &self.curve_coefficients, &mut th);
            }
            if let (Some(l), Some(d)) = (&self.latent, self.latent_values.get(p)) {
                l.add_to(d, &mut th);
            }
            self.thetas[p] = th;
        }
    }

    /// Chain point `y` of pose `p` as the tracker saw it: through the drift
    /// at the pose's time (unchanged without a drift model).
    pub fn drifted(&self, p: usize, y: Vec3) -> Vec3 {
        match &self.drift {
            Some(d) => super::drift::apply(&d.at_pose(&self.drift_coefficients, p), &d.basis.centre, &y),
            None => y,
        }
    }
}

/// Declares [`Family`] and [`Family::ALL`] from one list, so a new family
/// is in `ALL` by construction (in declaration order: a family's index is
/// its place in every block list).
macro_rules! families {
    (
        $(#[$m:meta])*
        pub enum $name:ident { $( $(#[$vm:meta])* $var:ident ),+ $(,)? }
    ) => {
        $(#[$m])*
        pub enum $name {
            $( $(#[$vm])* $var ),+
        }

        impl $name {
            /// Every family, in the order of their blocks in the problem and in each
            /// residual's block list (so in the covariance).
            pub const ALL: [$name; [$( stringify!($var) ),+].len()] = [$( $name::$var ),+];
        }
    };
}

families! {
    /// A family of parameter blocks of the fit (module doc).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub enum Family {
        /// Per joint (instance = joint, from 0): revolute the line `[c, n]`
        /// (`Manifold::Line`), prismatic the direction `n` (`UnitVector3`).
        Axis,
        /// Per target (instance = target): its position at the reference
        /// (`Euclidean(3)`), where the scope sees it.
        Target,
        /// Per pose (instance = pose), without readings: the swept joint's value
        /// (`Euclidean(1)`, eliminated), except at a sweep's first pose.
        Value,
        /// With readings and a term set: the terms' coefficients, one block
        /// (instance 0, `Euclidean(k)`).
        Terms,
        /// With readings and a drift model: per basis function of the drift in
        /// time (instance = function, `Euclidean(6)`: translation mm, rotation
        /// × [`super::drift::DRIFT_LEVER_MM`]), but the first (held at zero: the
        /// chain absorbs a constant transform).
        Drift,
        /// With readings and `curve` tables: each spline coefficient its own
        /// block (instance = global coefficient index, `Euclidean(1)`), the held
        /// (gauge) ones absent; a point touches the four of each curve at its reading.
        Curve,
    }
}

/// The residuals the families enter: which cost function a point is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Residual {
    /// [`super::kernel::SweepPoint`]: a point of a sweep, its joint's value free.
    Sweep,
    /// [`super::chain_cost::ChainPoint`]: a point of a pose with readings.
    Chain,
}

/// The poses a scope fits.
pub(crate) fn poses_in(ds: &Dataset, scope: Scope) -> Vec<usize> {
    match scope {
        Scope::Sweep(si) => ds.sweeps[si].poses.clone(),
        Scope::Chain => (0..ds.poses.len()).collect(),
    }
}

/// Whether a pose's joint values are fixed by readings in this scope.
pub(crate) fn uses_readings(ds: &Dataset, scope: Scope) -> bool {
    ds.has_readings && scope == Scope::Chain
}

/// Whether pose `p` is its sweep's first (its value 0 by definition).
fn first_of_sweep(ds: &Dataset, p: usize) -> bool {
    ds.poses[p].sweep.is_some_and(|s| ds.sweeps[s].poses[0] == p)
}
