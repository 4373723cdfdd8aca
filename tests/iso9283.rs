//! ISO 9283: the characteristics against an independent implementation
#![allow(clippy::needless_range_loop)]
//! written here (plain arrays and a different order of summation, no
//! nalgebra, none of the module's code), on random clusters; the plan's
//! cube checked from the standard's geometry; the statistics of simulated runs.

mod common;
use axcal::geom::Vec3;
use axcal::iso9283::formulas as f;
use common::iso::*;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

/// Random cluster: n points about a random centre, a random anisotropic scale.
fn cluster(rng: &mut ChaCha8Rng, n: usize) -> Vec<P> {
    let c: P = [rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0)];
    let s: P = [rng.random_range(0.001..0.5), rng.random_range(0.001..0.5), rng.random_range(0.001..0.5)];
    (0..n)
        .map(|_| {
            let g: P = [rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal)];
            [c[0] + s[0] * g[0], c[1] + s[1] * g[1], c[2] + s[2] * g[2]]
        })
        .collect()
}

#[test]
fn formulas_match_an_independent_implementation() {
    let mut rng = ChaCha8Rng::seed_from_u64(9283);
    for trial in 0..300 {
        let n = 2 + trial % 40;
        let a = cluster(&mut rng, n);
        let b = cluster(&mut rng, n);
        let ca: P = [rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0)];
        let cb: P = [ca[0] + rng.random_range(-500.0..500.0), ca[1] + rng.random_range(-500.0..500.0), ca[2] + 300.0];
        let av: Vec<Vec3> = a.iter().map(v).collect();
        let bv: Vec<Vec3> = b.iter().map(v).collect();
        // AP and its components
        let m = ref_mean(&a);
        let acc = f::position_accuracy(&av, &v(&ca));
        close(acc.ap, ref_dist(&m, &ca), 2000.0, "AP");
        for k in 0..3 {
            close(acc.components[k], m[k] - ca[k], 2000.0, "AP component");
        }
        // RP = l̄ + 3 S_l
        let l: Vec<f64> = a.iter().map(|p| ref_dist(p, &m)).collect();
        let (lm, ls) = ref_sd(&l);
        let rp = f::position_repeatability(&av).unwrap();
        close(rp.l_mean, lm, 4000.0, "l mean");
        close(rp.s_l, ls, 4000.0, "S_l");
        close(rp.rp, lm + 3.0 * ls, 4000.0, "RP");
        // AD, RD between the two clusters paired by cycle
        let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| ref_dist(x, y)).collect();
        let (dm, ds) = ref_sd(&d);
        let dc = ref_dist(&ca, &cb);
        let dist = f::distance(&av, &bv, &v(&ca), &v(&cb)).unwrap();
        close(dist.commanded, dc, 4000.0, "D_c");
        close(dist.ad, dm - dc, 4000.0, "AD");
        close(dist.rd, 3.0 * ds, 4000.0, "RD");
        let mb = ref_mean(&b);
        for k in 0..3 {
            close(dist.components[k], (m[k] - mb[k]) - (ca[k] - cb[k]), 4000.0, "AD component");
        }
        // drift between the first and second half
        let h = n / 2;
        if h >= 2 && n - h >= 2 {
            let ap = |s: &[P]| ref_dist(&ref_mean(s), &ca);
            let rpf = |s: &[P]| {
                let c = ref_mean(s);
                let l: Vec<f64> = s.iter().map(|p| ref_dist(p, &c)).collect();
                let (m, sd) = ref_sd(&l);
                m + 3.0 * sd
            };
            let dr = f::drift(&av[..h], &av[h..], &v(&ca)).unwrap();
            close(dr.dap, (ap(&a[h..]) - ap(&a[..h])).abs(), 2000.0, "dAP");
            close(dr.drp, (rpf(&a[h..]) - rpf(&a[..h])).abs(), 4000.0, "dRP");
        }
        // orientation: AP_a = mean, RP_a = 3 S
        let ang: Vec<[f64; 3]> =
            (0..n).map(|_| [rng.random_range(-1e-3..1e-3), rng.random_range(-1e-3..1e-3), rng.random_range(-1e-3..1e-3)]).collect();
        let o = f::orientation(&ang).unwrap();
        for k in 0..3 {
            let col: Vec<f64> = ang.iter().map(|x| x[k]).collect();
            let (m, s) = ref_sd(&col);
            close(o.ap[k], m, 1e-3, "AP_abc");
            close(o.rp[k], 3.0 * s, 1e-3, "RP_abc");
        }
    }
}

