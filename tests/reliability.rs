//! Regression tests for issue #11: every numbered defect, run through the
//! real binary on the shipped fixtures or files derived from them.

mod common;
use common::{axcal, fixture};
#[path = "common/result_axes.rs"]
mod result_axes;
use result_axes::{assert_axes_near, axes_of, json};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-rel-{}-{name}", std::process::id()))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = axcal(args);
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Exit 2 with exactly one stderr line that begins with `prefix` and contains `needle`.
fn refused(args: &[&str], prefix: &str, needle: &str) {
    let (code, _, err) = run(args);
    assert_eq!(code, 2, "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with(prefix), "starts with {prefix}: {err}");
    assert!(err.contains(needle), "says '{needle}': {err}");
}

/// Every row's measurement text with a `sigma` column of `sigma`.
fn with_sigma(meas: &str, sigma: &str) -> String {
    let mut out = String::new();
    for (i, l) in meas.lines().enumerate() {
        if l.starts_with('#') {
            out.push_str(l);
        } else if i <= 1 && l.starts_with("pose") {
            out.push_str(&format!("{l},sigma"));
        } else {
            out.push_str(&format!("{l},{sigma}"));
        }
        out.push('\n');
    }
    out
}

fn identify(robot: &str, meas: &Path, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut a = vec!["identify", "--robot", robot, "--measurements", meas.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    a.extend_from_slice(extra);
    run(&a)
}

/// #1: a tiny σ (1e-308 per row, 1e-320 in [tracker]) hung LM: now refused
/// at the row, and a σ at the floor finishes (refused: residuals 10⁷× it).
#[test]
fn tiny_sigma_is_refused_not_a_hang() {
    let d = tmp("sigma");
    let robot = fixture("example-readings/robot.toml");
    let text = std::fs::read_to_string(fixture("example-readings/measurements.csv")).unwrap();
    let m = d.join("m.csv");
    std::fs::write(&m, with_sigma(&text, "1e-308")).unwrap();
    let t0 = std::time::Instant::now();
    let (code, _, err) = identify(&robot, &m, &d.join("o.json"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("m.csv:3:") && err.contains("sigma") && err.contains("1e-308"), "{err}");
    std::fs::write(&m, with_sigma(&text, "1e-9")).unwrap();
    let (code, _, err) = identify(&robot, &m, &d.join("o.json"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("x the noise model") && err.starts_with(m.to_str().unwrap()), "{err}");
    assert!(t0.elapsed().as_secs() < 20, "no hang");
    let r = d.join("r.toml");
    std::fs::write(&r, "joints = [\"R\"]\n[tracker]\nsigma_range = 1e-320\nsigma_angle_urad = 2\n").unwrap();
    refused(
        &["identify", "--robot", r.to_str().unwrap(), "--measurements", &m.to_string_lossy(), "--out", "x.json"],
        &format!("{}:3:", r.display()),
        "sigma_range",
    );
}

/// #2: coincident targets (simulate --target-distance 0), with and without
/// readings, chain and circle: named, never a small σ on a reversed axis.
#[test]
fn coincident_targets_are_named() {
    for readings in [false, true] {
        let d = tmp(&format!("coinc-{readings}"));
        let mut a = vec![
            "simulate",
            "--preset",
            "industrial6",
            "--out-dir",
            d.to_str().unwrap(),
            "--targets",
            "3",
            "--target-distance",
            "0",
            "--noise",
            "0.02",
        ];
        if readings {
            a.push("--readings");
        }
        assert_eq!(run(&a).0, 0);
        for method in ["chain", "circle"] {
            let m = d.join("measurements.csv");
            let (code, _, err) = identify(&d.join("robot.toml").to_string_lossy(), &m, &d.join("o.json"), &["--method", method]);
            assert_eq!(code, 2, "{err}");
            assert!(err.starts_with(&format!("{}:", m.display())) && err.contains("apart") && err.contains("'S1'"), "{err}");
        }
    }
}

/// #3 and #8: non-finite and out-of-range numbers in files and options.
#[test]
fn extreme_numbers_are_refused_where_they_enter() {
    let d = tmp("extreme");
    let robot = fixture("example/robot.toml");
    let text = std::fs::read_to_string(fixture("example/measurements.csv")).unwrap();
    let m = d.join("m.csv");
    let big = text.replacen("1047.075032086", "1e100", 1);
    std::fs::write(&m, big).unwrap();
    refused(
        &["identify", "--robot", &robot, "--measurements", m.to_str().unwrap(), "--out", "x.json"],
        &format!("{}:3:", m.display()),
        "1e100",
    );
    let r = d.join("r.toml");
    let rt = std::fs::read_to_string(&robot).unwrap();
    std::fs::write(&r, rt.replacen("d = 445", "d = 1e300", 1)).unwrap();
    refused(
        &["identify", "--robot", r.to_str().unwrap(), "--measurements", &fixture("example/measurements.csv"), "--out", "x.json"],
        &format!("{}:6:", r.display()),
        "d is 1e300",
    );
    std::fs::write(&r, format!("{rt}\n[[coupling]]\njoint = 3\nwith = 2\nfactor = 1e308\n")).unwrap();
    refused(
        &["identify", "--robot", r.to_str().unwrap(), "--measurements", &fixture("example/measurements.csv"), "--out", "x.json"],
        &format!("{}:", r.display()),
        "factor",
    );
    for (opt, v) in [
        ("--noise", "nan"),
        ("--noise", "inf"),
        ("--target-distance", "nan"),
        ("--range-deg", "inf"),
        ("--range-deg", "0"),
        ("--tracker-range", "nan"),
    ] {
        let mut a = vec!["simulate", "--preset", "scara", "--out-dir", d.to_str().unwrap(), opt, v];
        if opt == "--tracker-range" {
            a.extend(["--tracker-angle-urad", "2"]);
        }
        let (code, _, err) = run(&a);
        assert_eq!(code, 2, "{opt} {v}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
    for v in ["90", "NaN", "0", "-1"] {
        let (code, _, err) = run(&["convert", "--from", &fixture("example/truth.json"), "--to", "dh", "--parallel-deg", v]);
        assert_eq!(code, 2, "--parallel-deg {v}: {err}");
        let (code, _, err) = identify(&robot, Path::new(&fixture("example/measurements.csv")), &d.join("o.json"), &["--parallel-deg", v]);
        assert_eq!(code, 2, "{err}");
    }
    // a result's axis point of 1e308
    let res = d.join("r.json");
    let t = std::fs::read_to_string(fixture("example/truth.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&t).unwrap();
    v["axes"][1]["point"][0] = serde_json::json!(1e308);
    std::fs::write(&res, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    refused(&["convert", "--from", res.to_str().unwrap(), "--to", "dh", "--format", "csv"], &format!("{}:", res.display()), "axis 2 point");
    // a result length unit other than m/mm
    std::fs::write(&res, t.replacen("\"length_unit\": \"mm\"", "\"length_unit\": \"cm\"", 1)).unwrap();
    refused(&["convert", "--from", res.to_str().unwrap(), "--to", "dh"], &format!("{}:", res.display()), "length_unit 'cm'");
}

/// #4: a robot file whose joint count differs from the result's, at every
/// entry point that reads both; convert on perpendicular axes at 89.9°.
#[test]
fn robot_result_mismatch_is_refused() {
    let d = tmp("mismatch");
    let r = d.join("r.toml");
    std::fs::write(&r, "joints = [\"R\", \"R\", \"R\"]\n[[nominal]]\ntheta = 0\nd = 1\na = 0\nalpha = 90\n[[nominal]]\ntheta = 0\nd = 0\na = 1\nalpha = 0\n[[nominal]]\ntheta = 0\nd = 0\na = 1\nalpha = 0\n").unwrap();
    let res = fixture("example-readings/truth.json");
    let rs = r.to_str().unwrap();
    refused(
        &["verify", "--robot", rs, "--result", &res, "--measurements", &fixture("example-readings/validation.csv")],
        &format!("{rs}:1:"),
        "3 joints but the result",
    );
    let t = d.join("t.csv");
    std::fs::write(&t, "id,target,x,y,z\na,S1,1,2,3\n").unwrap();
    refused(
        &["compensate", "--robot", rs, "--result", &res, "--targets", t.to_str().unwrap()],
        &format!("{rs}:1:"),
        "3 joints but the result",
    );
    refused(&["convert", "--from", &res, "--to", "urdf", "--robot", rs], &format!("{rs}:1:"), "3 joints but the result");
    // found by tests/fuzz.rs: a joint kind that differs (R in the result,
    // P here) was refused without a line; now at the `joints` line
    let rt = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let line = rt.lines().position(|l| l.starts_with("joints")).unwrap() + 1;
    std::fs::write(&r, rt.replacen("\"R\", \"R\", \"R\", \"R\", \"R\", \"R\"", "\"R\", \"R\", \"R\", \"R\", \"P\", \"R\"", 1)).unwrap();
    refused(
        &["compensate", "--robot", rs, "--result", &res, "--targets", t.to_str().unwrap()],
        &format!("{rs}:{line}:"),
        "joint 5 is P here but R",
    );
    let (code, out, err) = run(&["convert", "--from", &res, "--to", "dh", "--parallel-deg", "89.9"]);
    assert!(code == 0 || code == 2, "{err}");
    assert!(!out.contains("NaN") && !out.contains("inf"), "{out}");
}

/// #5: bounded memory: a file beyond the limit fails at once, naming it; a
/// line longer than the limit names its line.
#[test]
fn oversized_inputs_fail_fast() {
    let d = tmp("big");
    let r = d.join("r.toml");
    let f = std::fs::File::create(&r).unwrap();
    f.set_len(axcal::io::MAX_TOML_BYTES + 1).unwrap(); // sparse: no disk
    let t0 = std::time::Instant::now();
    refused(
        &["identify", "--robot", r.to_str().unwrap(), "--measurements", "m.csv", "--out", "x.json"],
        r.to_str().unwrap(),
        "larger than",
    );
    assert!(t0.elapsed().as_secs_f64() < 5.0);
    let m = d.join("m.csv");
    std::fs::write(&m, format!("pose,joint,target,x,y,z\n{}\n", "x".repeat(axcal::io::MAX_LINE_BYTES + 1))).unwrap();
    refused(
        &["identify", "--robot", &fixture("example/robot.toml"), "--measurements", m.to_str().unwrap(), "--out", "x.json"],
        &format!("{}:2:", m.display()),
        "longer than",
    );
    refused(
        &["identify", "--robot", &d.join("absent.toml").to_string_lossy(), "--measurements", "m.csv", "--out", "x.json"],
        &d.join("absent.toml").to_string_lossy(),
        "no such file",
    );
}

/// #6: --out must be a regular file or absent; never an input.
#[test]
fn out_paths_are_checked() {
    let d = tmp("out");
    let from = fixture("example/truth.json");
    let conv = |out: &Path| run(&["convert", "--from", &from, "--to", "dh", "--out", out.to_str().unwrap()]);
    let dir = d.join("sub");
    std::fs::create_dir(&dir).unwrap();
    assert_eq!(conv(&dir).0, 2);
    assert_eq!(conv(Path::new(&format!("{}/", d.join("new").display()))).0, 2);
    let target = d.join("target.md");
    std::fs::write(&target, "keep").unwrap();
    #[cfg(unix)]
    {
        let link = d.join("link.md");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        assert_eq!(conv(&link).0, 2);
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        let fifo = d.join("fifo");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        assert_eq!(conv(&fifo).0, 2);
    }
    let ro = d.join("ro.md");
    std::fs::write(&ro, "keep").unwrap();
    let mut p = std::fs::metadata(&ro).unwrap().permissions();
    p.set_readonly(true);
    std::fs::set_permissions(&ro, p).unwrap();
    assert_eq!(conv(&ro).0, 2);
    assert_eq!(std::fs::read_to_string(&ro).unwrap(), "keep");
    assert_eq!(conv(&d.join("ok.md")).0, 0);
    // report --result rep/report.html --out rep: its own input
    let rep = d.join("rep");
    std::fs::create_dir(&rep).unwrap();
    std::fs::copy(&from, rep.join("report.html")).unwrap();
    let before = std::fs::read(rep.join("report.html")).unwrap();
    let (code, _, err) = run(&["report", "--result", &rep.join("report.html").to_string_lossy(), "--out", rep.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is an input file"), "{err}");
    assert_eq!(std::fs::read(rep.join("report.html")).unwrap(), before);
    // `-`: result to standard output, nothing else on it
    let (code, out, err) =
        run(&["identify", "--robot", &fixture("example/robot.toml"), "--measurements", &fixture("example/measurements.csv"), "--out", "-"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("stdout is the result JSON");
    assert_eq!(v["axes"].as_array().unwrap().len(), 6);
}

/// Measurements from standard input (`-`).
#[test]
fn measurements_from_stdin() {
    use std::io::Write;
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_axcal"))
        .args(["identify", "--robot", &fixture("example/robot.toml"), "--measurements", "-", "--out", "-", "--quiet"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    c.stdin.take().unwrap().write_all(&std::fs::read(fixture("example/measurements.csv")).unwrap()).unwrap();
    let o = c.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["method"], "chain");
}

/// #7: messages carry FILE:LINE, one line, fields cut; a header after a
/// leading comment is reported at its real line.
#[test]
fn messages_are_one_located_line() {
    let d = tmp("msg");
    let robot = fixture("example/robot.toml");
    let m = d.join("m.csv");
    let r = robot.as_str();
    let ms = m.to_str().unwrap();
    // a quoted field with a newline, and a 1,000,000-character field
    std::fs::write(&m, "pose,joint,target,x,y,z\na0,1,S1,\"1\n2\",0,0\n").unwrap();
    refused(&["identify", "--robot", r, "--measurements", ms, "--out", "x.json"], &format!("{ms}:2:"), "column 'x'");
    std::fs::write(&m, format!("pose,joint,target,x,y,z\na0,1,S1,{},0,0\n", "7".repeat(60_000))).unwrap();
    let (code, _, err) = run(&["identify", "--robot", r, "--measurements", ms, "--out", "x.json"]);
    assert_eq!(code, 2);
    assert!(err.len() < 600, "cut: {} bytes", err.len());
    // the header after a comment line, and a missing column there
    std::fs::write(&m, "# exported\npose,joint,target,x,y\na0,1,S1,1,2\n").unwrap();
    refused(&["identify", "--robot", r, "--measurements", ms, "--out", "x.json"], &format!("{ms}:2:"), "missing column 'z'");
    // dataset rules with their lines: a joint without a sweep (header line), a still sweep
    let text = std::fs::read_to_string(fixture("example/measurements.csv")).unwrap();
    let no6: String = text.lines().filter(|l| !l.starts_with("j6")).map(|l| format!("{l}\n")).collect();
    std::fs::write(&m, no6).unwrap();
    refused(&["identify", "--robot", r, "--measurements", ms, "--out", "x.json"], &format!("{ms}:2:"), "joint 6 has no sweep");
    // compensate: a column named twice
    let t = d.join("t.csv");
    std::fs::write(&t, "id,target,x,y,z,x\na,S1,1,2,3,4\n").unwrap();
    let res = fixture("example-readings/truth.json");
    refused(
        &["compensate", "--robot", &fixture("example-readings/robot.toml"), "--result", &res, "--targets", t.to_str().unwrap()],
        &format!("{}:1:", t.display()),
        "appears twice",
    );
}

/// #8: verify predicts free poses (joint 0, readings) without [[nominal]].
#[test]
fn verify_accepts_free_poses_without_nominal() {
    let d = tmp("free");
    let rt = std::fs::read_to_string(fixture("example-readings/robot.toml")).unwrap();
    let cut = rt.find("[[nominal]]").unwrap_or(rt.len());
    let r = d.join("r.toml");
    std::fs::write(&r, &rt[..cut]).unwrap();
    let (code, out, err) = run(&[
        "verify",
        "--robot",
        r.to_str().unwrap(),
        "--result",
        &fixture("example-readings/truth.json"),
        "--measurements",
        &fixture("example-readings/validation.csv"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("after"), "{out}");
}

/// Found by tests/fuzz.rs: without readings a target missing from every
/// sweep's first (home) pose was refused with the file but no line; now at
/// the target's first row.
#[test]
fn target_never_at_home_is_located() {
    let d = tmp("home");
    let text = std::fs::read_to_string(fixture("example/measurements.csv")).unwrap();
    // rename S2 to S3 on every pose but the sweeps' first (p000): S3 is never at home
    let mut first = None;
    let out: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if l.contains(",S2,") && !l.split(',').next().unwrap().ends_with("p000") {
                first.get_or_insert(i + 1);
                format!("{}\n", l.replace(",S2,", ",S3,"))
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let m = d.join("m.csv");
    std::fs::write(&m, out).unwrap();
    let ms = m.to_str().unwrap();
    refused(
        &["identify", "--robot", &fixture("example/robot.toml"), "--measurements", ms, "--out", d.join("o.json").to_str().unwrap()],
        &format!("{ms}:{}:", first.unwrap()),
        "target 'S3' is seen at no sweep's first (home) pose",
    );
}

/// Found by tests/fuzz.rs: compensate with a robot file that has no
/// [[nominal]] blamed the result ("holds no nominal registration"); now it
/// names the robot file.
#[test]
fn compensate_without_nominal_names_the_robot() {
    let d = tmp("compnom");
    let res = d.join("r.json");
    let o = common::identify_example(&res, &["--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rt = std::fs::read_to_string(fixture("example/robot.toml")).unwrap();
    let r = d.join("r.toml");
    std::fs::write(&r, &rt[..rt.find("[[nominal]]").unwrap()]).unwrap();
    let t = d.join("t.csv");
    std::fs::write(&t, "id,target,x,y,z\nA,S1,700,100,900\n").unwrap();
    let rs = r.to_str().unwrap();
    refused(
        &["compensate", "--robot", rs, "--result", res.to_str().unwrap(), "--targets", t.to_str().unwrap()],
        &format!("{rs}: "),
        "no [[nominal]] model",
    );
}

/// Found by tests/fuzz.rs: with readings, a column q4 of zeros (joint 4's
/// sweep moves the targets while its reading stays put) reached the finite
/// guard ("condition_number is not a finite number", no line); now refused
/// at the sweep's second pose.
#[test]
fn sweep_whose_reading_never_changes_is_refused() {
    let d = tmp("still-q");
    let text = std::fs::read_to_string(fixture("example-readings/measurements.csv")).unwrap();
    let mut second = None;
    let mut poses = Vec::new();
    let out: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<&str> = l.split(',').collect();
            if l.starts_with('#') || l.starts_with("pose") {
                return format!("{l}\n");
            }
            if f[1] == "4" && !poses.contains(&f[0].to_owned()) {
                poses.push(f[0].to_owned());
                if poses.len() == 2 {
                    second = Some(i + 1);
                }
            }
            f[9] = "0";
            format!("{}\n", f.join(","))
        })
        .collect();
    let m = d.join("m.csv");
    std::fs::write(&m, out).unwrap();
    let ms = m.to_str().unwrap();
    refused(
        &[
            "identify",
            "--robot",
            &fixture("example-readings/robot.toml"),
            "--measurements",
            ms,
            "--out",
            d.join("o.json").to_str().unwrap(),
        ],
        &format!("{ms}:{}:", second.unwrap()),
        "the reading q4 is the same in every pose",
    );
}

/// `axcal identify … | head -1`: a reader that closes standard output is no
/// panic (was exit 101, "failed printing to stdout"): the run finishes, its
/// files are written whole, nothing on stderr, exit 0 (cli::out says why).
#[test]
fn closed_stdout_is_a_quiet_exit_0() {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let d = tmp("epipe");
    let res = d.join("r.json");
    let (r, m) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    let spawn =
        |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_axcal")).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let finish = |mut c: std::process::Child, what: &str| {
        let o = c.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(&mut c.stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(o.code(), Some(0), "{what}: {err}");
        assert!(err.is_empty(), "{what}: quiet: {err}");
    };
    // the reader closes before the summary is printed
    let mut c = spawn(&["identify", "--robot", &r, "--measurements", &m, "--out", res.to_str().unwrap()]);
    drop(c.stdout.take());
    finish(c, "identify");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&res).unwrap()).unwrap();
    assert_eq!(v["axes"].as_array().map(Vec::len), Some(6), "the result is written whole");
    // `| head -1` on output larger than a pipe's buffer (64 KiB): the writer
    // is still writing when the reader goes, whatever the timing
    for args in [
        vec!["convert", "--from", res.to_str().unwrap(), "--to", "json"],
        vec!["identify", "--robot", &r, "--measurements", &m, "--out", "-"],
    ] {
        let mut c = spawn(&args);
        let mut first = String::new();
        std::io::BufReader::new(c.stdout.take().unwrap()).read_line(&mut first).unwrap();
        assert_eq!(first.trim(), "{", "{args:?}");
        finish(c, args[0]);
    }
}

/// #25 item 8: a failed write to standard error was a panic (exit 101,
/// "failed printing to stderr") with `2>/dev/full` always and with
/// `2>&1 | head -c 120` when head had gone. Now the text is dropped and the
/// run exits with the status it would have had (README: 0 done, 2 bad
/// input), its files written: a warning of a finished run, a located input
/// error, a usage error, each to a full device and to a closed pipe.
#[test]
fn failed_stderr_write_is_quiet_with_the_runs_own_status() {
    use std::process::{Command, Stdio};
    let d = tmp("stderr");
    let res = d.join("r.json");
    let (r, m) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    let bad = d.join("bad.csv");
    let text = std::fs::read_to_string(&m).unwrap();
    std::fs::write(&bad, text.replacen(",0", ",zz", 1)).unwrap();
    let res_s = res.to_str().unwrap();
    let cases: [(&[&str], i32); 3] = [
        // --method circle on readings always warns (uncertainties per sweep)
        (&["identify", "--robot", &r, "--measurements", &m, "--out", res_s, "--method", "circle", "--quiet"], 0),
        (&["identify", "--robot", &r, "--measurements", bad.to_str().unwrap(), "--out", res_s, "--quiet"], 2),
        (&["identify", "--no-such-option"], 2),
    ];
    // the case's stderr text when it can be written (so each case does write there)
    for (args, code) in cases {
        let o = axcal(args);
        assert_eq!(o.status.code(), Some(code), "{args:?}");
        assert!(!o.stderr.is_empty(), "{args:?} writes to stderr");
    }
    let full = Path::new("/dev/full");
    for (args, code) in cases {
        let _ = std::fs::remove_file(&res);
        if full.exists() {
            let f = std::fs::OpenOptions::new().write(true).open(full).unwrap();
            let o = Command::new(env!("CARGO_BIN_EXE_axcal")).args(args).stdout(Stdio::null()).stderr(f).output().unwrap();
            assert_eq!(o.status.code(), Some(code), "2>/dev/full {args:?}");
            if code == 0 {
                assert!(res.exists(), "the result is written");
            }
        } else {
            println!("skipped 2>/dev/full: /dev/full is absent on this system");
        }
        // a reader that has gone before the first write: every write is EPIPE
        let mut c = Command::new(env!("CARGO_BIN_EXE_axcal")).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        drop(c.stderr.take());
        let mut out = Vec::new();
        std::io::Read::read_to_end(&mut c.stdout.take().unwrap(), &mut out).unwrap();
        assert_eq!(c.wait().unwrap().code(), Some(code), "closed stderr {args:?}");
    }
    // `2>&1 | head -c 120` through a shell, as reported
    {
        let cmd = format!(
            "set -o pipefail 2>/dev/null; '{}' identify --robot '{r}' --measurements '{}' --out '{res_s}' --method circle 2>&1 | head -c 120 >/dev/null; echo \"${{PIPESTATUS[0]:-}}\"",
            env!("CARGO_BIN_EXE_axcal"),
            m
        );
        for _ in 0..5 {
            let Ok(o) = Command::new("bash").arg("-c").arg(&cmd).output() else {
                println!("skipped `2>&1 | head -c 120`: no bash to run the pipeline");
                break;
            };
            let st = String::from_utf8_lossy(&o.stdout);
            assert_eq!(st.trim(), "0", "2>&1 | head -c 120: exit {st}");
        }
    }
}

/// #25 item 9: one coordinate 5 m off (row 50 of each example) made
/// closed-form (no readings) and circle (readings) refuse the file, blaming
/// sweep 4 or 6 as "too short for" 17-100 mm of noise: the bad point was
/// averaged into its target for every sweep (circle) or never rejected
/// (closed-form), and the residuals' RMS set the noise estimate. Now every
/// method exits 0 with that point, and only it, listed as the outlier, and
/// residuals within 5 % of the clean file's.
#[test]
fn one_gross_coordinate_is_an_outlier_for_every_method() {
    let d = tmp("gross");
    for fx in ["example", "example-readings"] {
        let (r, m) = (fixture(&format!("{fx}/robot.toml")), fixture(&format!("{fx}/measurements.csv")));
        let text = std::fs::read_to_string(&m).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let mut f: Vec<String> = lines[50].split(',').map(String::from).collect();
        let (pose, target) = (f[0].clone(), f[2].clone());
        f[3] = format!("{}", f[3].parse::<f64>().unwrap() + 5000.0);
        lines[50] = f.join(",");
        let bad = d.join(format!("{fx}.csv"));
        std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
        for method in ["chain", "circle", "closed-form"] {
            let clean = d.join("clean.json");
            let (code, _, err) = identify(&r, Path::new(&m), &clean, &["--method", method]);
            assert_eq!(code, 0, "{fx} {method} clean: {err}");
            let out = d.join("o.json");
            let (code, _, err) = identify(&r, &bad, &out, &["--method", method]);
            assert_eq!(code, 0, "{fx} {method} with one point 5 m off: {err}");
            let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
            let c: serde_json::Value = serde_json::from_slice(&std::fs::read(&clean).unwrap()).unwrap();
            let outl = v["residuals"]["outlier_points"].as_array().unwrap();
            assert_eq!(outl.len(), 1, "{fx} {method}: {outl:?}");
            assert_eq!(
                outl[0].to_string().matches(&pose).count() + outl[0].to_string().matches(&target).count(),
                2,
                "{fx} {method}: {outl:?}"
            );
            let (rb, rc) = (v["residuals"]["rms"].as_f64().unwrap(), c["residuals"]["rms"].as_f64().unwrap());
            assert!((rb - rc).abs() <= 0.05 * rc, "{fx} {method}: rms {rb} vs clean {rc}");
        }
    }
}

/// #2 (0.01° sweeps): a sweep too short for its noise gave an axis off by
/// 1.4 rad with σ 46 µrad (circle), 698 µrad (chain); now refused at the
/// sweep's line for every method, with and without readings. The chords of
/// a 0.01° sweep (≤ 0.26 mm at the industrial6's reach) are under 13 σ and
/// joint 6's (targets ~100 mm from it: 0.017 mm) under 1 σ of 0.02 mm.
#[test]
fn sweep_too_short_for_its_noise_is_refused() {
    let d = tmp("short");
    for readings in [false, true] {
        let mut a = vec![
            "simulate",
            "--preset",
            "industrial6",
            "--out-dir",
            d.to_str().unwrap(),
            "--range-deg",
            "0.01",
            "--noise",
            "0.02",
            "--seed",
            "2",
        ];
        if readings {
            a.push("--readings");
        }
        let (code, _, err) = run(&a);
        assert_eq!(code, 0, "{err}");
        let ms = d.join("measurements.csv");
        let ms = ms.to_str().unwrap();
        let rs = d.join("robot.toml");
        for method in ["circle", "chain", "closed-form"] {
            let (code, _, err) = identify(rs.to_str().unwrap(), Path::new(ms), &d.join("o.json"), &["--method", method]);
            assert_eq!(code, 2, "{method} readings {readings}: {err}");
            let line = err.strip_prefix(&format!("{ms}:")).and_then(|r| r.split(':').next()).and_then(|l| l.parse::<usize>().ok());
            assert!(line.is_some_and(|l| l > 2), "{method}: a sweep's line: {err}");
            assert!(err.contains("a sweep too short for its noise") && err.contains("x the noise"), "{method}: {err}");
            if readings {
                assert!(err.contains("turn it 0.0100 deg"), "{err}");
            }
        }
    }
    // the same robot and noise over 1° (joint 6's chord ≈ 1.7 mm ≈ 87 σ) fits
    let (code, _, err) = run(&[
        "simulate",
        "--preset",
        "industrial6",
        "--out-dir",
        d.to_str().unwrap(),
        "--range-deg",
        "1",
        "--noise",
        "0.02",
        "--seed",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) =
        identify(d.join("robot.toml").to_str().unwrap(), &d.join("measurements.csv"), &d.join("o.json"), &["--method", "circle"]);
    assert_eq!(code, 0, "{err}");
}

/// A target almost on a joint axis: one target 10 nm from the flange axis
/// of an error-free industrial6 (so 10 nm from axis 6), noise 0.02 mm. Sweep
/// 6 moves it by 1e-5 mm, and axis 6 came out fitted to the noise with a σ
/// as if determined; now joint 6's sweep is refused (its motion is noise,
/// at most a few σ: the 3-D difference of two noisy points is 2.3 σ on
/// average), with and without readings, for the chain and the circle.
#[test]
fn target_on_an_axis_is_refused() {
    use axcal::calib::{identify, IdentifyOptions, Method};
    use axcal::sim::{presets, simulate, Noise, SimOptions};
    let robot = presets::industrial6();
    for readings in [false, true] {
        let o = SimOptions {
            perfect: true,
            targets: 1,
            target_distance: 1e-5,
            noise: Noise::Isotropic { sigma: 0.02 },
            readings,
            seed: 3,
            ..Default::default()
        };
        let s = simulate(&robot, &o);
        for method in [Method::Chain, Method::Circle] {
            let r = identify(&s.robot, &s.dataset, &IdentifyOptions { method, ..Default::default() });
            let err = r.err().map(|e| e.to_string()).unwrap_or_default();
            assert!(
                err.contains("(joint 6): the targets move at most 0.") && err.contains("on or near the axis"),
                "{method:?} readings {readings}: {err}"
            );
        }
        // the same with the target 100 mm off the axis fits
        let s = simulate(&robot, &SimOptions { target_distance: 100.0, ..o });
        assert!(identify(&s.robot, &s.dataset, &IdentifyOptions::default()).is_ok());
    }
}

/// Found by tests/fuzz.rs: one coordinate of sweep 6 set to 0 (1.2 m off)
/// pulled the chain fit into a minimum that rejected 117 of sweep 6's 120
/// points as "outliers", leaving axis 6 undetermined; the finite guard then
/// refused with no line; then (session 8) refused at the sweep as a failed
/// fit. Since session 9 the chain refits from robust circle seeds when its
/// least-squares seed ends degenerate, and the point is one outlier, as a
/// coordinate 0.7 m off always was.
#[test]
fn a_sweep_pulled_by_one_far_coordinate_keeps_it_as_one_outlier() {
    let d = tmp("rejected");
    let text = std::fs::read_to_string(fixture("example/measurements.csv")).unwrap();
    let with_y = |y: &str| -> String {
        text.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                if l.starts_with("j6p042,6,S1,") {
                    f[4] = y;
                }
                format!("{}\n", f.join(","))
            })
            .collect()
    };
    let m = d.join("m.csv");
    let ms = m.to_str().unwrap();
    let robot = fixture("example/robot.toml");
    let (clean, o) = (d.join("clean.json"), d.join("o.json"));
    let (code, _, err) =
        run(&["identify", "--robot", &robot, "--measurements", &fixture("example/measurements.csv"), "--out", clean.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let want = axes_of(&json(&clean));
    for y in ["0", "500"] {
        std::fs::write(&m, with_y(y)).unwrap();
        let (code, out, err) = run(&["identify", "--robot", &robot, "--measurements", ms, "--out", o.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        if y == "0" {
            assert!(err.contains("refitted from robust circle seeds"), "{err}");
        }
        assert!(out.contains("1 outliers rejected"), "{out}");
        // the point dropped is the one moved, and every axis (direction and
        // line) is within 5 quoted σ of the clean file's fit
        let res = json(&o)["residuals"].clone();
        assert_eq!(res["outliers"], 1, "y = {y}");
        assert_eq!(res["outlier_points"], serde_json::json!([{ "pose": "j6p042", "target": "S1" }]), "y = {y}");
        assert_axes_near(&axes_of(&json(&o)), &want, &format!("y = {y}"));
    }
}

/// Found by tests/fuzz.rs: readings data cut after joint 3's sweep (joints
/// 4-6 never move): the chain's information matrix is singular, and the
/// finite guard refused the infinite condition number without a line. Now
/// the gauge holds what these data cannot determine at the seed and says
/// so (axis 6 whole, combinations of axes 4-5 and the targets), exit 0;
/// with `--free-unidentifiable` the singular fit is refused at the header,
/// naming what cannot be determined.
#[test]
fn joints_that_never_move_are_named_at_the_header() {
    let d = tmp("nullspace");
    let text = std::fs::read_to_string(fixture("example-readings/measurements.csv")).unwrap();
    let cut: String =
        text.lines().filter(|l| !["4", "5", "6"].contains(&l.split(',').nth(1).unwrap_or(""))).map(|l| format!("{l}\n")).collect();
    let m = d.join("m.csv");
    std::fs::write(&m, cut).unwrap();
    let ms = m.to_str().unwrap();
    let robot = fixture("example-readings/robot.toml");
    let out = d.join("o.json");
    let (code, _, err) = run(&["identify", "--robot", &robot, "--measurements", ms, "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.lines().any(|l| l
            == "axcal: warning: the data cannot identify axis 6 at all (4 parameters) (does joint 6 move in these data?): held at the seed (the gauge; identify --free-unidentifiable fits it)"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let held = v["identifiability"]["held"].as_array().expect("held list");
    assert!(held.iter().any(|h| h["parameter"] == "axis 6" && h["from"] == "seed"), "{held:?}");
    assert!(held.iter().all(|h| h["by"].as_str().is_some_and(|b| b.starts_with("the gauge"))), "{held:?}");
    refused(
        &["identify", "--robot", &robot, "--measurements", ms, "--out", d.join("o2.json").to_str().unwrap(), "--free-unidentifiable"],
        &format!("{ms}:2:"),
        "these data cannot determine every parameter",
    );
}

// Defects found by the fuzz test's importer, URDF, plan and report
// scenarios (session 5): each input named at its line.

/// A singular value of 5e-324 (the smallest f64) in a result made the
/// report's log axis pad below 0: `log10(0) = −∞` and its decade loop ran
/// over every i32 (a hang). Now the report is written and holds no NaN.
#[test]
fn report_of_a_denormal_singular_value_finishes() {
    let d = tmp("report-denormal");
    let res = d.join("r.json");
    let (c, _, e) = identify(&fixture("example/robot.toml"), Path::new(&fixture("example/measurements.csv")), &res, &[]);
    assert_eq!(c, 0, "{e}");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    let sv = v["identifiability"]["singular_values"].as_array_mut().expect("singular values");
    let last = sv.len() - 1;
    sv[last] = serde_json::json!(5e-324);
    std::fs::write(&res, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let out = d.join("rep");
    // A regression is a hang: the run is given 30 s (it takes milliseconds), then killed and failed.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_axcal"))
        .args(["report", "--result", res.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > std::time::Duration::from_secs(30) {
            let _ = child.kill();
            panic!("report still running after 30 s (the log axis' decade loop?)");
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    assert!(status.success(), "report exit {status}");
    let svg = std::fs::read_to_string(out.join("singular_values.svg")).unwrap();
    assert!(!svg.contains("NaN") && !svg.contains("inf"), "finite plot");
}

/// A `[[target]]` position of -1e308 mm was accepted, and plan then found
/// "no admissible design" with no file named. Now refused at its table.
#[test]
fn plan_target_position_beyond_a_km_is_refused_at_its_line() {
    let d = tmp("plan-target");
    let text = std::fs::read_to_string(fixture("plan/robot.toml")).unwrap();
    let bad = text.replacen("position = [100.0, 0.0, 60.0]", "position = [-1e308, 0.0, 60.0]", 1);
    assert_ne!(bad, text, "the fixture's first target");
    let r = d.join("robot.toml");
    std::fs::write(&r, bad).unwrap();
    // the error is at the line of the [[target]] table's header
    let pos = text.lines().position(|l| l.starts_with("position = [100.0, 0.0, 60.0]")).unwrap();
    let header = text.lines().take(pos).collect::<Vec<_>>().iter().rposition(|l| l.trim() == "[[target]]").unwrap() + 1;
    let out = d.join("plan.csv");
    let (code, _, err) = run(&["plan", "--robot", r.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.starts_with(&format!("{}:{header}: ", r.display())) && err.contains("beyond ±"), "{err}");
}

/// A cell the tracker cannot see (every target facing away) gives plan's
/// "no admissible design", now named at the robot file that describes it.
#[test]
fn plan_without_an_admissible_design_names_the_robot_file() {
    let d = tmp("plan-blind");
    let text = std::fs::read_to_string(fixture("plan/robot.toml")).unwrap();
    // the tracker 10 km away: beyond max_range from every pose
    let bad = text.replace("position_in_base = [3000.0, 400.0, 600.0]", "position_in_base = [900000.0, 400.0, 600.0]");
    assert_ne!(bad, text);
    let r = d.join("robot.toml");
    std::fs::write(&r, bad).unwrap();
    let out = d.join("plan.csv");
    refused(&["plan", "--robot", r.to_str().unwrap(), "--out", out.to_str().unwrap()], &format!("{}: ", r.display()), "admissible");
}

/// The UR5 fixture with `[nominal_urdf]`, copied to `d` with the URDF
/// changed by `edit`; returns the robot file and the URDF's path.
fn ur5_urdf_robot(d: &Path, edit: &dyn Fn(&str) -> String) -> (PathBuf, PathBuf) {
    let urdf = std::fs::read_to_string(fixture("ur5/ur5.urdf")).unwrap();
    let edited = edit(&urdf);
    assert_ne!(edited, urdf, "the edit applies");
    let (r, u) = (d.join("robot-urdf.toml"), d.join("ur5.urdf"));
    std::fs::copy(fixture("ur5/robot-urdf.toml"), &r).unwrap();
    std::fs::write(&u, edited).unwrap();
    (r, u)
}

/// The 1-based line of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

/// URDF defects found by the fuzz test, each now at its element's line:
/// a joint naming a link the file lacks (it was "no link 'tool0'
/// reachable", no line); a second root link (no line); an origin of 1e308 m
/// (became "axis 3 is not a finite line", no line).
#[test]
fn urdf_structure_errors_name_their_element() {
    let d = tmp("urdf-lines");
    let meas = {
        let sim = d.join("sim");
        let (c, _, e) = run(&[
            "simulate",
            "--robot",
            &fixture("ur5/robot.toml"),
            "--readings",
            "--poses",
            "5",
            "--targets",
            "1",
            "--validation",
            "2",
            "--out-dir",
            sim.to_str().unwrap(),
        ]);
        assert_eq!(c, 0, "{e}");
        sim.join("measurements.csv")
    };
    let urdf = std::fs::read_to_string(fixture("ur5/ur5.urdf")).unwrap();
    let out = d.join("r.json");
    type Edit = Box<dyn Fn(&str) -> String>;
    let cases: [(&str, Edit, usize, &str); 3] = [
        (
            "a joint's parent link missing",
            Box::new(|u: &str| u.replacen("<parent link=\"forearm_link\"/>", "<parent link=\"nowhere\"/>", 1)),
            // the line of the <joint> element holding that <parent>
            urdf.lines()
                .take(line_of(&urdf, "<parent link=\"forearm_link\"/>"))
                .collect::<Vec<_>>()
                .iter()
                .rposition(|l| l.contains("<joint "))
                .unwrap()
                + 1,
            "is not a <link> of this file",
        ),
        (
            "a second root",
            Box::new(|u: &str| u.replacen("</robot>", "  <link name=\"stray\"/>\n</robot>", 1)),
            urdf.lines().count(),
            "second root link",
        ),
        (
            "an origin of 1e308 m",
            Box::new(|u: &str| {
                // the origin of the first movable joint
                let k = u.find("<joint name=\"shoulder_pan_joint\"").unwrap();
                let i = k + u[k..].find("<origin xyz=\"").unwrap();
                let j = i + 13 + u[i + 13..].find('"').unwrap();
                format!("{}<origin xyz=\"1e308 0 0{}", &u[..i], &u[j..])
            }),
            line_of(&urdf, "<joint name=\"shoulder_pan_joint\""),
            "beyond ±",
        ),
    ];
    for (what, edit, line, needle) in cases {
        let (r, u) = ur5_urdf_robot(&d, &*edit);
        let (code, _, err) = identify(r.to_str().unwrap(), &meas, &out, &[]);
        assert_eq!(code, 2, "{what}: {err}");
        let prefix = format!("{}:", u.display());
        assert!(err.starts_with(&prefix), "{what}: {err}");
        let at: usize = err[prefix.len()..].split(':').next().unwrap().parse().unwrap_or_else(|_| panic!("{what}: no line: {err}"));
        if line > 0 {
            assert_eq!(at, line, "{what}: {err}");
        }
        assert!(err.contains(needle), "{what}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: {err}");
    }
}

/// `[nominal_urdf] file` naming a missing file was reported at that
/// (missing) path, which is no input; now at the robot file's `file` line.
#[test]
fn missing_nominal_urdf_is_named_at_the_robot_files_line() {
    let d = tmp("urdf-missing");
    let text = std::fs::read_to_string(fixture("ur5/robot-urdf.toml")).unwrap();
    let r = d.join("robot.toml");
    std::fs::write(&r, text.replace("file = \"ur5.urdf\"", "file = \"gone.urdf\"")).unwrap();
    let line = line_of(&text, "file = \"ur5.urdf\"");
    let out = d.join("plan.csv");
    // any command that reads the robot file
    let m = fixture("example-readings/measurements.csv");
    refused(
        &["identify", "--robot", r.to_str().unwrap(), "--measurements", &m, "--out", out.to_str().unwrap()],
        &format!("{}:{line}: ", r.display()),
        "gone.urdf",
    );
}

/// `--decimal-comma` on a file whose header the sniffer reads as
/// comma-separated was an option error naming no file; the header is what
/// to check, so it is named at its line.
#[test]
fn decimal_comma_on_a_comma_separated_header_names_the_header() {
    let d = tmp("decimal-comma");
    let m = d.join("m.csv");
    std::fs::write(&m, "# exported\nPoint,Axis,SMR,X,Y,Z\np1,1,S1,1,2,3\n").unwrap();
    let out = d.join("r.json");
    let r = fixture("example-readings/robot.toml");
    refused(
        &[
            "identify",
            "--robot",
            &r,
            "--measurements",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--format",
            "delimited",
            "--decimal-comma",
        ],
        &format!("{}:2: ", m.display()),
        "--decimal-comma",
    );
}

/// Free poses with readings and the one target on axis 6 (no lever arm):
/// axis 6's tilt about the target is determined only through the microns
/// the noise puts the fitted target off the fitted axis. It is never
/// reported as determined: the summary flags axis 6's direction poorly
/// determined, its σ tens of times the control's. (Before the lines' points
/// were placed at the data the tilt and the move across the axis nearly
/// cancelled and were named a null direction, "axis 6 position"; the
/// short-sweep refusal covers sweeps; this is its free-pose counterpart.)
#[test]
fn free_pose_target_on_the_last_axis_is_named_unidentifiable() {
    let d = tmp("target-on-axis");
    let out = d.join("r.json");
    // 200 free UR-like poses with readings, the one target `distance` mm from the flange along axis 6
    let fit = |distance: &str| {
        let sim = d.join(format!("sim-{distance}"));
        let (c, _, e) = run(&[
            "simulate",
            "--preset",
            "ur-like",
            "--readings",
            "--free-poses",
            "200",
            "--targets",
            "1",
            "--target-distance",
            distance,
            "--noise",
            "0.01",
            "--seed",
            "4",
            "--out-dir",
            sim.to_str().unwrap(),
        ]);
        assert_eq!(c, 0, "{e}");
        let m = sim.join("measurements.csv");
        let r = sim.join("robot.toml");
        let (c, stdout, err) =
            run(&["identify", "--robot", r.to_str().unwrap(), "--measurements", m.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(c, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        (stdout, v["axes"][5]["direction_std_urad"].as_f64().expect("axis 6 direction σ"))
    };
    let (stdout, on) = fit("0");
    let flags = stdout.lines().find(|l| l.starts_with("identifiability:")).unwrap_or_default().to_string();
    assert!(flags.contains("poorly determined") && flags.contains("axis 6 direction"), "{stdout}");
    // control: the same data with the target 100 mm off the axis determine axis 6's direction
    let (stdout, off) = fit("100");
    assert!(!stdout.contains("axis 6 direction;") && !stdout.contains("cannot identify"), "{stdout}");
    assert!(on > 20.0 * off, "axis 6 direction σ {on} µrad on the axis, {off} µrad 100 mm off");
}
