//! `axcal plan`: the cell in the robot file, the design model against
//! Monte Carlo, the search against the baseline, and the loop through
//! `simulate --plan` and `identify`.

use axcal::calib::JointLimit;
use axcal::formats::{read_robot, robot_to_toml};

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-plan-{name}-{}", std::process::id()))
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

mod common;
use axcal::calib::{identify, IdentifyOptions, Method, Model, Robot};
use axcal::geom::Vec3;
use axcal::kin::{chain_from_dh, JointKind};
use axcal::plan::search::{plan, Plan, PlanOptions};
use axcal::plan::{information, inverse, point_jacobian, predict, Criterion, Mode, Prediction, Region, Setup};
use axcal::sim::{presets, simulate, Noise, SimDesign, SimOptions};
use nalgebra::{DMatrix, Point3};

fn setup_of(name: &str) -> Setup {
    let r = presets::with_planning_cell(presets::by_name(name).unwrap());
    Setup::new(&r, std::path::Path::new(name)).unwrap()
}

fn region(setup: &Setup, poses: usize) -> Vec<Vec<f64>> {
    Region { bounds: setup.limits.clone(), poses, seed: 7 }.sample()
}

fn plan_of(setup: &Setup, mode: Mode, budget: usize, reg: &[Vec<f64>]) -> Plan {
    let t = std::time::Instant::now();
    let p =
        plan(setup, &PlanOptions { mode, budget, criterion: Criterion::I, seed: 1, region: reg.to_vec(), iterations: 120, candidates: 24 })
            .unwrap_or_else(|e| panic!("{} {mode:?}: {e}", setup.robot.name));
    println!("planned {} {mode:?} ({budget} poses): {} evaluations, {:.2} s", setup.robot.name, p.evaluations, t.elapsed().as_secs_f64());
    p
}

/// The analytic point Jacobian against central differences of the model
/// over the fit's own tangent steps (`Manifold::plus`), on every robot.
#[test]
fn point_jacobian_matches_finite_differences() {
    use axcal::nlls::Manifold;
    for name in presets::NAMES {
        let setup = setup_of(name);
        let q: Vec<f64> = setup.limits.iter().map(|(a, b)| a + 0.37 * (b - a)).collect();
        let reference: Vec<f64> = setup.limits.iter().map(|(a, b)| a + 0.55 * (b - a)).collect();
        let (chain, targets) = setup.model_at(&reference);
        let lay = setup.layout();
        let theta: Vec<f64> = q.iter().zip(&reference).map(|(a, b)| a - b).collect();
        let mut jac = DMatrix::zeros(3, lay.total);
        let (p, dth) = point_jacobian(&chain, &lay, 1, &targets[1], &theta, &mut jac, 0);
        assert!((p - chain.predict(&theta, &targets[1])).norm() < 1e-9);
        let h = 1e-6;
        for (k, &(off, size)) in lay.axis.iter().enumerate() {
            let l = chain.joints[k].line;
            let (man, x) = match chain.joints[k].kind {
                JointKind::Revolute => (Manifold::Line, vec![l.point.x, l.point.y, l.point.z, l.dir.x, l.dir.y, l.dir.z]),
                JointKind::Prismatic => (Manifold::UnitVector3, l.dir.as_slice().to_vec()),
            };
            for c in 0..size {
                let eval = |sgn: f64| {
                    let mut d = vec![0.0; size];
                    d[c] = sgn * h;
                    let mut y = vec![0.0; x.len()];
                    man.plus(&x, &d, &mut y);
                    let mut ch = chain.clone();
                    ch.joints[k].line = if man == Manifold::Line {
                        axcal::geom::AxisLine::new(Vec3::new(y[0], y[1], y[2]), Vec3::new(y[3], y[4], y[5]))
                    } else {
                        axcal::geom::AxisLine::new(l.point, Vec3::new(y[0], y[1], y[2]))
                    };
                    ch.predict(&theta, &targets[1])
                };
                let fd = (eval(1.0) - eval(-1.0)) / (2.0 * h);
                for r in 0..3 {
                    assert!(
                        (fd[r] - jac[(r, off + c)]).abs() < 1e-5 * (1.0 + fd.norm()),
                        "{name} axis {k} coord {c}: fd {fd} vs {}",
                        jac[(r, off + c)]
                    );
                }
            }
            let mut t2 = theta.clone();
            t2[k] += h;
            let mut t1 = theta.clone();
            t1[k] -= h;
            let fd = (chain.predict(&t2, &targets[1]) - chain.predict(&t1, &targets[1])) / (2.0 * h);
            assert!((fd - dth[k]).norm() < 1e-5 * (1.0 + fd.norm()), "{name} dθ{k}: {fd} vs {}", dth[k]);
        }
    }
}