#[test]
fn flange_frame_rotation_and_angles_recover_a_known_rotation() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..200 {
        let (a, b, c) = (rng.random_range(-3.0..3.0), rng.random_range(-1.5..1.5), rng.random_range(-3.0..3.0));
        let r = rot_xyz(a, b, c);
        let from: Vec<P> =
            (0..3).map(|_| [rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0)]).collect();
        let t: P = [5.0, -7.0, 11.0];
        let to: Vec<P> = from
            .iter()
            .map(|p| {
                let mut q = [0.0; 3];
                for i in 0..3 {
                    q[i] = r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i];
                }
                q
            })
            .collect();
        let fv: Vec<Vec3> = from.iter().map(v).collect();
        let tv: Vec<Vec3> = to.iter().map(v).collect();
        let got = f::best_rotation(&fv, &tv, 1e-9).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((got[(i, j)] - r[i][j]).abs() < 1e-9, "R[{i}][{j}]");
            }
        }
        let ang = f::rpy(&got);
        assert!((ang[0] - a).abs() < 1e-8 && (ang[1] - b).abs() < 1e-8 && (ang[2] - c).abs() < 1e-8, "{ang:?} vs {a} {b} {c}");
    }
    // three points on a line fix no rotation
    let line: Vec<Vec3> = (0..3).map(|k| Vec3::new(k as f64, 2.0 * k as f64, 0.0)).collect();
    assert!(f::best_rotation(&line, &line, 1e-9).is_none());
}

// ---- plan ----

use axcal::iso9283::plan::{plan, Cube, CubeSpec, PlanOptions};
use std::path::Path;

#[test]
fn cube_geometry_is_the_standards() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..100 {
        let c = [rng.random_range(-1000.0..1000.0), rng.random_range(-1000.0..1000.0), rng.random_range(0.0..1500.0)];
        let l = rng.random_range(50.0..1500.0);
        let cube = Cube { centre: v(&c), edge: l };
        let p = cube.poses();
        let diag = l * 3f64.sqrt();
        // P1 is the centre
        assert!(ref_dist(&[p[0].x, p[0].y, p[0].z], &c) < 1e-9);
        // the plane's corners are cube corners: every coordinate at c ± L/2, and y − c_y = z − c_z (the plane holds the edges y = z = ±L/2)
        let pc = cube.plane();
        for k in 0..4 {
            for i in 0..3 {
                assert!(((pc[k][i] - c[i]).abs() - l / 2.0).abs() < 1e-9);
            }
            assert!(((pc[k][1] - c[1]) - (pc[k][2] - c[2])).abs() < 1e-9);
        }
        for k in 1..5 {
            let x = [p[k].x, p[k].y, p[k].z];
            let corner = [pc[k - 1].x, pc[k - 1].y, pc[k - 1].z];
            // 10 % of the diagonal from its corner, on the line corner-centre (a space diagonal)
            assert!((ref_dist(&x, &corner) - 0.1 * diag).abs() < 1e-9, "10 % offset");
            assert!((ref_dist(&x, &c) + ref_dist(&x, &corner) - diag / 2.0).abs() < 1e-9, "on the diagonal");
            // in the measuring plane y − c_y = z − c_z
            assert!(((x[1] - c[1]) - (x[2] - c[2])).abs() < 1e-9, "in the plane");
        }
        // P2..P5 distinct corners of the plane's rectangle, the plane's diagonals are P2-P4 and P3-P5
        assert!((ref_dist(&[p[1].x, p[1].y, p[1].z], &[p[3].x, p[3].y, p[3].z]) - 0.8 * diag).abs() < 1e-9);
        assert!((ref_dist(&[p[2].x, p[2].y, p[2].z], &[p[4].x, p[4].y, p[4].z]) - 0.8 * diag).abs() < 1e-9);
    }
}

