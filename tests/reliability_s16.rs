//! Regression tests of session 16 (issue #25): the leftovers of session
//! 15's review. Each test that guards a fix failed on main's binary before
//! it (said in its doc); `AXCAL_S16_BIN` runs them on another binary (to
//! show by hand that a test fails on an older one).

mod common;
use common::{fixture, TempDir};
use std::path::Path;
use std::time::Duration;

/// A run that has not ended after this is killed and fails its test.
const WATCHDOG: Duration = Duration::from_secs(120);

/// Runs the binary (this build's, or `AXCAL_S16_BIN`): exit status (None
/// when the watchdog killed it), stdout, stderr.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    common::run::run_bin("AXCAL_S16_BIN", WATCHDOG, args)
}

/// Exit 2 with one stderr line (warnings aside) beginning `begins` and
/// holding every one of `needles`, the message whole: the line.
fn refused(args: &[&str], begins: &str, needles: &[&str]) -> String {
    common::run::assert_refused("AXCAL_S16_BIN", WATCHDOG, args, begins, needles)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// `text` with its 1-based line `line` replaced by `f(line)`.
fn with_line(text: &str, line: usize, f: &dyn Fn(&str) -> String) -> String {
    text.lines().enumerate().map(|(i, l)| if i + 1 == line { f(l) } else { l.to_string() } + "\n").collect()
}

/// The 1-based line of the first line of `text` holding `needle` after line `after`.
fn line_of(text: &str, after: usize, needle: &str) -> usize {
    text.lines().enumerate().skip(after).find(|(_, l)| l.contains(needle)).map(|(i, _)| i + 1).unwrap_or_else(|| panic!("'{needle}'"))
}

/// Session 15's review: the URDF finiteness check refused `inf` or `nan`
/// in any of 28 attribute names anywhere in the file, though urdfdom (its
/// `boost::lexical_cast` readers) accepts `effort="inf"` and a `nan` in a
/// colour, and axcal reads neither: a valid URDF was refused. Now what
/// axcal reads is checked (a joint's origin, axis, and a revolute or
/// prismatic joint's limits), refused at its element's line; the rest is
/// read as urdfdom reads it, and `convert --update` copies it into its
/// output as it is (session 18: it refused it until then, which session
/// 17's review found). Failed on main's binary (`identify` refused
/// `effort="inf"` at the `<limit>` line; since 5f117df, `--update` refused
/// the colour's nan).
#[test]
fn a_urdf_is_checked_where_axcal_reads_it() {
    let d = TempDir::new(&format!("axcal-s16-urdf-{}", std::process::id()));
    let urdf = std::fs::read_to_string(fixture("ur5/ur5.urdf")).unwrap();
    let robot_text = std::fs::read_to_string(fixture("ur5/robot-urdf.toml")).unwrap();
    // a robot file per URDF of d, and data simulated from the fixture's
    let robot_of = |urdf_name: &str| -> String {
        let p = d.join(format!("robot-{urdf_name}.toml"));
        std::fs::write(&p, robot_text.replace("ur5.urdf", urdf_name)).unwrap();
        s(&p)
    };
    std::fs::write(d.join("good.urdf"), &urdf).unwrap();
    let good = robot_of("good.urdf");
    let sim = d.join("sim");
    let (code, _, err) =
        run(&["simulate", "--robot", &good, "--readings", "--poses", "6", "--targets", "1", "--validation", "3", "--out-dir", &s(&sim)]);
    assert_eq!(code, Some(0), "{err}");
    let meas = s(&sim.join("measurements.csv"));
    let res = s(&d.join("res.json"));
    let (code, _, err) = run(&["identify", "--robot", &good, "--measurements", &meas, "--out", &res, "--quiet"]);
    assert_eq!(code, Some(0), "{err}");

    // Not read by axcal: an effort and a velocity of "inf", a colour's nan,
    // a continuous-style infinite limit on a fixed joint. Read as urdfdom reads it.
    let lim = line_of(&urdf, 0, "<limit");
    let color = line_of(&urdf, 0, "<color");
    let fixed = line_of(&urdf, 0, "type=\"fixed\"");
    let unread =
        with_line(&urdf, lim, &|l| l.replace("effort=\"150.0\"", "effort=\"inf\"").replace("velocity=\"3.15\"", "velocity=\"Infinity\""));
    let unread = with_line(&unread, color, &|l| l.replace("0.7 1", "0.7 nan"));
    let unread = with_line(&unread, fixed, &|l| format!("{l}<limit lower=\"-inf\" upper=\"inf\" effort=\"0\" velocity=\"0\"/>"));
    std::fs::write(d.join("unread.urdf"), &unread).unwrap();
    let unread_robot = robot_of("unread.urdf");
    let res2 = s(&d.join("res2.json"));
    let (code, _, err) = run(&["identify", "--robot", &unread_robot, "--measurements", &meas, "--out", &res2, "--quiet"]);
    assert_eq!(code, Some(0), "a URDF urdfdom reads, with non-finite numbers only where axcal does not read: {err}");
    // the same fit as the fixture's URDF (the numbers that differ are not read)
    let fit = |p: &str| -> serde_json::Value {
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("provenance");
        v
    };
    assert_eq!(fit(&res), fit(&res2));
    // --update copies those numbers into its output as they are (session 17's
    // review: it refused them, though they are valid where they came from);
    // what it writes, the calibrated origins, is the fixture URDF's update
    let u = s(&d.join("unread.urdf"));
    let (out, out_good) = (d.join("out.urdf"), d.join("out-good.urdf"));
    let good_urdf = s(&d.join("good.urdf"));
    for (from, to) in [(&u, &out), (&good_urdf, &out_good)] {
        let (code, _, err) =
            run(&["convert", "--from", &res, "--robot", &good, "--to", "urdf", "--update", from, "--out", &s(to), "--tip", "tool0"]);
        assert_eq!(code, Some(0), "{err}");
    }
    let (updated, updated_good) = (std::fs::read_to_string(&out).unwrap(), std::fs::read_to_string(&out_good).unwrap());
    for (k, l) in unread.lines().enumerate() {
        if [lim, color, fixed].contains(&(k + 1)) {
            assert!(updated.contains(l.trim()), "line {} copied: {l}", k + 1);
        }
    }
    // every other line as the fixture's update writes it (the note naming the source aside)
    let differ: Vec<(&str, &str)> =
        updated.lines().zip(updated_good.lines()).filter(|(a, b)| a != b && !a.starts_with("<!-- updated by axcal")).collect();
    assert_eq!(differ.len(), 3, "only the three edited lines differ: {differ:?}");

    // Read by axcal: refused at the element's line (the robot file's URDF and --update's).
    let axis = line_of(&urdf, lim.saturating_sub(3), "<axis");
    let origin = line_of(&urdf, line_of(&urdf, 0, "shoulder_lift_joint"), "<origin");
    // (what, the line edited, the edit, the attribute named)
    type Case<'a> = (&'a str, usize, &'a dyn Fn(&str) -> String, &'a str);
    let cases: [Case; 4] = [
        ("lower", lim, &|l: &str| l.replace("lower=\"-6.283185307179586\"", "lower=\"-inf\""), "lower"),
        ("upper", lim, &|l: &str| l.replace("upper=\"6.283185307179586\"", "upper=\"1e999\""), "upper"),
        ("axis", axis, &|l: &str| l.replace("0 0 1", "0 nan 1"), "xyz"),
        ("origin", origin, &|l: &str| l.replace("rpy=\"1.5707963267948966 0 0\"", "rpy=\"inf 0 0\""), "rpy"),
    ];
    for (what, line, edit, attr) in cases {
        let name = format!("{what}.urdf");
        let p = d.join(&name);
        std::fs::write(&p, with_line(&urdf, line, edit)).unwrap();
        assert_ne!(std::fs::read_to_string(&p).unwrap(), urdf, "{what}: the edit applies");
        refused(
            &["identify", "--robot", &robot_of(&name), "--measurements", &meas, "--out", &res2, "--quiet"],
            &format!("{}:{line}: ", p.display()),
            &[attr, "not a finite number"],
        );
        refused(
            &["convert", "--from", &res, "--robot", &good, "--to", "urdf", "--update", &s(&p), "--out", &s(&out), "--tip", "tool0"],
            &format!("{}:{line}: ", p.display()),
            &[attr, "not a finite number"],
        );
    }
}

