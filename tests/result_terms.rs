//! A result `identify --terms auto` wrote, read back and used (issue #21,
//! session 16): where auto chose only curve tables, or only a drift, the
//! printed model line, the file's `terms.model` and the report name that
//! family (before: "geometry only", `none`); `verify` and `compensate`,
//! run on that file, apply the tables, the drift and a blend between
//! reading and command. Every prediction is scored against the
//! simulation's truth, recomputed here from the simulator's own pieces
//! (its chain, its `SimCurve` sines, its drift through nalgebra's Euler
//! rotation, its w = 1 blend: the command), never against the engine.
//! The data are simulated in the library and written as files
//! (`write_measurements_exact`); identify, verify, compensate and report
//! run as the binary (`AXCAL_S16_RESULT_BIN`: another one).
//!
//! Bounds: a right model's prediction error at poses of the calibration's
//! distribution is the estimate's own, about σ·√(p / n) per coordinate
//! (p parameters, n = 3 × points observations): here p ≤ 70 and n ≥ 480
//! at σ = 0.01 mm, so an rms point error of ≤ 0.66 σ (√3 coordinates):
//! the tests allow 1.5 σ. A model without the family misses by the
//! family's size (a 0.05° table at ~1 m: ~0.5 mm; a 0.2 mm warm-up; 20″
//! of reading noise at ~1 m: ~0.1 mm): the same check on the geometric
//! result must exceed 5 × that bound, so the bound is one that can fail.

mod common;
use axcal::geom::Vec3;
use axcal::sim::{presets, simulate, DriftShape, Noise, SimCurve, SimDrift, SimOptions, Simulation};
use common::TempDir;
use nalgebra::{Point3, Rotation3};
use std::path::Path;
use std::time::Duration;

/// A run that has not ended after this is killed and fails its test.
const WATCHDOG: Duration = Duration::from_secs(600);

/// Noise of every simulated point (mm per coordinate).
const SIGMA: f64 = 0.01;

/// The held-out rms error to the truth a right model stays within (module doc).
const BOUND: f64 = 1.5 * SIGMA;

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    common::run::run_bin("AXCAL_S16_RESULT_BIN", WATCHDOG, args)
}

