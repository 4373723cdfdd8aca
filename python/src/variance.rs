//! Variance components in Python (issue #21 item 6): `identify(...,
//! variance_components="auto"|"range,angle,..."`) estimates the noise from
//! the data as `axcal identify --variance-components` does, and
//! `Calibration.variance_components` gives each component's σ with its 1σ,
//! redundancy and rows, their correlation and the rounds taken, in the
//! result file's units (the length unit; µrad for the angle).

use crate::{options_err, Calibration, R};
use axcal::calib::variance::VcSpec;
use axcal::calib::{Dataset, Robot};
use pyo3::prelude::*;

/// The `variance_components` argument as the CLI's option: None stays off;
/// a bad list is an `OptionsError` with the CLI's message.
pub fn spec(v: Option<&str>, robot: &Robot, ds: &Dataset) -> R<Option<VcSpec>> {
    v.map(|s| VcSpec::parse(s, robot, ds).map_err(options_err)).transpose()
}

/// One component: (name, σ, 1σ of σ, unit, redundancy, rows).
/// (name, σ, its 1σ: None at the boundary, unit, redundancy, rows)
type ComponentOut = (String, f64, Option<f64>, String, f64, f64);

/// The result's variance components: None when it holds none; else the
/// components, the correlation of their estimates, the rounds and whether
/// the factors settled.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn calibration_variance_components(cal: &Calibration) -> Option<(Vec<ComponentOut>, Vec<Vec<f64>>, usize, bool)> {
    let v = cal.file.variance_components.as_ref()?;
    let comps = v.components.iter().map(|c| (c.component.clone(), c.sigma, c.std, c.unit.clone(), c.redundancy, c.rows)).collect();
    Some((comps, v.correlation.clone(), v.iterations, v.converged))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(calibration_variance_components, m)?)?;
    Ok(())
}
