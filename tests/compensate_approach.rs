//! compensate with a `direction` (backlash) term (issue #21 item 5): the
//! approach per joint from dir1..dirN columns, else from the file's row
//! order, said on stderr for the first row.

mod common;
use common::axcal;
use nalgebra::Point3;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Zero noise, a backlash of 3e-4 rad on joint 5. The desired positions are
/// the validation run's own points (where the true robot put S1, base
/// frame), seeded with their true readings: with the true approach signs the
/// true readings are an exact solution and the seed, so compensate returns
/// them (within 1e-6 rad; identify recovers the model to ~1e-9); with the
/// file's order the same (the validation run was measured in that order);
/// with sign 0 on joint 5 instead, the calibrated model taken with the
/// true approach misses the desired point at the returned values by the
/// backlash's lever (> 1e-4 mm: 3e-4 rad × S1's ≈ 3 mm from axis 5 in
/// this preset, measured ≥ 8.5e-4 mm; the exact rows miss by ~1e-9) on every row the run
/// approached joint 5 (the joint values themselves barely move: the other
/// joints absorb it, the point IK being redundant).
#[test]
fn approach_from_columns_and_from_file_order() {
    let d = common::TempDir::new(&format!("axcal-comp-dir-{}", std::process::id()));
    let sim = d.join("sim");
    let o = axcal(&[
        "simulate",
        "--preset",
        "industrial6",
        "--noise",
        "0",
        "--seed",
        "5",
        "--readings",
        "--free-poses",
        "60",
        "--inject",
        "5:direction=0.0003",
        "--validation",
        "16",
        "--out-dir",
        s(&sim),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let robot_p = sim.join("robot.toml");
    let res_p = d.join("r.json");
    let o = axcal(&[
        "identify",
        "--robot",
        s(&robot_p),
        "--measurements",
        s(&sim.join("measurements.csv")),
        "--out",
        s(&res_p),
        "--terms",
        "5:direction",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let robot = axcal::formats::read_robot(&robot_p).unwrap();
    let res = axcal::formats::read_result(&res_p).unwrap();
    let reg = res.registration(&robot).unwrap();
    let model = res.model_for(&robot).unwrap();
    // the validation run's S1 points in its order, and the true approach signs
    let text = std::fs::read_to_string(sim.join("validation.csv")).unwrap();
    let mut rows: Vec<(String, [f64; 3], Vec<f64>)> = Vec::new();
    for l in text.lines().filter(|l| !l.starts_with('#') && !l.starts_with("pose")) {
        let c: Vec<&str> = l.split(',').collect();
        if c[2] != "S1" {
            continue;
        }
        let v = |i: usize| c[i].parse::<f64>().unwrap();
        let b = (reg.tracker_from_base.inverse() * Point3::new(v(3), v(4), v(5))).coords;
        rows.push((c[0].to_string(), [b.x, b.y, b.z], (6..12).map(v).collect()));
    }
    assert!(rows.len() >= 12, "{} rows", rows.len());
    let mut signs = vec![vec![0.0; 6]; rows.len()];
    for k in 1..rows.len() {
        let mut sk = signs[k - 1].clone();
        for (j, s) in sk.iter_mut().enumerate() {
            let dq: f64 = rows[k].2[j] - rows[k - 1].2[j];
            if dq.abs() > 1e-9 {
                *s = dq.signum();
            }
        }
        signs[k] = sk;
    }
    let qcols = "q1,q2,q3,q4,q5,q6";
    let write = |name: &str, dir: Option<&dyn Fn(usize) -> Vec<f64>>| {
        let mut csv = format!("id,target,x,y,z,{qcols}{}\n", if dir.is_some() { ",dir1,dir2,dir3,dir4,dir5,dir6" } else { "" });
        for (k, (id, p, q)) in rows.iter().enumerate() {
            let qs: Vec<String> = q.iter().map(|v| format!("{v:.12}")).collect();
            csv += &format!("{id},S1,{:.9},{:.9},{:.9},{}", p[0], p[1], p[2], qs.join(","));
            if let Some(f) = dir {
                csv += &format!(",{}", f(k).iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(","));
            }
            csv.push('\n');
        }
        let t = d.join(name);
        std::fs::write(&t, csv).unwrap();
        let o = axcal(&["compensate", "--robot", s(&robot_p), "--result", s(&res_p), "--targets", s(&t)]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out: Vec<Vec<f64>> = String::from_utf8_lossy(&o.stdout)
            .lines()
            .skip(1)
            .map(|l| l.split(',').skip(2).take(6).map(|v| v.parse::<f64>().unwrap().to_radians()).collect())
            .collect();
        (out, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let dev = |got: &[Vec<f64>], k: usize| got[k].iter().zip(&rows[k].2).map(|(a, b)| (a - b.to_radians()).abs()).fold(0.0, f64::max);
    let true_signs = |k: usize| signs[k].clone();
    let (given, err) = write("given.csv", Some(&true_signs));
    assert!(!err.contains("row order"), "{err}");
    let (ordered, err) = write("ordered.csv", None);
    assert!(err.contains(&format!("row '{}' comes first", rows[0].0)), "the first row named: {err}");
    let zero5 = |k: usize| {
        let mut s = signs[k].clone();
        s[4] = 0.0;
        s
    };
    let (wrong, _) = write("zero5.csv", Some(&zero5));
    let (mut worst_given, mut worst_order, mut least_wrong, mut approached) = (0.0f64, 0.0f64, f64::INFINITY, 0);
    for k in 0..rows.len() {
        worst_given = worst_given.max(dev(&given, k));
        worst_order = worst_order.max(dev(&ordered, k));
        if signs[k][4] != 0.0 {
            approached += 1;
            let want = reg.tracker_from_base * Point3::new(rows[k].1[0], rows[k].1[1], rows[k].1[2]);
            let got = model.predict_with(&wrong[k], &signs[k], None, "S1").unwrap();
            least_wrong = least_wrong.min((got - want.coords).norm());
        }
    }
    println!("{approached} rows approached on joint 5: with dir columns ≤ {worst_given:e} rad, by file order ≤ {worst_order:e} rad, sign 0 on joint 5 misses by ≥ {least_wrong:e} mm");
    assert!(approached >= 8, "{approached}");
    assert!(worst_given <= 1e-6 && worst_order <= 1e-6, "{worst_given:e} {worst_order:e}");
    assert!(least_wrong > 1e-4, "the approach matters: {least_wrong:e} mm");
}
