//! Regression tests of session 15 (issue #25, second pass): what campaign
//! seed 15 found (refusals naming the file that is wrong, messages never
//! cut, a URDF's numbers checked where they enter, the adaptive study's
//! budget), an output that is an input refused by every subcommand before
//! any work, and the non-finite refusal winning over an I/O error. Each
//! test that guards a fix failed on the binary (or the library) before it,
//! said in its doc; `AXCAL_S15_BIN` runs the CLI tests on another binary
//! (to show by hand that a test fails on an older one).

mod common;
use common::{fixture, TempDir};
use std::path::Path;
use std::time::{Duration, Instant};

/// A run that has not ended after this is killed and fails its test.
const WATCHDOG: Duration = Duration::from_secs(120);

/// Runs the binary (this build's, or `AXCAL_S15_BIN`): exit status (None
/// when the watchdog killed it), stdout, stderr.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    common::run::run_bin("AXCAL_S15_BIN", WATCHDOG, args)
}

/// Exit 2 with one stderr line (warnings aside) beginning `begins` and
/// holding every one of `needles`, the message whole: the line.
fn refused(args: &[&str], begins: &str, needles: &[&str]) -> String {
    common::run::assert_refused("AXCAL_S15_BIN", WATCHDOG, args, begins, needles)
}

/// Session 14's review: with a non-finite number in the value and an
/// output that cannot be created (a folder where no file can be made:
/// here /proc), `write_json_atomic` answered with the I/O error (exit 1:
/// "fix the disk") instead of the refusal of the degenerate value (exit
/// 2: "fix the data"), as the temporary file failed before the
/// serialisation reached the NaN. The refusal now wins whatever the
/// output's state; a finite value gets the I/O error. Failed on main's
/// library (an `Error::Io`, exit code 1).
#[cfg(target_os = "linux")]
#[test]
fn a_non_finite_value_is_refused_before_an_unwritable_output() {
    #[derive(serde::Serialize)]
    struct Holds {
        rms: f64,
        sigma: Vec<f64>,
    }
    let out = Path::new("/proc").join(format!("axcal-s15-{}.json", std::process::id()));
    let bad = Holds { rms: 1.0, sigma: vec![0.5, f64::NAN] };
    let e = axcal::formats::write_json_atomic(&out, &bad).expect_err("a NaN must not be written");
    assert_eq!(e.exit_code(), 2, "{}: {e}", out.display());
    let msg = e.to_string();
    assert!(msg.contains("not a finite number") && msg.contains("sigma"), "{msg}");
    // A finite value into the same output: the I/O error, exit 1.
    let good = Holds { rms: 1.0, sigma: vec![0.5, 2.0] };
    let e = axcal::formats::write_json_atomic(&out, &good).expect_err("no file can be made in /proc");
    assert_eq!(e.exit_code(), 1, "{}: {e}", out.display());
}

/// Every file directly in `d` (links as what they point to, or their own
/// text when dangling) and its bytes: the folder before and after a run.
fn snapshot(d: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file() || e.path().is_symlink())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap_or_default()))
        .collect();
    v.sort();
    v
}

/// One run whose output is one of its inputs: refused before any work,
/// exit 2, the folder unchanged (no input written, no other output made).
fn not_over_input(label: &str, args: &[String], d: &Path) {
    let before = snapshot(d);
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, _, err) = run(&a);
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("axcal: warning:")).collect();
    // An output path that is itself a link may be refused as one (axcal
    // would replace the link); any other name of an input, the input's
    // (session 16: `d-link/NAME`, no link itself, passes only when the
    // paths are compared after resolving links, or by inode).
    let as_link = |l: &str| {
        l.strip_prefix("axcal: error: invalid option: --out ")
            .and_then(|r| {
                r.strip_suffix(": is a symbolic link; axcal replaces files atomically and would replace the link, so give the real path")
            })
            .is_some_and(|p| Path::new(p).is_symlink())
    };
    assert!(
        code == Some(2)
            && lines.len() == 1
            && lines[0].starts_with("axcal: error: invalid option: ")
            && (lines[0].contains("is an input file") || as_link(lines[0])),
        "{label}: exit {code:?}, {err} ({args:?})"
    );
    assert_eq!(snapshot(d), before, "{label}: the folder changed ({args:?})");
}

