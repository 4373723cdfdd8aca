//! Regression tests of session 17's fresh campaign (issue #25): what
//! tests/fuzz/campaign.py found on seeds 18 (8,000 runs) and 19 (4,000
//! runs), reproduced in session 18 with `--pick` (the same runs, drawn as
//! in the whole campaign), and of session 17's review. Each test failed on
//! main's binary before its fix (84efc86), said in its doc;
//! `AXCAL_S18_BIN` runs them on another binary (to show by hand that a
//! test fails on an older one).

mod common;
use common::{fixture, TempDir};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A run that has not ended after this is killed and fails its test.
const WATCHDOG: Duration = Duration::from_secs(120);

/// Exit 2 with one stderr line (warnings aside) beginning `begins` and
/// holding every one of `needles`, the message whole: the line.
fn refused(args: &[&str], begins: &str, needles: &[&str]) -> String {
    common::run::assert_refused("AXCAL_S18_BIN", WATCHDOG, args, begins, needles)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `axcal` (this build) on `args`, which must succeed.
fn ok(args: &[&str]) {
    let o = common::axcal(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// `text`'s comment lines, its header and its first `rows` data rows.
fn first_rows(text: &str, rows: usize) -> String {
    let mut out = String::new();
    let mut data = 0;
    let mut header = false;
    for l in text.lines() {
        if l.starts_with('#') || l.trim().is_empty() {
            out.push_str(l);
        } else if !header {
            header = true;
            out.push_str(l);
        } else if data < rows {
            data += 1;
            out.push_str(l);
        } else {
            continue;
        }
        out.push('\n');
    }
    out
}

/// The 1-based line of `text`'s header (its first line neither blank nor a comment).
fn header_line(text: &str) -> usize {
    text.lines().position(|l| !l.starts_with('#') && !l.trim().is_empty()).unwrap() + 1
}

/// In `d`: data with readings on free poses and two targets a pose (the
/// campaign's "commanded" scenario: `simulate --preset ur-like`), as
/// (robot file, measurement file).
fn free_pose_data(d: &Path) -> (PathBuf, PathBuf) {
    let sim = d.join("cmd");
    ok(&[
        "simulate",
        "--preset",
        "ur-like",
        "--seed",
        "3",
        "--readings",
        "--free-poses",
        "30",
        "--targets",
        "2",
        "--validation",
        "6",
        "--out-dir",
        s(&sim),
    ]);
    (sim.join("robot.toml"), sim.join("measurements.csv"))
}

/// Campaign seed 18, run #87 (`identify --terms auto --cv-folds 3`, the
/// measurement file cut to 5 data rows, 3 poses): refused as an option
/// ("axcal: error: invalid option: --terms auto needs at least 6 poses"),
/// though the option is well formed and the file is what lacks poses. The
/// file is named now, at its header, with its pose count. Failed on main's
/// binary (the line began `axcal: error: invalid option`).
#[test]
fn terms_auto_on_too_few_poses_names_the_measurement_file() {
    let d = TempDir::new(&format!("axcal-s18-auto-{}", std::process::id()));
    let (robot, meas) = free_pose_data(&d);
    let text = std::fs::read_to_string(&meas).unwrap();
    let short = d.join("m5.csv");
    std::fs::write(&short, first_rows(&text, 5)).unwrap();
    let out = d.join("r.json");
    refused(
        &["identify", "--robot", s(&robot), "--measurements", s(&short), "--out", s(&out), "--quiet", "--terms", "auto", "--cv-folds", "3"],
        &format!("{}:{}: ", short.display(), header_line(&text)),
        &["3 poses", "--terms auto needs at least 6 poses for 3-fold cross-validation"],
    );
    assert!(!out.exists());
}

/// Campaign seed 19, run #3636 (`identify --variance-components
/// isotropic,repeatability`, the measurement file cut to 1 data row): the
/// repeatability component needs a pose of two or more points, which the
/// file lacks, and the refusal was an option's ("invalid option:
/// --variance-components: repeatability ..."). The file is named now, at
/// its header, saying what it lacks. Failed on main's binary (the line
/// began `axcal: error: invalid option`).
#[test]
fn repeatability_on_one_point_a_pose_names_the_measurement_file() {
    let d = TempDir::new(&format!("axcal-s18-vc-{}", std::process::id()));
    let (robot, meas) = free_pose_data(&d);
    let text = std::fs::read_to_string(&meas).unwrap();
    let short = d.join("m1.csv");
    std::fs::write(&short, first_rows(&text, 1)).unwrap();
    let out = d.join("r.json");
    refused(
        &[
            "identify",
            "--robot",
            s(&robot),
            "--measurements",
            s(&short),
            "--out",
            s(&out),
            "--quiet",
            "--variance-components",
            "isotropic,repeatability",
        ],
        &format!("{}:{}: ", short.display(), header_line(&text)),
        &["no pose has two or more points", "repeatability"],
    );
    assert!(!out.exists());
}

/// `fixtures/import/joint_log_rad.csv` with `edit` applied to its data
/// rows' fields (each row split at commas), written to `at`.
fn edited_log(at: &Path, edit: &dyn Fn(&mut [Vec<String>])) {
    let text = std::fs::read_to_string(fixture("import/joint_log_rad.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let hdr = lines.iter().position(|l| l.starts_with("pose,")).unwrap();
    let mut rows: Vec<Vec<String>> =
        lines[hdr + 1..].iter().filter(|l| !l.trim().is_empty()).map(|l| l.split(',').map(String::from).collect()).collect();
    let before = rows.clone();
    edit(&mut rows);
    assert_ne!(rows, before, "the edit changes the log");
    let mut out: Vec<String> = lines[..=hdr].iter().map(|l| l.to_string()).collect();
    out.extend(rows.iter().map(|r| r.join(",")));
    std::fs::write(at, out.join("\n") + "\n").unwrap();
}

/// Campaign seeds 18 and 19 (five runs: `identify` of an SA export with a
/// joint log, `--poses`, one of the log's columns shuffled): the log gives
/// every pose its joint and readings, so it makes the sweeps, but a sweep
/// the fit then refused (too short for its noise, most of its points
/// rejected) was blamed on the points file's line. The log is named now,
/// at the line of the sweep's first pose, and the message names the
/// points file where the sweep's points are. Two shuffles of the log: the
/// pose ids reversed (every pose gets another row's joint and readings) and
/// q2 rotated by 7 rows. Failed on main's binary (the line began with
/// sa_export_m.txt's path).
#[test]
fn a_sweep_a_joint_log_makes_is_refused_at_the_log() {
    let d = TempDir::new(&format!("axcal-s18-salog-{}", std::process::id()));
    let reversed = d.join("log-reversed.csv");
    edited_log(&reversed, &|rows| {
        let ids: Vec<String> = rows.iter().rev().map(|r| r[0].clone()).collect();
        for (r, id) in rows.iter_mut().zip(ids) {
            r[0] = id;
        }
    });
    let rotated = d.join("log-q2.csv");
    edited_log(&rotated, &|rows| {
        let q2: Vec<String> = rows.iter().map(|r| r[3].clone()).collect();
        for (i, r) in rows.iter_mut().enumerate() {
            r[3] = q2[(i + 7) % q2.len()].clone();
        }
    });
    let robot = fixture("example-readings/robot.toml");
    let points = fixture("import/sa_export_m.txt");
    for log in [&reversed, &rotated] {
        let out = d.join("r.json");
        let args = [
            "identify",
            "--robot",
            &robot,
            "--measurements",
            &points,
            "--length-unit",
            "m",
            "--poses",
            s(log),
            "--angle-unit",
            "rad",
            "--out",
            s(&out),
            "--quiet",
        ];
        let line = refused(&args, &format!("{}:", log.display()), &["sweep '", "as this joint log makes it", "'sa_export_m.txt' line "]);
        // at a data row of the log: the sweep's first pose
        let at: usize = line[log.display().to_string().len() + 1..].split(':').next().unwrap().parse().unwrap();
        let text = std::fs::read_to_string(log).unwrap();
        assert!(at > header_line(&text) && at <= text.lines().count(), "{line}");
        assert!(!out.exists());
    }
}

/// Campaign seed 18, run #6416 (`simulate --iso` on a test file cut to one
/// data row): "TEST: the test file has fewer than two cycles", a refusal
/// without a line that docs/formats.md's table does not list. It is at the
/// file's header now (every refusal `FILE:LINE: problem`), with the cycle
/// count. Failed on main's binary (no line).
#[test]
fn a_test_file_of_one_cycle_is_refused_at_its_header() {
    let d = TempDir::new(&format!("axcal-s18-iso1-{}", std::process::id()));
    let test = d.join("iso-test.csv");
    ok(&["iso9283", "plan", "--robot", &fixture("plan/robot.toml"), "--cycles", "8", "--out", s(&test)]);
    let text = std::fs::read_to_string(&test).unwrap();
    let one = d.join("one.csv");
    std::fs::write(&one, first_rows(&text, 1)).unwrap();
    let sim = d.join("sim");
    refused(
        &["simulate", "--robot", &fixture("plan/robot.toml"), "--iso", s(&one), "--repeatability", "0.01", "--out-dir", s(&sim)],
        &format!("{}:{}: ", one.display(), header_line(&text)),
        &["1 cycle(s)", "at least two"],
    );
    assert!(!sim.join("iso.csv").exists());
}

/// A UR5 fit with its nominal registration (from the URDF) in `d`: six
/// simulated free poses with readings, one target; the result's path.
fn ur5_fit(d: &Path) -> PathBuf {
    let sim = d.join("sim");
    ok(&[
        "simulate",
        "--robot",
        &fixture("ur5/robot.toml"),
        "--readings",
        "--poses",
        "6",
        "--targets",
        "1",
        "--noise",
        "0.01",
        "--validation",
        "3",
        "--seed",
        "2",
        "--out-dir",
        s(&sim),
    ]);
    let res = d.join("ur5.json");
    ok(&[
        "identify",
        "--robot",
        &fixture("ur5/robot-urdf.toml"),
        "--measurements",
        s(&sim.join("measurements.csv")),
        "--out",
        s(&res),
        "--quiet",
    ]);
    res
}

/// `fixtures/ur5/robot-urdf.toml` (its nominal from `[nominal_urdf]`, no
/// `[[nominal]]` rows) with that table removed, at `at`.
fn urdf_robot_without_nominal(at: &Path) {
    let text = std::fs::read_to_string(fixture("ur5/robot-urdf.toml")).unwrap();
    let mut keep = String::new();
    let mut skip = false;
    for l in text.lines() {
        if l.starts_with('[') {
            skip = l.trim() == "[nominal_urdf]";
        }
        if !skip {
            keep.push_str(l);
            keep.push('\n');
        }
    }
    fn tables(t: &str) -> Vec<&str> {
        t.lines().filter(|l| l.starts_with('[')).map(str::trim).collect()
    }
    assert!(tables(&text).contains(&"[nominal_urdf]") && !tables(&keep).iter().any(|l| l.contains("nominal")), "{keep}");
    std::fs::write(at, keep).unwrap();
}

/// Session 17's review (items 9 and 10 of the brief): a robot file without
/// a nominal model, where the base frame is needed, was told it "has no
/// [[nominal]] model", though a `[nominal_urdf]` serves too (the UR5's
/// robot file has only that); and the check was written apart in
/// `convert` (export.rs `no_nominal`), `iso9283 plan --result` (iso.rs
/// `run_plan`), `compensate` and the base-frame tables, each with its own
/// words. One function now looks the result's registration up against the
/// robot (`ResultFile::registration_for`, its refusal
/// `NoBaseFrame::refusal`): every command names the robot file, whole,
/// with both forms of the nominal model, in the same words up to what
/// needs the base frame. Failed on main's binary (no `[nominal_urdf]` in
/// any of the four messages, and four different texts).
#[test]
fn every_command_needing_the_base_frame_refuses_a_robot_without_a_nominal_model_alike() {
    let d = TempDir::new(&format!("axcal-s18-nonom-{}", std::process::id()));
    // a UR5 fit with its nominal registration (from the URDF), then the robot file without the URDF
    let res = ur5_fit(&d);
    let robot = d.join("robot.toml");
    urdf_robot_without_nominal(&robot);
    let (r, rs) = (s(&res), s(&robot));
    let targets = d.join("t.csv");
    std::fs::write(&targets, "id,target,x,y,z\nA,S1,300,200,400\n").unwrap();
    let out = |n: &str| d.join(n).to_str().unwrap().to_string();
    let (o1, o2, o3, o4, o5) = (out("a.urdf"), out("b.urdf"), out("c.txt"), out("test.csv"), out("comp.csv"));
    let urdf = fixture("ur5/ur5.urdf");
    let cases: [(&str, Vec<&str>, &str); 5] = [
        (
            "convert --frame base",
            vec!["convert", "--from", r, "--robot", rs, "--to", "urdf", "--frame", "base", "--out", &o1],
            "--frame base",
        ),
        (
            "convert --update",
            vec!["convert", "--from", r, "--robot", rs, "--to", "urdf", "--update", &urdf, "--tip", "tool0", "--out", &o2],
            "--update",
        ),
        (
            "convert --to dh --frame base",
            vec!["convert", "--from", r, "--robot", rs, "--to", "dh", "--frame", "base", "--out", &o3],
            "the base frame",
        ),
        ("iso9283 plan --result", vec!["iso9283", "plan", "--robot", rs, "--result", r, "--cycles", "8", "--out", &o4], "iso9283 plan"),
        ("compensate", vec!["compensate", "--robot", rs, "--result", r, "--targets", s(&targets), "--out", &o5], "compensate"),
    ];
    let mut heads = Vec::new();
    for (what, args, why) in &cases {
        let line = refused(args, &format!("{rs}: "), &["has no [[nominal]] model", "[nominal_urdf]", why]);
        // the same words up to what needs the base frame
        heads.push((what, line.split_once(": ").unwrap().1.split_once(": ").unwrap().0.to_string()));
    }
    for (what, h) in &heads {
        assert_eq!(h, &heads[0].1, "{what} against {}", heads[0].0);
    }
    for o in [&o1, &o2, &o3, &o4, &o5] {
        assert!(!Path::new(o).exists(), "{o} written");
    }
}

/// `text` with the `[[target]]` table named `name` removed (`None`) or renamed.
fn target_edited(text: &str, name: &str, to: Option<&str>) -> String {
    let blocks: Vec<&str> = text.split("\n\n").collect();
    let want = format!("name = \"{name}\"");
    let hit = blocks.iter().position(|b| b.lines().any(|l| l.trim() == "[[target]]") && b.contains(&want)).expect("the target's table");
    let mut out: Vec<String> = blocks.iter().map(|b| b.to_string()).collect();
    match to {
        None => {
            out.remove(hit);
        }
        Some(t) => out[hit] = out[hit].replace(&want, &format!("name = \"{t}\"")),
    }
    out.join("\n\n")
}

/// Campaign seed 18, runs #4338 and #6951 (`simulate --plan`, the robot
/// file edited: a `[[target]]` renamed to "é", a `[[target]]` table
/// removed): refused as plan.csv at its first row of that target ("target
/// S2 is not a [[target]] of the robot file"), though the plan was made for
/// the robot file's cell and measures that target on every pose of its
/// sweeps. The robot file is named now, whole, with the plan's name and
/// line quoted; a target a single plan row names (a typo in the plan) is
/// still the plan's, at its line. Failed on main's binary (the line began
/// with plan.csv's path).
#[test]
fn a_plan_target_the_robot_file_lacks_names_the_robot_file() {
    let d = TempDir::new(&format!("axcal-s18-plan-{}", std::process::id()));
    let plan = d.join("plan.csv");
    let fx = fixture("plan/robot.toml");
    ok(&[
        "plan",
        "--robot",
        &fx,
        "--out",
        s(&plan),
        "--mode",
        "sweeps",
        "--budget",
        "18",
        "--iterations",
        "1",
        "--candidates",
        "1",
        "--validation-poses",
        "4",
    ]);
    let text = std::fs::read_to_string(&fx).unwrap();
    for (what, name, to) in [("renamed", "S2", Some("é")), ("removed", "S1", None)] {
        let robot = d.join(format!("robot-{what}.toml"));
        std::fs::write(&robot, target_edited(&text, name, to)).unwrap();
        let sim = d.join(format!("sim-{what}"));
        refused(
            &["simulate", "--robot", s(&robot), "--plan", s(&plan), "--out-dir", s(&sim), "--validation", "2"],
            &format!("{}: ", robot.display()),
            &[&format!("has no [[target]] '{name}'"), "'plan.csv'", "from line "],
        );
        assert!(!sim.join("measurements.csv").exists());
    }
    // one plan row naming a target the robot file lacks: the plan's typo, at its line
    let ptext = std::fs::read_to_string(&plan).unwrap();
    let row = ptext.lines().position(|l| l.contains(",S2,")).unwrap();
    let typo: Vec<String> =
        ptext.lines().enumerate().map(|(i, l)| if i == row { l.replace(",S2,", ",S9,") } else { l.to_string() }).collect();
    let plan2 = d.join("plan-typo.csv");
    std::fs::write(&plan2, typo.join("\n") + "\n").unwrap();
    refused(
        &["simulate", "--robot", &fx, "--plan", s(&plan2), "--out-dir", s(&d.join("sim-typo")), "--validation", "2"],
        &format!("{}:{}: ", plan2.display(), row + 1),
        &["S9"],
    );
}

/// Campaign seed 19, runs #2716 and #3118 (`compensate` of a pose file
/// whose rows name tool "g", the robot file's `[[tool]]` removed): refused
/// as the pose file ("TARGETS:2: tool 'g' is not defined (the robot file
/// has no [[tool]] tables)"), though the pose file is right and the robot
/// file lacks every tool. The robot file is named now, whole, with the
/// pose file's row quoted; a tool missing from a robot file that has
/// others is still the pose file's row. Failed on main's binary (the line
/// began with targets.csv's path).
#[test]
fn a_pose_file_on_a_robot_file_without_tools_names_the_robot_file() {
    let d = TempDir::new(&format!("axcal-s18-tool-{}", std::process::id()));
    let res = d.join("r.json");
    let o = common::identify_example(&res, &["--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let targets = d.join("targets.csv");
    std::fs::write(&targets, "id,tool,x,y,z,rx,ry,rz\nA,g,700,100,900,10,20,30\nB,g,650,-50,1000,0,90,0\n").unwrap();
    let out = d.join("comp.csv");
    let example = fixture("example/robot.toml");
    assert!(!std::fs::read_to_string(&example).unwrap().contains("[[tool]]"));
    refused(
        &["compensate", "--robot", &example, "--result", s(&res), "--targets", s(&targets), "--out", s(&out)],
        &format!("{example}: "),
        &["has no [[tool]] tables", "'targets.csv' line 2", "'g'"],
    );
    assert!(!out.exists());
    // a robot file with another tool: the row is what names a wrong one
    let robot = d.join("robot.toml");
    let text =
        std::fs::read_to_string(&example).unwrap() + "\n[[tool]]\nname = \"h\"\nxyz = [10.0, -20.0, 150.0]\nrpy_deg = [5.0, 80.0, -30.0]\n";
    std::fs::write(&robot, text).unwrap();
    refused(
        &["compensate", "--robot", s(&robot), "--result", s(&res), "--targets", s(&targets), "--out", s(&out)],
        &format!("{}:2: ", targets.display()),
        &["tool 'g' is not defined", "h"],
    );
}

/// Campaign seed 18, run #4563 (`identify --fix "axis 2" --fix-from
/// nominal`, the robot file's `[[nominal]]` row 2 with `a = 5e-324` for
/// 700): axis 2 held at a nominal placed 700 mm off, the fit rejected 38 of
/// sweep 2's 40 points, and the sweep was blamed at the measurement file's
/// line. The nominal model, which holds that axis, is named now (the robot
/// file, whole), with the sweep's refusal and the measurement file quoted.
/// Failed on main's binary (the line began with measurements.csv's path).
#[test]
fn a_sweep_failing_at_an_axis_held_at_a_far_nominal_names_the_robot_file() {
    let d = TempDir::new(&format!("axcal-s18-fixnom-{}", std::process::id()));
    let text = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let row2 = text.lines().enumerate().filter(|(_, l)| l.trim() == "[[nominal]]").nth(1).unwrap().0;
    let a = text.lines().enumerate().skip(row2).find(|(_, l)| l.starts_with("a = ")).unwrap().0;
    let edited: Vec<String> =
        text.lines().enumerate().map(|(i, l)| if i == a { "a = 5e-324".to_string() } else { l.to_string() }).collect();
    assert_eq!(text.lines().nth(a), Some("a = 700"));
    let robot = d.join("robot.toml");
    std::fs::write(&robot, edited.join("\n") + "\n").unwrap();
    let out = d.join("r.json");
    let meas = fixture("example-readings/measurements.csv");
    refused(
        &[
            "identify",
            "--robot",
            s(&robot),
            "--measurements",
            &meas,
            "--out",
            s(&out),
            "--quiet",
            "--fix",
            "axis 2",
            "--fix-from",
            "nominal",
        ],
        &format!("{}: ", robot.display()),
        &["the nominal model holds axis 2", "--fix-from nominal", "'measurements.csv'", "sweep '2'"],
    );
    assert!(!out.exists());
    // the same run on the fixture's robot file fits
    ok(&[
        "identify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        &meas,
        "--out",
        s(&out),
        "--quiet",
        "--fix",
        "axis 2",
        "--fix-from",
        "nominal",
    ]);
}

/// Session 17's review: when every measured point coincides (a spread of
/// 1e-5 mm here), no length unit explains the points' extent against the
/// nominal reach, and the "no unit explains it" branch blamed the robot
/// file's longest `[[nominal]]` row ("is a length of this model
/// mistyped?"), though the reach is right and the points span nothing. The
/// measurement file is named now, at its header; so are points that
/// coincide exactly (extent 0, until now past this check to the sweeps').
/// Failed on main's binary (the line began with robot.toml's path).
#[test]
fn points_that_coincide_name_the_measurement_file_not_the_reach() {
    let d = TempDir::new(&format!("axcal-s18-coincide-{}", std::process::id()));
    let text = std::fs::read_to_string(fixture("example-readings/measurements.csv")).unwrap();
    let hl = header_line(&text);
    let head: Vec<&str> = text.lines().nth(hl - 1).unwrap().split(',').collect();
    let xyz: Vec<usize> = ["x", "y", "z"].iter().map(|c| head.iter().position(|h| h == c).unwrap()).collect();
    let mut out = String::new();
    for (i, l) in text.lines().enumerate() {
        if i < hl || l.trim().is_empty() {
            out.push_str(l);
        } else {
            let mut f: Vec<String> = l.split(',').map(String::from).collect();
            for (k, &c) in xyz.iter().enumerate() {
                f[c] = format!("{}", 1000.0 + 100.0 * k as f64 + 1e-8 * i as f64);
            }
            out.push_str(&f.join(","));
        }
        out.push('\n');
    }
    let meas = d.join("m.csv");
    std::fs::write(&meas, &out).unwrap();
    let exact = d.join("exact.csv");
    std::fs::write(
        &exact,
        out.lines()
            .map(|l| {
                // every coordinate exactly 1000, 1100, 1200
                let mut f: Vec<String> = l.split(',').map(String::from).collect();
                if f.len() == head.len() && !l.starts_with('#') && f[xyz[0]] != "x" {
                    for (k, &c) in xyz.iter().enumerate() {
                        f[c] = format!("{}", 1000 + 100 * k);
                    }
                }
                f.join(",") + "\n"
            })
            .collect::<String>(),
    )
    .unwrap();
    for m in [&meas, &exact] {
        let res = d.join("r.json");
        refused(
            &["identify", "--robot", &fixture("example-readings/robot.toml"), "--measurements", s(m), "--out", s(&res), "--quiet"],
            &format!("{}:{hl}: ", m.display()),
            &["the points span", "do they coincide"],
        );
    }
}

/// Session 17's review: `convert --update` refused a URDF with
/// `effort="inf"` (a joint without an effort limit, as urdfdom reads it),
/// though it copies that attribute as it is and axcal never reads it; the
/// reader accepts it since session 16. It is updated now, the attribute
/// copied. Failed on main's binary (exit 2, "--update copies it into its
/// output").
#[test]
fn convert_update_copies_an_infinite_effort() {
    let d = TempDir::new(&format!("axcal-s18-effort-{}", std::process::id()));
    let res = ur5_fit(&d);
    let urdf = std::fs::read_to_string(fixture("ur5/ur5.urdf")).unwrap();
    assert!(urdf.contains("effort=\"150.0\""));
    let inf = d.join("inf.urdf");
    std::fs::write(&inf, urdf.replacen("effort=\"150.0\"", "effort=\"inf\"", 1)).unwrap();
    let out = d.join("out.urdf");
    let (code, _, err) = common::run::run_bin(
        "AXCAL_S18_BIN",
        WATCHDOG,
        &[
            "convert",
            "--from",
            s(&res),
            "--robot",
            &fixture("ur5/robot-urdf.toml"),
            "--to",
            "urdf",
            "--update",
            s(&inf),
            "--tip",
            "tool0",
            "--out",
            s(&out),
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(std::fs::read_to_string(&out).unwrap().contains("effort=\"inf\""));
}
