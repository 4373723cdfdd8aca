//! compensate through the whole calibrated model (issue #21 item 7): curve
//! tables, the tracker's drift, and a joint outside a table's calibrated
//! range flagged with its own status and the range.
mod common;
use axcal::calib::curve::{Curve, FittedCurve};
use axcal::calib::drift::DriftOptions;
use axcal::calib::{compensate_row, compensate_row_approach, identify, IdentifyOptions, RowStatus};
use axcal::formats::result_file;
use axcal::geom::Vec3;
use axcal::sim::{presets, simulate, DriftShape, Noise, SimDrift, SimOptions, Simulation};
use nalgebra::{Point3, Rotation3};

/// nalgebra's Euler rotation (Rz Ry Rx) about the tracker's origin: the
/// simulator's drift written independently of the engine.
fn drifted(d: &[f64; 6], y: &Vec3) -> Vec3 {
    Rotation3::from_euler_angles(d[3], d[4], d[5]) * y + Vec3::new(d[0], d[1], d[2])
}

const POSES: usize = 80;

/// 80 free poses of the industrial arm, zero noise: true spline tables on
/// joints 2 and 3 (on the knots `2:curve:15deg` makes, 0.05° amplitude) and
/// a cubic warm-up of the tracker (0.1 mm, 40 µrad); the points recomputed
/// here from the truth: `D(t) · chain(θ + s(q))`.
fn sim() -> (Simulation, Vec<FittedCurve>, SimDrift) {
    let drift =
        SimDrift { centre: Vec3::zeros(), warmup: [0.08, -0.05, 0.06, 20e-6, -10e-6, 30e-6], shape: DriftShape::Cubic, steps: vec![] };
    let opts = SimOptions {
        seed: 5,
        readings: true,
        free_poses: POSES,
        targets: 1,
        noise: Noise::Isotropic { sigma: 0.0 },
        drift: Some(drift.clone()),
        ..Default::default()
    };
    let mut s = simulate(&presets::industrial6(), &opts);
    let ranges = axcal::calib::curve_fit::ranges(&s.dataset, 6);
    let truth: Vec<FittedCurve> = [1usize, 2]
        .iter()
        .map(|&j| {
            let curve = Curve::new(j, ranges[j].0, ranges[j].1, 15f64.to_radians(), true, f64::INFINITY, false);
            let coefficients = (0..curve.count()).map(|k| 0.05f64.to_radians() * (0.9 * k as f64 + j as f64).sin()).collect();
            FittedCurve { curve, coefficients, covariance: None }
        })
        .collect();
    for p in 0..s.dataset.poses.len() {
        let th = true_theta(&s, &truth, s.dataset.poses[p].q.as_ref().unwrap()).unwrap();
        let t = s.dataset.poses[p].time.unwrap();
        for (ti, pt) in s.dataset.poses[p].points.iter_mut().enumerate() {
            if let Some(pt) = pt {
                pt.pos = drifted(&drift.at(t, POSES), &s.truth.chain.predict(&th, &s.truth.targets[ti]));
                pt.sigma = Some(1e-3);
            }
        }
    }
    (s, truth, drift)
}

/// The true robot's joint values at readings `q` (None outside the true tables' range).
fn true_theta(s: &Simulation, truth: &[FittedCurve], q: &[f64]) -> Option<Vec<f64>> {
    let mut th: Vec<f64> = q.iter().zip(&s.truth.reference_q).map(|(a, b)| a - b).collect();
    for c in truth {
        th[c.curve.joint] += c.correction(q[c.curve.joint])?;
    }
    Some(th)
}

