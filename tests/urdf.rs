//! URDF export and the robot file's `[[limits]]`.

use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("axcal-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// `[[limits]]` are read in file units (degrees / length unit) to rad / mm,
/// and bad ones are refused with the line.
#[test]
fn limits_are_parsed_and_checked() {
    let p = tmp("limits.toml");
    std::fs::write(&p, "joints = [\"R\", \"P\"]\nlength_unit = \"m\"\n\n[[limits]]\njoint = 2\nmin = -0.5\nmax = 1.25\n\n[[limits]]\njoint = 1\nmin = -170\nmax = 170\n").unwrap();
    let r = axcal::io::read_robot(&p).unwrap();
    let l1 = r.limit(0).unwrap();
    assert!((l1.min + 170f64.to_radians()).abs() < 1e-15 && (l1.max - 170f64.to_radians()).abs() < 1e-15);
    let l2 = r.limit(1).unwrap();
    assert_eq!((l2.min, l2.max), (-500.0, 1250.0));
    // Written back and read again: the same.
    let q = tmp("limits2.toml");
    std::fs::write(&q, axcal::io::robot_to_toml(&r)).unwrap();
    let r2 = axcal::io::read_robot(&q).unwrap();
    assert_eq!(r2.limits, r.limits);
    for (bad, what) in [
        ("[[limits]]\njoint = 3\nmin = 0\nmax = 1\n", "joints are 1..2"),
        ("[[limits]]\njoint = 1\nmin = 5\nmax = 1\n", "min < max"),
        ("[[limits]]\njoint = 1\nmin = 0\nmax = 1\n[[limits]]\njoint = 1\nmin = 0\nmax = 2\n", "twice"),
    ] {
        std::fs::write(&p, format!("joints = [\"R\", \"P\"]\n{bad}")).unwrap();
        let e = axcal::io::read_robot(&p).unwrap_err().to_string();
        assert!(e.contains(what) && e.contains(":2:"), "{e}");
    }
}
