//! Joint-angle error terms (issue 12): the robot file's `[[terms]]`,
//! `[[mass]]`, `gravity` and tracker `position`, read and refused where bad.

mod common;
use axcal::calib::{gravity_torques, LinkMass, TermKind, TermSet};
use axcal::error::Error;
use axcal::formats::{read_robot, robot_to_toml};
use axcal::geom::Vec3;
use axcal::kin::{DhRow, JointKind};
use std::path::PathBuf;

/// `text` as robot.toml in a scratch folder, removed when the guard drops.
fn write(name: &str, text: &str) -> (common::TempDir, PathBuf) {
    let dir = common::TempDir::new(&format!("axcal-terms-{}-{name}", std::process::id()));
    let p = dir.join("robot.toml");
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

const NOMINAL3: &str = "
[[nominal]]
theta = 0.0
d = 300.0
a = 0.0
alpha = 90.0

[[nominal]]
theta = 0.0
d = 0.0
a = 500.0
alpha = 0.0

[[nominal]]
theta = 0.0
d = 0.0
a = 400.0
alpha = 0.0
";

#[test]
fn terms_masses_gravity_and_tracker_position_are_read() {
    let text = format!(
        "joints = [\"R\", \"R\", \"R\"]\nlength_unit = \"m\"\ngravity = [0.0, 0.0, -2.0]\n\n[tracker]\nsigma_range = 0.00001\nsigma_angle_urad = 5.0\nposition = [1.0, -2.0, 0.5]\n\n[[terms]]\njoint = 2\nuse = [\"scale\", \"harmonic1\", \"gravity\", \"gravity@3\"]\n\n[[terms]]\njoint = 3\nuse = [\"direction\"]\n\n[[mass]]\nlink = 2\nkg = 8.0\ncom = [-0.25, 0.0, 0.01]\n\n[[mass]]\nlink = 3\nkg = 3.0\ncom = [-0.2, 0.0, 0.0]\n{}",
        NOMINAL3.replace("300.0", "0.3").replace("500.0", "0.5").replace("400.0", "0.4")
    );
    let (_d, p) = write("ok", &text);
    let r = read_robot(&p).unwrap();
    assert_eq!(r.tracker.unwrap().position, Vec3::new(1000.0, -2000.0, 500.0));
    assert_eq!(r.gravity, Some(Vec3::new(0.0, 0.0, -1.0)));
    assert_eq!(r.terms.of(0), &[] as &[TermKind]);
    assert_eq!(r.terms.of(1), &[TermKind::Scale, TermKind::Harmonic1, TermKind::Gravity, TermKind::GravityOf(2)]);
    assert_eq!(r.terms.of(2), &[TermKind::Direction]);
    assert_eq!(r.terms.coefficient_count(), 6);
    assert_eq!(
        r.masses,
        vec![
            LinkMass { link: 1, kg: 8.0, com: Vec3::new(-250.0, 0.0, 10.0) },
            LinkMass { link: 2, kg: 3.0, com: Vec3::new(-200.0, 0.0, 0.0) }
        ]
    );
    // what simulate writes reads back the same
    let (_d2, p2) = write("again", &robot_to_toml(&r));
    let again = read_robot(&p2).unwrap();
    assert_eq!(again.terms, r.terms);
    assert_eq!(again.masses, r.masses);
    assert_eq!(again.tracker, r.tracker);
    assert_eq!(again.gravity, r.gravity);
}

/// Every bad value is refused with the line it is on.
#[test]
fn bad_terms_and_masses_name_their_line() {
    let head = "joints = [\"R\", \"R\", \"P\"]\n";
    let cases: &[(&str, usize, &str)] = &[
        ("[[terms]]\njoint = 4\nuse = [\"scale\"]\n", 3, "joints are 1..3"),
        ("[[terms]]\njoint = 1\nuse = [\"wobble\"]\n", 4, "unknown term 'wobble'"),
        ("[[terms]]\njoint = 1\nuse = []\n", 4, "`use` is empty"),
        ("[[terms]]\njoint = 3\nuse = [\"harmonic1\"]\n", 4, "revolute joints only"),
        ("[[terms]]\njoint = 1\nuse = [\"gravity@1\"]\n", 4, "use \"gravity\""),
        ("[[terms]]\njoint = 1\nuse = [\"gravity@7\"]\n", 4, "gravity@K needs a joint K in 1..3"),
        ("[[terms]]\njoint = 1\nuse = [\"gravity\"]\n", 4, "needs a [[mass]] table"),
        ("[[terms]]\njoint = 1\nuse = [\"scale\"]\n\n[[terms]]\njoint = 1\nuse = [\"direction\"]\n", 7, "appears twice"),
        ("[[mass]]\nlink = 0\nkg = 1.0\ncom = [0.0, 0.0, 0.0]\n", 3, "links are 1..3"),
        ("[[mass]]\nlink = 1\nkg = -1.0\ncom = [0.0, 0.0, 0.0]\n", 4, "positive"),
        ("[[mass]]\nlink = 1\nkg = 1.0\ncom = [0.0, 0.0]\n", 5, "three finite numbers"),
        ("[[mass]]\nlink = 1\nkg = 1.0\ncom = [0.0, 0.0, 0.0]\n[[mass]]\nlink = 1\nkg = 1.0\ncom = [0.0, 0.0, 0.0]\n", 7, "appears twice"),
        ("[tracker]\nsigma_range = 0.01\nsigma_angle_urad = 2.0\nposition = [1.0, 2.0]\n", 5, "position must be three"),
        ("[tracker]\nsigma_range = 0.01\nsigma_angle_urad = 2.0\nposition = [1.0, 2.0, nan]\n", 5, "position must be three"),
    ];
    for (i, (body, line, needle)) in cases.iter().enumerate() {
        let (_d, p) = write(&format!("bad{i}"), &format!("{head}{body}"));
        match read_robot(&p) {
            Err(Error::Input { line: l, msg, .. }) => {
                assert_eq!(l, Some(*line), "case {i} ({needle}): {msg}");
                assert!(msg.contains(needle), "case {i}: '{msg}' lacks '{needle}'");
            }
            other => panic!("case {i} ({needle}) accepted: {:?}", other.map(|r| r.terms)),
        }
    }
    let (_d, p) = write("badg", "gravity = [0.0, 0.0, 0.0]\njoints = [\"R\"]\n");
    assert!(matches!(read_robot(&p), Err(Error::Input { line: Some(1), .. })));
}

#[test]
fn term_lists_parse_and_refuse() {
    let j = [JointKind::Revolute, JointKind::Revolute, JointKind::Prismatic];
    let all = TermSet::parse("harmonic1,scale", &j).unwrap();
    assert_eq!(all.of(0), &[TermKind::Scale, TermKind::Harmonic1]);
    assert_eq!(all.of(2), &[TermKind::Scale], "no harmonic on a prismatic joint");
    assert_eq!(all.describe(), "1:scale+harmonic1,2:scale+harmonic1,3:scale");
    assert_eq!(TermSet::parse(&all.describe(), &j).unwrap(), all, "describe() parses back");
    assert!(TermSet::parse("3:harmonic2", &j).is_err());
    assert!(TermSet::parse("0:scale", &j).is_err());
    assert!(TermSet::parse("2:scale+twist", &j).is_err());
    assert!(TermSet::parse("", &j).unwrap().is_empty());
}

/// The gravity torque against a hand computation: a planar 2R arm with
/// horizontal axes (frame 0's z horizontal, gravity along −y of frame 0).
#[test]
fn gravity_torques_of_a_planar_arm() {
    let rows = [DhRow { a: 600.0, ..Default::default() }, DhRow { a: 400.0, ..Default::default() }];
    let kinds = [JointKind::Revolute; 2];
    // link 1's centre 0.3 m from joint 1; link 2's 0.2 m from joint 2 (com in frame i, at −a/2 along x)
    let m =
        [LinkMass { link: 0, kg: 5.0, com: Vec3::new(-300.0, 0.0, 0.0) }, LinkMass { link: 1, kg: 2.0, com: Vec3::new(-200.0, 0.0, 0.0) }];
    let g = Vec3::new(0.0, -1.0, 0.0);
    for (q1, q2) in [(0.0f64, 0.0f64), (0.7, -1.1), (2.0, 0.4)] {
        let t = gravity_torques(&rows, &kinds, &m, &g, &[q1, q2]);
        let gg = axcal::calib::G;
        // τ about +z = x-lever × (−m g)
        let x1 = 0.3 * q1.cos();
        let x2 = 0.6 * q1.cos() + 0.2 * (q1 + q2).cos();
        let t2 = -2.0 * gg * 0.2 * (q1 + q2).cos();
        let t1 = -5.0 * gg * x1 - 2.0 * gg * x2;
        assert!((t[0] - t1).abs() < 1e-9 && (t[1] - t2).abs() < 1e-9, "{t:?} vs {t1} {t2}");
    }
}

mod fit {
    use super::common::terms::{arm7, masses, sim, six, truth_terms};
    use axcal::calib::refine::{problem_at, Estimate, Scope};
    use axcal::calib::terms_auto::term_fit;
    use axcal::calib::{identify, IdentifyOptions, Robot, TermKind, TermSet};
    use axcal::geom::Vec3;
    use axcal::nlls::{check_columns, check_gradients, ColumnOptions};
    use axcal::sim::{presets, simulate, Noise, SimOptions, Simulation};
    use std::sync::Arc;

    /// Every new Jacobian column (φ × screw column, each kind, revolute and
    /// prismatic joints) against central differences through nlls' checker.
    #[test]
    fn term_jacobians_match_finite_differences() {
        let all =
            [TermKind::Scale, TermKind::Harmonic1, TermKind::Harmonic2, TermKind::Gravity, TermKind::GravityOf(1), TermKind::Direction];
        for robot in [six(), Robot { masses: masses(4), ..presets::scara() }] {
            let mut set = TermSet::none(robot.joints.len());
            for j in 0..robot.joints.len() {
                for k in all {
                    if axcal::calib::terms::check_term(j, k, &robot.joints).is_ok() {
                        set.insert(j, k);
                    }
                }
            }
            let c: Vec<f64> = (0..set.coefficient_count()).map(|i| 1e-4 * (1.0 + 0.3 * i as f64)).collect();
            let s = sim(&robot, &set, &c, 0.0, 3, 12);
            let base: Vec<Vec<f64>> = s.dataset.poses.iter().map(|p| p.q.clone().unwrap()).collect();
            let fit = Arc::new(term_fit(&s.robot, &s.dataset, &set, &base));
            let est = Estimate {
                lines: s.truth.chain.joints.iter().map(|j| j.line).collect(),
                targets: s.truth.targets.clone(),
                thetas: s.truth.thetas.clone(),
                terms: Some(fit),
                coefficients: c.clone(),
                ..Default::default()
            };
            let p = problem_at(&s.dataset, &s.robot, &est, Scope::Chain);
            let checks = check_gradients(&p, 1e-6);
            assert!(!checks.is_empty());
            let worst = checks.iter().map(|c| c.max_rel_error).fold(0.0, f64::max);
            assert!(worst < 1e-6, "{}: worst relative Jacobian error {worst:e}", robot.name);
            // and every column on its own: a coefficient's column is φ times a screw column, often far smaller than its neighbours
            for c in check_columns(&p, &ColumnOptions::default()) {
                assert!(c.passed(), "{}: {c:?}", robot.name);
            }
        }
    }

    fn identify_with(s: &Simulation, set: &TermSet) -> axcal::calib::Calibration {
        // Run the solver to the limit of double precision: these coefficients
        // are 1e-4 beside metre-sized coordinates, and the default parameter
        // tolerance (relative to the whole vector) stops them near 1e-8 relative.
        let mut opts = IdentifyOptions { terms: Some(set.clone()), ..Default::default() };
        opts.refine.solver.function_tolerance = 1e-30;
        opts.refine.solver.parameter_tolerance = 1e-30;
        opts.refine.solver.gradient_tolerance = 1e-30;
        identify(&s.robot, &s.dataset, &opts).unwrap()
    }

    /// Zero noise: every term alone and all together, 6R and 7R, gravity
    /// on a mass table, recovered to 1e-9 relative (coefficients), the axes
    /// to 1e-9 of the robot's size.
    #[test]
    fn exact_recovery_of_every_term_alone_and_together() {
        let kinds = [TermKind::Scale, TermKind::Harmonic1, TermKind::Harmonic2, TermKind::Gravity, TermKind::Direction];
        for robot in [six(), arm7()] {
            let mut cases: Vec<Vec<TermKind>> = kinds.iter().map(|k| vec![*k]).collect();
            cases.push(kinds.to_vec());
            for case in cases {
                let (set, c) = truth_terms(&robot, &case);
                let s = sim(&robot, &set, &c, 0.0, 11, 80);
                let cal = identify_with(&s, &set);
                let t = cal.terms.as_ref().expect("terms fitted");
                for (i, (e, w)) in t.coefficients.iter().zip(&c).enumerate() {
                    assert!((e - w).abs() <= 1e-9 * w.abs(), "{} {}: coefficient {i} {e:e} vs {w:e}", robot.name, set.describe());
                }
                let at = s.truth.targets.iter().sum::<Vec3>() / 3.0;
                for (jt, je) in s.truth.chain.joints.iter().zip(&cal.chain.joints) {
                    let dir = jt.line.dir.cross(&je.line.dir).norm();
                    let pos = je.line.distance(&jt.line.foot(&at));
                    assert!(dir < 1e-9 && pos < 3e-6, "{} {}: axis off by {dir:e} rad {pos:e} mm", robot.name, set.describe());
                }
            }
        }
    }

    /// `--terms none` is today's model: the same fit with no term set.
    #[test]
    fn no_terms_is_the_geometric_model_bit_for_bit() {
        let robot = six();
        let s = simulate(&robot, &SimOptions { seed: 2, noise: Noise::Isotropic { sigma: 0.01 }, readings: true, ..Default::default() });
        let a = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
        let b = identify(&s.robot, &s.dataset, &IdentifyOptions { terms: Some(TermSet::none(6)), ..Default::default() }).unwrap();
        assert!(a.terms.is_none() && b.terms.is_none());
        for (x, y) in a.chain.joints.iter().zip(&b.chain.joints) {
            assert_eq!(x.line, y.line);
        }
    }

    /// A term whose φ is zero on every pose (gravity about industrial6's
    /// vertical joint 1) is refused by name (exit 2), not fitted singular.
    #[test]
    fn a_term_zero_on_every_pose_is_refused() {
        let robot = six();
        let set = TermSet::parse("1:gravity", &robot.joints).unwrap();
        let s = sim(&robot, &TermSet::none(6), &[], 0.01, 4, 40);
        match identify(&s.robot, &s.dataset, &IdentifyOptions { terms: Some(set), ..Default::default() }) {
            Err(e) => assert!(e.to_string().contains("joint 1's gravity") && e.exit_code() == 2, "{e}"),
            Ok(_) => panic!("fitted a term that is zero on every pose"),
        }
    }

    /// Without readings the terms are refused.
    #[test]
    fn terms_without_readings_are_refused() {
        let robot = six();
        let s = simulate(&robot, &SimOptions { seed: 2, ..Default::default() });
        let set = TermSet::parse("2:scale", &robot.joints).unwrap();
        match identify(&s.robot, &s.dataset, &IdentifyOptions { terms: Some(set), ..Default::default() }) {
            Err(e) => assert!(e.to_string().contains("joint readings") && e.exit_code() == 2, "{e}"),
            Ok(_) => panic!("accepted terms without readings"),
        }
    }
}

/// Real data (../shared/datasets/jacobi-wam, converted on the fly): the
/// Barrett WAM's 20 held-out random poses, calibrated on the 216 grid poses.
mod wam {
    use super::common;
    use axcal::calib::{identify, terms_auto::AutoOptions, verify, ErrorStats, IdentifyOptions, Robot};
    use axcal::formats::{read_measurements, read_robot, result_file};

    fn held_out(
        robot: &Robot,
        cal_csv: &std::path::Path,
        val_csv: &std::path::Path,
        auto: bool,
    ) -> (ErrorStats, ErrorStats, axcal::calib::Calibration) {
        let ds = read_measurements(cal_csv, robot).unwrap();
        let val = read_measurements(val_csv, robot).unwrap();
        let opts = IdentifyOptions { auto_terms: auto.then(AutoOptions::default), ..Default::default() };
        let cal = identify(robot, &ds, &opts).unwrap();
        // through the result file, as `axcal verify` predicts
        let file = result_file(&cal, robot.length_unit, 0.5, false).unwrap();
        let v = verify(&file.model_for(robot).unwrap(), cal.registration.as_ref(), &val).unwrap();
        (v.after, v.before.unwrap(), cal)
    }

    /// The geometric model improves on the registered nominal one; the
    /// terms chosen by cross-validation (no masses) reach a held-out mean
    /// ≤ 2.5 mm (issue 12's target; the published MDH + neural network on
    /// these data: 2.92 mm) and beat the geometric model.
    #[test]
    fn barrett_wam_held_out() {
        let Some((_wam, robot_toml, cal, val)) = common::jacobi_wam() else { return };
        let robot = read_robot(&robot_toml).unwrap();
        assert!(robot.tracker.is_none(), "no tracker model: the points are in the base frame");
        let (geo, before, _) = held_out(&robot, &cal, &val, false);
        let (terms, _, cal_t) = held_out(&robot, &cal, &val, true);
        println!("WAM held-out mean: nominal {:.3} mm, geometric {:.3} mm, --terms auto {:.3} mm", before.mean, geo.mean, terms.mean);
        assert_eq!(geo.count, 20);
        assert!(geo.mean < before.mean && geo.rms < before.rms);
        let t = cal_t.terms.as_ref().unwrap();
        println!("chosen: {}", t.set.describe());
        assert!(terms.mean <= 2.5, "held-out mean {:.3} mm with --terms auto", terms.mean);
        assert!(terms.mean < geo.mean);
    }

    /// With the WAM's published link masses and centres of mass
    /// (fixtures/jacobi-wam/robot-masses.toml, Barrett AC-02) the gravity
    /// term is a candidate too: issue 12's target is a held-out mean ≤ 2.2 mm
    /// (measured 2.14 mm, gravity chosen on joints 3, 4 and 6; without the
    /// masses 2.12 mm: on these data the masses buy nothing held-out).
    #[test]
    fn barrett_wam_held_out_with_masses() {
        let Some((_wam, robot_toml, cal, val)) = common::jacobi_wam() else { return };
        let masses = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/jacobi-wam/robot-masses.toml");
        let plain = read_robot(&robot_toml).unwrap();
        let robot = read_robot(&masses).unwrap();
        assert_eq!(robot.masses.len(), 7);
        assert_eq!(robot.nominal, plain.nominal, "the same nominal model as robot.toml");
        let (terms, _, cal_t) = held_out(&robot, &cal, &val, true);
        let (without, _, _) = held_out(&plain, &cal, &val, true);
        let t = cal_t.terms.as_ref().unwrap();
        println!(
            "WAM held-out mean with masses: --terms auto {:.3} mm (without masses {:.3} mm); chosen: {}",
            terms.mean,
            without.mean,
            t.set.describe()
        );
        assert!(terms.mean <= 2.2, "held-out mean {:.3} mm with masses", terms.mean);
    }
}
