//! `axcal plan`: the cell in the robot file, the design model against
//! Monte Carlo, the search against the baseline, and the loop through
//! `simulate --plan` and `identify`.

use axcal::calib::JointLimit;
use axcal::io::{read_robot, robot_to_toml};
use std::path::PathBuf;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("axcal-plan-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const CELL: &str = "length_unit = \"m\"\njoints = [\"R\", \"P\"]\n\
[tracker]\nsigma_range = 0.00001\nsigma_angle_urad = 2.5\nmax_range = 12.0\nposition_in_base = [3.0, 0.5, 0.25]\n\
[[limits]]\njoint = 1\nmin = -170.0\nmax = 170.0\n\
[[limits]]\njoint = 2\nmin = 0.0\nmax = 0.4\n\
[[target]]\nname = \"S1\"\nposition = [0.1, 0.0, 0.06]\nnormal = [0.0, 0.0, 2.0]\n\
[[target]]\nname = \"S2\"\nposition = [0.0, 0.1, 0.06]\ncone_deg = 25.0\n";

/// The cell's fields reach the `Robot` in internal units (rad, mm), and
/// `robot_to_toml` writes them back so that reading gives the same robot.
#[test]
fn robot_file_cell_round_trips() {
    let d = tmpdir("cell");
    let p = d.join("r.toml");
    std::fs::write(&p, CELL).unwrap();
    let r = read_robot(&p).unwrap();
    let l0 = r.limit(0).unwrap();
    assert!((l0.min + 170f64.to_radians()).abs() < 1e-15 && (l0.max - 170f64.to_radians()).abs() < 1e-15);
    assert_eq!(r.limit(1), Some(JointLimit { min: 0.0, max: 400.0 }));
    assert_eq!(r.cell.max_range, Some(12000.0));
    assert_eq!(r.cell.tracker_in_base.unwrap(), axcal::geom::Vec3::new(3000.0, 500.0, 250.0));
    assert_eq!(r.cell.targets.len(), 2);
    assert_eq!(r.cell.targets[0].normal, axcal::geom::Vec3::z(), "normal normalised");
    assert!((r.cell.targets[0].cone - 30f64.to_radians()).abs() < 1e-15, "default cone 30°");
    assert!((r.cell.targets[1].cone - 25f64.to_radians()).abs() < 1e-15);
    assert_eq!(r.cell.targets[1].position, axcal::geom::Vec3::new(0.0, 100.0, 60.0));
    let p2 = d.join("r2.toml");
    std::fs::write(&p2, robot_to_toml(&r)).unwrap();
    let r2 = read_robot(&p2).unwrap();
    assert_eq!(r2.limits, r.limits);
    assert_eq!(r2.cell, r.cell);
}

/// Every bad cell value is refused with the file and the line of its table.
#[test]
fn robot_file_cell_errors_name_the_line() {
    let d = tmpdir("cell-bad");
    let base = "joints = [\"R\", \"R\"]\n";
    let cases: &[(&str, usize, &str)] = &[
        ("[[limits]]\njoint = 3\nmin = 0.0\nmax = 1.0\n", 2, "joints are 1..2"),
        ("[[limits]]\njoint = 1\nmin = 10.0\nmax = -10.0\n", 2, "min < max"),
        ("[[limits]]\njoint = 1\nmin = 0.0\nmax = 1.0\n[[limits]]\njoint = 1\nmin = 0.0\nmax = 2.0\n", 2, "twice"),
        ("[[limits]]\njoint = 1\nmin = 0.0\nmax = nan\n", 2, "min < max"),
        ("[[target]]\nname = \"S1\"\nposition = [1.0, 2.0]\n", 2, "three finite numbers"),
        ("[[target]]\nname = \"S1\"\nposition = [1.0, 2.0, 3.0]\nnormal = [0.0, 0.0, 0.0]\n", 2, "zero vector"),
        ("[[target]]\nname = \"S1\"\nposition = [1.0, 2.0, 3.0]\ncone_deg = 95.0\n", 2, "(0, 90]"),
        ("[[target]]\nname = \"S1\"\nposition = [1.0, 2.0, 3.0]\n[[target]]\nname = \"S1\"\nposition = [1.0, 2.0, 4.0]\n", 5, "twice"),
        ("[tracker]\nsigma_range = 0.01\nsigma_angle_urad = 2.0\nmax_range = -1.0\n", 5, "max_range"),
        ("[tracker]\nsigma_range = 0.01\nsigma_angle_urad = 2.0\nposition_in_base = [1.0, 2.0]\n", 5, "position_in_base"),
    ];
    for (i, (extra, line, msg)) in cases.iter().enumerate() {
        let p = d.join(format!("r{i}.toml"));
        std::fs::write(&p, format!("{base}{extra}")).unwrap();
        let e = read_robot(&p).expect_err(extra).to_string();
        let want = format!("{}:{line}: ", p.display());
        assert!(e.starts_with(&want) && e.contains(msg), "case {i}: {e} (want {want}…{msg})");
    }
}
