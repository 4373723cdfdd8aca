//! Regression tests of session 14 (issue #25, second pass): the work
//! budgets of `study --trials auto` and `plan`, the windowed 2-opt of the
//! free tour, the scale-invariant identifiability decision, and what this
//! session's campaigns found. Each test that guards a fix failed on the
//! binary before it (said in its doc); `AXCAL_S14_BIN` runs the CLI tests
//! on another binary (to show by hand that a test fails on an older one).

mod common;
use axcal::plan::search::order;
use axcal::plan::{Design, DesignPose, Mode, Setup};
use common::{fixture, TempDir};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use std::time::{Duration, Instant};

/// A run that has not ended after this is killed and fails its test.
const WATCHDOG: Duration = Duration::from_secs(120);

/// Runs the binary (this build's, or `AXCAL_S14_BIN`): exit status (None
/// when the watchdog killed it), stdout, stderr.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    common::run::run_bin("AXCAL_S14_BIN", WATCHDOG, args)
}

/// Exit 2 with one stderr line (warnings aside) beginning `begins` and
/// holding every one of `needles`, the message whole.
fn refused(args: &[&str], begins: &str, needles: &[&str]) {
    common::run::assert_refused("AXCAL_S14_BIN", WATCHDOG, args, begins, needles);
}