/// The names of one path `p` in `d`: itself, a link to it (made here,
/// `link-N`), the path through a link to `d` (`d-link/NAME`: a name that
/// is no link itself), a hard link to it (`hard-N`: another file name of
/// the same file, equal after no resolution of names) and the path through
/// a sub-folder and `..`. Each must be refused as the input (session 16:
/// the link was accepted as refused for being a link, so no case tested
/// that the names are compared after resolving links).
fn names(d: &Path, p: &Path, k: &mut usize) -> [String; 5] {
    *k += 1;
    let link = d.join(format!("link-{k}"));
    std::os::unix::fs::symlink(p, &link).unwrap();
    let dlink = d.join("d-link");
    if !dlink.exists() {
        std::os::unix::fs::symlink(d, &dlink).unwrap();
    }
    let hard = d.join(format!("hard-{k}"));
    std::fs::hard_link(p, &hard).unwrap();
    let name = p.file_name().unwrap();
    let dotdot = d.join("sub").join("..").join(name);
    [p, &link, &dlink.join(name), &hard, &dotdot].map(|x| x.display().to_string())
}

/// A subcommand with an `--out` file: its label, the arguments before
/// `--out`, the inputs to name as the output, the arguments after.
type FileCase<'a> = (&'a str, Vec<String>, Vec<&'a std::path::PathBuf>, Vec<String>);

