//! Properties of the file formats (INTERFACE.md, docs/formats.md): a random
//! valid file, written here by the test's own formatter (other spacing, key
//! order, letter case and quoting than axcal's writers), is parsed, written
//! by axcal and parsed again; the two parses agree to the writers' stated
//! precision, and writing again reproduces the written text byte for byte.
//!
//! - robot.toml: name (quotes, backslashes, tabs, non-ASCII), length unit,
//!   joints, home_q, [tracker], [[limits]], [[nominal]] (with β), gravity,
//!   [[mass]]; `robot_to_toml` rounds to 1e-12 of a file unit;
//! - measurements CSV: pose ids and target names with commas, quotes and a
//!   leading `#`, sweeps, free poses, readings, row σ, `time`; numbers
//!   written with 9 decimals of length_unit and 12 of degrees;
//! - result JSON, from random simulations through `identify`: read, write,
//!   read again is exact (float_roundtrip).
//!
//! Both carry a `[[coupling]]` (readings ≠ physical values): the writers
//! invert it.
//!
//! Case counts: [`CASES`] files per format, fixed seed (PROPTEST_RNG_SEED,
//! PROPTEST_CASES override).
mod common;

use axcal::calib::{identify, Dataset, IdentifyOptions, Method, Robot};
use axcal::formats::{parse_measurements, parse_robot, read_result, result_file, robot_to_toml, write_json_atomic, write_measurements};
use axcal::kin::JointKind;
use axcal::sim::{presets, simulate, Noise, SimOptions};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use std::fmt::Write;
use std::path::Path;

/// Text files per format (parsing is microseconds; 128 cost ~0.1 s).
const CASES: u32 = 128;
/// Result files per run: each is a simulation and a fit (~5 ms).
const RESULT_CASES: u32 = 16;
/// `robot_to_toml` rounds every degree and length to this (file units).
const TOML_ROUND: f64 = 1e-12;
/// `write_measurements`: 9 decimals of length_unit, 12 of degrees / length.
const CSV_LEN_ROUND: f64 = 5e-10;
const CSV_Q_ROUND: f64 = 5e-13;

fn config(cases: u32, seed: u64) -> Config {
    let mut c = Config::with_cases(cases);
    if std::env::var("PROPTEST_RNG_SEED").is_err() {
        c.rng_seed = RngSeed::Fixed(seed);
    }
    c.failure_persistence = None;
    c
}