#[test]
fn planned_poses_are_within_limits_and_reach_their_positions() {
    let robot = example_robot_with_limits();
    let dh = example_dh();
    for spec in [CubeSpec::Auto, CubeSpec::Edge(300.0)] {
        let o = PlanOptions { cube: spec, centre: None, cycles: 30, tcp: None, orientation: None };
        let p = plan(&robot, Path::new("robot.toml"), None, &o).expect("plan");
        if let CubeSpec::Edge(l) = spec {
            assert_eq!(p.cube.edge, l);
        } else {
            assert!(p.cube.edge > 100.0, "auto cube of {} mm", p.cube.edge);
        }
        for (pp, want) in p.poses.iter().zip(p.cube.poses()) {
            for (j, v) in pp.q_nominal.iter().enumerate() {
                let d = v.to_degrees();
                assert!(d >= LIMITS[j].0 - 1e-9 && d <= LIMITS[j].1 + 1e-9, "joint {} at {d}°", j + 1);
            }
            let at = dh_forward(&dh, &pp.q_nominal, &[0.0, 0.0, 0.0]);
            assert!(ref_dist(&at, &[want.x, want.y, want.z]) < 1e-6, "reached {at:?} for {want:?}");
        }
        // the test file: 30 cycles x 5 poses in order P1..P5, ids P<i>-c<jj>
        let text = axcal::iso9283::plan::test_file(&p, &robot, None, 1.0);
        let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).skip(1).collect();
        assert_eq!(rows.len(), 150);
        assert!(rows[0].starts_with("P1-c01,") && rows[4].starts_with("P5-c01,") && rows[149].starts_with("P5-c30,"));
        let ds = axcal::formats::parse_measurements(&text, Path::new("test.csv"), &robot).expect("the test file reads as measurements");
        assert_eq!(ds.poses.len(), 150);
    }
    // the auto cube is the largest: 5 % larger is refused
    let p = plan(
        &robot,
        Path::new("robot.toml"),
        None,
        &PlanOptions { cube: CubeSpec::Auto, centre: None, cycles: 30, tcp: None, orientation: None },
    )
    .unwrap();
    assert!(plan(
        &robot,
        Path::new("robot.toml"),
        None,
        &PlanOptions { cube: CubeSpec::Edge(p.cube.edge * 1.05), centre: None, cycles: 30, tcp: None, orientation: None }
    )
    .is_err());
}