/// Issue #25, "refuse an output that is any input of the run (paths
/// compared after resolving links) before any work, for every subcommand
/// with an output": every subcommand with an output (identify, verify,
/// compensate, convert, plan, iso9283 plan and evaluate: `--out`;
/// simulate, study, study run, study plan, study merge and report: files
/// in a folder) given each of its inputs (the robot file and its URDF,
/// measurements, joint log, result, targets, commanded test, study file,
/// shard spec, partials) as its output, by the same path, through a link,
/// through a link to its folder, by a hard link and through `sub/..` (a
/// folder output: the input under an output's name in the folder, the
/// folder named directly, through a link and through `sub/..`; one input
/// hard-linked into it). Each must exit 2 with the
/// refusal, the folder unchanged (the input byte-identical, no output
/// begun). Failed on main's binary: `study --config` whose robot file's
/// `[nominal_urdf]` is in the output folder under an output's name ran
/// the study and wrote over the URDF.
#[test]
fn no_subcommand_writes_over_an_input() {
    let d = TempDir::new(&format!("axcal-s15-outin-{}", std::process::id()));
    let dp: &Path = &d;
    std::fs::create_dir_all(dp.join("sub")).unwrap();
    let s = |p: &Path| p.display().to_string();
    let copy = |from: &str, name: &str| -> std::path::PathBuf {
        let p = dp.join(name);
        std::fs::copy(fixture(from), &p).unwrap();
        p
    };
    let mut k = 0;
    // inputs, each a copy in d
    let robot = copy("example-readings/robot.toml", "robot.toml");
    let meas = copy("example-readings/measurements.csv", "measurements.csv");
    let val = copy("example-readings/validation.csv", "validation.csv");
    let sa = copy("import/sa_export_m.txt", "sa.txt");
    let log = copy("import/joint_log_rad.csv", "log.csv");
    let urdf_robot = copy("ur5/robot-urdf.toml", "robot-urdf.toml");
    let urdf = copy("ur5/ur5.urdf", "ur5.urdf");
    let plan_robot = copy("plan/robot.toml", "plan-robot.toml");
    let result = dp.join("result.json");
    let (code, _, err) = run(&["identify", "--robot", &s(&robot), "--measurements", &s(&meas), "--out", &s(&result), "--quiet"]);
    assert_eq!(code, Some(0), "{err}");
    let targets = dp.join("targets.csv");
    std::fs::write(&targets, "id,target,x,y,z\nA,S1,300,200,400\n").unwrap();
    let iso_test = dp.join("iso-test.csv");
    let (code, _, err) = run(&["iso9283", "plan", "--robot", &s(&robot), "--cycles", "2", "--out", &s(&iso_test)]);
    assert_eq!(code, Some(0), "{err}");
    let v = |a: &[&str]| a.iter().map(|x| x.to_string()).collect::<Vec<String>>();
    let sa_args = |sub: &str| -> Vec<String> {
        let mut a = v(&[sub, "--robot", &s(&robot)]);
        if sub == "verify" {
            a.extend(v(&["--result", &s(&result)]));
        }
        a.extend(v(&["--measurements", &s(&sa), "--length-unit", "m", "--poses", &s(&log), "--angle-unit", "rad"]));
        a
    };
    let file_cases: Vec<FileCase> = vec![
        ("identify", v(&["identify", "--robot", &s(&robot), "--measurements", &s(&meas)]), vec![&robot, &meas], v(&["--quiet"])),
        ("identify --poses", sa_args("identify"), vec![&robot, &sa, &log], v(&["--quiet"])),
        ("identify (URDF)", v(&["identify", "--robot", &s(&urdf_robot), "--measurements", &s(&meas)]), vec![&urdf], v(&["--quiet"])),
        (
            "verify",
            v(&["verify", "--robot", &s(&robot), "--result", &s(&result), "--measurements", &s(&val)]),
            vec![&robot, &result, &val],
            vec![],
        ),
        ("verify --poses", sa_args("verify"), vec![&log, &sa], vec![]),
        (
            "verify (URDF)",
            v(&["verify", "--robot", &s(&urdf_robot), "--result", &s(&result), "--measurements", &s(&val)]),
            vec![&urdf],
            vec![],
        ),
        (
            "compensate",
            v(&["compensate", "--robot", &s(&robot), "--result", &s(&result), "--targets", &s(&targets)]),
            vec![&robot, &result, &targets],
            vec![],
        ),
        (
            "compensate (URDF)",
            v(&["compensate", "--robot", &s(&urdf_robot), "--result", &s(&result), "--targets", &s(&targets)]),
            vec![&urdf],
            vec![],
        ),
        ("convert", v(&["convert", "--from", &s(&result), "--robot", &s(&robot), "--to", "dh"]), vec![&result, &robot], vec![]),
        (
            "convert --update",
            v(&["convert", "--from", &s(&result), "--robot", &s(&urdf_robot), "--to", "urdf", "--update", &s(&urdf)]),
            vec![&urdf, &result, &urdf_robot],
            vec![],
        ),
        ("plan", v(&["plan", "--robot", &s(&plan_robot), "--mode", "free", "--budget", "18"]), vec![&plan_robot], vec![]),
        ("plan (URDF)", v(&["plan", "--robot", &s(&urdf_robot), "--mode", "free", "--budget", "18"]), vec![&urdf], vec![]),
        ("iso9283 plan", v(&["iso9283", "plan", "--robot", &s(&robot), "--result", &s(&result)]), vec![&robot, &result], vec![]),
        ("iso9283 plan (URDF)", v(&["iso9283", "plan", "--robot", &s(&urdf_robot)]), vec![&urdf], vec![]),
        (
            "iso9283 evaluate",
            v(&[
                "iso9283",
                "evaluate",
                "--robot",
                &s(&robot),
                "--measurements",
                &s(&val),
                "--commanded",
                &s(&iso_test),
                "--result",
                &s(&result),
            ]),
            vec![&robot, &val, &iso_test, &result],
            vec![],
        ),
        ("iso9283 evaluate --poses", sa_args("iso9283 evaluate"), vec![&log], vec![]),
    ];
    for (label, before, ins, after) in &file_cases {
        for i in ins {
            for out in names(dp, i, &mut k) {
                let mut a = before.clone();
                if a[0].contains(' ') {
                    let w: Vec<String> = a[0].split(' ').map(str::to_string).collect();
                    a.splice(0..1, w);
                }
                a.extend(["--out".to_string(), out]);
                a.extend(after.iter().cloned());
                not_over_input(label, &a, dp);
            }
        }
    }
    // plan's summary (OUT.json beside OUT): the robot file under that name
    let summary = dp.join("summary.json");
    std::fs::copy(&plan_robot, &summary).unwrap();
    for out in names(dp, &summary, &mut k) {
        let out = out.trim_end_matches(".json").to_string() + ".csv";
        // (a link's name has no .json: its summary is link-N.json, no input)
        if out.ends_with("summary.csv") {
            not_over_input("plan summary", &v(&["plan", "--robot", &s(&summary), "--mode", "free", "--budget", "18", "--out", &out]), dp);
        }
    }

    // Folder outputs: the input under an output's name in the folder, the
    // folder named directly, through a link and through `sub/..`.
    let o = dp.join("o");
    std::fs::create_dir_all(o.join("sub")).unwrap();
    std::os::unix::fs::symlink(&o, dp.join("o-link")).unwrap();
    let dirs = [s(&o), s(&dp.join("o-link")), s(&o.join("sub").join(".."))];
    let put = |from: &Path, name: &str| -> std::path::PathBuf {
        let p = o.join(name);
        std::fs::copy(from, &p).unwrap();
        p
    };
    let ex = fixture("example/robot.toml");
    // simulate: its robot file, URDF and plan under output names
    let sim_robot = put(Path::new(&ex), "truth.json");
    let sim_urdf_robot = put(&urdf_robot, "robot-urdf.toml");
    let _ = put(&urdf, "validation.csv");
    std::fs::write(&sim_urdf_robot, std::fs::read_to_string(&urdf_robot).unwrap().replace("ur5.urdf", "validation.csv")).unwrap();
    let cases_dir: Vec<(&str, Vec<String>)> = vec![
        ("simulate (robot)", v(&["simulate", "--robot", &s(&sim_robot), "--poses", "5", "--out-dir"])),
        ("simulate (URDF)", v(&["simulate", "--robot", &s(&sim_urdf_robot), "--poses", "5", "--out-dir"])),
    ];
    for (label, a) in &cases_dir {
        for dir in &dirs {
            let mut a = a.clone();
            a.push(dir.clone());
            not_over_input(label, &a, &o);
        }
    }
    for name in ["truth.json", "robot-urdf.toml", "validation.csv"] {
        std::fs::remove_file(o.join(name)).unwrap();
    }
    // an input named outside the folder, hard-linked into it under an output's name
    std::fs::hard_link(&robot, o.join("truth.json")).unwrap();
    for dir in &dirs {
        not_over_input("simulate (hard link)", &v(&["simulate", "--robot", &s(&robot), "--poses", "5", "--out-dir", dir]), &o);
    }
    std::fs::remove_file(o.join("truth.json")).unwrap();
    // study: its study file, its robot file and that file's URDF under output names
    let study_cfg = "seed = 1\ntrials = 2\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.01]\nposes = [4]\n";
    std::fs::write(o.join("study.csv"), study_cfg).unwrap();
    for dir in &dirs {
        not_over_input("study (study file)", &v(&["study", "--config", &s(&o.join("study.csv")), "--threads", "1", "--out", dir]), &o);
    }
    std::fs::remove_file(o.join("study.csv")).unwrap();
    let cfg = dp.join("study.toml");
    std::fs::write(&cfg, format!("robot_file = \"o/study.md\"\n{study_cfg}")).unwrap();
    put(Path::new(&ex), "study.md");
    for dir in &dirs {
        not_over_input("study (robot file)", &v(&["study", "--config", &s(&cfg), "--threads", "1", "--out", dir]), &o);
    }
    std::fs::remove_file(o.join("study.md")).unwrap();
    // (the robot file beside the study file, its URDF in the folder)
    std::fs::write(dp.join("study-robot.toml"), std::fs::read_to_string(&urdf_robot).unwrap().replace("ur5.urdf", "o/study_vs_sigma.svg"))
        .unwrap();
    std::fs::write(&cfg, format!("robot_file = \"study-robot.toml\"\n{study_cfg}")).unwrap();
    put(&urdf, "study_vs_sigma.svg");
    for dir in &dirs {
        not_over_input("study (URDF)", &v(&["study", "--config", &s(&cfg), "--threads", "1", "--out", dir]), &o);
    }
    std::fs::remove_file(o.join("study_vs_sigma.svg")).unwrap();
    // study plan: the study file as a spec's name; study run: the spec as an output's name
    std::fs::write(o.join("shard-0-of-2.json"), study_cfg).unwrap();
    for dir in &dirs {
        not_over_input(
            "study plan",
            &v(&["study", "plan", "--config", &s(&o.join("shard-0-of-2.json")), "--shards", "2", "--out", dir]),
            &o,
        );
    }
    std::fs::remove_file(o.join("shard-0-of-2.json")).unwrap();
    std::fs::write(&cfg, study_cfg).unwrap();
    let specs = dp.join("specs");
    let (code, _, err) = run(&["study", "plan", "--config", &s(&cfg), "--shards", "1", "--out", &s(&specs)]);
    assert_eq!(code, Some(0), "{err}");
    put(&specs.join("shard-0-of-1.json"), "study.csv");
    for dir in &dirs {
        not_over_input("study run", &v(&["study", "run", &s(&o.join("study.csv")), "--threads", "1", "--out", dir]), &o);
    }
    std::fs::remove_file(o.join("study.csv")).unwrap();
    // study merge: an output's name a link to a partials file of the folder
    let (code, _, err) = run(&["study", "plan", "--config", &s(&cfg), "--shards", "2", "--out", &s(&specs)]);
    assert_eq!(code, Some(0), "{err}");
    let parts = dp.join("parts");
    let (code, _, err) = run(&["study", "run", &s(&specs.join("shard-0-of-2.json")), "--threads", "1", "--out", &s(&parts)]);
    assert_eq!(code, Some(0), "{err}");
    std::os::unix::fs::symlink(parts.join("partials-0-of-2.json"), parts.join("study.md")).unwrap();
    std::os::unix::fs::symlink(&parts, dp.join("parts-link")).unwrap();
    for dir in [s(&parts), s(&dp.join("parts-link"))] {
        not_over_input("study merge", &v(&["study", "merge", &dir]), &parts);
        not_over_input("study merge --out", &v(&["study", "merge", &s(&parts), "--out", &dir]), &parts);
    }
    // report: the result, the robot file and its URDF under output names
    put(&result, "report.html");
    for dir in &dirs {
        not_over_input("report (result)", &v(&["report", "--result", &s(&o.join("report.html")), "--out", dir]), &o);
    }
    std::fs::remove_file(o.join("report.html")).unwrap();
    let rr = put(&urdf_robot, "report.html");
    std::fs::write(&rr, std::fs::read_to_string(&urdf_robot).unwrap().replace("ur5.urdf", &s(&urdf))).unwrap();
    for dir in &dirs {
        not_over_input("report (robot)", &v(&["report", "--result", &s(&result), "--robot", &s(&rr), "--out", dir]), &o);
    }
    std::fs::remove_file(&rr).unwrap();
    std::fs::write(dp.join("rr.toml"), std::fs::read_to_string(&urdf_robot).unwrap().replace("ur5.urdf", "o/report.html")).unwrap();
    put(&urdf, "report.html");
    for dir in &dirs {
        not_over_input("report (URDF)", &v(&["report", "--result", &s(&result), "--robot", &s(&dp.join("rr.toml")), "--out", dir]), &o);
    }
}