/// Session 15's review: an SA export joined to a joint log whose readings
/// are radians (`--poses`, no `--angle-unit`) was refused ("are they
/// radians? use `--angle-unit rad`") at the SA export's line, though the
/// SA file holds no reading: the joint log is now named, at the line of
/// the reading the message quotes (the largest). Failed on main's binary
/// (the SA export named).
#[test]
fn radian_readings_of_a_joint_log_name_the_log() {
    let log = fixture("import/joint_log_rad.csv");
    let text = std::fs::read_to_string(&log).unwrap();
    let d = TempDir::new(&format!("axcal-s16-angle-{}", std::process::id()));
    let args = [
        "identify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        &fixture("import/sa_export_m.txt"),
        "--length-unit",
        "m",
        "--poses",
        &log,
        "--out",
        &s(&d.join("r.json")),
        "--quiet",
    ];
    let msg = refused(&args, &format!("{log}:"), &["are they radians?", "--angle-unit rad"]);
    let line: usize = msg[log.len() + 1..].split(':').next().unwrap().parse().expect("a line");
    // the line holds a reading of the largest magnitude in the log (q1..q6: columns 2..)
    let largest =
        |l: &str| -> f64 { l.split(',').skip(2).filter_map(|v| v.trim().parse::<f64>().ok()).fold(0.0, |m: f64, v| m.max(v.abs())) };
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with('j')).collect();
    let most = rows.iter().map(|l| largest(l)).fold(0.0, f64::max);
    let at = text.lines().nth(line - 1).unwrap_or("");
    assert!(at.starts_with('j') && largest(at) == most, "line {line} ('{at}') holds the largest reading {most}: {msg}");
    // with the unit said, the same files are read
    let mut a = args.to_vec();
    a.extend(["--angle-unit", "rad"]);
    let (code, _, err) = run(&a);
    assert_eq!(code, Some(0), "{err}");
}