/// `study --trials auto` counted each fit at its poses only, at 16 µs a
/// pose, while a fit of few poses costs about 50 poses' time whatever its
/// size: a study of 50 grid points of 3 poses a sweep, adaptive up to its
/// default cap of 1e6 trials, was counted at 5.7e9 fitted poses (within
/// the 1e10 budget) and could run for about 33 CPU-hours. It is now
/// refused before the first trial, naming the cap, the limit and
/// max_trials; with `max_trials` set low the same study is accepted (the
/// budget is of the most the study may reach, not of the grid). Failed on
/// main's binary (the study started its trials: exit None at the watchdog
/// or 0, not 2).
#[test]
fn adaptive_study_is_bounded_at_its_cap_before_the_first_trial() {
    let dir = TempDir::new("axcal-s14-auto");
    let sigmas: Vec<String> = (1..=50).map(|i| format!("{}", 0.001 * i as f64)).collect();
    let cfg = dir.join("study.toml");
    std::fs::write(
        &cfg,
        format!(
            "seed = 1\ntrials = \"auto\"\ntolerance = \"6 significant digits\"\nvalidation_poses = 20\n[grid]\nsigma = [{}]\nposes = [3]\n",
            sigmas.join(", ")
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let t0 = Instant::now();
    refused(
        &["study", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1"],
        &format!("{}:", cfg.display()),
        &["trials = \"auto\" may reach 1000000 trials per grid point", "MAX_STUDY_WORK", "max_trials"],
    );
    assert!(t0.elapsed() < Duration::from_secs(30), "refused after {:?}: before the first trial?", t0.elapsed());
    assert!(!out.exists(), "nothing written");
    // The CLI's --trials auto --tolerance on a fixed study: the same budget.
    std::fs::write(&cfg, format!("seed = 1\ntrials = 2\nvalidation_poses = 20\n[grid]\nsigma = [{}]\nposes = [3]\n", sigmas.join(", ")))
        .unwrap();
    refused(
        &[
            "study",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "1",
            "--trials",
            "auto",
            "--tolerance",
            "6 significant digits",
        ],
        "axcal: error: invalid option: ",
        &["may reach 1000000 trials", "MAX_STUDY_WORK", "with --trials/--tolerance"],
    );
    // A small cap: within the budget, so the check does not refuse the
    // study itself (checked by the library, without running it).
    let text = format!(
        "seed = 1\ntrials = \"auto\"\ntolerance = \"6 significant digits\"\nmax_trials = 1000\nvalidation_poses = 20\n[grid]\nsigma = [{}]\nposes = [3]\n",
        sigmas.join(", ")
    );
    let c: axcal::sim::study::StudyConfig = toml::from_str(&text).unwrap();
    assert_eq!(c.check(), Ok(()));
}

/// The plan's robot cell (fixtures/plan/robot.toml).
fn plan_setup() -> Setup {
    let path = std::path::PathBuf::from(fixture("plan/robot.toml"));
    let robot = axcal::formats::read_robot(&path).unwrap();
    Setup::new(&robot, &path).unwrap()
}

/// The plan's ordering metric, written here (the largest joint move,
/// radians; every joint of the plan's robot is revolute).
fn travel(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn path_length(start: &[f64], tour: &[Vec<f64>]) -> f64 {
    let mut at = start;
    let mut sum = 0.0;
    for q in tour {
        sum += travel(at, q);
        at = q;
    }
    sum
}

/// The plain (unwindowed) tour of the free mode, written here from its
/// description: nearest neighbour from `start`, then up to `passes`
/// passes of first-improvement 2-opt over every reversal `i..=k` of the
/// open path, a reversal taken when it shortens the path by more than
/// `min_gain`.
fn plain_tour(start: &[f64], poses: &[Vec<f64>], passes: usize, min_gain: f64) -> Vec<Vec<f64>> {
    let mut left = poses.to_vec();
    let mut at = start.to_vec();
    let mut tour: Vec<Vec<f64>> = Vec::new();
    while !left.is_empty() {
        let i = (0..left.len()).min_by(|a, b| travel(&at, &left[*a]).total_cmp(&travel(&at, &left[*b]))).unwrap();
        let p = left.swap_remove(i);
        at = p.clone();
        tour.push(p);
    }
    for _ in 0..passes {
        let mut better = false;
        for i in 0..tour.len().saturating_sub(1) {
            for k in i + 1..tour.len() {
                let prev: &[f64] = if i == 0 { start } else { &tour[i - 1] };
                let next = tour.get(k + 1);
                let before = travel(prev, &tour[i]) + next.map_or(0.0, |n| travel(&tour[k], n));
                let after = travel(prev, &tour[k]) + next.map_or(0.0, |n| travel(&tour[i], n));
                if after < before - min_gain {
                    tour[i..=k].reverse();
                    better = true;
                }
            }
        }
        if !better {
            break;
        }
    }
    tour
}

/// `n` seeded configurations in the plan robot's limits.
fn random_poses(setup: &Setup, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| setup.limits.iter().map(|&(a, b)| rng.random_range(a..b)).collect()).collect()
}

fn free_order(setup: &Setup, poses: &[Vec<f64>], start: &[f64]) -> Vec<Vec<f64>> {
    let nt = setup.targets_zero.len();
    let mut d = Design {
        mode: Mode::Free,
        poses: poses.iter().map(|q| DesignPose { joint: 0, sweep: None, q: q.clone(), visible: vec![true; nt] }).collect(),
        reference: vec![0.0; setup.joints()],
    };
    order(setup, &mut d, start);
    d.poses.into_iter().map(|p| p.q).collect()
}

/// The free tour's 2-opt (plan/search.rs `order`) is windowed to bound its
/// work: up to 2,236 poses (TOUR_2OPT_WORK / passes / poses ≥ poses) its
/// tour must be the plain 2-opt's, pose for pose; here at 60 and at 2,236
/// poses against the plain 2-opt written above. Above that its window
/// shrinks; at 6,000 poses (a window of 833) its path is compared with the
/// plain 2-opt's and the nearest neighbour's it starts from: it must take
/// at least half of the plain 2-opt's shortening of that path (measured:
/// two thirds, 4,104 rad against the plain 4,052 and the nearest
/// neighbour's 4,210; no 2-opt at all would take none of it).
#[test]
fn windowed_two_opt_matches_the_plain_one_and_stays_close_above_its_window() {
    let setup = plan_setup();
    let start: Vec<f64> = (0..setup.joints()).map(|j| setup.robot.home_q[j].clamp(setup.limits[j].0, setup.limits[j].1)).collect();
    let gain = axcal::tol::TOUR_MIN_GAIN;
    for (n, seed) in [(60, 3), (2236, 4)] {
        let poses = random_poses(&setup, n, seed);
        let got = free_order(&setup, &poses, &start);
        let want = plain_tour(&start, &poses, 8, gain);
        assert_eq!(got.len(), n);
        let same = got.iter().zip(&want).filter(|(a, b)| a == b).count();
        assert_eq!(same, n, "{n} poses: {same} of {n} poses at the plain 2-opt's place");
    }
    let n = 6000;
    let poses = random_poses(&setup, n, 5);
    let got = free_order(&setup, &poses, &start);
    let mut sorted_got = got.clone();
    let mut sorted_in = poses.clone();
    let key =
        |a: &Vec<f64>, b: &Vec<f64>| a.iter().zip(b).map(|(x, y)| x.total_cmp(y)).find(|o| o.is_ne()).unwrap_or(std::cmp::Ordering::Equal);
    sorted_got.sort_by(key);
    sorted_in.sort_by(key);
    assert_eq!(sorted_got, sorted_in, "the tour is a permutation of the poses");
    let plain = plain_tour(&start, &poses, 8, gain);
    let nn = plain_tour(&start, &poses, 0, gain);
    let (lg, lp, ln) = (path_length(&start, &got), path_length(&start, &plain), path_length(&start, &nn));
    println!("{n} poses: windowed {lg:.2}, plain {lp:.2}, nearest neighbour {ln:.2} rad, share {:.3}", (ln - lg) / (ln - lp));
    assert!(lp < ln, "the plain 2-opt shortened nothing: no reference");
    let share = (ln - lg) / (ln - lp);
    assert!(share >= 0.5, "the windowed 2-opt takes {:.0} % of the plain one's shortening (at least 50 %)", 100.0 * share);
}

/// fixtures/example (robot file and measurements) with every length
/// scaled by `k`: the DH rows' d and a, the measured x, y, z.
fn scaled_example(dir: &std::path::Path, k: f64) -> (std::path::PathBuf, std::path::PathBuf) {
    scaled_fixture(dir, "example", k)
}

/// [`scaled_example`] of fixtures/`name` (its readings, in degrees, as they
/// are). Where the scaled nominal would reach beyond the reader's
/// `limits::MAX_REACH_MM` (160 m: the example ×74 and more) its
/// `[[nominal]]` rows are dropped (the chain fit does not need them; the
/// limit is the robot file's, not the engine's): so ×300 still runs.
fn scaled_fixture(dir: &std::path::Path, name: &str, k: f64) -> (std::path::PathBuf, std::path::PathBuf) {
    let robot = std::fs::read_to_string(fixture(&format!("{name}/robot.toml"))).unwrap();
    let mut row = [0.0f64; 2];
    let mut reach = 0.0;
    for l in robot.lines() {
        match l.split_once(" = ") {
            Some(("d", v)) => row[0] = v.trim().parse::<f64>().unwrap() * k,
            Some(("a", v)) => {
                row[1] = v.trim().parse::<f64>().unwrap() * k;
                reach += row[0].hypot(row[1]);
            }
            _ => {}
        }
    }
    let keep_nominal = reach <= axcal::limits::MAX_REACH_MM;
    let robot: String = robot
        .lines()
        .take_while(|l| keep_nominal || !l.starts_with("[[nominal]]"))
        .map(|l| match l.split_once(" = ") {
            Some((key @ ("d" | "a"), v)) => format!("{key} = {:?}", v.trim().parse::<f64>().unwrap() * k),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    let meas = std::fs::read_to_string(fixture(&format!("{name}/measurements.csv"))).unwrap();
    let meas: String = meas
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if l.starts_with('#') || l.starts_with("pose") || f.len() < 6 {
                return l.to_string();
            }
            let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
            for c in 3..6 {
                g[c] = format!("{:?}", f[c].parse::<f64>().unwrap() * k);
            }
            g.join(",")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let (r, m) = (dir.join(format!("robot-{name}-{k}.toml")), dir.join(format!("meas-{name}-{k}.csv")));
    std::fs::write(&r, robot + "\n").unwrap();
    std::fs::write(&m, meas + "\n").unwrap();
    (r, m)
}

/// The chain fit's identifiability verdict did not survive a change of
/// scale: on fixtures/example with every length ×300 it warned four times
/// "the data cannot identify this combination: axis … position (across …)"
/// and held them (the rank decision compared eigenvalues of the unscaled
/// information, whose tilt and across columns scale apart by the square of
/// the robot's size); at ×1 and ×100 it named none. The decision is now on
/// the information with every angle measured by its own lever (an axis's
/// tilts by the points' RMS distance from its line, at least their spread:
/// calib::refine::build::decision_units), the same matrix up to one factor
/// at every scale: from ×0.05 (targets 8 mm apart,
/// near the 5 mm the reader allows) to ×400 (coordinates near the reader's
/// 1 km) no combination is named, and the result's `unidentifiable` and
/// `held` lists are empty. Failed on main's binary (×300: four warnings).
/// (f2950b1 decided on the Jacobi scaling instead and was reverted: it
/// unheld the drift spline's gauge, tests/reliability_s9.rs
/// a_spread_gauge_direction_is_named; that test passes with this rule.)
#[test]
fn identifiability_verdict_does_not_depend_on_the_robot_s_scale() {
    let dir = TempDir::new("axcal-s14-scale");
    for k in [0.05, 0.3, 1.0, 3.0, 30.0, 100.0, 300.0, 400.0] {
        let (r, m) = scaled_example(&dir, k);
        let out = dir.join(format!("r-{k}.json"));
        let (code, _, err) = run(&[
            "identify",
            "--robot",
            r.to_str().unwrap(),
            "--measurements",
            m.to_str().unwrap(),
            "--method",
            "chain",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "×{k}: {err}");
        assert!(!err.contains("cannot identify"), "×{k}: {err}");
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let un = &v["identifiability"]["unidentifiable"];
        assert!(un.as_array().is_some_and(|a| a.is_empty()), "×{k}: unidentifiable {un}");
        let held = &v["identifiability"]["held"];
        assert!(held.is_null() || held.as_array().is_some_and(|a| a.is_empty()), "×{k}: held {held}");
    }
}

/// The drift spline's gauge at every scale: `identify --drift 20` on
/// fixtures/example-readings (two targets: a rotation of the tracker about
/// the line through them moves neither, so the unpenalised spline's
/// rotations near the run's end are determined by its smoothness alone)
/// holds four directions at ×0.3, ×1, ×30 and ×300 (main's binary: 5, 6,
/// 27 and 72), each named by drift coordinates (the held directions'
/// shares in the decision's units, the same at every scale: one spread
/// over 126 coordinates), nothing else named undetermined, and the drift
/// quoted is k × the same figure at each to 1e-3. (×1 held six on main, at
/// 6e-16 to 1e-12 of S's largest eigenvalue, the last at the cut: with
/// each angle measured by its own lever, 550-920 mm here against a 510 mm
/// spread, two of them are above it; the drift quoted moves from 0.5458 to
/// 0.5452 mm.) The scaled nominal beyond the reader's reach limit is
/// dropped ([`scaled_fixture`]).
#[test]
fn the_drift_gauge_does_not_depend_on_the_robot_s_scale() {
    let dir = TempDir::new("axcal-s14-drift-scale");
    let mut drift = Vec::new();
    let mut names = Vec::new();
    for k in [0.3, 1.0, 30.0, 300.0] {
        let (r, m) = scaled_fixture(&dir, "example-readings", k);
        let out = dir.join(format!("d-{k}.json"));
        let (code, text, err) = run(&[
            "identify",
            "--robot",
            r.to_str().unwrap(),
            "--measurements",
            m.to_str().unwrap(),
            "--drift",
            "20",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "×{k}: {err}");
        let mut held: Vec<&str> =
            err.lines().filter(|l| l.contains("cannot identify this combination") && l.contains("held at the seed")).collect();
        assert_eq!(held.len(), 4, "×{k}: {held:#?}");
        assert!(held.iter().all(|l| l.contains("drift")), "×{k}: {held:#?}");
        assert!(held.iter().any(|l| l.contains("spread over")), "×{k}: {held:#?}");
        held.sort_unstable();
        names.push(held.iter().map(|l| l.to_string()).collect::<Vec<_>>());
        assert!(!err.contains("poorly determined: the data cannot identify"), "×{k}: nothing else undetermined: {err}");
        let line = text.lines().chain(err.lines()).find(|l| l.starts_with("drift of the tracker")).unwrap_or_else(|| panic!("×{k}: {err}"));
        let up_to: f64 = line.split("up to ").nth(1).and_then(|x| x.split(' ').next()).and_then(|x| x.parse().ok()).unwrap();
        drift.push(up_to / k);
    }
    // the same held set at every scale: the same names, the same fit
    for (i, k) in [(0, 0.3), (2, 30.0), (3, 300.0)] {
        assert_eq!(names[i], names[1], "×{k} against ×1");
        assert!((drift[i] / drift[1] - 1.0).abs() < 1e-3, "×{k}: {drift:?}");
    }
    // (measured: 0.5452-0.5453 mm per unit of k; main's binary at ×1 0.5458)
    assert!((drift[1] / 0.5458 - 1.0).abs() < 0.01, "{drift:?}");
}

/// `plan`'s work budget (limits::MAX_PLAN_WORK) counted every random home
/// and Nelder–Mead step at its validation poses × targets, which under
/// `--criterion d` (no validation moment) and with readings (one moment,
/// at a fixed reference) they do not cost, and not at the design's own
/// poses, which they do: `--criterion d --validation-poses 100000` was
/// refused (5.5e7 "validation-pose evaluations") though it plans in about
/// 6 s, and `--criterion d --candidates 200000 --validation-poses 1` was
/// accepted (6e5) and searched for about 75 s of CPU. Now the first plans
/// and the second is refused before the search. Failed on main's binary
/// (the first refused with exit 2).
#[test]
fn plan_work_counts_what_each_evaluation_costs() {
    let d = TempDir::new("axcal-s14-plan-work");
    let robot = fixture("plan/robot.toml");
    let out = d.join("plan.csv");
    let out = out.to_str().unwrap();
    let (code, _, err) = run(&["plan", "--robot", &robot, "--out", out, "--criterion", "d", "--validation-poses", "100000"]);
    assert_eq!(code, Some(0), "--criterion d --validation-poses 100000: {err}");
    std::fs::remove_file(out).unwrap();
    refused(
        &["plan", "--robot", &robot, "--out", out, "--criterion", "d", "--candidates", "200000", "--validation-poses", "1"],
        "axcal: error: invalid option: ",
        &["MAX_PLAN_WORK", "point evaluations", "--criterion d"],
    );
    assert!(!std::path::Path::new(out).exists(), "a plan was written");
}

/// `plan --targets T`: a search that finds no admissible design (the
/// tracker sees the targets at too few poses) was refused as the robot
/// file's problem alone, `ROBOT: no admissible sweeps design found …
/// (check position_in_base, the targets' normals and cone_deg,
/// max_range)`, though the targets, their normals and cones come from T
/// (this session's campaign: a normal of T edited to [0, 4294967296, 1]).
/// The refusal now names T too. Failed on main's binary (T not named).
#[test]
fn plan_with_a_targets_file_names_it_when_no_design_is_admissible() {
    let d = TempDir::new("axcal-s14-plan-targets");
    let targets = d.join("targets.toml");
    std::fs::write(
        &targets,
        "[[target]]\nname = \"S1\"\nposition = [100.0, 0.0, 60.0]\nnormal = [0.0, 0.0, 1.0]\n\n[[target]]\nname = \"S2\"\nposition = [-30.0, 95.0, 40.0]\nnormal = [0.0, 4294967296, 1.0]\n",
    )
    .unwrap();
    let robot = fixture("plan/robot.toml");
    let out = d.join("plan.csv");
    let t = targets.to_str().unwrap();
    refused(
        &[
            "plan",
            "--robot",
            &robot,
            "--targets",
            t,
            "--out",
            out.to_str().unwrap(),
            "--budget",
            "18",
            "--iterations",
            "1",
            "--candidates",
            "1",
        ],
        &format!("{robot}: "),
        &["design found among", &format!("from {t}")],
    );
    assert!(!out.exists());
}

/// A chain fit on sweeps (no readings) in which the outlier test rejects
/// every point of one pose: that pose's angle block is then touched by no
/// residual, and `nlls::Layout::new`'s counting sort of the eliminated
/// blocks (00b7d6d) indexed one past its end for it ("index out of
/// bounds", exit 101, on seeds 1-6 of this simulation; found by review).
/// Exit 0 with the rejection listed; fails on 00b7d6d's binary.
#[test]
fn a_pose_whose_every_point_is_rejected_is_fitted_without_it() {
    let dir = TempDir::new("axcal-s14-unowned");
    let d = dir.join("sim");
    let (code, _, err) = run(&[
        "simulate",
        "--robot",
        &fixture("example/robot.toml"),
        "--targets",
        "1",
        "--outliers",
        "0.05",
        "--seed",
        "1",
        "--out-dir",
        d.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let out = dir.join("result.json");
    let (code, _, err) = run(&[
        "identify",
        "--robot",
        d.join("robot.toml").to_str().unwrap(),
        "--measurements",
        d.join("measurements.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("outlier"), "the rejection is listed: {err}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(!text.contains("NaN") && !text.contains("inf"), "finite result");
}