/// `identify` of an SA export joined to a controller joint log (`--poses`).
fn identify_sa(d: &Path, log: &str) -> Vec<String> {
    let lp = d.join("log.csv");
    std::fs::write(&lp, log).unwrap();
    [
        "identify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        &fixture("import/sa_export_m.txt"),
        "--out",
        &d.join("r.json").display().to_string(),
        "--quiet",
        "--length-unit",
        "m",
        "--poses",
        &lp.display().to_string(),
        "--angle-unit",
        "rad",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// Campaign seed 15 (`identify_sa*`): what the joint log gives (the joint,
/// the readings) was refused at the SA export's line when wrong: a reading
/// of 1e6 rad, a joint '5日本', header names swapped (the joint column then
/// holds readings), a column of one value on every row (a sweep whose
/// reading never moves). Each is now refused naming the log at the
/// pose's line there. Failed on main's binary (each named the SA export).
#[test]
fn a_wrong_joint_log_is_named_at_its_line() {
    let d = TempDir::new(&format!("axcal-s15-log-{}", std::process::id()));
    let log = std::fs::read_to_string(fixture("import/joint_log_rad.csv")).unwrap();
    let lines: Vec<&str> = log.lines().collect();
    let header = lines.iter().position(|l| l.starts_with("pose,")).unwrap();
    let with_line = |i: usize, f: &dyn Fn(&str) -> String| -> String {
        lines.iter().enumerate().map(|(k, l)| if k == i { f(l) } else { l.to_string() } + "\n").collect()
    };
    let field = |l: &str, c: usize, v: &str| -> String {
        let mut w: Vec<String> = l.split(',').map(str::to_string).collect();
        w[c] = v.to_string();
        w.join(",")
    };
    let lp = d.join("log.csv").display().to_string();
    let row = header + 4; // a pose of the first sweep
    let cases: Vec<(String, usize, &str)> = vec![
        (with_line(row, &|l| field(l, 6, "1e6")), row + 1, "column 'q5'"),
        (with_line(row, &|l| field(l, 1, "5日本")), row + 1, "column 'joint'"),
        (with_line(header, &|l| field(&field(l, 1, "q2"), 3, "joint")), header + 2, "column 'joint'"),
        (
            lines.iter().enumerate().map(|(k, l)| if k > header { field(l, 2, "5e-324") } else { l.to_string() } + "\n").collect(),
            header + 2,
            "the reading q1 is the same",
        ),
    ];
    for (text, line, needle) in cases {
        let a = identify_sa(&d, &text);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        if needle.starts_with("the reading") {
            // the sweep is named at a pose of its own (the native reader's choice): a row of sweep 1 in the log
            let msg = refused(&a, &format!("{lp}:"), &[needle]);
            let at: usize = msg[lp.len() + 1..].split(':').next().unwrap().parse().expect("a line");
            assert!((line..line + 60).contains(&at), "a row of sweep 1: {msg}");
        } else {
            refused(&a, &format!("{lp}:{line}: "), &[needle]);
        }
    }
}

/// Campaign seed 15 (`identify_priors`, `identify_chain_(readings)`,
/// `identify_sa`): a `[[nominal]]` length of 1e6 mm (1 km, within the
/// length limit) made the nominal reach 1,000 km, and the measurements
/// were blamed ("is the file in metres?"). A reach beyond the longest
/// tracker's range is now refused at the robot file's row. Failed on
/// main's binary (the measurement file named).
#[test]
fn a_nominal_reach_beyond_any_tracker_names_the_robot_file() {
    let d = TempDir::new(&format!("axcal-s15-reach-{}", std::process::id()));
    let text = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let first = text.lines().position(|l| l.trim() == "[[nominal]]").expect("a [[nominal]] table");
    let dline = text.lines().enumerate().skip(first).find(|(_, l)| l.trim_start().starts_with("d ")).map(|(i, _)| i).unwrap();
    let robot = d.join("robot.toml");
    let bad: String =
        text.lines().enumerate().map(|(i, l)| if i == dline { "d = 1e6".to_string() } else { l.to_string() } + "\n").collect();
    std::fs::write(&robot, bad).unwrap();
    let r = robot.display().to_string();
    let out = d.join("r.json").display().to_string();
    let msg = refused(
        &["identify", "--robot", &r, "--measurements", &fixture("example-readings/measurements.csv"), "--out", &out, "--quiet"],
        &format!("{r}:"),
        &["[[nominal]] row 1", "nominal reach", "MAX_REACH_MM"],
    );
    let line: usize = msg[r.len() + 1..].split(':').next().unwrap().parse().expect("a line");
    assert!(line > first && line <= dline + 1, "the row's line: {msg}");
}

/// Campaign seed 15 (`convert_latent`): an unknown variance component of
/// 400 characters was echoed whole, and the message cut at its end
/// ("…"). The name is now quoted short, the message whole. Failed on
/// main's binary (the message ended '…').
#[test]
fn an_unknown_component_is_quoted_short() {
    let d = TempDir::new(&format!("axcal-s15-vc-{}", std::process::id()));
    let res = d.join("res.json");
    let (code, _, err) = run(&[
        "identify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        &fixture("example-readings/measurements.csv"),
        "--out",
        &res.display().to_string(),
        "--quiet",
        "--variance-components",
        "auto",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let text = std::fs::read_to_string(&res).unwrap();
    let at = text.find("\"component\": \"").expect("a variance component") + "\"component\": \"".len();
    let end = at + text[at..].find('"').unwrap();
    let long = "x".repeat(400);
    std::fs::write(&res, format!("{}{long}{}", &text[..at], &text[end..])).unwrap();
    let r = res.display().to_string();
    let out = d.join("c.json").display().to_string();
    let msg = refused(
        &["convert", "--from", &r, "--robot", &fixture("example-readings/robot.toml"), "--to", "json", "--out", &out],
        &format!("{r}:"),
        &["unknown component 'xxxx"],
    );
    assert!(msg.len() < 300, "{msg}");
}

/// Campaign seed 15 (`convert_update`): a `nan` in a colour of the URDF
/// (`<color rgba="0.7 0.7 0.7 nan"/>`) was copied into `convert --update`'s
/// output, exit 0. Session 16 refused it; session 17's review found that
/// refusal wrong (the file is valid as urdfdom reads it, and --update
/// copies what kinematics does not read as it is), so since session 18 it
/// is copied again, the calibrated origins still finite
/// (tests/reliability_s18.rs `convert_update_copies_an_infinite_effort`).
#[test]
fn a_non_finite_number_axcal_does_not_read_is_copied_by_update() {
    let d = TempDir::new(&format!("axcal-s15-urdf-{}", std::process::id()));
    std::fs::copy(fixture("ur5/robot-urdf.toml"), d.join("robot.toml")).unwrap();
    let urdf = std::fs::read_to_string(fixture("ur5/ur5.urdf")).unwrap();
    let line = urdf.lines().position(|l| l.contains("<link")).unwrap() + 1;
    let bad: String = urdf
        .lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == line { format!("{l}<visual><material name=\"m\"><color rgba=\"0.7 0.7 0.7 nan\"/></material></visual>") } else { l.to_string() } + "\n")
        .collect();
    let (good, u) = (d.join("good.urdf"), d.join("ur5.urdf"));
    std::fs::write(&good, &urdf).unwrap();
    std::fs::write(&u, &bad).unwrap();
    let robot = d.join("robot.toml").display().to_string();
    let sim = d.join("sim");
    let res = d.join("res.json");
    // a result of the good URDF's robot
    std::fs::write(d.join("robot-good.toml"), std::fs::read_to_string(&robot).unwrap().replace("ur5.urdf", "good.urdf")).unwrap();
    let rg = d.join("robot-good.toml").display().to_string();
    let s = |p: &Path| p.display().to_string();
    let (code, _, err) =
        run(&["simulate", "--robot", &rg, "--readings", "--poses", "6", "--targets", "1", "--validation", "3", "--out-dir", &s(&sim)]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) =
        run(&["identify", "--robot", &rg, "--measurements", &s(&sim.join("measurements.csv")), "--out", &s(&res), "--quiet"]);
    assert_eq!(code, Some(0), "{err}");
    let out = d.join("out.urdf");
    let (code, _, err) =
        run(&["convert", "--from", &s(&res), "--robot", &rg, "--to", "urdf", "--update", &s(&u), "--out", &s(&out), "--tip", "tool0"]);
    assert_eq!(code, Some(0), "{err}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("<color rgba=\"0.7 0.7 0.7 nan\"/>"), "the colour copied as it is");
    // and nothing axcal wrote is non-finite: the only nan is the copied one
    assert_eq!(text.matches("nan").count(), 1, "{text}");
    // (the robot file's own URDF is read: axcal reads no colour, and
    // urdfdom takes a nan there; session 16's a_urdf_is_checked_where_axcal_reads_it)
}

/// Campaign seed 15 (`iso_plan_orientation`): `iso9283 plan --tool g` of a
/// robot file whose `[[tool]]` table was removed was refused as an option
/// (`axcal: error: …`), though the file is what lacks the tool. The
/// robot file is now named (a documented whole-file refusal). Failed on
/// main's binary (`axcal: error: invalid option: --tool …`).
#[test]
fn a_tool_the_robot_file_lacks_names_the_file() {
    let d = TempDir::new(&format!("axcal-s15-tool-{}", std::process::id()));
    let robot = fixture("example/robot.toml");
    let out = d.join("test.csv").display().to_string();
    refused(
        &["iso9283", "plan", "--robot", &robot, "--out", &out, "--cycles", "2", "--cube", "100", "--orientation", "0,180,0", "--tool", "g"],
        &format!("{robot}: "),
        &["--tool 'g' is not a [[tool]] of this file (it has none)"],
    );
    let t = d.join("robot.toml");
    std::fs::write(
        &t,
        std::fs::read_to_string(&robot).unwrap() + "\n[[tool]]\nname = \"h\"\nxyz = [10.0, -20.0, 150.0]\nrpy_deg = [5.0, 80.0, -30.0]\n",
    )
    .unwrap();
    let tp = t.display().to_string();
    refused(
        &["iso9283", "plan", "--robot", &tp, "--out", &out, "--cycles", "2", "--cube", "100", "--orientation", "0,180,0", "--tool", "g"],
        &format!("{tp}: "),
        &["(h)"],
    );
    // the documented whole-file phrase
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/formats.md")).unwrap();
    assert!(doc.contains("`is not a [[tool]] of this file`"));
}

/// Session 14's review: a study fit's fixed cost was counted as 50 poses,
/// the whole cost of a 20-pose fit, on top of its 20 poses (40 % over).
/// Measured this session (one thread, the three estimators alike): fits
/// of 20, 62 and 242 poses took 0.55, 1.09 and 3.2 ms, 11.7 µs a pose plus
/// 0.36 ms (31 poses' time); the fixed part is counted as 30. A study of
/// 150 grid points of 20-pose fits and a million trials each (1.5e8 fits,
/// about 23 CPU-hours at 0.55 ms) is within the budget of 1e10 fitted
/// poses at 50 per fit (7.5e9), refused at 70 (1.05e10); 201 points
/// (1.005e10) are refused. Failed on main's library (150 points refused).
#[test]
fn a_study_fit_is_counted_at_what_it_costs() {
    let cfg = |points: usize| -> axcal::sim::study::StudyConfig {
        let sigmas: Vec<String> = (1..=points).map(|i| format!("{}", 0.001 * i as f64)).collect();
        let text = format!(
            "seed = 1\ntrials = 1000000\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [{}]\nposes = [3]\n",
            sigmas.join(", ")
        );
        toml::from_str(&text).unwrap()
    };
    assert_eq!(axcal::limits::STUDY_FIT_OVERHEAD_POSES, 30);
    let c = cfg(150);
    assert!(c.check_for(6).is_ok(), "{:?}", c.check_for(6));
    assert_eq!(c.most_work(6), 150.0 * 1e6 * (3.0 * 6.0 + 2.0 + 30.0));
    let c = cfg(201);
    let (key, msg) = c.check_for(6).expect_err("over the budget");
    assert_eq!(key, "trials");
    assert!(msg.contains("MAX_STUDY_WORK") && msg.contains("30 more a fit"), "{msg}");
}

/// A study that may run long says so before its first trial (an
/// adaptive one at its default cap of a million trials: campaign seed
/// 15's `study_auto`, within the budget, ran past the campaign's 60 s
/// without a word). The warning names the cap and max_trials. Failed on
/// main's binary (no warning).
#[test]
fn a_long_study_says_so_before_its_first_trial() {
    let d = TempDir::new(&format!("axcal-s15-long-{}", std::process::id()));
    let cfg = d.join("study.toml");
    std::fs::write(
        &cfg,
        "seed = 2\ntrials = \"auto\"\ntolerance = \"2 significant digits\"\nvalidation_poses = 2\n[grid]\nsigma = [0.01]\nposes = [4]\n",
    )
    .unwrap();
    let bin = std::env::var("AXCAL_S15_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_axcal").to_string());
    let mut child = std::process::Command::new(bin)
        .args(["study", "--config", cfg.to_str().unwrap(), "--out", d.join("o").to_str().unwrap(), "--threads", "1"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // the first line of stderr, then the study is stopped
    let mut first = String::new();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let t0 = Instant::now();
    let read = std::thread::spawn(move || {
        let _ = std::io::BufRead::read_line(&mut err, &mut first);
        first
    });
    while !read.is_finished() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    let first = read.join().unwrap();
    assert!(
        first.starts_with(
            "axcal: warning: this study may fit up to 168000000 poses (trials = \"auto\" at its cap: set max_trials to bound it), about"
        ),
        "{first}"
    );
}
