//! Regression tests for issue #25 (reliability, second pass), items 1-7
//! and 10: each ran through the real binary, each failing before its fix
//! (a panic, an exit 0 on a bad file, a replaced input, a message without
//! its line, or a run that went on for minutes).

mod common;
use common::fixture;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("axcal-rel25-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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
