//! Prior against posterior of every placed prior, for the result.

use super::*;

/// Prior against posterior of every placed prior, from the fit's values
/// `est` (in `problem`) and covariance (σ² = 1, measurement rows whitened
/// by σ̂). An axis prior's figures are per component (the RMS of the two
/// tilts' or moves' σ) and its value the fitted axis' deviation from the
/// nominal (the angle, the distance across at the nominal's point).
pub(crate) fn report(
    robot: &Robot,
    placed: &[Placed],
    est: &Estimate,
    blocks: &Table,
    cov: &Covariance,
    problem: &Problem,
) -> Vec<PriorReport> {
    let block_cov = |id| -> Option<(usize, usize)> { cov.offset(id) };
    placed
        .iter()
        .map(|p| {
            let spec = &robot.priors[p.spec];
            let (value, sd) = match &p.on {
                On::Coordinate { family, instance, k } => {
                    let id = blocks.get(*family, *instance).expect("a prior's block");
                    let var = block_cov(id).map_or(0.0, |(off, _)| cov.matrix[(off + k, off + k)]);
                    (problem.values(id)[*k], var.max(0.0).sqrt())
                }
                On::Axis { joint, position: false, n0, .. } => {
                    let id = blocks.get(Family::Axis, *joint).expect("an axis block");
                    let var = block_cov(id).map_or(0.0, |(off, _)| cov.matrix[(off, off)] + cov.matrix[(off + 1, off + 1)]);
                    let n = est.lines[*joint].dir;
                    (n.cross(n0).norm().atan2(n.dot(n0)), (var / 2.0).max(0.0).sqrt())
                }
                On::Axis { joint, position: true, p0, .. } => {
                    let l = est.lines[*joint];
                    let sd =
                        blocks.sigma(cov, robot, est, Family::Axis, *joint, p0).and_then(Sigma::axis).and_then(|s| s.point).unwrap_or(0.0);
                    ((l.foot(p0) - p0).norm(), sd / std::f64::consts::SQRT_2)
                }
                On::Dh { row, entry, frame } => {
                    let chain = frame.chain(&est.lines);
                    let joints = dh_joints(*row, frame.kinds.len());
                    let mut at = Vec::new();
                    for &j in &joints {
                        let id = blocks.get(Family::Axis, j).expect("an axis block");
                        let t = axis_manifold(frame.kinds[j]).tangent_size();
                        at.extend((0..t).map(|c| block_cov(id).map(|(off, _)| off + c)));
                    }
                    match dh_posterior(frame, &chain, *row, *entry, &at, &cov.matrix) {
                        Some((v, sd)) => (if p.unit == "deg" { p.mean + wrap_pi(v - p.mean) } else { v }, sd),
                        // the entry cannot be formed at the fit: no value, no σ (null, warned)
                        None => (f64::NAN, f64::NAN),
                    }
                }
            };
            if !(value.is_finite() && sd.is_finite()) {
                return PriorReport {
                    parameter: spec.parameter.clone(),
                    unit: p.unit.clone(),
                    prior_value: spec.value,
                    prior_sigma: spec.sigma,
                    posterior_value: None,
                    posterior_sigma: None,
                    prior_dominated: false,
                    source: spec.source.clone(),
                };
            }
            let posterior_sigma = sd * p.to_file;
            PriorReport {
                parameter: spec.parameter.clone(),
                unit: p.unit.clone(),
                prior_value: spec.value,
                prior_sigma: spec.sigma,
                posterior_value: Some(value * p.to_file),
                posterior_sigma: Some(posterior_sigma),
                prior_dominated: posterior_sigma > crate::tol::PRIOR_DOMINATED_RATIO * spec.sigma,
                source: spec.source.clone(),
            }
        })
        .collect()
}
