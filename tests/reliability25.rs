//! Regression tests for issue #25 (reliability, second pass), items 1-7
//! and 10: each ran through the real binary, each failing before its fix
//! (a panic, an exit 0 on a bad file, a replaced input, a message without
//! its line, or a run that went on for minutes).

mod common;
use common::fixture;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-rel25-{}-{name}", std::process::id()))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = common::axcal(args);
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Exit 2 within `within`, one stderr line beginning `prefix`, saying `needle`.
fn refused_within(args: &[&str], prefix: &str, needle: &str, within: Duration) {
    let t0 = Instant::now();
    let (code, _, err) = run(args);
    let took = t0.elapsed();
    assert_eq!(code, 2, "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with(prefix), "starts with {prefix}: {err}");
    assert!(err.contains(needle), "says '{needle}': {err}");
    assert!(took < within, "{args:?} took {took:?}: refused only after work");
}

fn refused(args: &[&str], prefix: &str, needle: &str) {
    refused_within(args, prefix, needle, Duration::from_secs(10));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// #25 items 2 and 4: study files a trial (a `simulate`) would refuse, or
/// past the study's budget, are refused at their line before any trial
/// (they panicked: outlier_mm = [[0, inf]], estimators = []; or ran into
/// gigabytes: poses = 1e6, validation_poses = 1e8, trials = 1e12, a 27M-cell
/// grid; or reported range_deg -90 as estimator error).
#[test]
fn study_files_are_checked_as_simulate_checks_its_options() {
    let d = tmp("study");
    let out = d.join("out");
    let nonom = d.join("nonom.toml");
    std::fs::write(&nonom, "name = \"x\"\nlength_unit = \"mm\"\njoints = [\"R\", \"R\"]\n").unwrap();
    let big: String = (1..=300).map(|i| i.to_string()).collect::<Vec<_>>().join(", ");
    let cases: Vec<(String, usize, &str)> = vec![
        ("trials = 1\n[grid]\noutlier_fraction = [0.1]\noutlier_mm = [[0, inf]]\n".into(), 4, "grid.outlier_mm is inf"),
        ("trials = 1\nestimators = []\n[grid]\nsigma = [0.01, 0.02]\n".into(), 2, "estimators = []"),
        ("trials = 1\nrobot_file = \"nonom.toml\"\n".into(), 2, "has no [[nominal]] model"),
        ("trials = 1\n[grid]\nrange_deg = [-90]\n".into(), 3, "grid.range_deg is -90"),
        ("trials = 1\n[grid]\nrange_deg = [720]\n".into(), 3, "at most 360 degrees"),
        ("trials = 1\n[grid]\ntarget_distance = [-100]\n".into(), 3, "grid.target_distance is -100"),
        ("trials = 1\n[grid]\nposes = [1000000]\n".into(), 3, "grid.poses 1000000"),
        ("trials = 1\nvalidation_poses = 100000000\n".into(), 2, "validation_poses 100000000"),
        ("trials = 1000000000000\n".into(), 1, "trials 1000000000000"),
        (format!("trials = 1\n[grid]\nsigma = [{big}]\nrange_deg = [{big}]\nposes = [{big}]\n"), 2, "at most 10000"),
        ("seed = 2\ntrials = 1000000\n[grid]\nsigma = [0.01, 0.02]\nposes = [1000]\n".into(), 2, "MAX_STUDY_WORK"),
        ("trials = 1\n[grid]\ntracker = [[0.01, -5]]\n".into(), 3, "grid.tracker (angle, µrad)"),
        ("trials = 1\n[grid]\nsigma = [-0.01]\n".into(), 3, "grid.sigma is -0.01"),
        ("trials = 1\n[grid]\ntargets = [4]\n".into(), 3, "grid.targets 4"),
    ];
    for (i, (text, line, needle)) in cases.iter().enumerate() {
        let cfg = d.join(format!("s{i}.toml"));
        std::fs::write(&cfg, text).unwrap();
        refused_within(
            &["study", "--config", s(&cfg), "--out", s(&out)],
            &format!("{}:{line}: ", cfg.display()),
            needle,
            Duration::from_secs(5),
        );
        assert!(!out.exists(), "no output for a refused study");
    }
    let cfg = d.join("ok.toml");
    std::fs::write(&cfg, "trials = 1\nestimators = [\"chain\"]\n").unwrap();
    refused(&["study", "--config", s(&cfg), "--out", s(&out), "--threads", "100000"], "axcal: error:", "--threads 100000");
}

fn partials(d: &Path) -> PathBuf {
    let cfg = d.join("s.toml");
    std::fs::write(&cfg, "seed = 4\ntrials = 12\nestimators = [\"chain\"]\n").unwrap();
    let out = d.join("run");
    let (code, _, err) = run(&["study", "--config", s(&cfg), "--out", s(&out), "--shard", "0/2"]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&["study", "--config", s(&cfg), "--out", s(&out), "--shard", "1/2"]);
    assert_eq!(code, 0, "{err}");
    out
}

/// #25 item 3: `study merge` of edited partials panicked (an empty `hdir`,
/// a short `pos2`, `trials = 0`) or, with `failures > trials`, exited 0
/// with "30 trials, 1000 failures": now refused at the partial's line.
#[test]
fn merge_refuses_edited_partials_at_their_line() {
    let d = tmp("merge");
    let run_dir = partials(&d);
    let p0 = run_dir.join("partials-0-of-2.json");
    let text = std::fs::read_to_string(&p0).unwrap();
    let (code, _, err) = run(&["study", "merge", s(&run_dir), "--out", s(&d.join("whole"))]);
    assert_eq!(code, 0, "the untouched shards merge: {err}");
    let first = |t: &str, from: &str, to: &str| -> String {
        assert!(t.contains(from), "{from}");
        t.replacen(from, to, 1)
    };
    let hdir_start = text.find("\"hdir\": [").unwrap();
    let hdir_end = hdir_start + text[hdir_start..].find("\"hpos\"").unwrap();
    let empty_hdir = format!("{}\"hdir\": [],\n        {}", &text[..hdir_start], &text[hdir_end..]);
    let pos2_start = text.find("\"pos2\": [").unwrap();
    let pos2_end = pos2_start + text[pos2_start..].find(']').unwrap();
    let short_pos2 = format!("{}\"pos2\": [0.1{}", &text[..pos2_start], &text[pos2_end..]);
    let cases = [
        (empty_hdir, "hdir has 0 entries"),
        (short_pos2, "pos2 has 1 entries"),
        (first(&text, "\"trials\": 10,", "\"trials\": 0,"), "trials 0"),
        (first(&text, "\"failures\": 0,", "\"failures\": 1000,"), "failures 1000 exceed"),
        (first(&text, "\"dir2\": [", "\"dir2\": [-1, "), "entries for 7 axes"),
        (first(&text, "\"shard\": [0, 2]", "\"shard\": [3, 2]"), "shard [3, 2]"),
        (first(&text, "\"val2\": ", "\"val2\": -"), "val2 is -"),
    ];
    for (i, (edited, needle)) in cases.iter().enumerate() {
        let dir = d.join(format!("edit{i}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("partials-0-of-2.json"), edited).unwrap();
        std::fs::copy(run_dir.join("partials-1-of-2.json"), dir.join("partials-1-of-2.json")).unwrap();
        let bad = dir.join("partials-0-of-2.json");
        let (code, _, err) = run(&["study", "merge", s(&dir)]);
        assert_eq!(code, 2, "case {i} ({needle}): {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        let rest = err.strip_prefix(&format!("{}:", bad.display())).unwrap_or_else(|| panic!("names the file: {err}"));
        assert!(rest.starts_with(|c: char| c.is_ascii_digit()), "names a line: {err}");
        assert!(err.contains(needle), "case {i} says '{needle}': {err}");
        assert!(!dir.join("study.csv").exists(), "case {i}: no table written");
    }
    // A block in two shards: the second file's line; a missing shard: the folder.
    let dup = d.join("dup");
    std::fs::create_dir_all(&dup).unwrap();
    std::fs::write(dup.join("partials-0-of-2.json"), &text).unwrap();
    std::fs::write(dup.join("partials-1-of-2.json"), first(&text, "\"shard\": [0, 2]", "\"shard\": [1, 2]")).unwrap();
    refused(&["study", "merge", s(&dup)], &format!("{}:", dup.join("partials-1-of-2.json").display()), "is also in");
    let half = d.join("half");
    std::fs::create_dir_all(&half).unwrap();
    std::fs::write(half.join("partials-0-of-2.json"), &text).unwrap();
    refused(&["study", "merge", s(&half)], &format!("{}: ", half.display()), "is missing");
}

/// #25 item 5: `simulate --preset … --plan` panicked ("clap requires --robot").
#[test]
fn simulate_plan_with_a_preset_is_refused() {
    let d = tmp("preset-plan");
    let plan = d.join("plan.csv");
    std::fs::write(&plan, "x\n").unwrap();
    refused(
        &["simulate", "--preset", "industrial6", "--plan", s(&plan), "--out-dir", s(&d.join("o"))],
        "axcal: error:",
        "--plan needs --robot",
    );
}

/// #25 item 6: an output that is an input of the run is refused before any
/// work (paths compared after resolving links), and the input is untouched:
/// `verify --poses L --out L`, `simulate --plan D/measurements.csv
/// --out-dir D` and `study --config D/study.csv --out D` replaced the
/// input and exited 0; `study --out FILE` ran every trial first.
#[test]
fn an_output_that_is_an_input_is_refused_before_any_work() {
    let d = tmp("out-in");
    let (robot, val) = (fixture("example-readings/robot.toml"), fixture("example-readings/validation.csv"));
    let res = d.join("res.json");
    let (code, _, err) =
        run(&["identify", "--robot", &robot, "--measurements", &fixture("example-readings/measurements.csv"), "--out", s(&res), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let log = d.join("log.csv");
    let log_text = "pose,joint\n";
    std::fs::write(&log, log_text).unwrap();
    refused(
        &["verify", "--robot", &robot, "--result", s(&res), "--measurements", &val, "--poses", s(&log), "--out", s(&log)],
        "axcal: error:",
        "is an input file",
    );
    assert_eq!(std::fs::read_to_string(&log).unwrap(), log_text);

    // simulate: the plan inside the output folder, named directly and through a link
    let sim = d.join("D");
    std::fs::create_dir_all(&sim).unwrap();
    let plan_robot = fixture("plan/robot.toml");
    let (code, _, err) =
        run(&["plan", "--robot", &plan_robot, "--out", s(&sim.join("measurements.csv")), "--mode", "free", "--budget", "18"]);
    assert_eq!(code, 0, "{err}");
    let plan_text = std::fs::read(sim.join("measurements.csv")).unwrap();
    std::os::unix::fs::symlink(&sim, d.join("link")).unwrap();
    for plan in [sim.join("measurements.csv"), d.join("link/measurements.csv"), d.join("link/../D/measurements.csv")] {
        refused(&["simulate", "--robot", &plan_robot, "--plan", s(&plan), "--out-dir", s(&sim)], "axcal: error:", "is an input file");
        assert_eq!(std::fs::read(sim.join("measurements.csv")).unwrap(), plan_text);
    }
    assert!(!sim.join("truth.json").exists());

    // study: the study file in the output folder; an --out that is a file
    let cfg = sim.join("study.csv");
    let cfg_text = "trials = 1000\nestimators = [\"chain\"]\n";
    std::fs::write(&cfg, cfg_text).unwrap();
    refused_within(&["study", "--config", s(&cfg), "--out", s(&sim)], "axcal: error:", "is an input file", Duration::from_secs(3));
    assert_eq!(std::fs::read_to_string(&cfg).unwrap(), cfg_text);
    let file = d.join("file");
    std::fs::write(&file, "x").unwrap();
    refused_within(&["study", "--config", s(&cfg), "--out", s(&file)], "axcal: error:", "not a folder", Duration::from_secs(3));

    // report: the result inside the report folder
    let rep = d.join("rep");
    std::fs::create_dir_all(&rep).unwrap();
    let inside = rep.join("report.html");
    std::fs::copy(&res, &inside).unwrap();
    refused(&["report", "--result", s(&inside), "--out", s(&rep)], "axcal: error:", "is an input file");
    assert_eq!(std::fs::read(&inside).unwrap(), std::fs::read(&res).unwrap());
}

fn identify_example(d: &Path) -> PathBuf {
    let res = d.join("res.json");
    let (code, _, err) = run(&[
        "identify",
        "--robot",
        &fixture("example/robot.toml"),
        "--measurements",
        &fixture("example/measurements.csv"),
        "--out",
        s(&res),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    res
}

/// #25 item 1: `report` panicked (exit 101, io/svg.rs) when the result's
/// `parameter_names` and correlation matrix differ in size; every part of
/// the identifiability section is now checked where the result is read.
#[test]
fn report_of_an_inconsistent_identifiability_section_is_refused_at_its_line() {
    let d = tmp("report-id");
    let res = identify_example(&d);
    let text = std::fs::read_to_string(&res).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let id = &mut v["identifiability"];
    let mut fewer = id.clone();
    fewer["parameter_names"].as_array_mut().unwrap().truncate(3);
    let mut longer = id.clone();
    longer["correlation"][0].as_array_mut().unwrap().push(serde_json::json!(0.5));
    let mut big = id.clone();
    big["correlation"][1][0] = serde_json::json!(7.0);
    let mut neg = id.clone();
    neg["singular_values"][0] = serde_json::json!(-1.0);
    for (i, (edited, needle)) in [
        (fewer, "30 values for 3 parameter_names"),
        (longer, "correlation row 1 has 31 entries"),
        (big, "correlation holds 7"),
        (neg, "singular_values holds -1"),
    ]
    .into_iter()
    .enumerate()
    {
        let mut r = v.clone();
        r["identifiability"] = edited;
        let f = d.join(format!("r{i}.json"));
        std::fs::write(&f, serde_json::to_string_pretty(&r).unwrap()).unwrap();
        let (code, _, err) = run(&["report", "--result", s(&f), "--out", s(&d.join(format!("rep{i}")))]);
        assert_eq!(code, 2, "case {i}: {err}");
        let rest = err.strip_prefix(&format!("{}:", f.display())).unwrap_or_else(|| panic!("names the file: {err}"));
        assert!(rest.starts_with(|c: char| c.is_ascii_digit()), "names a line: {err}");
        assert!(err.contains(needle), "case {i} says '{needle}': {err}");
    }
}

/// A plan robot file with `n` targets on the flange (the fixture's three
/// replaced), and the line of the `k`-th `[[target]]` (1-based).
fn plan_robot_with_targets(n: usize, k: usize) -> (String, usize) {
    let base = std::fs::read_to_string(fixture("plan/robot.toml")).unwrap();
    let mut kept = String::new();
    let mut skip = false;
    for l in base.lines() {
        if l.starts_with('[') {
            skip = l == "[[target]]";
        }
        if !skip {
            kept.push_str(l);
            kept.push('\n');
        }
    }
    let mut line = 0;
    for t in 0..n {
        if t + 1 == k {
            line = kept.lines().count() + 2;
        }
        let a = t as f64 * 0.7;
        kept.push_str(&format!(
            "\n[[target]]\nname = \"T{t}\"\nposition = [{:.3}, {:.3}, {}]\nnormal = [0.0, 0.0, 1.0]\n",
            100.0 * a.cos(),
            100.0 * a.sin(),
            20 + t % 5 * 10
        ));
    }
    (kept, line)
}

/// #25 item 7: plan's time grew with the cube of the `[[target]]` count,
/// unbounded (100 targets 84 s and 343 MB in free mode): more than
/// limits::MAX_TARGETS (16) is refused at the first one too many, at once,
/// in the robot file and in `--targets`.
#[test]
fn plan_refuses_more_targets_than_its_limit_at_once() {
    let d = tmp("plan-targets");
    let (text, line) = plan_robot_with_targets(100, axcal::limits::MAX_TARGETS + 1);
    let robot = d.join("robot.toml");
    std::fs::write(&robot, &text).unwrap();
    let out = d.join("plan.csv");
    refused_within(
        &["plan", "--robot", s(&robot), "--out", s(&out), "--mode", "free"],
        &format!("{}:{line}: ", robot.display()),
        "more than 16 [[target]]",
        Duration::from_secs(3),
    );
    let targets = d.join("targets.toml");
    let only: String = (0..40).map(|t| format!("[[target]]\nname = \"T{t}\"\nposition = [{t}.0, 50.0, 60.0]\n\n")).collect();
    std::fs::write(&targets, only).unwrap();
    refused_within(
        &["plan", "--robot", &fixture("plan/robot.toml"), "--targets", s(&targets), "--out", s(&out)],
        &format!("{}:65: ", targets.display()),
        "more than 16 [[target]]",
        Duration::from_secs(3),
    );
    assert!(!out.exists());
}

/// #25 item 10: 1e308 and 4.9e-324 were echoed as 300-digit decimals (by
/// axcal's own messages and the TOML parser's), so the 400-character cut
/// removed the end of the message; `nominal = []` exited 2 without a line.
#[test]
fn extreme_numbers_are_echoed_short_and_messages_end_whole() {
    let d = tmp("short-numbers");
    let base = std::fs::read_to_string(fixture("plan/robot.toml")).unwrap();
    let out = d.join("plan.csv");
    let cases = [
        ("max_range = 20000.0", "max_range = -1e308", 11, "max_range = -1e308 must be a positive number"),
        ("sigma_range = 0.005", "sigma_range = 4.9e-324", 9, "5e-324"),
        ("joint = 1\n", "joint = 1e308\n", 15, "1e308"),
        ("joint = 1\n", "joint = -4.9e-324\n", 15, "-5e-324"),
    ];
    for (i, (from, to, line, needle)) in cases.iter().enumerate() {
        assert!(base.contains(from));
        let robot = d.join(format!("r{i}.toml"));
        std::fs::write(&robot, base.replacen(from, to, 1)).unwrap();
        let (code, _, err) = run(&["plan", "--robot", s(&robot), "--out", s(&out)]);
        assert_eq!(code, 2, "{err}");
        let err = err.trim_end();
        assert!(err.starts_with(&format!("{}:{line}: ", robot.display())), "{err}");
        assert!(err.contains(needle), "says '{needle}': {err}");
        assert!(!err.ends_with('…'), "cut: {err}");
        let longest = err.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0);
        assert!(longest <= 20, "a {longest}-digit number: {err}");
    }
    let ex = std::fs::read_to_string(fixture("example/robot.toml")).unwrap();
    let head: String = ex.lines().take_while(|l| !l.starts_with("[[nominal]]")).map(|l| format!("{l}\n")).collect();
    let robot = d.join("empty-nominal.toml");
    std::fs::write(&robot, format!("{head}nominal = []\n")).unwrap();
    let line = head.lines().count() + 1;
    refused(
        &["identify", "--robot", s(&robot), "--measurements", &fixture("example/measurements.csv"), "--out", s(&d.join("r.json"))],
        &format!("{}:{line}: ", robot.display()),
        "0 [[nominal]] rows for 6 joints",
    );
}

/// #25 item 6 on the subcommands added since (checked after rebasing):
/// `simulate --iso D/iso.csv --out-dir D` and `iso9283 evaluate --poses L
/// --out L` would write over an input; refused before any work.
#[test]
fn iso_outputs_that_are_inputs_are_refused() {
    let d = tmp("iso-out-in");
    let iso = d.join("iso.csv");
    let iso_text = "not read: refused first\n";
    std::fs::write(&iso, iso_text).unwrap();
    refused(
        &["simulate", "--robot", &fixture("example/robot.toml"), "--iso", s(&iso), "--repeatability", "0.01", "--out-dir", s(&d)],
        "axcal: error:",
        "is an input file",
    );
    assert_eq!(std::fs::read_to_string(&iso).unwrap(), iso_text);
    let log = d.join("log.csv");
    std::fs::write(&log, "pose,joint\n").unwrap();
    refused(
        &[
            "iso9283",
            "evaluate",
            "--robot",
            &fixture("example-readings/robot.toml"),
            "--measurements",
            &fixture("example-readings/validation.csv"),
            "--poses",
            s(&log),
            "--out",
            s(&log),
        ],
        "axcal: error:",
        "is an input file",
    );
    assert_eq!(std::fs::read_to_string(&log).unwrap(), "pose,joint\n");
}

/// The line of the first line of `path` starting with `prefix`.
fn line_starting(path: &Path, prefix: &str) -> usize {
    std::fs::read_to_string(path).unwrap().lines().position(|l| l.starts_with(prefix)).expect("the prefix is in the file") + 1
}

/// Whole-file messages found by a mutation loop (session 8), each now at
/// its line; each printed `FILE: problem` (or named a file that was not an
/// input) on the binary before: chain's refusal of a sweep whose fit ended
/// reversed (one y coordinate ten times too large), verify of a file
/// without joint readings, report of a verification in another length
/// unit, `simulate --plan` of a plan that is not sweeps, `study run` of a
/// spec whose robot text is broken (named the robot file of the machine
/// that planned it, not the spec) and of a round spec.
#[test]
fn refusals_found_by_the_mutation_loop_name_their_line() {
    let d = tmp("lines-s8");
    // chain: sweep 6's fit ends reversed; refused at the sweep's first line
    let meas = d.join("meas.csv");
    let text = std::fs::read_to_string(fixture("example/measurements.csv")).unwrap();
    let bad = text.replace("j6p019,6,S1,1008.046385909,1162.449463795,", "j6p019,6,S1,1008.046385909,11624.49463795,");
    assert_ne!(bad, text, "the fixture's row is there");
    std::fs::write(&meas, bad).unwrap();
    let robot = fixture("example/robot.toml");
    let res = d.join("res.json");
    let sweep6 = line_starting(&meas, "j6p000,");
    refused(
        &["identify", "--robot", &robot, "--measurements", s(&meas), "--out", s(&res), "--method", "chain"],
        &format!("{}:{sweep6}: ", meas.display()),
        "reversed axis",
    );
    // verify without readings: at the header
    let (code, _, err) =
        run(&["identify", "--robot", &robot, "--measurements", &fixture("example/measurements.csv"), "--out", s(&res), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let sweeps = fixture("example/measurements.csv");
    refused(&["verify", "--robot", &robot, "--result", s(&res), "--measurements", &sweeps], &format!("{sweeps}:2: "), "joint readings");
    // report of a verification in metres for a result in mm: at length_unit
    let (rr, vr) = (fixture("example-readings/robot.toml"), d.join("v.json"));
    let res_r = d.join("res-r.json");
    let (code, _, err) =
        run(&["identify", "--robot", &rr, "--measurements", &fixture("example-readings/measurements.csv"), "--out", s(&res_r), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&[
        "verify",
        "--robot",
        &rr,
        "--result",
        s(&res_r),
        "--measurements",
        &fixture("example-readings/validation.csv"),
        "--out",
        s(&vr),
    ]);
    assert_eq!(code, 0, "{err}");
    let v = std::fs::read_to_string(&vr).unwrap();
    let unit_line = v.lines().position(|l| l.contains("\"length_unit\"")).unwrap() + 1;
    std::fs::write(&vr, v.replacen("\"length_unit\": \"mm\"", "\"length_unit\": \"m\"", 1)).unwrap();
    refused(
        &["report", "--result", s(&res_r), "--verify", s(&vr), "--out", s(&d.join("rep"))],
        &format!("{}:{unit_line}: ", vr.display()),
        "verification is in \"m\"",
    );
    // simulate --plan of free poses without readings: at the first one
    let val = fixture("example-readings/validation.csv");
    refused(
        &["simulate", "--robot", &fixture("plan/robot.toml"), "--plan", &val, "--out-dir", s(&d.join("sim"))],
        &format!("{val}:3: "),
        "must be sweeps",
    );
    // study run: a spec whose robot text is broken names the spec's line
    let cfg = d.join("study.toml");
    std::fs::write(&cfg, "trials = 1\nrobot_file = \"robot.toml\"\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nposes = [4]\n")
        .unwrap();
    std::fs::copy(&rr, d.join("robot.toml")).unwrap();
    let specs = d.join("specs");
    let (code, _, err) = run(&["study", "plan", "--config", s(&cfg), "--shards", "1", "--out", s(&specs)]);
    assert_eq!(code, 0, "{err}");
    let spec = specs.join("shard-0-of-1.json");
    let st = std::fs::read_to_string(&spec).unwrap();
    let rt_line = st.lines().position(|l| l.contains("\"robot_text\"")).unwrap() + 1;
    let broken = st.replacen("length_unit = \\\"mm\\\"", "length_unit = \\\"furlong\\\"", 1);
    assert_ne!(broken, st, "the spec carries the robot's length_unit");
    std::fs::write(&spec, broken).unwrap();
    refused(&["study", "run", s(&spec), "--out", s(&d.join("run"))], &format!("{}:{rt_line}: robot_text", spec.display()), "furlong");
    // a round spec (it lists its blocks): at "blocks"
    let auto = d.join("auto.toml");
    std::fs::write(
        &auto,
        "trials = \"auto\"\ntolerance = \"1 significant digits\"\nmax_trials = 1000\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nposes = [4]\n",
    )
    .unwrap();
    let aspecs = d.join("aspecs");
    let (code, _, err) = run(&["study", "plan", "--config", s(&auto), "--shards", "1", "--out", s(&aspecs)]);
    assert_eq!(code, 0, "{err}");
    let aspec = aspecs.join("shard-0-of-1.json");
    let t = std::fs::read_to_string(&aspec).unwrap();
    let t = t.replacen("{\n", "{\n  \"blocks\": [[0, 0]],\n", 1);
    std::fs::write(&aspec, t).unwrap();
    refused(&["study", "run", s(&aspec), "--out", s(&d.join("arun"))], &format!("{}:2: ", aspec.display()), "one round");
}

/// Found by the mutation loop (session 8): `identify --drift 255` on the
/// 120 poses of example-readings ran past 120 s at 320 MB (a spline of 258
/// functions, 1,548 coefficients, on 720 coordinates); a given N is now
/// refused at once when a knot interval would hold fewer than 4 poses, and
/// the most it names is taken.
#[test]
fn drift_intervals_beyond_the_data_are_refused_at_once() {
    let d = tmp("drift-n");
    let out = d.join("r.json");
    let (rr, rm) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    let args = |n: &'static str| vec!["identify", "--robot", &rr, "--measurements", &rm, "--out", s(&out), "--quiet", "--drift", n];
    refused_within(
        &args("255"),
        "axcal: error: invalid option: --drift: too few poses for 255 knot intervals",
        "at most 30 intervals per segment",
        Duration::from_secs(10),
    );
    let (code, _, err) = run(&args("30"));
    assert_eq!(code, 0, "{err}");
}