/// The design model's information inverted equals the library's own
/// Cramér–Rao bound (the chain fit's covariance machinery) on the planned
/// dataset, for every mode: two independent formations.
#[test]
fn design_information_matches_library_bound() {
    for (name, mode) in
        [("industrial6", Mode::Sweeps), ("ur-like", Mode::SweepsReadings), ("scara", Mode::Sweeps), ("industrial6", Mode::Free)]
    {
        let setup = setup_of(name);
        let reg = region(&setup, 30);
        let p = plan_of(&setup, mode, 8 * setup.joints(), &reg);
        let pred = predict(&setup, &p.design, &reg);
        let lib = pred.covariance.as_ref().expect("identifiable");
        let own = inverse(&information(&setup, &p.design)).expect("identifiable");
        for i in 0..own.nrows() {
            let rel = (own[(i, i)] - lib[(i, i)]).abs() / lib[(i, i)];
            assert!(rel < 1e-6, "{name} {mode:?} coord {i}: own {} library {}", own[(i, i)], lib[(i, i)]);
        }
    }
}

/// Every planned pose is within the limits, and the tracker sees every
/// target it lists: checked here from the DH model directly (flange frames
/// of `chain_from_dh`, not the planner's chain).
#[test]
fn planned_poses_are_admissible() {
    for name in presets::NAMES {
        let setup = setup_of(name);
        let r = &setup.robot;
        let reg = region(&setup, 20);
        for mode in [Mode::Sweeps, Mode::SweepsReadings, Mode::Free] {
            let p = plan_of(&setup, mode, 8 * setup.joints(), &reg);
            assert_eq!(p.design.poses.len(), 8 * setup.joints(), "{name} {mode:?}: the budget");
            for dp in &p.design.poses {
                for (j, v) in dp.q.iter().enumerate() {
                    let l = r.limit(j).unwrap();
                    assert!(*v >= l.min - 1e-9 && *v <= l.max + 1e-9, "{name} {mode:?}: joint {} at {v} outside {l:?}", j + 1);
                }
                // The DH frames at these joint values: standard DH with θ offset + q for R, d + q for P.
                let rows: Vec<_> = r
                    .nominal
                    .as_ref()
                    .unwrap()
                    .iter()
                    .zip(&r.joints)
                    .zip(&dp.q)
                    .map(|((row, k), q)| {
                        let mut row = *row;
                        match k {
                            JointKind::Revolute => row.theta += q,
                            JointKind::Prismatic => row.d += q,
                        }
                        row
                    })
                    .collect();
                let (_, frames) = chain_from_dh(&rows, &r.joints, &axcal::geom::Motion::identity());
                let flange = frames.last().unwrap();
                let tracker = r.cell.tracker_in_base.unwrap();
                for (t, spec) in r.cell.targets.iter().enumerate() {
                    assert!(dp.visible[t], "{name} {mode:?}: a planned pose lists every target");
                    let pos = (flange * Point3::from(spec.position)).coords;
                    let normal = flange.rotation * spec.normal;
                    let to_tracker = tracker - pos;
                    assert!(to_tracker.norm() <= r.cell.max_range.unwrap() + 1e-9, "{name}: out of range");
                    let ang = normal.angle(&to_tracker);
                    assert!(ang <= spec.cone + 1e-9, "{name} {mode:?}: target {} at {:.2}° off its normal", spec.name, ang.to_degrees());
                }
            }
        }
    }
}