/// Zero noise: compensating positions the true robot reaches at
/// calibration readings (inside the tables' range), at the run's end and at
/// a given time, gives joint values at which the true robot (the
/// simulator's chain with its tables, through nalgebra's drift at that
/// time) is at the desired point to 1e-6 mm; the same rows compensated
/// without the tables or without the drift miss by far more. A desired
/// point the true robot reaches with joint 2 beyond its table's range is
/// flagged `outside-table-range`, with the joint and the range in the
/// message (before: `unreachable`).
#[test]
fn compensation_inverts_tables_and_drift_and_flags_the_range() {
    let (s, truth, drift) = sim();
    let mut o = IdentifyOptions::default();
    o.set_terms(&s.robot, Some("2:curve:15deg:inf,3:curve:15deg:inf"), 5, 1).unwrap();
    o.drift = Some(DriftOptions { intervals: Some(1), breaks: vec![], centre: Some(Vec3::zeros()) });
    let cal = identify(&s.robot, &s.dataset, &o).unwrap();
    println!("fit rms {:e} mm", cal.residuals.rms);
    let file = result_file(&cal, s.robot.length_unit, 1.0, false).unwrap();
    let model = file.model_for(&s.robot).unwrap();
    let reg = file.registration(&s.robot).expect("a nominal registration");
    assert!(model.curves.is_some() && model.drift.is_some());
    let name = s.dataset.targets[0].clone();
    let tcp = s.truth.targets[0];
    let end = (POSES - 1) as f64;
    let (mut worst, mut worst_bare) = (0.0f64, f64::INFINITY);
    for (k, p) in [3usize, 17, 29, 44, 61].into_iter().enumerate() {
        let q = s.dataset.poses[p].q.clone().unwrap();
        // the row's time: the run's end (None) or a time in the run
        let time = if k % 2 == 0 { None } else { Some(10.0 + 9.0 * k as f64) };
        let d = drift.at(time.unwrap_or(end), POSES);
        let x = drifted(&d, &s.truth.chain.predict(&true_theta(&s, &truth, &q).unwrap(), &tcp));
        let desired = (reg.tracker_from_base.inverse() * Point3::from(x)).coords;
        let seed: Vec<f64> = q.iter().map(|v| v + 0.01).collect();
        let row = compensate_row_approach(&model, &reg, &s.robot, 0, &name, &desired, Some(&seed), (&[], time), 1e-6, 0.0);
        assert_eq!(row.status, RowStatus::Ok, "pose {p}: {:?} {:?}", row.residual, row.message);
        let qc = row.solution.unwrap().q;
        let th = true_theta(&s, &truth, &qc).expect("inside the true tables");
        let e = (drifted(&d, &s.truth.chain.predict(&th, &tcp)) - x).norm();
        worst = worst.max(e);
        // the same row without the tables, and without the drift
        for bare in [axcal::calib::Model { curves: None, ..model.clone() }, axcal::calib::Model { drift: None, ..model.clone() }] {
            let r = compensate_row_approach(&bare, &reg, &s.robot, 0, &name, &desired, Some(&seed), (&[], time), 1e-6, 0.0);
            let qb = r.solution.unwrap().q;
            let th = true_theta(&s, &truth, &qb).expect("inside the true tables");
            worst_bare = worst_bare.min((drifted(&d, &s.truth.chain.predict(&th, &tcp)) - x).norm());
        }
    }
    println!("true robot at the compensated joint values: worst {worst:e} mm; without tables or drift: best {worst_bare:e} mm");
    assert!(worst < 1e-6, "{worst:e} mm");
    assert!(worst_bare > 1e-3, "leaving out the tables or the drift must matter: {worst_bare:e} mm");

    // joint 2 beyond its table: the geometry alone puts the point there
    let hi = model.curves.as_ref().unwrap().of(1).unwrap().curve.hi;
    let mut q = s.dataset.poses[8].q.clone().unwrap();
    q[1] = hi + 4f64.to_radians();
    let th: Vec<f64> = q.iter().zip(&s.truth.reference_q).map(|(a, b)| a - b).collect();
    let x = drifted(&drift.at(end, POSES), &s.truth.chain.predict(&th, &tcp));
    let desired = (reg.tracker_from_base.inverse() * Point3::from(x)).coords;
    let row = compensate_row(&model, &reg, &s.robot, 0, &name, &desired, Some(&q), 1e-6, 0.0);
    assert_eq!(row.status, RowStatus::OutsideTableRange, "{:?}", row.residual);
    assert_eq!(row.status.name(), "outside-table-range");
    let m = row.message.unwrap();
    let range = format!("{:.4}..{:.4} deg", model.curves.as_ref().unwrap().of(1).unwrap().curve.lo.to_degrees(), hi.to_degrees());
    assert!(m.contains("joint 2 reading") && m.contains(&range), "{m} (wanted {range})");
    assert!(row.solution.unwrap().q[1] > hi, "the solution's joint 2 is beyond the range");
}