/// Session 15's review: the warning of a long study ("this study may fit
/// up to …", before the first trial past limits::STUDY_WARN_WORK fitted
/// poses) was printed by `study` but not by `study run`, which runs a
/// shard spec's trials as long. Now printed by both, the sharded one
/// saying the figure is the whole study's. Failed on main's binary (no
/// warning: the first line of stderr was the progress bar's or none).
#[test]
fn study_run_warns_of_a_long_study() {
    let d = TempDir::new(&format!("axcal-s16-run-{}", std::process::id()));
    let cfg = d.join("study.toml");
    // 1e6 trials of one fit of 4 poses a sweep on 6 joints, 2 validation
    // poses and the fixed cost of 30: 1e6 × (24 + 2 + 30) = 5.6e7 poses
    std::fs::write(
        &cfg,
        "seed = 3\ntrials = 1000000\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.01]\nposes = [4]\n",
    )
    .unwrap();
    for shards in [1, 2] {
        let specs = d.join(format!("specs{shards}"));
        let (code, _, err) = run(&["study", "plan", "--config", &s(&cfg), "--shards", &shards.to_string(), "--out", &s(&specs)]);
        assert_eq!(code, Some(0), "{err}");
        let spec = specs.join(format!("shard-0-of-{shards}.json"));
        let first = first_stderr_line(&["study", "run", &s(&spec), "--threads", "1", "--out", &s(&d.join("o"))]);
        let want = "axcal: warning: this study may fit up to 56000000 poses, about ";
        assert!(first.starts_with(want), "{shards} shard(s): '{first}'");
        assert_eq!(first.contains("the whole study"), shards > 1, "{first}");
    }
}

/// The first line the binary writes to standard error; the run is then
/// stopped (a study that would run for hours).
fn first_stderr_line(args: &[&str]) -> String {
    use std::time::Instant;
    let bin = std::env::var("AXCAL_S16_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_axcal").to_string());
    let mut child = std::process::Command::new(bin)
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let read = std::thread::spawn(move || {
        let mut first = String::new();
        let _ = std::io::BufRead::read_line(&mut err, &mut first);
        first
    });
    let t0 = Instant::now();
    while !read.is_finished() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    read.join().unwrap()
}

