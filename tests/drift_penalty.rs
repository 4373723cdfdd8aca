//! The drift spline's stiffness (issue #21 item 4, `calib::drift`): the
//! penalty row's Jacobian against central differences, its rows' layout
//! (second differences within each segment), and `--drift-stiffness` at the
//! CLI: its refusals and its length unit (a robot in m against the same
//! robot in mm).
mod common;
use axcal::calib::drift::{penalty_triples, DriftBasis, DriftPenalty};
use axcal::geom::Vec3;
use axcal::nlls::CostFunction;
use common::{axcal, fixture};
use rand::{RngExt, SeedableRng};
use std::path::Path;

/// `DriftPenalty`'s analytic Jacobian (per block, 6 × 6 row-major) against
/// central differences of its own residuals, and its residuals against
/// `Σ_k w_k b_k[c]` formed here, for 1-3 blocks of random weights and values.
#[test]
fn drift_penalty_jacobian_against_central_differences() {
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(21);
    for blocks in 1..=3usize {
        for _ in 0..20 {
            let w: Vec<f64> = (0..blocks).map(|_| rng.random_range(-50.0..50.0)).collect();
            let x: Vec<Vec<f64>> = (0..blocks).map(|_| (0..6).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
            let cost = DriftPenalty { w: w.clone() };
            assert_eq!(cost.num_residuals(), 6);
            let eval = |x: &[Vec<f64>], jac: Option<&mut [Vec<f64>]>| {
                let p: Vec<&[f64]> = x.iter().map(Vec::as_slice).collect();
                let mut r = vec![0.0; 6];
                assert!(cost.evaluate(&p, &mut r, jac));
                r
            };
            // poisoned: every entry must be written
            let mut jac: Vec<Vec<f64>> = vec![vec![f64::NAN; 36]; blocks];
            let r = eval(&x, Some(&mut jac));
            // residuals: a sum of ≤ 3 products |w| ≤ 50, |x| ≤ 1, rounded to ~1e-14: 1e-12 is a
            // hundred times that; the differences: the cost is linear, so central differences
            // err by rounding only, ε·|r|/h ≈ 2.2e-16 · 150 / 1e-6 ≈ 3e-8: 1e-7 is three times it
            for c in 0..6 {
                let want: f64 = (0..blocks).map(|k| w[k] * x[k][c]).sum();
                assert!((r[c] - want).abs() <= 1e-12 * (1.0 + want.abs()), "residual {c}: {} vs {want}", r[c]);
            }
            let h = 1e-6;
            for k in 0..blocks {
                for i in 0..6 {
                    let (mut a, mut b) = (x.clone(), x.clone());
                    a[k][i] += h;
                    b[k][i] -= h;
                    let (ra, rb) = (eval(&a, None), eval(&b, None));
                    for c in 0..6 {
                        let fd = (ra[c] - rb[c]) / (2.0 * h);
                        let an = jac[k][c * 6 + i];
                        assert!((fd - an).abs() <= 1e-7 * (1.0 + an.abs()), "block {k} row {c} col {i}: analytic {an} fd {fd}");
                    }
                }
            }
        }
    }
}

/// The penalty's triples are consecutive functions of one segment (never
/// across a break) and cover each segment's interior: `intervals + 1` per segment.
#[test]
fn drift_penalty_rows_stay_within_segments() {
    let times: Vec<f64> = (0..100).map(f64::from).collect();
    let b = DriftBasis::new(&times, &[40.0, 70.0], 3, Vec3::zeros());
    let t = penalty_triples(&b);
    assert_eq!(t.len(), 3 * 4);
    for s in &b.segments {
        let inside: Vec<&[usize; 3]> = t.iter().filter(|r| r[0] >= s.first && r[0] < s.first + s.intervals + 3).collect();
        assert_eq!(inside.len(), s.intervals + 1);
        for r in inside {
            assert!(r[1] == r[0] + 1 && r[2] == r[0] + 2 && r[2] < s.first + s.intervals + 3, "{r:?} in {s:?}");
        }
    }
}

fn refused(args: &[&str], words: &[&str]) {
    let o = axcal(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for w in words {
        assert!(err.contains(w), "{w:?} in {err}");
    }
}

/// The example with readings rewritten in m (every length of the robot file
/// and of the measurements divided by 1000).
fn in_metres(dir: &Path) -> (String, String) {
    let robot = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let mut out = String::new();
    for line in robot.lines() {
        let l = line.trim();
        if l.starts_with("length_unit") {
            out.push_str("length_unit = \"m\"\n");
        } else if let Some((k, v)) = l.split_once(" = ").filter(|(k, _)| *k == "d" || *k == "a") {
            out.push_str(&format!("{k} = {}\n", v.parse::<f64>().unwrap() / 1000.0));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(!robot.contains("[[target]]") && !robot.contains("[tracker]"), "no other lengths to convert");
    let meas = std::fs::read_to_string(fixture("example-readings/measurements.csv")).unwrap();
    let mut m = String::new();
    for line in meas.lines() {
        let f: Vec<&str> = line.split(',').collect();
        match f.get(3).map(|v| v.parse::<f64>()) {
            Some(Ok(_)) => {
                let xyz: Vec<String> = f[3..6].iter().map(|v| format!("{}", v.parse::<f64>().unwrap() / 1000.0)).collect();
                m.push_str(&[f[..3].join(","), xyz.join(","), f[6..].join(",")].join(","));
            }
            _ => m.push_str(line),
        }
        m.push('\n');
    }
    let (r, c) = (dir.join("robot-m.toml"), dir.join("meas-m.csv"));
    std::fs::write(&r, out).unwrap();
    std::fs::write(&c, m).unwrap();
    (r.to_string_lossy().into_owned(), c.to_string_lossy().into_owned())
}

fn drift_of(path: &Path) -> (Vec<[f64; 6]>, Option<f64>) {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let d = &v["drift"];
    let c = d["coefficients"].as_array().expect("drift coefficients").iter().map(|r| {
        let r: Vec<f64> = r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        [r[0], r[1], r[2], r[3], r[4], r[5]]
    });
    (c.collect(), d["stiffness"].as_f64())
}

/// `--drift-stiffness` is refused without `--drift N` (with `--drift auto`,
/// without `--drift`, with `--terms auto`) and when not a positive number;
/// given in the robot's length unit, a robot in m with K m fits the same
/// drift as the robot in mm with 1000 K mm (translations 1000× the m ones,
/// rotations equal, to 1e-6 of the largest), and the result states K in
/// the file's unit. The stiffness chosen changes the fit (the unpenalised
/// drift differs by more than 1 %): a unit ignored or applied twice
/// (K × 1 or K × 10⁶ mm) would not give the mm fit.
#[test]
fn drift_stiffness_refusals_and_length_unit() {
    let d = std::env::temp_dir().join(format!("axcal-drift-penalty-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let (robot, meas) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    let out = d.join("r.json");
    let run = |robot: &str, meas: &str, extra: &[&str]| {
        let mut a = vec!["identify", "--robot", robot, "--measurements", meas, "--out", out.to_str().unwrap(), "--quiet"];
        a.extend(extra);
        let o = axcal(&a);
        (o, drift_of_if(&out))
    };
    fn drift_of_if(p: &Path) -> Option<(Vec<[f64; 6]>, Option<f64>)> {
        p.exists().then(|| drift_of(p))
    }
    let outs = out.to_string_lossy().into_owned();
    let base = |extra: &[&str]| {
        let mut a = vec!["identify", "--robot", robot.as_str(), "--measurements", meas.as_str(), "--out", outs.as_str()];
        a.extend(extra);
        a.into_iter().map(str::to_string).collect::<Vec<_>>()
    };
    let needs = &["--drift-stiffness needs --drift N"][..];
    for (extra, words) in [
        (&["--drift", "auto", "--drift-stiffness", "0.01"][..], needs),
        (&["--drift-stiffness", "0.01"][..], &["required", "--drift <DRIFT>"][..]),
        (&["--drift", "2", "--terms", "auto", "--drift-stiffness", "0.01"][..], needs),
    ] {
        let a = base(extra);
        refused(&a.iter().map(String::as_str).collect::<Vec<_>>(), words);
        assert!(!out.exists(), "no result written when refused");
    }
    for k in ["abc", "-0.01", "0", "inf", "nan"] {
        let k = format!("--drift-stiffness={k}");
        let a = base(&["--drift", "2", &k]);
        refused(&a.iter().map(String::as_str).collect::<Vec<_>>(), &["--drift-stiffness", "positive finite number"]);
    }
    // the unit: K = 0.002 mm against 2e-6 m
    let (o, mm) = run(&robot, &meas, &["--drift", "4", "--drift-stiffness", "0.002"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (mm, k_mm) = mm.unwrap();
    std::fs::remove_file(&out).unwrap();
    let (rm, cm) = in_metres(&d);
    let (o, m) = run(&rm, &cm, &["--drift", "4", "--drift-stiffness", "2e-6"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (m, k_m) = m.unwrap();
    std::fs::remove_file(&out).unwrap();
    let (o, free) = run(&robot, &meas, &["--drift", "4"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (free, k_free) = free.unwrap();
    assert_eq!((k_mm, k_m, k_free), (Some(0.002), Some(2e-6), None));
    let big = |c: &[[f64; 6]], r: std::ops::Range<usize>| c.iter().flat_map(|x| x[r.clone()].to_vec()).fold(0.0f64, |a, v| a.max(v.abs()));
    let (bt, br) = (big(&mm, 0..3), big(&mm, 3..6));
    assert!(bt > 0.0 && br > 0.0, "a drift: {mm:?}");
    let (mut dt, mut dr, mut dfree) = (0.0f64, 0.0f64, 0.0f64);
    for ((a, b), f) in mm.iter().zip(&m).zip(&free) {
        for c in 0..3 {
            dt = dt.max((a[c] - 1000.0 * b[c]).abs());
            dfree = dfree.max((a[c] - f[c]).abs() / bt);
        }
        for c in 3..6 {
            dr = dr.max((a[c] - b[c]).abs());
            dfree = dfree.max((a[c] - f[c]).abs() / br);
        }
    }
    println!(
        "largest drift coefficient {bt:.3e} mm, {br:.3e} rad; m vs mm: {dt:.2e} mm, {dr:.2e} rad; unpenalised vs K: {dfree:.3} relative"
    );
    assert!(dt <= 1e-6 * bt && dr <= 1e-6 * br, "m vs mm: {dt} mm, {dr} rad");
    assert!(dfree > 0.01, "the stiffness must change this fit: {dfree}");
    let _ = std::fs::remove_dir_all(&d);
}