/// Monte Carlo figures of a design: RMS direction error (rad) and position
/// error (mm, revolute axes, at the foot of the targets' centroid) over all
/// axes and trials, and RMS validation model error (mm) against the
/// noise-free truth.
struct Mc {
    dir: f64,
    pos: f64,
    val: f64,
    failures: usize,
}

fn monte_carlo(setup: &Setup, design: &axcal::plan::Design, reg: &[Vec<f64>], trials: usize) -> Mc {
    let mut robot: Robot = setup.robot.clone();
    if !design.mode.readings() {
        robot.home_q = design.reference.clone();
    }
    let sd = SimDesign {
        tracker_in_base: setup.tracker_in_base,
        targets: robot.cell.targets.iter().map(|t| t.position).collect(),
        names: setup.names.clone(),
        poses: design.poses.iter().map(|p| (p.joint, p.sweep, p.q.clone(), p.visible.clone())).collect(),
        validation: reg.to_vec(),
    };
    let (mut d2, mut p2, mut v2, mut nd, mut np, mut nv, mut failures) = (0.0, 0.0, 0.0, 0usize, 0usize, 0usize, 0usize);
    for seed in 0..trials as u64 {
        let s = simulate(
            &robot,
            &SimOptions {
                seed: 1000 + seed,
                noise: Noise::Tracker(setup.tracker),
                readings: design.mode.readings(),
                design: Some(sd.clone()),
                ..Default::default()
            },
        );
        let cal =
            match identify(&s.robot, &s.dataset, &IdentifyOptions { method: Method::Chain, full_outputs: false, ..Default::default() }) {
                Ok(c) => c,
                Err(e) => {
                    if failures == 0 {
                        println!("trial {seed}: {e}");
                    }
                    failures += 1;
                    continue;
                }
            };
        let at = common::centroid(&s.truth.targets);
        for (j, (d, p)) in common::axis_errors(&s.truth.chain, &cal.chain, &at).into_iter().enumerate() {
            d2 += d * d;
            nd += 1;
            if setup.robot.joints[j] == JointKind::Revolute {
                p2 += p * p;
                np += 1;
            }
        }
        let model = Model::geometric(&cal);
        for q in reg {
            let m = s.truth.chain_zero.forward(q);
            for (t, name) in s.dataset.targets.iter().enumerate() {
                let truth = (m * Point3::from(s.truth.targets_zero[t])).coords;
                v2 += (model.predict(q, name).unwrap() - truth).norm_squared();
                nv += 1;
            }
        }
    }
    Mc { dir: (d2 / nd as f64).sqrt(), pos: (p2 / np as f64).sqrt(), val: (v2 / nv as f64).sqrt(), failures }
}

fn predicted_axis_rms(setup: &Setup, p: &Prediction) -> (f64, f64) {
    let n = setup.joints() as f64;
    let dir = (p.axes.iter().map(|a| a.direction.unwrap().powi(2)).sum::<f64>() / n).sqrt();
    let rev: Vec<f64> = p.axes.iter().filter_map(|a| a.point).collect();
    (dir, (rev.iter().map(|v| v * v).sum::<f64>() / rev.len() as f64).sqrt())
}

