//! Approach direction columns (issue #21 item 5): `dir1..dirN` in a
//! measurement file give each joint's approach sign to the `direction`
//! term, so a single held-out pose is predicted as the robot approached it.
mod common;
use axcal::calib::{identify, last_motion_signs, verify, Dataset, IdentifyOptions, TermKind, TermSet};
use axcal::error::Error;
use axcal::formats::{parse_measurements, result_file, write_measurements};
use axcal::sim::{simulate, Noise, SimOptions};
use std::path::Path;

/// Zero noise, a backlash of 3e-4 rad on joint 5: each validation pose
/// alone, with its true approach signs in dir columns, is predicted to
/// 1e-10 relative to the arm's size (the exact model); the same pose
/// without them (sign 0) is off by the backlash's lever, far above it.
#[test]
fn a_single_pose_with_its_approach_is_predicted_exactly() {
    let robot = common::terms::six();
    let mut set = TermSet::none(6);
    set.insert(4, TermKind::Direction);
    let s = simulate(
        &robot,
        &SimOptions {
            seed: 5,
            noise: Noise::Isotropic { sigma: 0.0 },
            readings: true,
            free_poses: 60,
            targets: 3,
            validation_poses: 30,
            terms: Some((set.clone(), vec![3e-4])),
            ..Default::default()
        },
    );
    let cal = identify(&s.robot, &s.dataset, &IdentifyOptions { terms: Some(set), ..Default::default() }).unwrap();
    let model = result_file(&cal, s.robot.length_unit, 0.5, false).unwrap().model_for(&s.robot).unwrap();
    // the truth's approach signs: the validation run's own measuring order
    let signs = last_motion_signs(&s.validation);
    let (mut with_dir, mut without, mut moved) = (0.0f64, 0.0f64, 0);
    for (k, sign) in signs.iter().enumerate() {
        let one = Dataset { poses: vec![s.validation.poses[k].clone()], sweeps: vec![], ..s.validation.clone() };
        let given = Dataset { approach: Some(vec![sign.clone()]), ..one.clone() };
        with_dir = with_dir.max(verify(&model, None, &given).unwrap().after.max);
        if sign[4] != 0.0 {
            moved += 1;
            without = without.max(verify(&model, None, &one).unwrap().after.max);
        }
    }
    println!("{moved} poses approached: max error with dir columns {with_dir:e} mm, without {without:e} mm");
    assert!(moved >= 20, "the run moves joint 5 before most poses ({moved})");
    // the arm spans ~1000 mm: 1e-10 relative (measured 2.5e-11 mm)
    assert!(with_dir < 1e-7, "with its approach: {with_dir:e} mm");
    assert!(without > 1e-2, "without it the backlash is missing: {without:e} mm");
}

/// dir columns are read, written back (the same signs), and refused where bad.
#[test]
fn dir_columns_round_trip_and_refuse_bad_values() {
    let robot = axcal::calib::Robot { joints: vec![axcal::kin::JointKind::Revolute; 2], ..Default::default() };
    let text =
        "pose,joint,target,x,y,z,q1,q2,dir1,dir2\np1,0,S1,1,2,3,0.1,0.2,1,-1\np1,0,S2,1,2,40,0.1,0.2,1,-1\np2,0,S1,1,2,3,0.3,0.2,0,1\n";
    let ds = parse_measurements(text, Path::new("m.csv"), &robot).unwrap();
    assert_eq!(ds.approach, Some(vec![vec![1.0, -1.0], vec![0.0, 1.0]]));
    assert_eq!(last_motion_signs(&ds), vec![vec![1.0, -1.0], vec![0.0, 1.0]]);
    let back = parse_measurements(&write_measurements(&ds, &robot, ""), Path::new("w.csv"), &robot).unwrap();
    assert_eq!(back.approach, ds.approach);
    let bad = |t: &str, want: &str| {
        let e = parse_measurements(t, Path::new("m.csv"), &robot).unwrap_err();
        assert!(matches!(e, Error::Input { .. }), "{e}");
        let m = e.to_string();
        assert!(m.contains(want), "{m} (wanted {want})");
    };
    bad("pose,joint,target,x,y,z,q1,q2,dir1,dir2\np1,0,S1,1,2,3,0.1,0.2,2,1\n", "m.csv:2: column 'dir1': 2 is not an approach direction");
    bad("pose,joint,target,x,y,z,q1,q2,dir1\np1,0,S1,1,2,3,0.1,0.2,1\n", "m.csv:1: missing column 'dir2'");
    bad("pose,joint,target,x,y,z,q1,q2,dir1,dir2,dir3\np1,0,S1,1,2,3,0.1,0.2,1,1,1\n", "m.csv:1: column 'dir3'");
    bad(
        "pose,joint,target,x,y,z,q1,q2,dir1,dir2\np1,0,S1,1,2,3,0.1,0.2,1,1\np1,0,S2,1,2,40,0.1,0.2,-1,1\n",
        "m.csv:3: pose 'p1' has dir1 = -1 here but 1 on line 2",
    );
}