#[test]
fn calibrated_plan_reaches_the_commanded_positions() {
    let dir = common::TempDir::new(&format!("axcal-iso-plan-{}", std::process::id()));
    let out = dir.join("result.json");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_axcal"))
        .args(["identify", "--robot", "fixtures/example/robot.toml", "--measurements", "fixtures/example/measurements.csv", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let robot = example_robot_with_limits();
    let res = axcal::formats::read_result(&out).unwrap();
    let model = res.model_for(&robot).unwrap();
    let reg = res.registration(&robot).unwrap();
    let o = PlanOptions { cube: CubeSpec::Edge(400.0), centre: None, cycles: 30, tcp: Some("S2".into()), orientation: None };
    let p = plan(&robot, Path::new("robot.toml"), Some((&model, &reg)), &o).expect("plan");
    for pp in &p.poses {
        let (q, _, _) = pp.calibrated.as_ref().expect("calibrated solution");
        let goal = reg.tracker_from_base * nalgebra::Point3::from(pp.position);
        let at = model.predict(q, "S2").unwrap();
        assert!((at - goal.coords).norm() < 1e-6, "calibrated IK {} mm off", (at - goal.coords).norm());
    }
    std::fs::remove_dir_all(&dir).ok();
}

// ---- simulated runs: the statistics of AP, RP and the RP Monte Carlo ----

use axcal::iso9283::evaluate::{evaluate, group, Commander, EvalOptions, McOptions};
use axcal::iso9283::simulate::{measure, IsoSim};

/// E[l̄ + 3 S_l] of n points with isotropic σ per coordinate, by a plain Monte Carlo written here.
fn expected_rp(n: usize, sigma: f64, trials: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sum = 0.0;
    for _ in 0..trials {
        let pts: Vec<P> = (0..n).map(|_| [0, 1, 2].map(|_| sigma * rng.sample::<f64, _>(StandardNormal))).collect();
        let m = ref_mean(&pts);
        let l: Vec<f64> = pts.iter().map(|p| ref_dist(p, &m)).collect();
        let (lm, ls) = ref_sd(&l);
        sum += lm + 3.0 * ls;
    }
    sum / trials as f64
}

#[test]
fn simulated_runs_recover_bias_and_repeatability() {
    let robot = example_robot_with_limits();
    let (_, commanded) = plan_400(&robot, 30);
    let reg = tcp_at_flange(&robot);
    let truth = |q: &[f64], t: usize| reg.predict(q, t).unwrap();
    let (sigma_r, sigma_t, n) = (0.02f64, 0.005f64, 30usize);
    let sigma = (sigma_r * sigma_r + sigma_t * sigma_t).sqrt();
    let trials = 200;
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    let (mut covered, mut clusters) = (0usize, 0usize);
    let (mut rps, mut us) = (Vec::new(), Vec::new());
    for trial in 0..trials {
        let bias: Vec<Vec3> = (0..5)
            .map(|_| {
                let d = Vec3::new(rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal));
                d.normalize() * rng.random_range(0.05..0.5)
            })
            .collect();
        let sim = IsoSim {
            truth: &truth,
            targets: vec!["TCP".into()],
            commanded: commanded.clone(),
            cycles: n,
            bias: bias.clone(),
            repeatability: sigma_r,
            noise: axcal::sim::Noise::Isotropic { sigma: sigma_t },
            rotation_bias: Vec::new(),
            rotation_repeatability: 0.0,
            pivot: 0,
        };
        let ds = measure(&sim, &mut rng);
        let run = group(&ds, &robot, Some(&commanded)).unwrap();
        let mc = McOptions { seed: trial as u64, batch: 500, max_batches: 8, digits: 2 };
        let m = evaluate(&run, &Commander::Nominal(&reg), "nominal", "truth", &EvalOptions { mc, ..Default::default() }, 1.0).unwrap();
        for (f, b) in m.poses.iter().zip(&bias) {
            clusters += 1;
            if (f.ap.value - b.norm()).abs() <= f.ap.expanded {
                covered += 1;
            }
            rps.push(f.rp.value);
            us.push(f.rp.u);
        }
    }
    // AP within U (k = 2) in 95 % of clusters; the band is wider than 4 binomial σ of this count
    let cov = covered as f64 / clusters as f64;
    let sd = (0.95 * 0.05 / clusters as f64).sqrt();
    assert!(0.03 >= 4.0 * sd, "band 3 % is not 4 σ ({sd}) of {clusters} clusters");
    assert!((cov - 0.95).abs() <= 0.03, "AP coverage {cov} over {clusters} clusters");
    // the RP estimator's mean against E[l̄ + 3S] for isotropic σ (a Monte Carlo of 100 000 runs written here)
    let want = expected_rp(n, sigma, 100_000, 7);
    let (mean, spread) = ref_sd(&rps);
    assert!(0.02 * want >= 4.0 * spread / (rps.len() as f64).sqrt(), "2 % is not 4 σ of the mean");
    assert!((mean / want - 1.0).abs() <= 0.02, "RP mean {mean} vs expected {want}");
    // the Monte Carlo u of RP against the spread of RP over the clusters
    let (u_mean, _) = ref_sd(&us);
    let ratio = u_mean / spread;
    assert!((0.85..=1.15).contains(&ratio), "MC u {u_mean} vs spread {spread}: ratio {ratio}");
    eprintln!("coverage {cov:.4}, RP mean {mean:.5} vs {want:.5}, u/spread {ratio:.3} over {clusters} clusters");
}

// ---- end to end: plan -> simulate -> identify -> evaluate -> report, rendered in Chromium ----

fn axcal(args: &[&str]) -> String {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_axcal")).args(args).output().unwrap();
    assert!(o.status.success(), "axcal {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

#[test]
fn plan_simulate_evaluate_report_end_to_end() {
    let d = common::TempDir::new(&format!("axcal-iso-e2e-{}", std::process::id()));
    let p = |n: &str| d.join(n).display().to_string();
    axcal(&["iso9283", "plan", "--robot", "fixtures/example/robot.toml", "--out", &p("test.csv"), "--cube", "400"]);
    let sim = p("sim");
    axcal(&[
        "simulate",
        "--robot",
        "fixtures/example/robot.toml",
        "--out-dir",
        &sim,
        "--seed",
        "3",
        "--noise",
        "0.01",
        "--readings",
        "--free-poses",
        "60",
        "--iso",
        &p("test.csv"),
        "--repeatability",
        "0.02",
        "--bias",
        "0.1",
    ]);
    let s = |n: &str| d.join("sim").join(n).display().to_string();
    axcal(&["identify", "--robot", &s("robot.toml"), "--measurements", &s("measurements.csv"), "--out", &p("result.json")]);
    axcal(&[
        "iso9283",
        "evaluate",
        "--robot",
        &s("robot.toml"),
        "--measurements",
        &s("iso.csv"),
        "--result",
        &s("truth.json"),
        "--commanded",
        &p("test.csv"),
        "--out",
        &p("iso.json"),
    ]);
    // under the true model the AP is the injected bias (0.1 mm) within its U plus a margin for the simulated scatter
    let iso: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p("iso.json")).unwrap()).unwrap();
    let cal = iso["models"].as_array().unwrap().iter().find(|m| m["model"] == "calibrated").unwrap();
    for f in cal["poses"].as_array().unwrap() {
        let ap = f["ap"]["value"].as_f64().unwrap();
        let u = f["ap"]["U"].as_f64().unwrap();
        assert!((ap - 0.1).abs() <= 2.0 * u, "AP {ap} ± {u} vs the injected 0.1");
    }
    axcal(&["report", "--result", &p("result.json"), "--iso", &p("iso.json"), "--iso-rp", "0.1", "--iso-ap", "0.2", "--out", &p("report")]);
    let html = std::fs::read_to_string(d.join("report").join("report.html")).unwrap();
    assert!(html.contains("<section id=\"iso9283\">") && html.contains("iso9283_plane.svg"));
    let Some(chrome) = common::chromium() else {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true and chromium is absent");
        println!("NOT CHECKED in a browser: chromium is not installed here");
        return;
    };
    let o = common::headless_chromium(chrome, &d.join("profile"))
        .arg("--dump-dom")
        .arg(format!("file://{}", d.join("report").join("report.html").display()))
        .output()
        .unwrap();
    let errors = common::console_errors(&o.stderr);
    assert!(errors.is_empty(), "console errors: {errors:?}");
    let dom = String::from_utf8_lossy(&o.stdout);
    assert!(dom.contains("<section id=\"iso9283\">"), "ISO section missing from the rendered DOM");
    assert!(
        dom.contains("id=\"t-iso9283-poses\"") && dom.contains("id=\"iso9283_plane.svg\""),
        "ISO table or plane missing from the rendered DOM"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_cell_that_cannot_be_checked_is_refused_and_no_cell_is_said() {
    // the plan fixture places the tracker; without joint 6's [[limits]] plan::Setup refuses it: so must iso9283 plan, with Setup's reason
    let full = std::fs::read_to_string("fixtures/plan/robot.toml").unwrap();
    let i = full.find("[[limits]]\njoint = 6").expect("joint 6 limits in the fixture");
    let j = i + full[i..].find("\n\n").expect("block end") + 2;
    let mut text = full.clone();
    text.replace_range(i..j, "");
    let robot = axcal::formats::parse_robot(&text, Path::new("cell.toml")).unwrap();
    let o = PlanOptions { cube: CubeSpec::Edge(40.0), centre: None, cycles: 30, tcp: None, orientation: None };
    let e = plan(&robot, Path::new("cell.toml"), None, &o).unwrap_err().to_string();
    assert!(e.starts_with("cell.toml: ") && e.contains("no [[limits]] for joint 6") && e.contains("position_in_base"), "{e}");
    // with the whole cell: visibility checked, nothing left unchecked
    let robot = axcal::formats::parse_robot(&full, Path::new("cell.toml")).unwrap();
    let p = plan(&robot, Path::new("cell.toml"), None, &o).expect("plan in the cell");
    assert!(p.not_checked.is_empty() && p.checks.iter().any(|c| c.contains("SMR cones")), "{:?} {:?}", p.checks, p.not_checked);
    assert!(p.poses.iter().all(|x| x.visible.as_ref().is_some_and(|v| v.iter().all(|s| *s))));
    // no cell: planned, and the test file's header says what was not checked
    let robot = example_robot_with_limits();
    let o = PlanOptions { cube: CubeSpec::Edge(300.0), centre: None, cycles: 2, tcp: None, orientation: None };
    let p = plan(&robot, Path::new("robot.toml"), None, &o).unwrap();
    assert_eq!(p.not_checked.len(), 1);
    let head = axcal::iso9283::plan::test_file(&p, &robot, None, 1.0);
    assert!(head.lines().next().unwrap().contains("NOT checked: the tracker's range and the SMR cones"), "{head}");
}

/// The nominal model registered on each simulated run (three targets, a
/// base off the identity): the spread of AP over 200 runs against the
/// quoted u(AP), which holds the registration's covariance and its
/// correlation with the barycentres; the scatter-only u (the budget's
/// scatter_u) is shown to miss it, so the check can fail.
#[test]
fn registered_nominal_ap_uncertainty_matches_the_spread_over_runs() {
    use axcal::geom::Motion;
    let robot = example_robot_with_limits();
    let (_, commanded) = plan_400(&robot, 30);
    let names: Vec<String> = ["A", "B", "C"].map(String::from).to_vec();
    let tf = vec![Some(Vec3::new(100.0, 0.0, 60.0)), Some(Vec3::new(-80.0, 50.0, 40.0)), Some(Vec3::new(0.0, -90.0, 70.0))];
    let base =
        Motion::from_parts(nalgebra::Translation3::new(2000.0, 300.0, -400.0), nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7));
    let truth_reg = axcal::calib::Registration::from_parts(&robot, base, names.clone(), tf, 0.0).unwrap();
    let truth = |q: &[f64], t: usize| truth_reg.predict(q, t).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(91);
    let bias: Vec<Vec3> =
        (0..5).map(|_| Vec3::new(rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal)) * 0.2).collect();
    let trials = 200;
    let (mut ap, mut u, mut us) = (vec![Vec::new(); 15], vec![Vec::new(); 15], vec![Vec::new(); 15]);
    for trial in 0..trials {
        let sim = IsoSim {
            truth: &truth,
            targets: names.clone(),
            commanded: commanded.clone(),
            cycles: 30,
            bias: bias.clone(),
            repeatability: 0.02,
            noise: axcal::sim::Noise::Isotropic { sigma: 0.005 },
            rotation_bias: Vec::new(),
            rotation_repeatability: 0.0,
            pivot: 0,
        };
        let ds = measure(&sim, &mut rng);
        let run = group(&ds, &robot, Some(&commanded)).unwrap();
        let qs: Vec<Vec<f64>> =
            ds.poses.iter().map(|p| commanded[axcal::iso9283::evaluate::parse_pose_id(&p.id).unwrap().0 - 1].clone()).collect();
        let reg = axcal::calib::register_nominal_at(&robot, &ds, &qs).unwrap();
        let mc = McOptions { seed: trial, batch: 100, max_batches: 2, digits: 1 };
        let m = evaluate(&run, &Commander::Registered(&reg), "nominal", "registered here", &EvalOptions { mc, ..Default::default() }, 1.0)
            .unwrap();
        assert_eq!(m.poses.len(), 15);
        for (k, f) in m.poses.iter().enumerate() {
            assert!(f.ap_budget.registration_variance.is_some());
            ap[k].push(f.ap.value);
            u[k].push(f.ap.u);
            us[k].push(f.ap_budget.scatter_u);
        }
    }
    let pooled = |x: &[Vec<f64>]| (x.iter().map(|v| v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sum::<f64>() / 15.0).sqrt();
    let spread = (ap.iter().map(|v| ref_sd(v).1.powi(2)).sum::<f64>() / 15.0).sqrt();
    let ratio = pooled(&u) / spread;
    let scatter_only = pooled(&us) / spread;
    eprintln!("registered nominal: u(AP)/spread {ratio:.3}, scatter-only {scatter_only:.3} over {trials} runs x 15 clusters");
    assert!((0.85..=1.15).contains(&ratio), "u(AP) {} vs spread {spread}: ratio {ratio}", pooled(&u));
    assert!(scatter_only > 1.2, "the scatter alone ({scatter_only}) should overstate: the check could not fail");
}

/// Drift (P1, groups of consecutive cycles in measurement order, first
/// against last) and the distance characteristics (the standard's pair
/// P2 → P4) against plain arrays computed here from the dataset's rows.
#[test]
fn drift_groups_and_the_p2_p4_distance_match_plain_arrays() {
    let robot = example_robot_with_limits();
    let (_, commanded) = plan_400(&robot, 30);
    let reg = tcp_at_flange(&robot);
    let truth = |q: &[f64], t: usize| reg.predict(q, t).unwrap();
    let sim = IsoSim {
        truth: &truth,
        targets: vec!["TCP".into()],
        commanded: commanded.clone(),
        cycles: 30,
        bias: vec![Vec3::new(0.1, -0.2, 0.05); 5],
        repeatability: 0.03,
        noise: axcal::sim::Noise::Isotropic { sigma: 0.005 },
        rotation_bias: Vec::new(),
        rotation_repeatability: 0.0,
        pivot: 0,
    };
    let mut ds = measure(&sim, &mut ChaCha8Rng::seed_from_u64(5));
    // measurement order not the cycle order: reverse the times of P1's cycles 11..20
    for pose in ds.poses.iter_mut().filter(|p| p.id.starts_with("P1-")) {
        let j: usize = pose.id[4..].parse().unwrap();
        if (11..=20).contains(&j) {
            pose.time = Some(1000.0 - pose.time.unwrap());
        }
    }
    let run = group(&ds, &robot, Some(&commanded)).unwrap();
    let mc = McOptions { seed: 1, batch: 100, max_batches: 2, digits: 1 };
    for g in [10usize, 7, 15] {
        let m = evaluate(&run, &Commander::Nominal(&reg), "nominal", "truth", &EvalOptions { mc, drift_cycles: g }, 1.0).unwrap();
        // plain arrays: P1's rows sorted by time, chunks of g
        let mut rows: Vec<(f64, P)> = ds
            .poses
            .iter()
            .filter(|p| p.id.starts_with("P1-"))
            .map(|p| {
                let x = p.points[0].as_ref().unwrap().pos;
                (p.time.unwrap(), [x.x, x.y, x.z])
            })
            .collect();
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let c = reg.predict(&commanded[0], 0).unwrap();
        let c = [c.x, c.y, c.z];
        let chunks: Vec<Vec<P>> = rows.chunks(g).filter(|ch| ch.len() == g).map(|ch| ch.iter().map(|r| r.1).collect()).collect();
        let ap = |pts: &[P]| ref_dist(&ref_mean(pts), &c);
        let rp = |pts: &[P]| {
            let mm = ref_mean(pts);
            let l: Vec<f64> = pts.iter().map(|p| ref_dist(p, &mm)).collect();
            let (a, s) = ref_sd(&l);
            a + 3.0 * s
        };
        assert_eq!(m.drift.len(), 1);
        let d = &m.drift[0];
        assert_eq!((d.pose.as_str(), d.group_cycles, d.groups.len()), ("P1", g, chunks.len()));
        for (got, want) in d.groups.iter().zip(&chunks) {
            close(got.ap, ap(want), 2000.0, "drift group AP");
            close(got.rp, rp(want), 2000.0, "drift group RP");
        }
        let (first, last) = (&chunks[0], &chunks[chunks.len() - 1]);
        close(d.dap, (ap(last) - ap(first)).abs(), 2000.0, "dAP");
        close(d.drp, (rp(last) - rp(first)).abs(), 2000.0, "dRP");
    }
    // the distance pair is P2 -> P4 only, paired by cycle
    let m = evaluate(&run, &Commander::Nominal(&reg), "nominal", "truth", &EvalOptions { mc, drift_cycles: 10 }, 1.0).unwrap();
    assert_eq!(m.distances.len(), 1);
    let dd = &m.distances[0];
    assert_eq!((dd.from.as_str(), dd.to.as_str(), dd.cycles), ("P2", "P4", 30));
    let at = |pose: &str, j: usize| -> P {
        let x = ds.poses.iter().find(|p| p.id == format!("{pose}-c{j:02}")).unwrap().points[0].as_ref().unwrap().pos;
        [x.x, x.y, x.z]
    };
    let dj: Vec<f64> = (1..=30).map(|j| ref_dist(&at("P2", j), &at("P4", j))).collect();
    let (c2, c4) = (reg.predict(&commanded[1], 0).unwrap(), reg.predict(&commanded[3], 0).unwrap());
    let dc = ref_dist(&[c2.x, c2.y, c2.z], &[c4.x, c4.y, c4.z]);
    let (dm, ds_) = ref_sd(&dj);
    close(dd.commanded, dc, 1000.0, "D_c");
    close(dd.ad.value, dm - dc, 1000.0, "AD");
    close(dd.rd, 3.0 * ds_, 2000.0, "RD");
}

/// `--cube auto` without a centre searches the workspace: at least as large
/// as the largest cube about the TCP at home, every pose reached within
/// limits (DH forward kinematics written here), and no cube 1 % larger is
/// reachable with its centre moved along the axes and two diagonals.
#[test]
fn auto_cube_searches_centres_and_no_larger_one_is_reachable_nearby() {
    let robot = example_robot_with_limits();
    let dh = example_dh();
    let home_tcp = dh_forward(&dh, &robot.home_q, &[0.0, 0.0, 0.0]);
    let about_home = plan(
        &robot,
        Path::new("robot.toml"),
        None,
        &PlanOptions { cube: CubeSpec::Auto, centre: Some(v(&home_tcp)), cycles: 2, tcp: None, orientation: None },
    )
    .unwrap();
    let p = plan(
        &robot,
        Path::new("robot.toml"),
        None,
        &PlanOptions { cube: CubeSpec::Auto, centre: None, cycles: 2, tcp: None, orientation: None },
    )
    .unwrap();
    let (c, l) = (p.cube.centre, p.cube.edge);
    eprintln!("auto cube: edge {l:.1} mm about {c:?}; about the TCP at home: {:.1} mm", about_home.cube.edge);
    assert!(l >= about_home.cube.edge * (1.0 - 1e-9), "searched {l} < about home {}", about_home.cube.edge);
    assert!(p.checks.iter().any(|x| x.starts_with("largest cube over")), "{:?}", p.checks);
    for (pp, want) in p.poses.iter().zip(p.cube.poses()) {
        for (j, q) in pp.q_nominal.iter().enumerate() {
            let d = q.to_degrees();
            assert!(d >= LIMITS[j].0 - 1e-9 && d <= LIMITS[j].1 + 1e-9, "joint {} at {d}°", j + 1);
        }
        assert!(ref_dist(&dh_forward(&dh, &pp.q_nominal, &[0.0, 0.0, 0.0]), &[want.x, want.y, want.z]) < 1e-6);
    }
    let dirs = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [0.0, -1.0, 1.0]];
    for d in dirs {
        let n: f64 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        for sign in [1.0, -1.0] {
            for shift in [0.0, 0.01, 0.03, 0.1] {
                let s = sign * shift * l / n.sqrt();
                let centre = c + Vec3::new(d[0] * s, d[1] * s, d[2] * s);
                let o = PlanOptions { cube: CubeSpec::Edge(l * 1.01), centre: Some(centre), cycles: 2, tcp: None, orientation: None };
                assert!(plan(&robot, Path::new("robot.toml"), None, &o).is_err(), "edge {} about {centre:?} is reachable", l * 1.01);
            }
        }
    }
}