/// Session 15's review: `report` built the whole report (every section,
/// plot and table) before checking the plots' and tables' names against
/// its inputs, and read and checked every input first. The folder's files
/// the report may replace (report.html, *.svg, *.csv) are now checked
/// against the inputs (after resolving links, and hard links) before any
/// input is read: an input there is refused first, even beside an input
/// that is itself wrong. Failed on main's binary (the broken verification
/// file was named: the inputs were read before the output was checked).
#[test]
fn report_refuses_an_input_among_its_outputs_before_any_work() {
    let d = TempDir::new(&format!("axcal-s16-report-{}", std::process::id()));
    let res = d.join("res.json");
    let (code, _, err) = run(&[
        "identify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        &fixture("example-readings/measurements.csv"),
        "--out",
        &s(&res),
        "--quiet",
    ]);
    assert_eq!(code, Some(0), "{err}");
    let o = d.join("o");
    std::fs::create_dir_all(&o).unwrap();
    let broken = d.join("verify.json");
    std::fs::write(&broken, "{ \"points\": [1, \n").unwrap();
    let snapshot = |dir: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap())
            .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap_or_default()))
            .collect();
        v.sort();
        v
    };
    let refuse = |args: &[&str], input: &Path| {
        let before = snapshot(&o);
        let msg = refused(args, "axcal: error: invalid option: ", &["is an input file", &s(input)]);
        assert_eq!(snapshot(&o), before, "the folder unchanged: {msg}");
    };
    // the result under a plot's name, beside a verification file that is not JSON
    let plot = o.join("correlation.svg");
    std::fs::copy(&res, &plot).unwrap();
    refuse(&["report", "--result", &s(&plot), "--verify", &s(&broken), "--out", &s(&o)], &plot);
    std::fs::remove_file(&plot).unwrap();
    // a hard link to the result under a table's name
    let table = o.join("axes.csv");
    std::fs::hard_link(&res, &table).unwrap();
    refuse(&["report", "--result", &s(&res), "--verify", &s(&broken), "--out", &s(&o)], &res);
    std::fs::remove_file(&table).unwrap();
    // through a link to the folder
    let link = d.join("o-link");
    std::os::unix::fs::symlink(&o, &link).unwrap();
    std::fs::copy(&res, o.join("report.html")).unwrap();
    refuse(&["report", "--result", &s(&link.join("report.html")), "--out", &s(&o)], &link.join("report.html"));
    std::fs::remove_file(o.join("report.html")).unwrap();
    // an input in the folder under a name the report never writes: read, kept
    let kept = o.join("result.json");
    std::fs::copy(&res, &kept).unwrap();
    let (code, _, err) = run(&["report", "--result", &s(&kept), "--out", &s(&o)]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(std::fs::read(&kept).unwrap(), std::fs::read(&res).unwrap());
    assert!(o.join("report.html").is_file());
}

/// Session 15's review: a `[[nominal]]` length of 1.5e5 mm (150 m: within
/// the nominal reach limit, limits::MAX_REACH_MM) made the measurements'
/// span look too small for the reach, and the measurement file was blamed
/// ("is the file in metres?"), though in metres its points would span
/// 1.4 km, wider than any tracker measures: neither unit explains the
/// span, the reach is what is wrong. The robot file is now named, at its
/// longest row; a file in metres read as millimetres is still named as
/// before. Failed on main's binary (the measurement file named).
#[test]
fn a_reach_no_unit_explains_names_the_robot_file() {
    let d = TempDir::new(&format!("axcal-s16-reach-{}", std::process::id()));
    let text = std::fs::read_to_string(fixture("ur5/robot.toml")).unwrap();
    let sim = d.join("sim");
    let (code, _, err) = run(&[
        "simulate",
        "--robot",
        &fixture("ur5/robot.toml"),
        "--poses",
        "6",
        "--targets",
        "1",
        "--validation",
        "3",
        "--out-dir",
        &s(&sim),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let meas = s(&sim.join("measurements.csv"));
    // row 2's a = -425 mm made -1.5e5
    let row2 = text.lines().enumerate().filter(|(_, l)| l.trim() == "[[nominal]]").nth(1).map(|(i, _)| i + 1).unwrap();
    let a_line = text.lines().enumerate().skip(row2).find(|(_, l)| l.starts_with("a = ")).map(|(i, _)| i + 1).unwrap();
    let robot = d.join("robot.toml");
    std::fs::write(&robot, with_line(&text, a_line, &|l| l.replace("-425", "-1.5e5"))).unwrap();
    assert_ne!(std::fs::read_to_string(&robot).unwrap(), text);
    let r = s(&robot);
    let out = s(&d.join("r.json"));
    refused(
        &["identify", "--robot", &r, "--measurements", &meas, "--out", &out, "--quiet"],
        &format!("{r}:{row2}: [[nominal]] row 2: "),
        &["nominal reach", "no length unit of theirs explains it", "beyond any tracker's range", &meas],
    );
    // the fixture's robot and the points in metres read as millimetres: the points named
    let csv = std::fs::read_to_string(&meas).unwrap();
    let head = csv.lines().find(|l| !l.starts_with('#')).unwrap();
    let cols: Vec<&str> = head.split(',').collect();
    let xyz: Vec<usize> = ["x", "y", "z"].iter().map(|c| cols.iter().position(|h| h == c).unwrap()).collect();
    let metres: String = csv
        .lines()
        .map(|l| {
            if l.starts_with('#') || l == head {
                return l.to_string() + "\n";
            }
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            for &k in &xyz {
                f[k] = format!("{}", f[k].parse::<f64>().unwrap() / 1000.0);
            }
            f.join(",") + "\n"
        })
        .collect();
    let m = d.join("metres.csv");
    std::fs::write(&m, metres).unwrap();
    refused(
        &["identify", "--robot", &fixture("ur5/robot.toml"), "--measurements", &s(&m), "--out", &out, "--quiet"],
        &format!("{}:", m.display()),
        &["is the file in metres? use `--length-unit m`"],
    );
}