/// The promise holds: for three robots, 100 Monte Carlo trials of the
/// plan's own design (true robots with 0.05-0.3° / 0.1-1 mm axis errors,
/// the tracker's noise, the robust chain fit) give RMS axis and validation
/// errors within [0.85, 1.15] of the predicted ones. (With 100 trials of
/// ≥ 6 axes the RMS of a direction error has a relative 1σ under 3 %; the
/// validation RMS averages 40 configurations × every target.)
#[test]
fn prediction_is_honest_under_monte_carlo() {
    for (name, mode) in [("industrial6", Mode::Sweeps), ("ur-like", Mode::SweepsReadings), ("scara", Mode::Sweeps)] {
        let setup = setup_of(name);
        let reg = region(&setup, 40);
        let p = plan_of(&setup, mode, 10 * setup.joints(), &reg);
        let pred = predict(&setup, &p.design, &reg);
        let (pd, pp) = predicted_axis_rms(&setup, &pred);
        let mc = monte_carlo(&setup, &p.design, &reg, 100);
        let ratios = [mc.dir / pd, mc.pos / pp, mc.val / pred.validation_rms];
        println!(
            "{name} {mode:?}: direction {:.3} µrad MC vs {:.3} predicted, position {:.5} vs {:.5} mm, validation {:.5} vs {:.5} mm; ratios {ratios:.3?}",
            mc.dir * 1e6,
            pd * 1e6,
            mc.pos,
            pp,
            mc.val,
            pred.validation_rms
        );
        assert_eq!(mc.failures, 0, "{name}: a fit failed");
        for r in ratios {
            assert!((0.85..=1.15).contains(&r), "{name} {mode:?}: Monte Carlo / predicted = {ratios:.3?}");
        }
    }
}

/// The plan beats the evenly spaced baseline of the same budget by at
/// least 20 % in predicted and in Monte Carlo validation RMS, on the
/// industrial 6R and the UR-like arm.
#[test]
fn plan_beats_the_baseline() {
    // The UR-like arm's home posture points the flange down: joint 1 then
    // turns SMRs the tracker never sees, and the baseline cannot identify
    // axis 1 (a gain no Monte Carlo can confirm). There the baseline is
    // taken about the first of seeded random homes at which the tracker
    // sees every target and the baseline identifies every axis — what an
    // engineer choosing a home by eye would do.
    for (name, mode) in [("industrial6", Mode::SweepsReadings), ("ur-like", Mode::SweepsReadings)] {
        let mut r = presets::with_planning_cell(presets::by_name(name).unwrap());
        let mut setup = Setup::new(&r, std::path::Path::new(name)).unwrap();
        let probe = region(&setup, 20);
        let ok = |s: &Setup| predict(s, &axcal::plan::search::baseline(s, mode, 10 * s.joints()), &probe).identifiable;
        if !ok(&setup) {
            let homes = Region { bounds: setup.limits.clone(), poses: 4000, seed: 11 }.sample();
            let home = homes
                .into_iter()
                .find(|h| {
                    let mut r2 = r.clone();
                    r2.home_q = h.clone();
                    let s2 = Setup::new(&r2, std::path::Path::new(name)).unwrap();
                    s2.admissible(h) && ok(&s2)
                })
                .expect("a home whose baseline identifies everything");
            println!("{name}: baseline home {:?} deg", home.iter().map(|v| v.to_degrees()).collect::<Vec<_>>());
            r.home_q = home;
            setup = Setup::new(&r, std::path::Path::new(name)).unwrap();
        }
        let reg = region(&setup, 40);
        let p = plan_of(&setup, mode, 10 * setup.joints(), &reg);
        let pred = predict(&setup, &p.design, &reg);
        let base = predict(&setup, &p.baseline, &reg);
        assert!(base.identifiable, "{name}: the baseline identifies everything ({:?})", base.unidentifiable);
        let mc_plan = monte_carlo(&setup, &p.design, &reg, 100);
        let mc_base = monte_carlo(&setup, &p.baseline, &reg, 100);
        println!(
            "{name} {mode:?}: validation RMS predicted plan {:.5} baseline {:.5} mm (gain {:.1} %); Monte Carlo plan {:.5} baseline {:.5} mm (gain {:.1} %)",
            pred.validation_rms,
            base.validation_rms,
            100.0 * (1.0 - pred.validation_rms / base.validation_rms),
            mc_plan.val,
            mc_base.val,
            100.0 * (1.0 - mc_plan.val / mc_base.val)
        );
        assert!(pred.validation_rms <= 0.8 * base.validation_rms, "{name}: predicted gain under 20 %");
        assert!(mc_plan.val <= 0.8 * mc_base.val, "{name}: Monte Carlo gain under 20 %");
    }
}