/// A TOML basic string (written here, not by axcal).
fn toml_str(s: &str) -> String {
    let mut o = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\t' => o.push_str("\\t"),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => {
                let _ = write!(o, "\\u{:04X}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

fn name() -> impl Strategy<Value = String> {
    prop::collection::vec(
        prop_oneof![
            Just('a'),
            Just('Z'),
            Just('7'),
            Just(' '),
            Just('"'),
            Just('\\'),
            Just('\t'),
            Just('é'),
            Just('°'),
            Just('\u{301}'),
            Just('-')
        ],
        0..12,
    )
    .prop_map(|v| v.into_iter().collect())
}

/// [tracker]: sigma_range (mm), sigma_angle_urad, position (mm), max_range (mm).
type TrackerSpec = (f64, f64, Option<[f64; 3]>, Option<f64>);
/// [[nominal]] row: theta (deg), d, a (mm), alpha (deg), beta (deg).
type NominalSpec = (f64, f64, f64, f64, Option<f64>);

#[derive(Clone, Debug)]
struct RobotSpec {
    name: String,
    unit: &'static str,
    joints: Vec<(bool, bool)>, // (prismatic, lower-case letter)
    home: Option<Vec<f64>>,
    tracker: Option<TrackerSpec>,
    limits: Vec<Option<(f64, f64)>>,
    nominal: Option<Vec<NominalSpec>>,
    gravity: Option<[f64; 3]>,
    mass: Option<(usize, f64, [f64; 3])>,
    /// (joint, with, factor), 0-based; used when the two differ.
    coupling: Option<(usize, usize, f64)>,
}

fn robot_spec() -> impl Strategy<Value = RobotSpec> {
    (1usize..=7).prop_flat_map(|n| {
        let unit = prop_oneof![Just("mm"), Just("m"), Just("MM")];
        let v3 = || prop::array::uniform3(-2000.0f64..2000.0);
        (
            name(),
            unit,
            prop::collection::vec((any::<bool>(), any::<bool>()), n),
            prop::option::of(prop::collection::vec(-170.0f64..170.0, n)),
            prop::option::of((1e-3f64..0.1, 0.5f64..50.0, prop::option::of(v3()), prop::option::of(1000.0f64..40000.0))),
            prop::collection::vec(prop::option::of((-170.0f64..0.0, 1.0f64..170.0)), n),
            prop::option::of(prop::collection::vec(
                (-180.0f64..180.0, -900.0f64..900.0, -900.0f64..900.0, -180.0f64..180.0, prop::option::of(-1.0f64..1.0)),
                n,
            )),
            prop::option::of(prop::array::uniform3(0.1f64..1.0)),
            prop::option::of((0..n, 0.1f64..40.0, v3())),
            prop::option::of((0..n, 0..n, -2.0f64..2.0)),
        )
            .prop_map(|(name, unit, joints, home, tracker, limits, nominal, gravity, mass, coupling)| RobotSpec {
                name,
                unit,
                joints,
                home,
                tracker,
                limits,
                nominal,
                gravity,
                mass,
                coupling,
            })
    })
}

/// The test's own robot.toml: tables first where TOML allows, keys in
/// another order than axcal's writer, numbers in exponent form.
fn robot_text(r: &RobotSpec) -> String {
    // Lengths are drawn in mm; a file in m gets them / 1000.
    let s = if r.unit == "m" { 1e-3 } else { 1.0 };
    let mut t = String::new();
    let _ = writeln!(t, "# written by tests/prop_files.rs\nlength_unit = \"{}\"", r.unit);
    let joints: Vec<String> = r
        .joints
        .iter()
        .map(|&(p, low)| {
            format!(
                "\"{}\"",
                if p {
                    if low {
                        "p"
                    } else {
                        "P"
                    }
                } else if low {
                    "r"
                } else {
                    "R"
                }
            )
        })
        .collect();
    let _ = writeln!(t, "joints = [ {} ]", joints.join(" , "));
    let _ = writeln!(t, "name = {}", toml_str(&r.name));
    let kind_scale = |j: usize, v: f64| if r.joints[j].0 { v * s } else { v };
    if let Some(h) = &r.home {
        let h: Vec<String> = h.iter().enumerate().map(|(j, v)| format!("{:e}", kind_scale(j, *v))).collect();
        let _ = writeln!(t, "home_q = [{}]", h.join(","));
    }
    if let Some(g) = r.gravity {
        let _ = writeln!(t, "gravity = [{}, {}, {}]", -g[0], g[1], -g[2]);
    }
    if let Some((sr, sa, pos, mr)) = r.tracker {
        let _ = writeln!(t, "\n[tracker]\nsigma_angle_urad = {sa:e}\nsigma_range = {:e}", sr * s);
        if let Some(p) = pos {
            let _ = writeln!(t, "position = [{:e}, {:e}, {:e}]", p[0] * s, p[1] * s, p[2] * s);
        }
        if let Some(m) = mr {
            let _ = writeln!(t, "max_range = {:e}", m * s);
        }
    }
    for (j, l) in r.limits.iter().enumerate() {
        if let Some((lo, hi)) = l {
            let _ = writeln!(t, "\n[[limits]]\nmax = {:e}\nmin = {:e}\njoint = {}", kind_scale(j, *hi), kind_scale(j, *lo), j + 1);
        }
    }
    if let Some(rows) = &r.nominal {
        for (th, d, a, al, be) in rows {
            let _ = writeln!(t, "\n[[nominal]]\nalpha = {al:e}\na = {:e}\nd = {:e}\ntheta = {th:e}", a * s, d * s);
            if let Some(b) = be {
                let _ = writeln!(t, "beta = {b:e}");
            }
        }
    }
    // Only between joints of one kind: a factor has no unit (R with P is not checked by the reader).
    if let Some((j, w, f)) = r.coupling.filter(|c| c.0 != c.1 && r.joints[c.0].0 == r.joints[c.1].0) {
        let _ = writeln!(t, "\n[[coupling]]\nfactor = {f:e}\nwith = {}\njoint = {}", w + 1, j + 1);
    }
    if let Some((link, kg, com)) = r.mass {
        let _ = writeln!(t, "\n[[mass]]\ncom = [{:e}, {:e}, {:e}]\nkg = {kg:e}\nlink = {}", com[0] * s, com[1] * s, com[2] * s, link + 1);
    }
    t
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

/// Internal values (rad, mm) of two parses agree to the writer's rounding
/// (`tol` file units, so `tol * mm` in mm, `tol` degrees in rad).
fn robots_agree(a: &Robot, b: &Robot) -> Result<(), TestCaseError> {
    let mm = a.length_unit.to_mm();
    let (tl, ta) = (TOML_ROUND * mm, TOML_ROUND.to_radians());
    let tq = |k: JointKind| if k == JointKind::Revolute { ta } else { tl };
    prop_assert_eq!(&a.name, &b.name);
    prop_assert_eq!(a.length_unit, b.length_unit);
    prop_assert_eq!(&a.joints, &b.joints);
    prop_assert_eq!(a.home_q.len(), b.home_q.len());
    for ((x, y), k) in a.home_q.iter().zip(&b.home_q).zip(&a.joints) {
        // Physical home: a coupling (|factor| < 2) adds its partner's rounding.
        prop_assert!(close(*x, *y, 3.0 * tq(*k)), "home_q {x} vs {y}");
    }
    prop_assert_eq!(a.tracker.is_some(), b.tracker.is_some());
    if let (Some(x), Some(y)) = (a.tracker, b.tracker) {
        prop_assert!(close(x.sigma_range, y.sigma_range, 1e-15) && close(x.sigma_angle, y.sigma_angle, 1e-15), "{x:?} vs {y:?}");
        prop_assert!((x.position - y.position).norm() <= 3.0 * tl * (1.0 + x.position.norm()), "{x:?} vs {y:?}");
    }
    prop_assert_eq!(a.cell.max_range.is_some(), b.cell.max_range.is_some());
    if let (Some(x), Some(y)) = (a.cell.max_range, b.cell.max_range) {
        prop_assert!(close(x, y, tl), "max_range {x} vs {y}");
    }
    prop_assert_eq!(a.limits.iter().flatten().count(), b.limits.iter().flatten().count());
    for (j, (x, y)) in a.limits.iter().zip(&b.limits).enumerate() {
        prop_assert_eq!(x.is_some(), y.is_some());
        if let (Some(x), Some(y)) = (x, y) {
            let t = tq(a.joints[j]);
            prop_assert!(close(x.min, y.min, t) && close(x.max, y.max, t), "limits {x:?} vs {y:?}");
        }
    }
    prop_assert_eq!(a.nominal.is_some(), b.nominal.is_some());
    if let (Some(x), Some(y)) = (&a.nominal, &b.nominal) {
        for (p, q) in x.iter().zip(y) {
            let ok = close(p.theta, q.theta, ta)
                && close(p.alpha, q.alpha, ta)
                && close(p.d, q.d, tl)
                && close(p.a, q.a, tl)
                && p.beta.is_some() == q.beta.is_some()
                && close(p.beta.unwrap_or(0.0), q.beta.unwrap_or(0.0), ta);
            prop_assert!(ok, "nominal {p:?} vs {q:?}");
        }
    }
    prop_assert_eq!(a.gravity.is_some(), b.gravity.is_some());
    if let (Some(x), Some(y)) = (a.gravity, b.gravity) {
        prop_assert!((x - y).norm() < 1e-11, "gravity {x} vs {y}");
    }
    prop_assert_eq!(a.couplings.len(), b.couplings.len());
    for (x, y) in a.couplings.iter().zip(&b.couplings) {
        prop_assert!(x.joint == y.joint && x.with == y.with && x.factor == y.factor, "{x:?} vs {y:?}");
    }
    prop_assert_eq!(a.masses.len(), b.masses.len());
    for (x, y) in a.masses.iter().zip(&b.masses) {
        prop_assert!(x.link == y.link && x.kg == y.kg && (x.com - y.com).norm() <= 3.0 * tl * (1.0 + x.com.norm()), "{x:?} vs {y:?}");
    }
    Ok(())
}

fn parse_robot_ok(text: &str) -> Result<Robot, TestCaseError> {
    parse_robot(text, Path::new("robot.toml")).map_err(|e| TestCaseError::fail(format!("{e}\n--- file:\n{text}")))
}

#[derive(Clone, Debug)]
struct CsvSpec {
    unit_m: bool,
    prismatic: Vec<bool>,
    targets: Vec<String>,
    /// Per sweep: joint (1-based), label or default, poses (seen-mask per target).
    sweeps: Vec<(usize, Option<String>, Vec<Vec<bool>>)>,
    free: Vec<Vec<bool>>,
    readings: bool,
    sigma: bool,
    time: bool,
    values: Vec<f64>,
    /// (joint, with, factor), 0-based; used when the two differ.
    coupling: Option<(usize, usize, f64)>,
}

/// Ids and names the CSV must quote: commas, quotes, a leading `#`, spaces inside.
fn label() -> impl Strategy<Value = String> {
    (
        prop::collection::vec(prop_oneof![Just('a'), Just('B'), Just('3'), Just(','), Just('"'), Just(' '), Just('#'), Just('é')], 0..6),
        any::<u16>(),
    )
        .prop_map(|(v, k)| format!("{}{k}", v.into_iter().collect::<String>()))
        .prop_map(|s| s.trim().to_string())
        .prop_filter("non-empty", |s| !s.is_empty())
}

fn csv_spec() -> impl Strategy<Value = CsvSpec> {
    (1usize..=6, 1usize..=3, any::<bool>()).prop_flat_map(|(n, nt, readings)| {
        let mask = move || {
            prop::collection::vec(any::<bool>(), nt).prop_map(|mut m| {
                m[0] = true; // every pose sees the first target: consecutive poses share one
                m
            })
        };
        let sweep = (1..=n, prop::option::of(label()), prop::collection::vec(mask(), 3..6));
        (
            any::<bool>(),
            prop::collection::vec(any::<bool>(), n),
            prop::collection::hash_set(label(), nt).prop_map(|s| s.into_iter().collect::<Vec<_>>()),
            prop::collection::vec(sweep, 1..4),
            prop::collection::vec(mask(), if readings { 0..4 } else { 0..1 }),
            Just(readings),
            any::<bool>(),
            any::<bool>(),
            prop::collection::vec(-1.0f64..1.0, 400),
            prop::option::of((0..n, 0..n, -2.0f64..2.0)),
        )
            .prop_map(|(unit_m, prismatic, targets, sweeps, free, readings, sigma, time, values, coupling)| CsvSpec {
                unit_m,
                prismatic,
                targets,
                sweeps,
                free,
                readings,
                sigma,
                time,
                values,
                coupling,
            })
    })
}

/// A CSV field quoted the RFC 4180 way, here (not by axcal).
fn field(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

fn csv_robot(c: &CsvSpec) -> Robot {
    let joints: Vec<JointKind> = c.prismatic.iter().map(|&p| if p { JointKind::Prismatic } else { JointKind::Revolute }).collect();
    let n = joints.len();
    let unit = if c.unit_m { "m" } else { "mm" };
    let letters: Vec<String> = joints.iter().map(|k| format!("\"{}\"", k.letter())).collect();
    let coupling = match c.coupling.filter(|k| k.0 != k.1 && c.prismatic[k.0] == c.prismatic[k.1]) {
        Some((j, w, f)) => format!("[[coupling]]\njoint = {}\nwith = {}\nfactor = {f}\n", j + 1, w + 1),
        None => String::new(),
    };
    parse_robot(&format!("length_unit = \"{unit}\"\njoints = [{}]\n{coupling}", letters.join(",")), Path::new("robot.toml"))
        .unwrap_or_else(|e| panic!("{e} ({n} joints)"))
}

/// The test's CSV: columns in another order (z first, readings before the
/// target), every text field quoted, a comment and a blank line, distinct
/// sweep labels; coordinates spread over metres so targets never coincide.
fn csv_text(c: &CsvSpec) -> String {
    let n = c.prismatic.len();
    let s = if c.unit_m { 1e-3 } else { 1.0 };
    let mut vals = c.values.iter().cycle();
    let mut v = || *vals.next().unwrap();
    let mut t = String::from("# written by tests/prop_files.rs\n\n");
    let mut head = vec!["Z".to_string(), "pose".into(), "Joint".into(), "sweep".into()];
    if c.readings {
        head.extend((1..=n).map(|k| format!("q{k}")));
    }
    head.extend(["target".into(), "x".into(), "y".into()]);
    if c.sigma {
        head.push("sigma".into());
    }
    if c.time {
        head.push("time".into());
    }
    let _ = writeln!(t, "{}", head.join(","));
    let mut row = 0usize;
    let mut pose = |t: &mut String, id: String, joint: usize, label: &str, seen: &[bool], v: &mut dyn FnMut() -> f64| {
        let q: Vec<String> = (0..n).map(|k| format!("{}", if c.prismatic[k] { 400.0 * v() * s } else { 170.0 * v() })).collect();
        let time = row as f64 * 0.5;
        for (ti, name) in c.targets.iter().enumerate().filter(|(ti, _)| seen[*ti]) {
            // Targets 200 mm apart per index, moving by up to ±100 mm: never within 5 mm.
            let base = 300.0 * ti as f64;
            let (x, y, z) = ((base + 100.0 * v()) * s, (1500.0 + 100.0 * v()) * s, (base - 800.0 + 100.0 * v()) * s);
            let mut f = vec![format!("{z}"), field(&id), joint.to_string(), field(label)];
            if c.readings {
                f.extend(q.iter().cloned());
            }
            f.extend([field(name), format!("{x}"), format!("{y}")]);
            if c.sigma {
                f.push(format!("{:e}", (0.01 + 0.005 * v()) * s));
            }
            if c.time {
                f.push(format!("{time}"));
            }
            let _ = writeln!(t, "{}", f.join(","));
        }
        row += 1;
    };
    for (k, (joint, label, poses)) in c.sweeps.iter().enumerate() {
        // Labels must be unique per sweep: the drawn one, made unique by its index.
        let label = match label {
            Some(l) => format!("{l}~{k}"),
            None => format!("{joint}.{k}"),
        };
        for (i, seen) in poses.iter().enumerate() {
            pose(&mut t, format!("s{k}p{i}"), *joint, &label, seen, &mut v);
        }
    }
    for (i, seen) in c.free.iter().enumerate() {
        pose(&mut t, format!("#free {i}"), 0, "", seen, &mut v);
    }
    t
}

fn datasets_agree(a: &Dataset, b: &Dataset, robot: &Robot) -> Result<(), TestCaseError> {
    let mm = robot.length_unit.to_mm();
    prop_assert_eq!(&a.targets, &b.targets);
    prop_assert_eq!(a.has_readings, b.has_readings);
    prop_assert_eq!(a.poses.len(), b.poses.len());
    prop_assert_eq!(a.sweeps.len(), b.sweeps.len());
    for (x, y) in a.sweeps.iter().zip(&b.sweeps) {
        prop_assert!(x.label == y.label && x.joint == y.joint && x.poses == y.poses, "sweep {x:?} vs {y:?}");
    }
    for (p, q) in a.poses.iter().zip(&b.poses) {
        prop_assert!(p.id == q.id && p.joint == q.joint && p.sweep == q.sweep, "pose {} vs {}", p.id, q.id);
        prop_assert_eq!(p.time, q.time);
        match (&p.q, &q.q) {
            (Some(x), Some(y)) => {
                for ((u, w), k) in x.iter().zip(y).zip(&robot.joints) {
                    // A coupling (|factor| < 2) adds its partner's rounding.
                    let tol = 3.0 * if *k == JointKind::Revolute { CSV_Q_ROUND.to_radians() } else { CSV_Q_ROUND * mm };
                    prop_assert!((u - w).abs() <= tol * (1.0 + u.abs()), "pose {}: q {u} vs {w}", p.id);
                }
            }
            (None, None) => {}
            _ => prop_assert!(false, "pose {}: readings on one side only", p.id),
        }
        for (u, w) in p.points.iter().zip(&q.points) {
            prop_assert_eq!(u.is_some(), w.is_some());
            if let (Some(u), Some(w)) = (u, w) {
                prop_assert!((u.pos - w.pos).amax() <= CSV_LEN_ROUND * mm * 1.0001, "pose {}: {} vs {}", p.id, u.pos, w.pos);
                prop_assert_eq!(u.sigma.is_some(), w.sigma.is_some());
                if let (Some(x), Some(y)) = (u.sigma, w.sigma) {
                    prop_assert!(close(x, y, 1e-15), "σ {x} vs {y}");
                }
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(CASES, 0x11b_0003))]

    #[test]
    fn robot_toml_parse_write_parse_is_identity(spec in robot_spec()) {
        let text = robot_text(&spec);
        let r1 = parse_robot_ok(&text)?;
        let written = robot_to_toml(&r1);
        let r2 = parse_robot_ok(&written)?;
        robots_agree(&r1, &r2)?;
        prop_assert_eq!(&robot_to_toml(&r2), &written, "writing the re-read robot gives the same text");
    }

    #[test]
    fn measurements_csv_parse_write_parse_is_identity(spec in csv_spec()) {
        let robot = csv_robot(&spec);
        let text = csv_text(&spec);
        let d1 = parse_measurements(&text, Path::new("m.csv"), &robot).map_err(|e| TestCaseError::fail(format!("{e}\n--- file:\n{text}")))?;
        let written = write_measurements(&d1, &robot, "round trip");
        let d2 = parse_measurements(&written, Path::new("m2.csv"), &robot).map_err(|e| TestCaseError::fail(format!("{e}\n--- written:\n{written}")))?;
        datasets_agree(&d1, &d2, &robot)?;
        prop_assert_eq!(&write_measurements(&d2, &robot, "round trip"), &written, "writing the re-read data gives the same text");
    }
}

proptest! {
    #![proptest_config(config(RESULT_CASES, 0x11b_0004))]

    #[test]
    fn result_json_read_write_read_is_exact(
        preset in 0usize..3, seed in any::<u64>(), readings in any::<bool>(), circle in any::<bool>(),
        sigma in prop_oneof![Just(0.0), 1e-3f64..0.05], in_m in any::<bool>(),
    ) {
        let mut robot = presets::by_name(presets::NAMES[preset]).unwrap();
        if in_m {
            robot.length_unit = axcal::calib::LengthUnit::M;
        }
        let s = simulate(&robot, &SimOptions { seed, readings, noise: Noise::Isotropic { sigma }, poses_per_sweep: 6, validation_poses: 0, ..Default::default() });
        let method = if circle { Method::Circle } else { Method::Chain };
        let cal = identify(&s.robot, &s.dataset, &IdentifyOptions { method, ..Default::default() }).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let file = result_file(&cal, robot.length_unit, 1.0, false).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let dir = common::TempDir::new(&format!("axcal-prop-files-{}", std::process::id()));
        let (p1, p2) = (dir.join("a.json"), dir.join("b.json"));
        write_json_atomic(&p1, &file).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let r1 = read_result(&p1).map_err(|e| TestCaseError::fail(e.to_string()))?;
        write_json_atomic(&p2, &r1).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let r2 = read_result(&p2).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let (t1, t2) = (std::fs::read_to_string(&p1).unwrap(), std::fs::read_to_string(&p2).unwrap());
        let _ = std::fs::remove_dir_all(&dir);
        prop_assert_eq!(&t1, &t2, "read then write reproduces the file byte for byte");
        prop_assert_eq!(serde_json::to_value(&r1).unwrap(), serde_json::to_value(&r2).unwrap());
        // The numbers read are the engine's, exactly (shortest round-trip floats).
        let mm = robot.length_unit.to_mm();
        for (a, j) in r1.axes.iter().zip(&cal.chain.joints) {
            for k in 0..3 {
                prop_assert_eq!(a.direction[k], j.line.dir[k]);
                if j.kind == JointKind::Revolute {
                    prop_assert!((a.point[k] * mm - j.line.point[k]).abs() <= 1e-15 * j.line.point[k].abs().max(1.0) * 4.0);
                }
            }
        }
    }
}

/// Regression: a simulation of a robot with a `[[coupling]]` (FANUC-like
/// J3 with J2, factor −1), written as `axcal simulate` writes it, reads back
/// with the simulated physical joint values and home (the writers wrote
/// physical values, which the reader coupled a second time: q3 off by q2).
#[test]
fn simulated_coupled_robot_reads_back_its_joint_values() {
    let mut robot = presets::industrial6();
    robot.couplings = vec![axcal::calib::Coupling { joint: 2, with: 1, factor: -1.0 }];
    let s = simulate(&robot, &SimOptions { seed: 12, readings: true, poses_per_sweep: 4, validation_poses: 0, ..Default::default() });
    let back = parse_robot(&robot_to_toml(&s.robot), Path::new("robot.toml")).unwrap();
    for (a, b) in back.home_q.iter().zip(&s.robot.home_q) {
        assert!((a - b).abs() < 1e-12, "home {a} vs {b}");
    }
    let ds = parse_measurements(&write_measurements(&s.dataset, &s.robot, ""), Path::new("m.csv"), &back).unwrap();
    for (p, q) in ds.poses.iter().zip(&s.dataset.poses) {
        for (a, b) in p.q.as_ref().unwrap().iter().zip(q.q.as_ref().unwrap()) {
            assert!((a - b).abs() < 1e-11, "pose {}: {a} vs {b}", p.id);
        }
    }
}
