//! compensate row by row: a status per row, reachable rows written, exit 0
//! with a warning count; exit 2 only for malformed input.

mod common;
use common::{axcal, fixture, identify_example};

fn cols(line: &str) -> Vec<&str> {
    line.split(',').collect()
}

#[test]
fn one_unreachable_row_among_valid_ones() {
    let d = common::TempDir::new(&format!("axcal-comp-{}", std::process::id()));
    let res = d.join("r.json");
    let o = identify_example(&res, &["--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = res.to_str().unwrap();
    let robot = fixture("example/robot.toml");
    let t = d.join("t.csv");
    std::fs::write(&t, "id,target,x,y,z\nA,S1,700,100,900\nfar,S1,9000,0,0\nB,S2,650,-50,1000\n").unwrap();
    let o = axcal(&["compensate", "--robot", &robot, "--result", r, "--targets", t.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("1 of 3 rows not ok") && err.contains("far (line 3): unreachable"), "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 4, "{out}");
    let head = cols(lines[0]);
    assert_eq!(
        head,
        [
            "id",
            "target",
            "q1_deg",
            "q2_deg",
            "q3_deg",
            "q4_deg",
            "q5_deg",
            "q6_deg",
            "fx_mm",
            "fy_mm",
            "fz_mm",
            "residual_um",
            "sigma_min_mm_per_rad",
            "status"
        ]
    );
    let st = head.iter().position(|h| *h == "status").unwrap();
    let by_id = |id: &str| cols(lines.iter().find(|l| l.starts_with(&format!("{id},"))).unwrap());
    for id in ["A", "B"] {
        let row = by_id(id);
        assert_eq!(row[st], "ok", "{id}");
        assert!(row[2..11].iter().all(|v| v.parse::<f64>().is_ok()), "{id}: {row:?}");
        assert!(row[11].parse::<f64>().unwrap() < 1.0);
        assert!(row[12].parse::<f64>().unwrap() > 10.0);
    }
    let far = by_id("far");
    assert_eq!(far[st], "unreachable");
    assert!(far[2..11].iter().all(|v| v.is_empty()), "no joint values for an unreachable row: {far:?}");
    assert!(far[11].parse::<f64>().unwrap() > 1e6, "residual in µm: {far:?}");

    // Limits: joint 1 confined away from A's solution → outside-limits, values still written.
    let a_q1: f64 = by_id("A")[2].parse().unwrap();
    let lim = d.join("lim.toml");
    let (lo, hi) = if a_q1 > 0.0 { (-170.0, a_q1 - 5.0) } else { (a_q1 + 5.0, 170.0) };
    std::fs::write(&lim, format!("{}\n[[limits]]\njoint = 1\nmin = {lo}\nmax = {hi}\n", std::fs::read_to_string(&robot).unwrap())).unwrap();
    let o = axcal(&["compensate", "--robot", lim.to_str().unwrap(), "--result", r, "--targets", t.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let row_a = cols(out.lines().find(|l| l.starts_with("A,")).unwrap()).iter().map(|s| s.to_string()).collect::<Vec<_>>();
    assert_eq!(row_a[st], "outside-limits");
    // Near a singularity: with a threshold above every row's σ_min.
    let o = axcal(&["compensate", "--robot", &robot, "--result", r, "--targets", t.to_str().unwrap(), "--singular", "1e9"]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(out.lines().filter(|l| l.ends_with(",near-singularity")).count(), 2, "{out}");
    // Malformed input is still exit 2 with FILE:LINE.
    std::fs::write(&t, "id,target,x,y,z\nA,S1,700,100,900\nB,S9,1,2,3\n").unwrap();
    let o = axcal(&["compensate", "--robot", &robot, "--result", r, "--targets", t.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("t.csv:3:"), "{}", String::from_utf8_lossy(&o.stderr));
}