fn ok(args: &[&str]) -> String {
    let (code, out, err) = run(args);
    assert_eq!(code, Some(0), "{args:?}: {err}");
    out
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// nalgebra's Euler rotation (Rz Ry Rx) about the tracker's origin: the
/// simulator's drift written independently of the engine.
fn drifted(d: &[f64; 6], y: &Vec3) -> Vec3 {
    Rotation3::from_euler_angles(d[3], d[4], d[5]) * y + Vec3::new(d[0], d[1], d[2])
}

/// The run's length as the simulator counts it (free poses).
fn run_len(s: &Simulation) -> usize {
    s.dataset.poses.len()
}

/// Where the true robot puts target `t` at reading `q` (command `cmd`, time
/// `time`, None: the run's last pose): θ = the command where the
/// simulation has reading noise (its blend w = 1), else the reading, plus
/// each injected table's sine at the reading; through the drift at `time`.
fn truth(s: &Simulation, opts: &SimOptions, q: &[f64], cmd: Option<&[f64]>, time: Option<f64>, t: usize) -> Vec3 {
    let follow = match cmd {
        Some(c) if opts.reading_noise > 0.0 => c,
        _ => q,
    };
    let mut th: Vec<f64> = follow.iter().zip(&s.truth.reference_q).map(|(a, b)| a - b).collect();
    for c in &opts.curves {
        th[c.joint] += c.amplitude * (std::f64::consts::TAU * q[c.joint] / c.period + c.phase).sin();
    }
    let p = s.truth.chain.predict(&th, &s.truth.targets[t]);
    match &opts.drift {
        Some(d) => drifted(&d.at(time.unwrap_or((run_len(s) - 1) as f64), run_len(s)), &p),
        None => p,
    }
}

/// A simulated case written to files: robot, measurements, validation.
struct Case {
    dir: TempDir,
    sim: Simulation,
    opts: SimOptions,
}

impl Case {
    fn new(name: &str, opts: SimOptions) -> Case {
        let dir = TempDir::new(&format!("axcal-s16-result-{name}-{}", std::process::id()));
        let sim = simulate(&presets::industrial6(), &opts);
        std::fs::write(dir.join("robot.toml"), axcal::formats::robot_to_toml(&sim.robot)).unwrap();
        for (f, ds) in [("measurements.csv", &sim.dataset), ("validation.csv", &sim.validation)] {
            std::fs::write(dir.join(f), axcal::formats::write_measurements_exact(ds, &sim.robot).0).unwrap();
        }
        Case { dir, sim, opts }
    }

    fn path(&self, p: &str) -> String {
        self.dir.join(p).to_string_lossy().into_owned()
    }

    /// `identify` with `args` into `out`: its standard output.
    fn identify(&self, out: &str, args: &[&str]) -> String {
        let (robot, meas, o) = (self.path("robot.toml"), self.path("measurements.csv"), self.path(out));
        let mut a = vec!["identify", "--robot", &robot, "--measurements", &meas, "--out", &o];
        a.extend_from_slice(args);
        ok(&a)
    }

    /// `verify` of result `res` on the validation file: per point scored
    /// inside every table's range, |predicted − truth| with predicted =
    /// measured − `after_xyz`; the rms of those and how many points were
    /// left out as outside a table's range.
    fn verify_vs_truth(&self, res: &str) -> (f64, usize) {
        let out = format!("{res}.verify.json");
        ok(&[
            "verify",
            "--robot",
            &self.path("robot.toml"),
            "--result",
            &self.path(res),
            "--measurements",
            &self.path("validation.csv"),
            "--out",
            &self.path(&out),
        ]);
        let v = json(&self.dir.join(&out));
        let val = &self.sim.validation;
        let (mut sum, mut count, mut outside) = (0.0, 0usize, 0usize);
        for p in v["points"].as_array().unwrap() {
            if p.get("outside_range").and_then(|x| x.as_bool()) == Some(true) {
                outside += 1;
                continue;
            }
            let k = val.poses.iter().position(|x| x.id == p["pose"].as_str().unwrap()).expect("a validation pose");
            let t = val.targets.iter().position(|x| x == p["target"].as_str().unwrap()).expect("a target");
            let pose = &val.poses[k];
            let e = p["after_xyz"].as_array().unwrap().iter().map(|c| c.as_f64().unwrap()).collect::<Vec<_>>();
            let predicted = pose.points[t].as_ref().unwrap().pos - Vec3::new(e[0], e[1], e[2]);
            let cmd = val.commanded.as_ref().map(|c| c[k].as_slice());
            let x = truth(&self.sim, &self.opts, pose.q.as_ref().unwrap(), cmd, pose.time, t);
            sum += (predicted - x).norm_squared();
            count += 1;
        }
        assert_eq!(count + outside, val.point_count(), "every validation point in the verify file");
        assert!(count * 2 >= val.point_count(), "most validation points inside the tables' ranges: {count} of {}", val.point_count());
        ((sum / count as f64).sqrt(), outside)
    }

    /// `compensate` of result `res` for the positions the true robot
    /// reaches at the first 24 validation poses' commands (their readings
    /// where there is no reading noise), each at its time (a `time`
    /// column where the simulation has a drift), seeded 0.5° away; the true robot driven to each
    /// `ok` row's joint values (reading = command: no noise in a commanded
    /// move) is scored against the desired point: rms, rows ok.
    fn compensate_vs_truth(&self, res: &str) -> (f64, usize, usize) {
        let file = axcal::formats::read_result(&self.dir.join(res)).unwrap();
        let reg = file.registration(&self.sim.robot).expect("a nominal registration");
        let val = &self.sim.validation;
        let drift = val.poses.iter().any(|p| p.time.is_some());
        let mut csv = String::from("id,target,x,y,z,q1,q2,q3,q4,q5,q6");
        csv.push_str(if drift { ",time\n" } else { "\n" });
        let mut rows = Vec::new();
        for (k, pose) in val.poses.iter().enumerate().take(24) {
            let q = match &val.commanded {
                Some(c) => c[k].clone(),
                None => pose.q.clone().unwrap(),
            };
            let time = pose.time;
            let t = k % val.targets.len();
            let x = truth(&self.sim, &self.opts, &q, Some(&q), time, t);
            let desired = (reg.tracker_from_base.inverse() * Point3::from(x)).coords;
            let seed: Vec<String> = q.iter().map(|v| format!("{}", (v + 0.5f64.to_radians()).to_degrees())).collect();
            csv.push_str(&format!("r{k},{},{},{},{},{}", val.targets[t], desired.x, desired.y, desired.z, seed.join(",")));
            if let Some(t) = time {
                csv.push_str(&format!(",{t}"));
            }
            csv.push('\n');
            rows.push((x, t, time));
        }
        let (inp, out) = (format!("{res}.targets.csv"), format!("{res}.comp.csv"));
        std::fs::write(self.dir.join(&inp), csv).unwrap();
        ok(&[
            "compensate",
            "--robot",
            &self.path("robot.toml"),
            "--result",
            &self.path(res),
            "--targets",
            &self.path(&inp),
            "--out",
            &self.path(&out),
        ]);
        let text = std::fs::read_to_string(self.dir.join(&out)).unwrap();
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |n: &str| head.iter().position(|h| *h == n).unwrap_or_else(|| panic!("column {n} in {head:?}"));
        let (mut sum, mut n_ok) = (0.0, 0usize);
        let mut n = 0;
        for (line, (x, t, time)) in lines.zip(&rows) {
            n += 1;
            let f: Vec<&str> = line.split(',').collect();
            if f[col("status")] != "ok" {
                continue;
            }
            let q: Vec<f64> = (1..=6).map(|j| f[col(&format!("q{j}_deg"))].parse::<f64>().unwrap().to_radians()).collect();
            sum += (truth(&self.sim, &self.opts, &q, Some(&q), *time, *t) - x).norm_squared();
            n_ok += 1;
        }
        assert_eq!(n, rows.len(), "a row per desired position");
        assert!(n_ok * 4 >= 3 * n, "{n_ok} of {n} rows ok:\n{text}");
        ((sum / n_ok as f64).sqrt(), n_ok, n)
    }

    /// The result's `terms.model` and its model line; the report names the label.
    fn label(&self, res: &str, stdout: &str) -> (String, String) {
        let line = stdout.lines().find(|l| l.starts_with("model:")).expect("a model line").to_string();
        let r = json(&self.dir.join(res));
        let model = r["terms"]["model"].as_str().expect("a terms section").to_string();
        // read back by the reader every command uses (the label's pieces checked against their sections)
        axcal::formats::read_result(&self.dir.join(res)).expect("the result reads back");
        let rep = format!("{res}.report");
        ok(&["report", "--result", &self.path(res), "--out", &self.path(&rep)]);
        let html = std::fs::read_to_string(self.dir.join(&rep).join("report.html")).unwrap();
        assert!(html.contains(&format!("<code>{model}</code>")), "the report names {model}");
        (model, line)
    }
}

fn base(seed: u64, poses: usize) -> SimOptions {
    SimOptions {
        seed,
        noise: Noise::Isotropic { sigma: SIGMA },
        readings: true,
        free_poses: poses,
        targets: 2,
        range_deg: 120.0,
        validation_poses: 60,
        ..Default::default()
    }
}

/// The held-out checks of one case: auto's result within [`BOUND`] of the
/// truth in verify and compensate, the geometric result 5 × beyond it in
/// verify (the family matters there).
fn held_out(c: &Case, auto: &str, geo: &str, compensate_contrast: bool) {
    let ((a, out_a), (g, _)) = (c.verify_vs_truth(auto), c.verify_vs_truth(geo));
    let ((ca, na, n), (cg, ng, _)) = (c.compensate_vs_truth(auto), c.compensate_vs_truth(geo));
    println!(
        "verify vs truth: auto {a:.5} mm ({out_a} points outside a table), geometric {g:.5}; compensate vs truth: auto {ca:.5} ({na}/{n} ok), geometric {cg:.5} ({ng}/{n})"
    );
    assert!(a <= BOUND, "verify predicts with auto's model: {a:.5} mm from the truth, bound {BOUND}");
    assert!(g >= 5.0 * BOUND, "without the family verify misses: {g:.5} mm (the bound {BOUND} could not fail)");
    assert!(ca <= BOUND, "compensate inverts auto's model: the true robot {ca:.5} mm from the desired points, bound {BOUND}");
    if compensate_contrast {
        assert!(cg >= 5.0 * BOUND, "without the family compensate misses: {cg:.5} mm");
    }
}

/// A table on joint 2 only (0.05°, period 30°), 150 poses: auto's model
/// is that table alone, named `2:curve:…` (no term, no drift) in the model
/// line, `terms.model` and the report; verify and compensate apply it.
#[test]
fn auto_tables_alone_named_and_applied() {
    let mut o = base(3, 150);
    o.curves = vec![SimCurve { joint: 1, amplitude: 0.05f64.to_radians(), period: 30f64.to_radians(), phase: 0.4 }];
    let c = Case::new("tables", o);
    let out = c.identify("auto.json", &["--terms", "auto"]);
    c.identify("geo.json", &["--terms", "none"]);
    let (model, line) = c.label("auto.json", &out);
    println!("{line}\nterms.model {model}");
    let (terms, curves, drift) = axcal::formats::result_terms::model_parts(&model).unwrap();
    assert_eq!((terms.as_str(), drift), ("none", None), "auto chose tables alone: {model}");
    assert_eq!(curves.iter().map(|c| c.0).collect::<Vec<_>>(), vec![2], "one table, on joint 2: {model}");
    assert!(line.contains("curve tables 2:curve:") && !line.contains("geometry only"), "{line}");
    held_out(&c, "auto.json", "geo.json", true);
}

/// A cubic warm-up of the tracker (0.2 mm, 60 µrad) over 80 poses, no
/// other truth: `--terms auto --drift auto` chooses a drift alone, named
/// `drift:N` in the model line, `terms.model` and the report; verify (at
/// each validation pose's time) and compensate (at a row's time, or the
/// run's end) apply it.
#[test]
fn auto_drift_alone_named_and_applied() {
    let mut o = base(11, 80);
    o.drift = Some(SimDrift {
        centre: Vec3::zeros(),
        warmup: [0.12, -0.10, 0.12, 40e-6, -20e-6, 40e-6],
        shape: DriftShape::Cubic,
        steps: vec![],
    });
    let c = Case::new("drift", o);
    let out = c.identify("auto.json", &["--terms", "auto", "--drift", "auto"]);
    c.identify("geo.json", &["--terms", "none"]);
    let (model, line) = c.label("auto.json", &out);
    println!("{line}\nterms.model {model}");
    let (terms, curves, drift) = axcal::formats::result_terms::model_parts(&model).unwrap();
    assert!(terms == "none" && curves.is_empty() && drift.is_some(), "auto chose a drift alone: {model}");
    assert!(line.contains("tracker drift (") && !line.contains("geometry only"), "{line}");
    // the warm-up is over by the run's end, where the geometric fit sits on average: compensate's contrast is verify's
    held_out(&c, "auto.json", "geo.json", false);
}

/// Reading noise of 20″ on every revolute joint with the commands beside
/// the readings (the true angle is the command: w = 1), 160 poses: auto
/// keeps a blend (the `commanded` terms or the latent angles), the model
/// line names it; verify, with the validation file's commands, predicts at
/// the truth, and compensate's joint values (the commands) bring the true
/// robot to the desired points.
#[test]
fn auto_blend_applied() {
    let mut o = base(7, 160);
    o.reading_noise = (20.0f64 / 3600.0).to_radians();
    let c = Case::new("blend", o);
    let out = c.identify("auto.json", &["--terms", "auto"]);
    c.identify("geo.json", &["--terms", "none"]);
    let (model, line) = c.label("auto.json", &out);
    println!("{line}\nterms.model {model}");
    let r = json(&c.dir.join("auto.json"));
    assert!(model.contains("commanded") || r.get("joint_angles").is_some_and(|x| !x.is_null()), "auto keeps a blend: {model}");
    assert!(line.contains("commanded") || line.contains("latent joint angles"), "{line}");
    held_out(&c, "auto.json", "geo.json", false);
}

/// A `--terms` list with terms and a table (`2:scale,3:curve:10deg`): the
/// list's label is its terms (`terms.model` "2:scale", as before), and the
/// model line names the table on joint 3 beside them (review of d9c38c2:
/// it read "geometry + joint-angle terms 2:scale (list)" with a table in
/// `joint_tables`). Fails on 5632370's binary (`AXCAL_S16_RESULT_BIN`).
#[test]
fn a_list_of_terms_and_a_table_names_both() {
    let mut o = base(5, 100);
    o.curves = vec![SimCurve { joint: 2, amplitude: 0.05f64.to_radians(), period: 30f64.to_radians(), phase: 0.4 }];
    let c = Case::new("list", o);
    let out = c.identify("list.json", &["--terms", "2:scale,3:curve:10deg"]);
    let line = out.lines().find(|l| l.starts_with("model:")).expect("a model line");
    let r = json(&c.dir.join("list.json"));
    let tables: Vec<u64> =
        r["joint_tables"]["tables"].as_array().expect("a joint_tables section").iter().map(|t| t["joint"].as_u64().unwrap()).collect();
    assert_eq!(tables, vec![3], "the list fits one table, on joint 3");
    assert!(line.contains("joint-angle terms 2:scale") && line.contains("curve tables on joint(s) 3"), "{line}");
}
