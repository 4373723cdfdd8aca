//! The `variance_components` section of the result file (docs/formats.md
//! "Variance components"): each component's σ with its 1σ, redundancy and
//! rows, their correlation, and the rounds the estimation took.

use crate::calib::variance::{Component, ComponentEstimate, VarianceComponents};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ComponentOut {
    /// `range`, `angle`, `isotropic` or `repeatability`.
    pub component: String,
    /// σ in `unit` (the length unit; µrad for the angle).
    pub sigma: f64,
    /// 1σ of `sigma` (REML's information); null at the boundary.
    pub std: Option<f64>,
    pub unit: String,
    /// The group's redundancy (its share of the degrees of freedom) and rows.
    pub redundancy: f64,
    pub rows: f64,
    /// Held at its boundary (the data cannot tell it from zero; written only when true).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub at_boundary: bool,
    /// At the boundary: the σ's one-sided 95 % upper bound in `unit`, what a
    /// prediction's σ uses (written only then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct VarianceOut {
    /// How they were estimated.
    pub method: String,
    pub components: Vec<ComponentOut>,
    /// Correlation of the components' estimates (their order).
    pub correlation: Vec<Vec<f64>>,
    /// Re-weight-and-refit rounds, and whether the factors settled.
    pub iterations: usize,
    pub converged: bool,
}

pub const VC_METHOD: &str = "LS-VCE (REML Fisher scoring), re-weighted and refitted";

fn scale(c: Component, mm_per_unit: f64, unit: &str) -> (f64, String) {
    if c.is_angle() {
        (1e6, "urad".into())
    } else {
        (1.0 / mm_per_unit, unit.into())
    }
}

/// The section of estimated components, lengths in the unit of `mm_per_unit` mm named `unit`.
pub fn variance_out(v: &VarianceComponents, mm_per_unit: f64, unit: &str) -> VarianceOut {
    VarianceOut {
        method: VC_METHOD.into(),
        components: v
            .components
            .iter()
            .map(|e| {
                let (k, u) = scale(e.component, mm_per_unit, unit);
                ComponentOut {
                    component: e.component.name().into(),
                    sigma: e.sigma * k,
                    std: (!e.at_boundary).then_some(e.std * k),
                    unit: u,
                    redundancy: e.redundancy,
                    rows: e.rows,
                    at_boundary: e.at_boundary,
                    upper: e.upper.filter(|_| e.at_boundary).map(|u| u * k),
                }
            })
            .collect(),
        correlation: v.correlation.clone(),
        iterations: v.iterations,
        converged: v.converged,
    }
}

/// The components back in internal units (mm, rad); a malformed section is refused.
pub fn variance_in(v: &VarianceOut, mm_per_unit: f64, unit: &str) -> Result<VarianceComponents> {
    let components = v.components.iter().map(|c| component_in(c, mm_per_unit, unit).map_err(Error::Options)).collect::<Result<_>>()?;
    Ok(VarianceComponents { components, correlation: v.correlation.clone(), iterations: v.iterations, converged: v.converged })
}

/// One component of the section in internal units, checked (the result
/// reader calls it per component, to refuse at the component's line).
pub fn component_in(c: &ComponentOut, mm_per_unit: f64, unit: &str) -> std::result::Result<ComponentEstimate, String> {
    let k = Component::parse(&c.component)
        .ok_or_else(|| format!("variance_components: unknown component {}", crate::error::quote(&c.component)))?;
    let (f, _) = scale(k, mm_per_unit, unit);
    let std = match (c.std, c.at_boundary) {
        (Some(s), false) => s,
        (None, true) => 0.0,
        _ => return Err(format!("variance_components: {}'s std is null exactly when it is at_boundary", k.name())),
    };
    if !(c.sigma.is_finite() && c.sigma >= 0.0 && std.is_finite() && std >= 0.0) {
        return Err(format!("variance_components: {}'s sigma and std must be finite and not negative", c.component));
    }
    if let Some(u) = c.upper {
        if !c.at_boundary {
            return Err(format!("variance_components: {}'s upper is given but it is not at_boundary", c.component));
        }
        if !(u.is_finite() && u >= c.sigma) {
            return Err(format!("variance_components: {}'s upper must be finite and at least its sigma", c.component));
        }
    }
    Ok(ComponentEstimate {
        component: k,
        sigma: c.sigma / f,
        std: std / f,
        redundancy: c.redundancy,
        rows: c.rows,
        at_boundary: c.at_boundary,
        upper: c.upper.map(|u| u / f),
    })
}
