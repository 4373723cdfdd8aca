//! Importers: the same dataset as a SpatialAnalyzer export (metres) joined
//! with a controller joint log (radians), and as a semicolon-delimited file
//! with a decimal comma, inches and its own column names, gives the native
//! file's result axes to 1e-12; malformed files are exit 2 with FILE:LINE.

mod common;
use common::{axcal, fixture};

/// The folder of one test (or one [`expect_error_in`] call), removed when it ends.
fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-import-{name}-{}", std::process::id()))
}

fn identify(out: &std::path::Path, meas: &str, extra: &[&str]) -> serde_json::Value {
    let robot = fixture("example-readings/robot.toml");
    let mut args = vec!["identify", "--robot", robot.as_str(), "--measurements", meas, "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = axcal(&args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

fn axes(v: &serde_json::Value) -> Vec<f64> {
    v["axes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|a| {
            a["point"].as_array().unwrap().iter().chain(a["direction"].as_array().unwrap()).map(|x| x.as_f64().unwrap()).collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn every_format_gives_the_native_result() {
    let dir = tmpdir("every_format_gives_the_native_result");
    let tmp = |name: &str| dir.join(name);
    let native = identify(&tmp("native.json"), &fixture("example-readings/measurements.csv"), &[]);
    let want = axes(&native);
    let sa = identify(
        &tmp("sa.json"),
        &fixture("import/sa_export_m.txt"),
        &["--length-unit", "m", "--poses", &fixture("import/joint_log_rad.csv"), "--angle-unit", "rad"],
    );
    let semi = identify(
        &tmp("semi.json"),
        &fixture("import/tracker_semicolon_in.csv"),
        &[
            "--format",
            "delimited",
            "--decimal-comma",
            "--length-unit",
            "in",
            "--columns",
            "pose=Point,joint=Axis,target=SMR,x=X [in],y=Y [in],z=Z [in],q1=A1,q2=A2,q3=A3,q4=A4,q5=A5,q6=A6",
        ],
    );
    for (name, v) in [("sa", &sa), ("semicolon", &semi)] {
        let got = axes(v);
        assert_eq!(got.len(), want.len());
        let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs() / b.abs().max(1.0)).fold(0.0, f64::max);
        println!("{name}: largest axis difference from the native file {worst:e} (relative)");
        assert!(worst < 1e-12, "{name}: {worst:e}");
        assert_eq!(v["residuals"]["count"], native["residuals"]["count"]);
        assert_eq!(v["joint_values"].as_object().unwrap().len(), native["joint_values"].as_object().unwrap().len());
    }
    // The SA export is sniffed (its // comments); the native file too.
    let o = axcal(&[
        "verify",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--result",
        tmp("native.json").to_str().unwrap(),
        "--measurements",
        &fixture("example-readings/validation.csv"),
        "--format",
        "axcal",
    ]);
    assert!(o.status.success());
}

fn expect_error(files: &[(&str, &str)], extra: &[&str], want: &str) {
    expect_error_in("", files, extra, want)
}

/// [`expect_error`] with every file named `{prefix}{name}`: tests running at
/// the same time don't write each other's files.
fn expect_error_in(prefix: &str, files: &[(&str, &str)], extra: &[&str], want: &str) {
    // a folder per call: calls of one test run one after another, tests at the same time differ in prefix
    static CALL: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let dir = tmpdir(&format!("err-{prefix}{}", CALL.fetch_add(1, std::sync::atomic::Ordering::Relaxed)));
    let tmp = |name: &str| dir.join(format!("{prefix}{name}"));
    for (name, text) in files {
        std::fs::write(tmp(name), text).unwrap();
    }
    let meas = tmp(files[0].0);
    let robot = tmp("r.toml");
    std::fs::write(&robot, "joints = [\"R\", \"R\"]\n").unwrap();
    let out = tmp("bad.json");
    let mut args =
        vec!["identify", "--robot", robot.to_str().unwrap(), "--measurements", meas.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let extra: Vec<String> =
        extra.iter().map(|e| e.strip_prefix('@').map_or(e.to_string(), |f| tmp(f).to_str().unwrap().to_string())).collect();
    args.extend(extra.iter().map(|s| s.as_str()));
    let o = axcal(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(want), "want '{want}' in: {err}");
}

#[test]
fn malformed_files_name_their_line() {
    let sa_ok = "// SA\nC p0 S1 1 0 0\nC p1 S1 0 1 0\nC p2 S1 -1 0 0\n";
    let log = "pose,joint\np0,1\np1,1\np2,1\n";
    // an SA line with a missing coordinate
    expect_error(&[("a.txt", "// SA\nC p0 S1 1 0 0\nC p1 S1 0 1\n"), ("log.csv", log)], &["--poses", "@log.csv"], "a.txt:3:");
    // a non-number in the joint log, named in the log
    expect_error(
        &[("b.txt", sa_ok), ("log2.csv", "pose,joint,q1,q2\np0,1,0,0\np1,1,x,0\np2,1,0,0\n")],
        &["--poses", "@log2.csv"],
        "log2.csv:3:",
    );
    // a pose missing from the log: the points file's line
    expect_error(
        &[("c.txt", sa_ok), ("log3.csv", "pose,joint\np0,1\np1,1\n")],
        &["--poses", "@log3.csv"],
        "c.txt:4: pose 'p2' is not in the joint log",
    );
    // the dataset rules, from the one validation, at the source line: a sweep of 2 poses
    expect_error(
        &[("d.txt", "// SA\nC p0 S1 1 0 0\nC p1 S1 0 1 0\n"), ("log4.csv", "pose,joint\np0,1\np1,1\n")],
        &["--poses", "@log4.csv"],
        "d.txt:2: sweep '1' (joint 1) has 2 poses",
    );
    // a target twice in one pose: the line of the second and of the first
    expect_error(
        &[("e.csv", "P;J;T;X;Y;Z\np0;1;S1;1,0;0;0\np1;1;S1;0;1;0\np1;1;S1;0;1,5;0\np2;1;S1;-1;0;0\n")],
        &["--format", "delimited", "--decimal-comma", "--columns", "pose=P,joint=J,target=T,x=X,y=Y,z=Z"],
        "e.csv:4: pose 'p1' has target 'S1' twice (first on line 3)",
    );
    // decimal comma field that is not a number
    expect_error(
        &[("f.csv", "P;J;T;X;Y;Z\np0;1;S1;1,0;0;0\np1;1;S1;0;abc;0\n")],
        &["--format", "delimited", "--decimal-comma", "--columns", "pose=P,joint=J,target=T,x=X,y=Y,z=Z"],
        "f.csv:3: column 'Y': 'abc' is not a number",
    );
    // a mapped column that is not in the header
    expect_error(
        &[("g.csv", "P,J,T,X,Y,Z\np0,1,S1,1,0,0\n")],
        &["--format", "delimited", "--columns", "pose=Point"],
        "g.csv:1: --columns pose=Point: no column 'Point'",
    );
    // neither native nor SA-like: the native message, with the other layouts named
    expect_error(&[("h.csv", "a;b;c\n1;2;3\n")], &[], "h.csv:1: missing column 'pose'");
    expect_error(&[("h2.csv", "a;b;c\n1;2;3\n")], &[], "--format sa, or delimited");
}

/// `axcal completions bash|zsh|fish`: a script naming the subcommands and
/// their options; bash's (and zsh's, where installed) parse (`-n`).
#[test]
fn shell_completions() {
    let dir = tmpdir("shell_completions");
    let tmp = |name: &str| dir.join(name);
    for shell in ["bash", "zsh", "fish"] {
        let o = axcal(&["completions", shell]);
        assert!(o.status.success(), "{shell}");
        let s = String::from_utf8(o.stdout).unwrap();
        for word in ["identify", "convert", "compensate", "--update", "--compare-nominal", "--poses", "--decimal-comma"] {
            assert!(s.contains(word.trim_start_matches('-')), "{shell}: {word}");
        }
        if shell != "fish" && std::process::Command::new(shell).arg("--version").output().is_ok() {
            let f = tmp(&format!("comp.{shell}"));
            std::fs::write(&f, &s).unwrap();
            let chk = std::process::Command::new(shell).arg("-n").arg(&f).output().unwrap();
            assert!(chk.status.success(), "{shell} -n: {}", String::from_utf8_lossy(&chk.stderr));
        } else if shell != "fish" {
            println!("{shell} is not installed: its script's syntax is not checked");
        }
    }
    assert_eq!(axcal(&["completions", "tcsh"]).status.code(), Some(2));
}

/// The result's provenance: version, command line and options, each input's
/// SHA-256 (checked against `sha256sum` where installed, else against the
/// NIST-tested implementation), units and the chain's solver stages.
#[test]
fn result_provenance() {
    let dir = tmpdir("result_provenance");
    let tmp = |name: &str| dir.join(name);
    // Also a copy with a byte-order mark: the parser drops it, the hash
    // (of the bytes read once for both) keeps it.
    let bom = tmp("bom.csv");
    let mut text = b"\xEF\xBB\xBF".to_vec();
    text.extend(std::fs::read(fixture("example-readings/measurements.csv")).unwrap());
    std::fs::write(&bom, text).unwrap();
    let with_bom = identify(&tmp("prov-bom.json"), bom.to_str().unwrap(), &[]);
    let out = tmp("prov.json");
    let v = identify(&out, &fixture("example-readings/measurements.csv"), &[]);
    assert_eq!(with_bom["axes"], v["axes"]);
    for p in [&with_bom["provenance"], &v["provenance"]] {
        let inputs = p["inputs"].as_array().unwrap();
        assert_eq!(inputs.len(), 2);
        for i in inputs {
            let path = i["path"].as_str().unwrap();
            let bytes = std::fs::read(path).unwrap();
            assert_eq!(i["bytes"].as_u64().unwrap(), bytes.len() as u64);
            let want = match std::process::Command::new("sha256sum").arg(path).output() {
                Ok(o) if o.status.success() => String::from_utf8(o.stdout).unwrap().split_whitespace().next().unwrap().to_string(),
                _ => axcal::io::hash::sha256_hex(&bytes),
            };
            assert_eq!(i["sha256"].as_str().unwrap(), want, "{path}");
        }
    }
    let p = &v["provenance"];
    assert_eq!(p["axcal_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(p["command"], "identify");
    assert_eq!(p["angle_unit"], "deg");
    assert_eq!(p["length_unit"], "mm");
    assert_eq!(p["options"]["method"], "chain");
    assert!(p["argv"].as_array().unwrap().iter().any(|a| a == "--quiet"));
    let stages = p["solver"].as_array().unwrap();
    assert!(!stages.is_empty());
    for s in stages {
        assert!(s["iterations"].as_u64().unwrap() >= 1, "{s}");
        assert!(s["final_cost"].as_f64().unwrap() <= s["initial_cost"].as_f64().unwrap());
        assert!(s["seconds"].as_f64().unwrap() >= 0.0 && !s["termination"].as_str().unwrap().is_empty());
    }
    assert!(stages.last().unwrap()["converged"].as_bool().unwrap());
    assert!(p["seconds"].as_f64().unwrap() > 0.0);
}

/// SA exports with one name per point and with extra columns (real
/// SpatialAnalyzer "Export ASCII" options: coordinate uncertainties, tolerance,
/// time stamp, measurement details; space or comma separated), each against
/// the native file written by this test from the same data: the same axes to
/// 1e-12 relative.
#[test]
fn sa_one_name_and_extra_columns_give_the_native_result() {
    let dir = tmpdir("sa_one_name_and_extra_columns_give_the_native_result");
    let tmp = |name: &str| dir.join(name);
    let native_text = std::fs::read_to_string(fixture("example-readings/measurements.csv")).unwrap();
    let log = fixture("import/joint_log_rad.csv");
    let log_args = ["--poses", log.as_str(), "--angle-unit", "rad"];
    let compare = |name: &str, got: &serde_json::Value, want: &serde_json::Value| {
        let (g, w) = (axes(got), axes(want));
        assert_eq!(g.len(), w.len());
        let worst = g.iter().zip(&w).map(|(a, b)| (a - b).abs() / b.abs().max(1.0)).fold(0.0, f64::max);
        println!("{name}: largest axis difference from the native file {worst:e} (relative)");
        assert!(worst < 1e-12, "{name}: {worst:e}");
        assert_eq!(got["residuals"]["count"], want["residuals"]["count"], "{name}");
    };
    // Native with a sigma column (the SA file's Ux = Uy = Uz = 0.02 mm).
    let mut with_sigma = String::new();
    for l in native_text.lines() {
        if l.starts_with('#') {
            continue;
        }
        with_sigma += &format!("{l},{}\n", if l.starts_with("pose,") { "sigma" } else { "0.02" });
    }
    std::fs::write(tmp("native_sigma.csv"), &with_sigma).unwrap();
    let want_sigma = identify(&tmp("native_sigma.json"), tmp("native_sigma.csv").to_str().unwrap(), &[]);
    let mut extra = vec!["--sa-split", "_"];
    extra.extend_from_slice(&log_args);
    let one = identify(&tmp("one.json"), &fixture("import/sa_one_name_unc.txt"), &extra);
    compare("one name, uncertainties, time stamp", &one, &want_sigma);

    let want = identify(&tmp("native2.json"), &fixture("example-readings/measurements.csv"), &[]);
    let mut extra = vec!["--sa-pose", "target"];
    extra.extend_from_slice(&log_args);
    let comma = identify(&tmp("comma.json"), &fixture("import/sa_comma_extras.txt"), &extra);
    compare("comma, tolerance, time stamp, details", &comma, &want);

    // One name, one SMR: the name is the pose, the SMR is S1 (or --sa-target).
    let (mut native_s1, mut sa_s1, mut sa_s9) = (String::new(), String::from("// Target X Y Z\n"), String::from("// Target X Y Z\n"));
    for l in native_text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = l.split(',').collect();
        if f[0] == "pose" || f[2] == "S1" {
            native_s1 += &format!("{l}\n");
        }
        if f[2] == "S1" {
            sa_s1 += &format!("{} {} {} {}\n", f[0], f[3], f[4], f[5]);
            sa_s9 += &format!("{} {} {} {}\n", f[0], f[3], f[4], f[5]);
        }
    }
    std::fs::write(tmp("native_s1.csv"), native_s1).unwrap();
    std::fs::write(tmp("sa_s1.txt"), sa_s1).unwrap();
    std::fs::write(tmp("sa_s9.txt"), sa_s9).unwrap();
    let want_s1 = identify(&tmp("native_s1.json"), tmp("native_s1.csv").to_str().unwrap(), &[]);
    let got_s1 = identify(&tmp("sa_s1.json"), tmp("sa_s1.txt").to_str().unwrap(), &log_args);
    compare("one name, one SMR", &got_s1, &want_s1);
    assert!(got_s1["targets"]["S1"].is_array());
    let mut extra = vec!["--sa-target", "SMR9"];
    extra.extend_from_slice(&log_args);
    let got_s9 = identify(&tmp("sa_s9.json"), tmp("sa_s9.txt").to_str().unwrap(), &extra);
    assert!(got_s9["targets"]["SMR9"].is_array(), "--sa-target names the SMR");

    // Malformed: exit 2, FILE:LINE.
    let log = "pose,joint\np0,1\np1,1\np2,1\n";
    let l = ("log.csv", log);
    let a = &["--poses", "@log.csv", "--format", "sa"];
    // one name: a missing coordinate
    expect_error(&[("c.txt", "// Target X Y Z\np0 1 0 0\np1 0 1\np2 -1 0 0\n"), l], a, "c.txt:3:");
    // --sa-split: a name without the character
    expect_error(
        &[("d.txt", "// Target X Y Z\np0_S1 1 0 0\np1S1 0 1 0\np2_S1 -1 0 0\n"), l],
        &["--poses", "@log.csv", "--sa-split", "_"],
        "d.txt:3:",
    );
    // a named uncertainty column that is not a number
    expect_error(&[("e.txt", "// Target X Y Z Ux Uy Uz Time\np0 1 0 0 0.01 0.01 0.01 09:00\np1 0 1 0 0.01 abc 0.01 09:01\np2 -1 0 0 0.01 0.01 0.01 09:02\n"), l], a, "e.txt:3:");
    // a non-positive uncertainty
    expect_error(
        &[("f.txt", "// Target X Y Z Ux Uy Uz\np0 1 0 0 0.01 0.01 0.01\np1 0 1 0 0.01 0.01 0.01\np2 -1 0 0 0 0.01 0.01\n"), l],
        a,
        "f.txt:4:",
    );
    // no names at all (SA's "none" naming)
    expect_error(&[("g.txt", "// X Y Z\n1 0 0\n0 1 0\n-1 0 0\n"), l], a, "g.txt:2:");
    // names whose count changes (a name with a space in a space-separated export)
    expect_error(&[("h.txt", "// Group Target X Y Z\nG p0 1 0 0\nG p 1 0 1 0\nG p2 -1 0 0\n"), l], a, "h.txt:3:");
}

/// Every tabular reader names the exact line of a bad row (and of a bad
/// header) with comment and blank lines before it, in an LF and in a CR LF
/// file: delimited, SpatialAnalyzer, joint log (`--poses`) and compensate's
/// targets. The line is counted here from the text (the line holding the
/// bad value); the `csv` crate's record position named the comment or blank
/// line before the row, and in a CR LF file the line before it.
#[test]
fn every_reader_names_the_exact_line_after_comments_and_in_crlf() {
    let dir = tmpdir("every_reader_names_the_exact_line_after_comments_and_in_crlf");
    let tmp = |name: &str| dir.join(name);
    let line_of = |text: &str, needle: &str| 1 + text.lines().position(|l| l.contains(needle)).unwrap();
    let semi = ["--format", "delimited", "--decimal-comma", "--columns", "pose=P,joint=J,target=T,x=X,y=Y,z=Z"];
    let sa_ok = "// SA\n# c\n\nC p0 S1 1 0 0\nC p1 S1 0 1 0\n\nC p2 S1 -1 0 0\n";
    let res = tmp("lines-result.json");
    let o = common::identify_example(&res, &["--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for crlf in [false, true] {
        let ends = |t: &str| if crlf { t.replace('\n', "\r\n") } else { t.to_string() };
        let tag = if crlf { "crlf" } else { "lf" };
        // delimited: a row, and the header
        let t = ends("# export\n\nP;J;T;X;Y;Z\np0;1;S1;1,0;0;0\n# note\n\np1;1;S1;0;abc;0\n");
        let f = format!("dl-{tag}.csv");
        expect_error_in("lines-", &[(&f, &t)], &semi, &format!("{f}:{}: column 'Y': 'abc' is not a number", line_of(&t, "abc")));
        expect_error_in(
            "lines-",
            &[(&f, &t)],
            &["--format", "delimited", "--columns", "pose=Point"],
            &format!("{f}:3: --columns pose=Point"),
        );
        // SpatialAnalyzer: a point with a missing coordinate
        let t = ends("// SA\n# c\n\nC p0 S1 1 0 0\n# c\n\nC p1 S1 0 1\nC p2 S1 -1 0 0\n");
        let f = format!("sa-{tag}.txt");
        let log = ("log-ok.csv", "pose,joint\np0,1\np1,1\np2,1\n");
        expect_error_in("lines-", &[(&f, &t), log], &["--poses", "@log-ok.csv"], &format!("{f}:{}:", line_of(&t, "C p1")));
        // joint log: a non-number, and a header without 'joint'
        let t = ends("# controller\n\npose,joint,q1,q2\np0,1,0,0\n\n# c\np1,1,qq,0\np2,1,0,0\n");
        let f = format!("jl-{tag}.csv");
        let at = format!("{f}:{}: column 'q1': 'qq' is not a number", line_of(&t, "qq"));
        expect_error_in("lines-", &[("sa-ok.txt", sa_ok), (&f, &t)], &["--poses", &format!("@{f}")], &at);
        let t = ends("# controller\n\npose,axis\np0,1\n");
        expect_error_in(
            "lines-",
            &[("sa-ok.txt", sa_ok), (&f, &t)],
            &["--poses", &format!("@{f}")],
            &format!("{f}:3: joint log: missing column 'joint'"),
        );
        // compensate's targets: a non-number, and a header without 'id'
        let targets = tmp(&format!("targets-{tag}.csv"));
        for (t, at, want) in [
            (
                ends("# desired\n\nid,target,x,y,z\nA,S1,700,100,900\n# c\n\nB,S2,zz,-50,1000\n"),
                "zz",
                "column 'x': 'zz' is not a finite number",
            ),
            (ends("# desired\n\nname,target,x,y,z\nA,S1,700,100,900\n"), "name", "missing column 'id'"),
        ] {
            let line = line_of(&t, at);
            std::fs::write(&targets, &t).unwrap();
            let o = axcal(&[
                "compensate",
                "--robot",
                &fixture("example/robot.toml"),
                "--result",
                res.to_str().unwrap(),
                "--targets",
                targets.to_str().unwrap(),
            ]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{err}");
            let want = format!("{}:{line}: {want}", targets.display());
            assert!(err.contains(&want), "want '{want}' in: {err}");
        }
    }
}
