//! calib::priors' own tests (the closed-form ones are calib::prior_tests).

use super::*;

/// A DH prior whose row the fitted axes no longer form as the nominal's
/// (joint 1's standard row, axis 2 turned parallel to axis 1: a Hayati
/// row) has no posterior (None: null in the result, with a warning),
/// never a value NaN with σ 0; on the nominal's own axes it has both.
#[test]
fn an_unformable_dh_prior_has_no_posterior() {
    let robot = crate::sim::presets::industrial6();
    let nominal = robot.nominal.clone().unwrap();
    let base = Motion::identity();
    let (chain, _) = crate::kin::chain_from_dh(&nominal, &robot.joints, &base);
    let frame = DhFrame {
        base_from_tracker: base,
        nominal: nominal.clone(),
        kinds: robot.joints.clone(),
        points: chain.joints.iter().map(|j| j.line.point).collect(),
    };
    let at: Vec<Option<usize>> = (0..8).map(Some).collect();
    let cov = nalgebra::DMatrix::<f64>::identity(8, 8) * 1e-6;
    // joint 1's a (row 0, entry 2) on the nominal's own axes: 150 mm, a σ > 0
    let (v, sd) = dh_posterior(&frame, &chain, 0, 2, &at, &cov).expect("formed on the nominal");
    assert!((v - 150.0).abs() < 1e-9 && sd > 0.0 && sd.is_finite(), "{v} ± {sd}");
    let mut parallel = chain.clone();
    parallel.joints[1].line.dir = chain.joints[0].line.dir;
    assert_eq!(dh_posterior(&frame, &parallel, 0, 2, &at, &cov), None);
    let r = PriorReport {
        parameter: "joint 1 dh a".into(),
        unit: "mm".into(),
        prior_value: 150.0,
        prior_sigma: 0.1,
        posterior_value: None,
        posterior_sigma: None,
        prior_dominated: false,
        source: "test".into(),
    };
    let w = unformed_warnings(&[r.clone(), PriorReport { posterior_value: Some(1.0), posterior_sigma: Some(0.1), ..r }]);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("\"joint 1 dh a\"") && w[0].contains("null"), "{}", w[0]);
}