/// The loop through the binary: `plan`, `simulate --plan` at zero noise,
/// `identify` recovers the truth to 1e-9 (sweeps without readings, and free
/// poses with readings).
#[test]
fn simulate_plan_then_identify_recovers_truth() {
    for (mode, readings) in [("sweeps", false), ("free", true)] {
        let d = tmpdir(&format!("loop-{mode}"));
        let robot = presets::with_planning_cell(presets::industrial6());
        std::fs::write(d.join("robot.toml"), robot_to_toml(&robot)).unwrap();
        let run = |args: &[&str]| {
            let o = common::axcal(args);
            assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
            String::from_utf8_lossy(&o.stdout).to_string()
        };
        let p = |f: &str| d.join(f).to_string_lossy().to_string();
        let out = run(&[
            "plan",
            "--robot",
            &p("robot.toml"),
            "--out",
            &p("plan.csv"),
            "--mode",
            mode,
            "--budget",
            "48",
            "--validation-poses",
            "30",
            "--iterations",
            "60",
        ]);
        assert!(out.contains("baseline"), "{out}");
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("plan.json")).unwrap()).unwrap();
        assert!(summary["predicted"]["validation_rms"].as_f64().unwrap() > 0.0);
        let (robot_s, plan_s, dir_s) = (p("robot.toml"), p("plan.csv"), p("sim"));
        let mut sim = vec!["simulate", "--robot", &robot_s];
        sim.extend(["--plan", &plan_s, "--out-dir", &dir_s]);
        if readings {
            sim.push("--readings");
        }
        run(&sim);
        let (r2, m2, o2) = (p("sim/robot.toml"), p("sim/measurements.csv"), p("sim/result.json"));
        run(&["identify", "--robot", &r2, "--measurements", &m2, "--out", &o2]);
        let res: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("sim/result.json")).unwrap()).unwrap();
        let truth: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("sim/truth.json")).unwrap()).unwrap();
        for (a, b) in res["axes"].as_array().unwrap().iter().zip(truth["axes"].as_array().unwrap()) {
            for key in ["point", "direction"] {
                let (x, y): (Vec<f64>, Vec<f64>) = (
                    a[key].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect(),
                    b[key].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect(),
                );
                let err = x.iter().zip(&y).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
                let scale = if key == "point" { 3000.0 } else { 1.0 };
                // points: the same line, compared across it
                if key == "direction" {
                    assert!(err < 1e-9 * scale, "{mode}: axis {key} {x:?} vs {y:?}");
                } else {
                    let dir = Vec3::new(
                        b["direction"][0].as_f64().unwrap(),
                        b["direction"][1].as_f64().unwrap(),
                        b["direction"][2].as_f64().unwrap(),
                    );
                    let dv = Vec3::new(x[0] - y[0], x[1] - y[1], x[2] - y[2]);
                    assert!(
                        (dv - dir * dir.dot(&dv)).norm() < 1e-9 * scale,
                        "{mode}: axis point off the true line by {}",
                        (dv - dir * dir.dot(&dv)).norm()
                    );
                }
            }
        }
        for (k, v) in truth["targets"].as_object().unwrap() {
            let e = &res["targets"][k];
            let err: f64 = (0..3).map(|i| (e[i].as_f64().unwrap() - v[i].as_f64().unwrap()).powi(2)).sum::<f64>().sqrt();
            assert!(err < 1e-9 * 3000.0, "{mode}: target {k} off by {err}");
        }
        // `axcal study` takes the plan as its design: a Monte Carlo of the plan in one command.
        let cfg = format!(
            "seed = 3\ntrials = 20\nestimators = [\"chain\"]\nrobot_file = \"robot.toml\"\nplan = \"plan.csv\"\nvalidation_poses = 30\n[grid]\ntracker = [[0.005, 2.5]]\nreadings = [{readings}]\n"
        );
        std::fs::write(d.join("study.toml"), cfg).unwrap();
        let (cfg_s, study_s) = (p("study.toml"), p("study"));
        run(&["study", "--config", &cfg_s, "--out", &study_s]);
        let csv = std::fs::read_to_string(d.join("study/study.csv")).unwrap();
        let (head, row) = (csv.lines().next().unwrap(), csv.lines().nth(1).unwrap());
        let col = head.split(',').position(|h| h == "validation_model_rms_mm").unwrap();
        let fails = head.split(',').position(|h| h == "failures").unwrap();
        let mc: f64 = row.split(',').nth(col).unwrap().parse().unwrap();
        assert_eq!(row.split(',').nth(fails).unwrap(), "0", "{mode}: study failures");
        // The study's validation poses are its own draw over the limits: the
        // same region as the plan's prediction, a different sample of it.
        let predicted = summary["predicted"]["validation_rms"].as_f64().unwrap();
        println!("{mode}: study of the plan: validation model RMS {mc:.5} mm over 20 trials, predicted {predicted:.5} mm");
        assert!((0.7..1.3).contains(&(mc / predicted)), "{mode}: study {mc} vs predicted {predicted}");
    }
}

/// The condition cut (`tol::PLAN_MAX_CONDITION`): a positive definite
/// information whose correlation is conditioned just inside the cut is
/// inverted, one just beyond it is refused (None, criterion +∞, so the
/// search never keeps it), whatever the units of its coordinates (the
/// diagonal scaling of µrad against mm does not move the cut).
#[test]
fn plan_refuses_designs_beyond_the_condition_cut() {
    use axcal::plan::{criterion_value, inverse, Criterion};
    use nalgebra::DMatrix;
    // correlation [[1, 1 − δ], [1 − δ, 1]]: Cholesky diagonal (1, √(2δ − δ²)),
    // so the squared diagonal ratio the cut reads is 1/(2δ − δ²) ≈ 1/(2δ)
    for (scale, unit) in [(1.0, 1.0), (1e12, 1e-6)] {
        let info = |delta: f64| {
            let s = [scale, unit];
            DMatrix::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 1.0 - delta } * s[i] * s[j])
        };
        let cut = axcal::tol::PLAN_MAX_CONDITION;
        let inside = 5.0 / cut; // condition ≈ 1e13
        let beyond = 0.05 / cut; // condition ≈ 1e15
        let fi = info(inside);
        let inv = inverse(&fi).expect("inside the cut: inverted");
        let id = &inv * &fi;
        assert!((id[(0, 0)] - 1.0).abs() < 1e-2 && (id[(1, 1)] - 1.0).abs() < 1e-2, "{id}");
        assert!(criterion_value(&fi, &DMatrix::identity(2, 2), Criterion::D).is_finite());
        let fb = info(beyond);
        assert!(fb.clone().cholesky().is_some(), "beyond the cut but still positive definite: the cut, not Cholesky, refuses it");
        assert!(inverse(&fb).is_none(), "beyond the condition cut: refused");
        assert_eq!(criterion_value(&fb, &DMatrix::identity(2, 2), Criterion::D), f64::INFINITY);
        assert_eq!(criterion_value(&fb, &DMatrix::identity(2, 2), Criterion::I), f64::INFINITY);
    }
}
