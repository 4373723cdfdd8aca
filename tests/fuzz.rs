//! Mutation fuzz test (issue #11): seeded mutations of the shipped fixtures
//! (robot.toml and measurements with and without readings, validation
//! points, results, compensation targets) run through the real binary's
//! identify (all three methods), verify, compensate and convert; and (since
//! session 5) the importers' inputs (SpatialAnalyzer exports with a joint
//! log, a semicolon/decimal-comma file), a robot file whose nominal model
//! is a URDF beside it (the URDF mutated too: attribute values), simulate,
//! plan and report (their output folders checked file by file); and (issue
//! #25) plan's `--targets`, study files (a preset, a robot file), study
//! partials through `study merge`, report's verification, robot and ISO
//! 9283 inputs, `iso9283 evaluate` (robot, measurements, commanded test),
//! and the options of simulate and study (an input of words spliced into
//! the arguments; refused by the parser on one `axcal: …` line); and
//! (session 8) every subcommand's options (an option of its own, read from
//! its `--help`, added with an edge value), identify's terms, fixes and
//! drift, verify and compensate of a result with terms, compensate of
//! whole poses, convert to a joint table and in the base frame, report's
//! `--meta`, `iso9283 plan` from a result, `study plan` and `study run`.
//! The runs are dealt evenly over the subcommands (13; 2,000 each by
//! default, 26,000 in all; the count, wall and CPU time per subcommand and
//! the slowest runs are printed). Since session 9 the runs execute the
//! binary's own entry (`main_code`, src/cli/ compiled into this test) in
//! worker processes ([`Worker`]), many runs each: starting the binary once a
//! run cost more than most runs; the setup and an unmutated pass of every
//! scenario still run the binary itself ([`binary_and_worker_agree`]). No
//! run may leave a temporary file, and no refusal may echo a number of more
//! than 20 digits it was not given, or end cut.
//!
//! For every run: the exit status is 0 or 2 and the run ends (a cap of 20 s
//! of CPU, 120 s of wall time);
//! exit 2 → stderr is one line (besides `axcal: warning:` lines) beginning
//! `FILE:LINE:` for one of the inputs, or `FILE:` for the whole-file errors
//! in docs/formats.md's table of refusals without a line; exit 0 → no NaN,
//! inf or null where a number belongs in any output (JSON nulls only at the
//! fields docs/formats.md's table "Fields that may be null" lists for that
//! file, read by [`doc_table`]); the inputs are byte-identical afterwards.
//!
//! `AXCAL_FUZZ_SEED`, `AXCAL_FUZZ_PER` and `AXCAL_FUZZ_RUNS` change the
//! seed (default 11), the runs per subcommand (2,000) or the total. A failure lists its mutation and leaves the
//! mutated inputs in a folder named in the message, to rerun by hand.

mod common;
#[path = "fuzz/mutate.rs"]
mod mutate;

use common::fixture;
use mutate::{Kind, Rng};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A table of docs/formats.md between `<!-- fuzz: NAME -->` and
/// `<!-- end -->`: per row, per cell, the cell's `backticked` items. The
/// fuzz's lists of what may be null and of the refusals without a line are
/// these tables (one documented schema, never copies kept here); a table
/// missing or empty fails the test.
fn doc_table(name: &str) -> Vec<Vec<Vec<String>>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs").join("formats.md");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    doc_table_of(&text, name)
}

/// [`doc_table`] of a text.
fn doc_table_of(text: &str, name: &str) -> Vec<Vec<Vec<String>>> {
    let body = text.split(&format!("<!-- fuzz: {name} -->")).nth(1).unwrap_or_else(|| panic!("docs/formats.md has no table '{name}'"));
    let rows: Vec<Vec<Vec<String>>> = body
        .split("<!-- end -->")
        .next()
        .unwrap_or("")
        .lines()
        .filter(|l| l.trim_start().starts_with('|'))
        .skip(2) // the header and its rule
        .map(|l| l.trim().trim_matches('|').split('|').map(|c| c.split('`').skip(1).step_by(2).map(str::to_owned).collect()).collect())
        .collect();
    assert!(
        !rows.is_empty() && rows.iter().all(|r| r.len() >= 2 && !r[0].is_empty() && !r[1].is_empty()),
        "docs/formats.md table '{name}': {rows:?}"
    );
    rows
}

/// docs/formats.md "Fields that may be null": (written by, fields) per row;
/// "written by" is a subcommand (its `--out` file) or `SUBCOMMAND/NAME` (a
/// file in its output folder, `*` a wildcard).
fn nullable_table() -> &'static [(Vec<String>, Vec<String>)] {
    static T: std::sync::OnceLock<Vec<(Vec<String>, Vec<String>)>> = std::sync::OnceLock::new();
    T.get_or_init(|| doc_table("nullable fields").into_iter().map(|r| (r[0].clone(), r[1].clone())).collect())
}

/// docs/formats.md "Input limits": the refusals without a line, as (how the
/// line begins: `FILE: `, `DIR: ` or an option's prefix, the first column's
/// first backticked item (the others say where); the phrases it may hold,
/// every backticked item of the second column).
fn whole_table() -> &'static [(String, Vec<String>)] {
    static T: std::sync::OnceLock<Vec<(String, Vec<String>)>> = std::sync::OnceLock::new();
    T.get_or_init(|| doc_table("refusals without a line").into_iter().map(|r| (r[0][0].clone(), r[1].clone())).collect())
}

/// `pattern` (one `*` at most) matches `s`.
fn glob(pattern: &str, s: &str) -> bool {
    match pattern.split_once('*') {
        Some((a, b)) => s.len() >= a.len() + b.len() && s.starts_with(a) && s.ends_with(b),
        None => pattern == s,
    }
}

/// The fields of the JSON file `name` that may be null: written by `sub`
/// as its `--out` (`inside` false) or in its output folder.
fn nullable_fields(sub: &str, name: &str, inside: bool) -> Vec<&'static str> {
    nullable_table()
        .iter()
        .filter(|(by, _)| {
            by.iter().any(|w| match w.split_once('/') {
                Some((s, f)) => inside && s == sub && glob(f, name),
                None => !inside && w == sub,
            })
        })
        .flat_map(|(_, f)| f.iter().map(String::as_str))
        .collect()
}

/// A run that does not end within this is a hang: CPU time of the worker
/// where /proc gives it (a loaded machine stretches the wall clock: at load
/// 15 on two cores a 3 s run took 20 s), else wall time.
const HANG: Duration = Duration::from_secs(20);

/// A run that uses no CPU (blocked) is a hang after this wall time.
const HANG_WALL: Duration = Duration::from_secs(120);

/// CPU seconds (user + system) process `pid` has used: /proc/PID/stat's
/// utime and stime, in clock ticks of 1/100 s (Linux's USER_HZ); None
/// without /proc.
fn proc_cpu(pid: u32) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let f: Vec<&str> = s.rsplit_once(')')?.1.split_whitespace().collect();
    Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
}

/// One input file of a scenario.
#[derive(Clone)]
struct Input {
    name: &'static str,
    kind: Kind,
    bytes: Vec<u8>,
}

/// A command with its inputs; `{name}` in an argument is that input's path,
/// `{out}` the output file.
struct Scenario {
    label: &'static str,
    args: Vec<String>,
    inputs: Vec<Input>,
    out: &'static str,
}

/// An input whose words are command-line options (`{@name}` in the
/// arguments splices them in): its refusals are the option parser's
/// (`error: …` from clap, `axcal: error: invalid option: …`).
const OPTIONS: &str = "options";

fn read(p: &str) -> Vec<u8> {
    std::fs::read(fixture(p)).unwrap_or_else(|e| panic!("{p}: {e}"))
}

fn input(name: &'static str, kind: Kind, bytes: Vec<u8>) -> Input {
    Input { name, kind, bytes }
}

fn args(a: &str) -> Vec<String> {
    a.split_whitespace().map(str::to_owned).collect()
}

/// The results verify, compensate and convert read: made here by identify
/// from the fixtures (never stored).
fn make_result(dir: &Path, fixture_dir: &str, method: &str) -> Vec<u8> {
    let out = dir.join(format!("{fixture_dir}-{method}.json"));
    let (r, m) = (fixture(&format!("{fixture_dir}/robot.toml")), fixture(&format!("{fixture_dir}/measurements.csv")));
    let o =
        common::axcal(&["identify", "--robot", &r, "--measurements", &m, "--out", out.to_str().unwrap(), "--method", method, "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(out).unwrap()
}

fn scenarios(dir: &Path) -> Vec<Scenario> {
    let ex_robot = read("example/robot.toml");
    let exr_robot = read("example-readings/robot.toml");
    let ex_meas = read("example/measurements.csv");
    let exr_meas = read("example-readings/measurements.csv");
    let exr_val = read("example-readings/validation.csv");
    let ex_val = read("example/validation.csv");
    let ex_chain = make_result(dir, "example", "chain");
    let exr_chain = make_result(dir, "example-readings", "chain");
    let ex_closed = make_result(dir, "example", "closed-form");
    let targets = b"id,target,x,y,z\nA,S1,700,100,900\nB,S2,650,-50,1000\nC,S1,800,0,1100\n".to_vec();
    let seeded = b"id,target,x,y,z,q1,q2,q3,q4,q5,q6\nA,S1,700,100,900,10,-20,15,20,40,0\nB,S2,650,-50,1000,0,0,0,0,0,0\n".to_vec();
    let mut s = Vec::new();
    for method in ["chain", "circle", "closed-form"] {
        let a = format!("identify --robot {{robot}} --measurements {{meas}} --out {{out}} --method {method}");
        s.push(Scenario {
            label: "identify (no readings)",
            args: args(&a),
            inputs: vec![input("robot", Kind::Toml, ex_robot.clone()), input("meas", Kind::Csv, ex_meas.clone())],
            out: "result.json",
        });
        s.push(Scenario {
            label: "identify (readings)",
            args: args(&a),
            inputs: vec![input("robot", Kind::Toml, exr_robot.clone()), input("meas", Kind::Csv, exr_meas.clone())],
            out: "result.json",
        });
    }
    let verify = "verify --robot {robot} --result {result} --measurements {meas} --out {out}";
    s.push(Scenario {
        label: "verify (readings)",
        args: args(verify),
        inputs: vec![
            input("robot", Kind::Toml, exr_robot.clone()),
            input("result", Kind::Json, exr_chain.clone()),
            input("meas", Kind::Csv, exr_val),
        ],
        out: "verify.json",
    });
    s.push(Scenario {
        label: "verify (sweeps result)",
        args: args(verify),
        inputs: vec![
            input("robot", Kind::Toml, ex_robot.clone()),
            input("result", Kind::Json, ex_chain.clone()),
            input("meas", Kind::Csv, ex_val),
        ],
        out: "verify.json",
    });
    for t in [targets, seeded] {
        s.push(Scenario {
            label: "compensate",
            args: args("compensate --robot {robot} --result {result} --targets {targets} --out {out}"),
            inputs: vec![
                input("robot", Kind::Toml, ex_robot.clone()),
                input("result", Kind::Json, ex_chain.clone()),
                input("targets", Kind::Csv, t),
            ],
            out: "comp.csv",
        });
    }
    for (to, result) in
        [("dh --format csv", &ex_chain), ("mdh", &exr_chain), ("json", &ex_closed), ("urdf", &exr_chain), ("dh", &ex_closed)]
    {
        s.push(Scenario {
            label: "convert",
            args: args(&format!("convert --from {{result}} --to {to} --out {{out}}")),
            inputs: vec![input("result", Kind::Json, result.clone())],
            out: "converted.txt",
        });
    }
    s.extend(more_scenarios(dir, &exr_robot, &ex_robot, &ex_chain, &exr_chain));
    s.extend(issue25_scenarios(dir, &ex_robot, &exr_robot, &exr_chain));
    s.extend(session8_scenarios(dir, &ex_robot, &exr_robot, &ex_chain, &exr_chain));
    s
}

/// Session 8: the inputs and options the scenarios above left out: every
/// subcommand's options (words spliced in, mutated: values, dropped,
/// repeated, an option of its own added with an extreme value), identify's
/// terms, fixes and drift, verify and compensate of a result with terms,
/// compensate of whole poses (a robot file with a `[[tool]]`), convert to a
/// joint table and from a base-frame comparison, report's title block
/// (`--meta`) and a result with terms, `iso9283 plan` from a result,
/// `study plan` (a study file with a robot file) and `study run` (a shard
/// spec that carries the robot's text).
fn session8_scenarios(dir: &Path, ex_robot: &[u8], exr_robot: &[u8], ex_chain: &[u8], exr_chain: &[u8]) -> Vec<Scenario> {
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = |f: &Path| f.to_str().unwrap().to_owned();
    let (rr, rm) = (fixture("example-readings/robot.toml"), fixture("example-readings/measurements.csv"));
    // results with terms: a scale and a curve (for the joint table), a scale and a direction
    let (curve, dir_terms) = (dir.join("s8-curve.json"), dir.join("s8-terms.json"));
    ok(common::axcal(&["identify", "--robot", &rr, "--measurements", &rm, "--out", &p(&curve), "--terms", "2:scale,3:curve", "--quiet"]));
    ok(common::axcal(&[
        "identify",
        "--robot",
        &rr,
        "--measurements",
        &rm,
        "--out",
        &p(&dir_terms),
        "--terms",
        "2:scale,3:direction",
        "--quiet",
    ]));
    let (curve, dir_terms) = (std::fs::read(curve).unwrap(), std::fs::read(dir_terms).unwrap());
    let mut tool_robot = ex_robot.to_vec();
    tool_robot.extend_from_slice(b"\n[[tool]]\nname = \"g\"\nxyz = [10.0, -20.0, 150.0]\nrpy_deg = [5.0, 80.0, -30.0]\n");
    let meta = b"[report]\ncustomer = \"ACME\"\nrobot_model = \"IRB\"\ndate = 2026-12-21\ntemperature_c = 21.5\n".to_vec();
    // a shard spec (study plan) carrying the robot file's text
    let cfg = dir.join("s8-study.toml");
    std::fs::write(&cfg, "seed = 3\ntrials = 1\nrobot_file = \"robot.toml\"\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.02]\nposes = [4]\nreadings = [true]\n").unwrap();
    std::fs::write(dir.join("robot.toml"), exr_robot).unwrap();
    let specs = dir.join("s8-specs");
    ok(common::axcal(&["study", "plan", "--config", &p(&cfg), "--shards", "2", "--out", &p(&specs)]));
    let spec = std::fs::read(specs.join("shard-1-of-2.json")).unwrap();
    let opts = |t: &str| input(OPTIONS, Kind::Text, t.as_bytes().to_vec());
    let robot_r = || input("robot", Kind::Toml, exr_robot.to_vec());
    let id = ["identify", "--robot", "{robot}", "--measurements", "{meas}", "--out", "{out}", "--quiet", "{@options}"];
    let exr_val = read("example-readings/validation.csv");
    vec![
        Scenario {
            label: "identify options (terms)",
            args: argv(&id),
            inputs: vec![
                // `3:curve:10deg`: knots every 10°, the penalty by GCV;
                // the knot search of a bare `3:curve` (221 ms a run, 22 of
                // its 42 ms here) was most of the fuzz's identify time and
                // is a fit's choice, not an input's reading (tests/curve.rs)
                opts("--terms 2:scale,3:curve:10deg --cv-folds 3 --parallel-deg 1"),
                robot_r(),
                input("meas", Kind::Csv, read("example-readings/measurements.csv")),
            ],
            out: "result.json",
        },
        Scenario {
            label: "identify options (fix, drift)",
            args: argv(&id),
            inputs: vec![
                opts("--fix axis\u{1f}2 --fix-from nominal --drift 2"),
                robot_r(),
                input("meas", Kind::Csv, read("example-readings/measurements.csv")),
            ],
            out: "result.json",
        },
        Scenario {
            label: "verify options (terms)",
            args: argv(&[
                "verify",
                "--robot",
                "{robot}",
                "--result",
                "{result}",
                "--measurements",
                "{meas}",
                "--out",
                "{out}",
                "{@options}",
            ]),
            inputs: vec![opts("--worst 3"), robot_r(), input("result", Kind::Json, dir_terms.clone()), input("meas", Kind::Csv, exr_val)],
            out: "verify.json",
        },
        Scenario {
            label: "compensate poses",
            args: argv(&[
                "compensate",
                "--robot",
                "{robot}",
                "--result",
                "{result}",
                "--targets",
                "{targets}",
                "--out",
                "{out}",
                "{@options}",
            ]),
            inputs: vec![
                opts("--tol-um 1 --tol-urad 10"),
                input("robot", Kind::Toml, tool_robot.clone()),
                input("result", Kind::Json, ex_chain.to_vec()),
                input("targets", Kind::Csv, b"id,tool,x,y,z,rx,ry,rz\nA,g,700,100,900,10,20,30\nB,g,650,-50,1000,0,90,0\n".to_vec()),
            ],
            out: "comp.csv",
        },
        Scenario {
            label: "compensate poses (quaternions)",
            args: argv(&[
                "compensate",
                "--robot",
                "{robot}",
                "--result",
                "{result}",
                "--targets",
                "{targets}",
                "--out",
                "{out}",
                "{@options}",
            ]),
            inputs: vec![
                opts("--singular 0.5"),
                input("robot", Kind::Toml, tool_robot),
                input("result", Kind::Json, ex_chain.to_vec()),
                input(
                    "targets",
                    Kind::Csv,
                    b"id,tool,x,y,z,qw,qx,qy,qz\nA,g,700,100,900,1,0,0,0\nB,g,650,-50,1000,0.7071068,0,0.7071068,0\n".to_vec(),
                ),
            ],
            out: "comp.csv",
        },
        Scenario {
            label: "compensate (terms)",
            args: argv(&["compensate", "--robot", "{robot}", "--result", "{result}", "--targets", "{targets}", "--out", "{out}"]),
            inputs: vec![
                robot_r(),
                input("result", Kind::Json, dir_terms),
                input("targets", Kind::Csv, b"id,target,x,y,z\nA,S1,700,100,900\nB,S2,650,-50,1000\n".to_vec()),
            ],
            out: "comp.csv",
        },
        Scenario {
            label: "convert options",
            args: argv(&["convert", "--from", "{result}", "--robot", "{robot}", "--out", "{out}", "{@options}"]),
            inputs: vec![opts("--to joint-table"), input("result", Kind::Json, curve.clone()), robot_r()],
            out: "converted.txt",
        },
        Scenario {
            label: "convert options (base frame)",
            args: argv(&["convert", "--from", "{result}", "--robot", "{robot}", "--out", "{out}", "{@options}"]),
            inputs: vec![opts("--to dh --frame base --compare-nominal"), input("result", Kind::Json, exr_chain.to_vec()), robot_r()],
            out: "converted.txt",
        },
        Scenario {
            label: "report (meta, terms)",
            args: argv(&["report", "--result", "{result}", "--robot", "{robot}", "--meta", "{meta}", "--out", "{out}", "{@options}"]),
            inputs: vec![opts("--tolerance 0.5"), input("result", Kind::Json, curve), robot_r(), input("meta", Kind::Toml, meta)],
            out: "report",
        },
        Scenario {
            label: "iso9283 plan (result)",
            // `--centre` (the TCP at home, the default's point) given: a
            // truncation that drops `--cube 200` leaves `--cube auto`,
            // which about a centre is a bisection (31 ms) and without one
            // the workspace search (legitimate and bounded, 1.6 s of CPU:
            // 49 centres, a bisection each and a pattern search), the
            // longest runs of the fuzz (6-9 s of wall at load 4)
            args: argv(&[
                "iso9283",
                "plan",
                "--robot",
                "{robot}",
                "--result",
                "{result}",
                "--out",
                "{out}",
                "--centre",
                "855.873,153.181,1282.650",
                "{@options}",
            ]),
            inputs: vec![
                // the cube first: a truncation keeps it before the cycles
                opts("--cube 200 --cycles 2"),
                input("robot", Kind::Toml, ex_robot.to_vec()),
                input("result", Kind::Json, ex_chain.to_vec()),
            ],
            out: "test.csv",
        },
        Scenario {
            label: "plan options",
            args: argv(&["plan", "--robot", "{robot}", "--out", "{out}", "{@options}"]),
            inputs: vec![
                // the search's bounds first: a truncation that dropped
                // them (most did) ran the defaults' 32 candidates of 150
                // iterations, up to 9 s of wall at load 13
                opts("--candidates 1 --iterations 2 --budget 18 --mode sweeps --validation-poses 10"),
                input("robot", Kind::Toml, read("plan/robot.toml")),
            ],
            out: "plan.csv",
        },
        Scenario {
            label: "study plan",
            args: argv(&["study", "plan", "--config", "{study}", "--out", "{out}", "{@options}"]),
            inputs: vec![
                opts("--shards 2"),
                input("study", Kind::Toml, std::fs::read(&cfg).unwrap()),
                input("robot", Kind::Toml, exr_robot.to_vec()),
            ],
            out: "specs",
        },
        Scenario {
            label: "study run",
            args: argv(&["study", "run", "{spec}", "--out", "{out}", "--threads", "1"]),
            inputs: vec![input("spec", Kind::Json, spec)],
            out: "run",
        },
    ]
}

/// Issue #25: every input of every subcommand: plan's `--targets`, study
/// files (with a preset and with a robot file), study partials through
/// `study merge`, report's verification and robot inputs, and the options
/// of simulate and study (mutated as text, spliced into the arguments).
fn issue25_scenarios(dir: &Path, ex_robot: &[u8], exr_robot: &[u8], exr_chain: &[u8]) -> Vec<Scenario> {
    let plan_robot = read("plan/robot.toml");
    let text = String::from_utf8_lossy(&plan_robot).into_owned();
    let targets: String = text
        .split("[[target]]")
        .skip(1)
        .map(|t| format!("[[target]]{}", t.split("\n\n").next().unwrap_or("")))
        .collect::<Vec<_>>()
        .join("\n\n")
        + "\n";
    let study = b"seed = 2\ntrials = 2\nestimators = [\"chain\", \"circle\"]\nvalidation_poses = 3\n[grid]\nsigma = [0.01]\nposes = [5]\ntargets = [2]\n".to_vec();
    let study_file = b"seed = 3\ntrials = 1\nrobot_file = \"robot.toml\"\nestimators = [\"closed-form\", \"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.02, 0.05]\nposes = [4]\nreadings = [true]\n".to_vec();
    // Partials of a two-shard study, made here by the binary.
    let cfg = dir.join("merge-study.toml");
    std::fs::write(&cfg, "seed = 5\ntrials = 12\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nsigma = [0.01]\nposes = [4]\n")
        .unwrap();
    let shards = dir.join("merge-shards");
    for sh in ["0/2", "1/2"] {
        let o = common::axcal(&["study", "--config", cfg.to_str().unwrap(), "--out", shards.to_str().unwrap(), "--shard", sh]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let p0 = std::fs::read(shards.join("partials-0-of-2.json")).unwrap();
    let p1 = std::fs::read(shards.join("partials-1-of-2.json")).unwrap();
    // A verification file for report.
    let vf = dir.join("verify.json");
    let (r, res, m) = (dir.join("vr.toml"), dir.join("vres.json"), fixture("example-readings/validation.csv"));
    std::fs::write(&r, exr_robot).unwrap();
    std::fs::write(&res, exr_chain).unwrap();
    let o = common::axcal(&[
        "verify",
        "--robot",
        r.to_str().unwrap(),
        "--result",
        res.to_str().unwrap(),
        "--measurements",
        &m,
        "--out",
        vf.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let verify = std::fs::read(&vf).unwrap();
    let opts = |t: &str| input(OPTIONS, Kind::Text, t.as_bytes().to_vec());
    // An ISO 9283 run: a test file planned for the plan fixture's cell, its
    // simulated measurements and their evaluation (made by the binary).
    let iso = dir.join("iso");
    let pr = fixture("plan/robot.toml");
    let (test, sim) = (iso.join("test.csv"), iso.join("sim"));
    std::fs::create_dir_all(&iso).unwrap();
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // 8 cycles, drift groups of 3: two groups and a trailing 2 cycles left out
    ok(common::axcal(&["iso9283", "plan", "--robot", &pr, "--cycles", "8", "--out", test.to_str().unwrap()]));
    ok(common::axcal(&[
        "simulate",
        "--robot",
        &pr,
        "--iso",
        test.to_str().unwrap(),
        "--repeatability",
        "0.01",
        "--out-dir",
        sim.to_str().unwrap(),
    ]));
    let iso_json = iso.join("iso.json");
    let sim_robot = sim.join("robot.toml");
    ok(common::axcal(&[
        "iso9283",
        "evaluate",
        "--robot",
        sim_robot.to_str().unwrap(),
        "--measurements",
        sim.join("iso.csv").to_str().unwrap(),
        "--commanded",
        test.to_str().unwrap(),
        "--out",
        iso_json.to_str().unwrap(),
        "--drift-cycles",
        "3",
    ]));
    let (iso_robot, iso_meas, iso_test, iso_eval) = (
        std::fs::read(&sim_robot).unwrap(),
        std::fs::read(sim.join("iso.csv")).unwrap(),
        std::fs::read(&test).unwrap(),
        std::fs::read(&iso_json).unwrap(),
    );
    vec![
        Scenario {
            label: "report (iso)",
            args: argv(&["report", "--result", "{result}", "--iso", "{iso}", "--out", "{out}"]),
            inputs: vec![input("result", Kind::Json, exr_chain.to_vec()), input("iso", Kind::JsonFields, iso_eval)],
            out: "report",
        },
        Scenario {
            label: "iso9283 evaluate",
            args: argv(&[
                "iso9283",
                "evaluate",
                "--robot",
                "{robot}",
                "--measurements",
                "{meas}",
                "--commanded",
                "{test}",
                "--out",
                "{out}",
                "--drift-cycles",
                "3",
                // a Monte Carlo of 50 trials a batch, at most 4 batches (the
                // default 1,000 and 100): the same code on every input, at
                // a twentieth of the cost that was most of these runs' CPU
                // (session 17; the default's figures are tests/iso9283.rs's)
                "--mc-batch",
                "50",
                "--mc-max-batches",
                "4",
            ]),
            inputs: vec![input("robot", Kind::Toml, iso_robot), input("meas", Kind::Csv, iso_meas), input("test", Kind::Csv, iso_test)],
            out: "iso.json",
        },
        Scenario {
            label: "plan --targets",
            args: argv(&["plan", "--robot", "{robot}", "--targets", "{targets}", "--out", "{out}", "--mode", "sweeps", "--budget", "18", "--iterations", "2", "--candidates", "1", "--validation-poses", "10"]),
            inputs: vec![input("robot", Kind::Toml, plan_robot.clone()), input("targets", Kind::Toml, targets.into_bytes())],
            out: "plan.csv",
        },
        Scenario {
            label: "study (preset)",
            args: argv(&["study", "--config", "{study}", "--out", "{out}", "--threads", "1"]),
            inputs: vec![input("study", Kind::Toml, study)],
            out: "study",
        },
        Scenario {
            label: "study (robot file)",
            args: argv(&["study", "--config", "{study}", "--out", "{out}", "--threads", "1"]),
            inputs: vec![input("study", Kind::Toml, study_file), input("robot", Kind::Toml, exr_robot.to_vec())],
            out: "study",
        },
        Scenario {
            label: "study merge",
            args: argv(&["study", "merge", "{dir}", "--out", "{out}"]),
            inputs: vec![input("partials-0-of-2", Kind::Json, p0), input("partials-1-of-2", Kind::Json, p1)],
            out: "merged",
        },
        Scenario {
            label: "report (verify, robot)",
            args: argv(&["report", "--result", "{result}", "--verify", "{verify}", "--robot", "{robot}", "--out", "{out}"]),
            inputs: vec![
                input("result", Kind::Json, exr_chain.to_vec()),
                input("verify", Kind::Json, verify),
                input("robot", Kind::Toml, exr_robot.to_vec()),
            ],
            out: "report",
        },
        Scenario {
            label: "simulate options",
            args: argv(&["simulate", "--robot", "{robot}", "--out-dir", "{out}", "{@options}"]),
            inputs: vec![
                opts("--poses 4 --validation 2 --seed 3 --noise 0.01 --targets 2 --target-distance 100 --range-deg 90 --range-p 50 --outliers 0.1"),
                input("robot", Kind::Toml, ex_robot.to_vec()),
            ],
            out: "sim",
        },
        Scenario {
            label: "simulate options (readings)",
            args: argv(&["simulate", "--robot", "{robot}", "--out-dir", "{out}", "{@options}"]),
            inputs: vec![
                opts("--readings --free-poses 6 --validation 2 --seed 4 --tracker-range 0.01 --tracker-angle-urad 5 --targets 1 --inject 2:scale=3e-4"),
                input("robot", Kind::Toml, exr_robot.to_vec()),
            ],
            out: "sim",
        },
        Scenario {
            label: "study options",
            args: argv(&["study", "--config", "{study}", "--out", "{out}", "{@options}"]),
            inputs: vec![opts("--shard 1/3 --threads 2"), input("study", Kind::Toml, b"trials = 25\nestimators = [\"chain\"]\nvalidation_poses = 2\n[grid]\nposes = [4]\n".to_vec())],
            out: "study",
        },
    ]
}

/// Values an added option takes: the edges of numbers, and words.
const OPTION_VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "3",
    "1e308",
    "-1e308",
    "5e-324",
    "nan",
    "inf",
    "-inf",
    "1e9",
    "4294967296",
    "18446744073709551616",
    "255",
    "100000",
    "0.5",
    "1/1",
    "0/0",
    "3/2",
    "auto",
    "none",
    "x",
    "",
    "1,2,3",
    "2:scale=1e9",
    "joint\u{1f}2\u{1f}*",
];

/// The options of subcommand `sub` that take a value other than a path
/// (read from its `--help`): what the fuzz adds to an options input.
fn value_options(sub: &str) -> Vec<String> {
    let mut a: Vec<&str> = sub.split(' ').collect();
    a.push("--help");
    let help = String::from_utf8_lossy(&common::axcal(&a).stdout).into_owned();
    const PATHS: &[&str] = &[
        "--robot",
        "--result",
        "--measurements",
        "--out",
        "--out-dir",
        "--config",
        "--plan",
        "--iso",
        "--verify",
        "--meta",
        "--update",
        "--commanded",
        "--from",
        "--help",
        "--spec",
    ];
    let words = ["file", "File", "CSV", "JSON", "TOML", "log", "older", "Write"];
    help.lines()
        .filter_map(|l| {
            let t = l.trim_start();
            let name = t.strip_prefix("-h, ").unwrap_or(t).split_whitespace().next()?;
            let path = PATHS.contains(&name) || words.iter().any(|w| t.contains(w)) || (sub == "plan" && name == "--targets");
            (name.starts_with("--") && !path).then(|| name.to_owned())
        })
        .collect()
}

/// The subcommand a scenario runs (`study merge`, `iso9283 plan`: two words).
fn subcommand(args: &[String]) -> String {
    match (args[0].as_str(), args.get(1)) {
        ("study" | "iso9283", Some(w)) if !w.starts_with('-') => format!("{} {w}", args[0]),
        (c, _) => c.to_owned(),
    }
}

/// Arguments as given (one may hold spaces, as `--columns x=X [in]`).
fn argv(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| (*s).to_owned()).collect()
}

/// The importers (SA exports with a joint log, a delimited file with its
/// own columns), a robot read from a URDF, simulate, plan and report.
fn more_scenarios(dir: &Path, exr_robot: &[u8], ex_robot: &[u8], ex_chain: &[u8], exr_chain: &[u8]) -> Vec<Scenario> {
    let id = ["identify", "--robot", "{robot}", "--measurements", "{meas}", "--out", "{out}"];
    let with = |extra: &[&str]| argv(&[&id[..], extra].concat());
    let robot = || input("robot", Kind::Toml, exr_robot.to_vec());
    let mut s = vec![
        Scenario {
            label: "identify (SA export, m, joint log in rad)",
            args: with(&["--length-unit", "m", "--poses", "{log}", "--angle-unit", "rad"]),
            inputs: vec![
                robot(),
                input("meas", Kind::Text, read("import/sa_export_m.txt")),
                input("log", Kind::Csv, read("import/joint_log_rad.csv")),
            ],
            out: "result.json",
        },
        Scenario {
            label: "identify (SA one-name export, uncertainties)",
            args: with(&["--sa-split", "_", "--poses", "{log}", "--angle-unit", "rad"]),
            inputs: vec![
                robot(),
                input("meas", Kind::Text, read("import/sa_one_name_unc.txt")),
                input("log", Kind::Csv, read("import/joint_log_rad.csv")),
            ],
            out: "result.json",
        },
        Scenario {
            label: "identify (SA comma export with extras)",
            args: with(&["--sa-pose", "target", "--poses", "{log}", "--angle-unit", "rad"]),
            inputs: vec![
                robot(),
                input("meas", Kind::Csv, read("import/sa_comma_extras.txt")),
                input("log", Kind::Csv, read("import/joint_log_rad.csv")),
            ],
            out: "result.json",
        },
        Scenario {
            label: "identify (delimited, semicolons, decimal comma, inches)",
            args: with(&[
                "--format",
                "delimited",
                "--decimal-comma",
                "--length-unit",
                "in",
                "--columns",
                "pose=Point,joint=Axis,target=SMR,x=X [in],y=Y [in],z=Z [in],q1=A1,q2=A2,q3=A3,q4=A4,q5=A5,q6=A6",
            ]),
            inputs: vec![robot(), input("meas", Kind::Csv, read("import/tracker_semicolon_in.csv"))],
            out: "result.json",
        },
        Scenario {
            label: "simulate",
            args: argv(&["simulate", "--robot", "{robot}", "--out-dir", "{out}", "--poses", "4", "--validation", "2", "--seed", "3"]),
            inputs: vec![input("robot", Kind::Toml, ex_robot.to_vec())],
            out: "sim",
        },
        Scenario {
            label: "plan",
            args: argv(&[
                "plan",
                "--robot",
                "{robot}",
                "--out",
                "{out}",
                "--mode",
                "free",
                "--budget",
                "18",
                "--iterations",
                "2",
                "--candidates",
                "1",
                "--validation-poses",
                "10",
            ]),
            inputs: vec![input("robot", Kind::Toml, read("plan/robot.toml"))],
            out: "plan.csv",
        },
    ];
    for result in [ex_chain, exr_chain] {
        s.push(Scenario {
            label: "report",
            args: argv(&["report", "--result", "{result}", "--out", "{out}"]),
            inputs: vec![input("result", Kind::Json, result.to_vec())],
            out: "report",
        });
    }
    // A UR5 robot file whose nominal model and limits come from a URDF
    // beside it (`file = "ur5.urdf"`), with data simulated here.
    let sim = dir.join("ur5-sim");
    let o = common::axcal(&[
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
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ur5_meas = std::fs::read(sim.join("measurements.csv")).unwrap();
    s.push(Scenario {
        label: "identify (robot from a URDF)",
        args: argv(&id),
        inputs: vec![
            input("robot", Kind::Toml, read("ur5/robot-urdf.toml")),
            input("ur5", Kind::Xml, read("ur5/ur5.urdf")),
            input("meas", Kind::Csv, ur5_meas),
        ],
        out: "result.json",
    });
    s
}

/// What went wrong in one run, with how to reproduce it.
struct Failure {
    what: String,
}

/// Words that are a non-finite number in text output.
fn non_finite_word(text: &str) -> Option<String> {
    text.split(|c: char| !(c.is_ascii_alphanumeric()))
        .find(|w| matches!(w.to_ascii_lowercase().as_str(), "nan" | "inf" | "infinity"))
        .map(str::to_owned)
}

/// The path of the first null not at a field of `allowed` (or a
/// provenance option that was not given).
fn bad_null(v: &serde_json::Value, path: &str, allowed: &[&str]) -> Option<String> {
    match v {
        serde_json::Value::Null => {
            let field = path.rsplit('.').next().unwrap_or("");
            let ok = allowed.contains(&field) || path.starts_with(".provenance.options.");
            (!ok).then(|| path.to_owned())
        }
        serde_json::Value::Array(a) => a.iter().enumerate().find_map(|(i, x)| bad_null(x, &format!("{path}[{i}]"), allowed)),
        serde_json::Value::Object(m) => m.iter().find_map(|(k, x)| bad_null(x, &format!("{path}.{k}"), allowed)),
        _ => None,
    }
}

/// compensate's CSV: every row whose status is "ok" has only finite numbers;
/// other rows may leave the joint values empty (documented), never non-finite.
fn check_compensate(text: &str) -> Option<String> {
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next()?.split(',').collect();
    let st = head.iter().position(|h| *h == "status")?;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let ok = f.get(st) == Some(&"ok");
        for (i, v) in f.iter().enumerate().skip(2) {
            if i == st {
                continue;
            }
            let good = v.parse::<f64>().is_ok_and(f64::is_finite) || (!ok && v.is_empty());
            if !good {
                return Some(format!("compensate row '{l}': field {} = '{v}'", head.get(i).unwrap_or(&"?")));
            }
        }
    }
    None
}

fn check_outputs(out: &Path, stdout: &str, name: &str, sub: &str, inside: bool) -> Option<String> {
    if let Some(w) = non_finite_word(stdout) {
        return Some(format!("stdout holds '{w}'"));
    }
    if out.is_dir() {
        // simulate's and report's folders: every file they wrote
        let mut files: Vec<PathBuf> = std::fs::read_dir(out).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
        files.sort();
        return files.iter().find_map(|f| {
            let n = f.file_name()?.to_str()?.to_owned();
            check_outputs(f, "", &n, sub, true).map(|p| format!("{name}/{p}"))
        });
    }
    let text = std::fs::read_to_string(out).ok()?;
    if name.ends_with(".json") {
        let v: serde_json::Value = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => return Some(format!("{name} is not JSON: {e}")),
        };
        let allowed = nullable_fields(sub, name, inside);
        return bad_null(&v, "", &allowed).map(|p| format!("{name}: null at {p}"));
    }
    if let Some(w) = non_finite_word(&text) {
        return Some(format!("{name} holds '{w}'"));
    }
    if name == "comp.csv" {
        return check_compensate(&text);
    }
    None
}

/// A message's own defects: a number echoed in full (more than 20 digits:
/// 1e308 as 309 digits) or the message cut at its end.
fn check_message(l: &str) -> Option<String> {
    let longest = l.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0);
    if longest > 20 {
        return Some(format!("a {longest}-digit number in the message"));
    }
    if l.ends_with('…') {
        return Some("the message is cut".into());
    }
    None
}

/// exit 2 after a mutated option: the parser's refusal (`error: …`, clap's
/// usage lines after it) or axcal's one line `axcal: error: …`; no panic.
fn check_option_refusal(stderr: &str, typed: &[u8]) -> Option<String> {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.starts_with("axcal: warning:")).collect();
    let first = lines.first().copied().unwrap_or("");
    if stderr.contains("panicked") {
        return Some("a panic".into());
    }
    // axcal's own refusal, or the parser's on one line (`axcal: unexpected
    // argument '--x' found (see --help)`), about what was typed: an option
    // the options name (`--cube`, also as `--cube=…`) or a typed word quoted
    // (`'-2'`). Any other `axcal: …` line (a degenerate fit's message, a
    // refusal of something no option says) is judged as an input run's
    // refusal is ([`check_refusal`]: a documented row or an input's line).
    if first.starts_with("axcal: ") && lines.len() == 1 && names_typed(first, typed) {
        // (a long number the user typed is echoed as typed, quoted)
        let typed = String::from_utf8_lossy(typed);
        let own = first.split(|c: char| !c.is_ascii_digit()).filter(|w| w.len() > 20).all(|w| typed.contains(w));
        return if own && !first.ends_with('…') { None } else { check_message(first) };
    }
    // an option naming a file that cannot be read (`--poses 0`): the file
    // refusal `PATH: problem`, PATH a word of the typed options
    let typed = String::from_utf8_lossy(typed);
    if lines.len() == 1 && first.split_once(": ").is_some_and(|(p, _)| !p.is_empty() && typed.split_whitespace().any(|w| w == p)) {
        return check_message(first);
    }
    Some(format!("not an option refusal: '{first}'"))
}

/// Whether the refusal `line` is about what the options `typed` say: it
/// holds an option they name (a word beginning `--`, before any `=`) or a
/// typed word (or the value after an option's `=`) in quotes.
fn names_typed(line: &str, typed: &[u8]) -> bool {
    // the parser's refusal of an option the command line lacks (one the
    // typed options need, `--tool` without `--orientation`, or one they
    // dropped) names no typed word
    if line.starts_with("axcal: the following required arguments were not provided: --") {
        return true;
    }
    let typed = String::from_utf8_lossy(typed);
    let words = typed.split(|c: char| c.is_whitespace() || c == '\0').filter(|w| !w.is_empty()).map(|w| w.replace('\u{1f}', " "));
    words.into_iter().any(|w| {
        let (opt, value) = w.split_once('=').map_or((w.as_str(), None), |(o, v)| (o, Some(v)));
        let option = opt.len() > 2 && opt.starts_with("--") && line.split(|c: char| !(c.is_alphanumeric() || c == '-')).any(|t| t == opt);
        // `--=x` (a long option of no name): the parser names it '--'
        let nameless = opt == "--" && value.is_some() && line.contains("'--'");
        // the parser reads a word `-X…` as the short flag `-X` (`-inf`: '-i')
        let short = w.starts_with('-') && !w.starts_with("--") && line.contains(&format!("'{}'", w.chars().take(2).collect::<String>()));
        option || nameless || short || line.contains(&format!("'{w}'")) || value.is_some_and(|v| line.contains(&format!("'{v}'")))
    })
}

/// exit 2 after a mutated option: the option's refusal
/// ([`check_option_refusal`]), or an input's refusal at its line
/// ([`check_refusal`]): an option may change how an input is read
/// (`--decimal-comma` on a file with decimal points is refused at FILE:2).
fn check_options_run(stderr: &str, typed: &[u8], inputs: &[PathBuf], dir: &Path) -> Option<String> {
    let problem = check_option_refusal(stderr, typed)?;
    check_refusal(stderr, inputs, dir).map(|_| problem)
}

/// exit 2: one line (warnings aside) that begins with an input's path and a line.
fn check_refusal(stderr: &str, inputs: &[PathBuf], dir: &Path) -> Option<String> {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.starts_with("axcal: warning:")).collect();
    if lines.len() != 1 {
        return Some(format!("{} lines on stderr", lines.len()));
    }
    let l = lines[0];
    if let Some(m) = check_message(l) {
        return Some(m);
    }
    let whole = |begin: &str, rest: &str| whole_table().iter().any(|(b, ws)| b == begin && ws.iter().any(|w| rest.contains(w.as_str())));
    for (b, ws) in whole_table() {
        // an option the inputs make impossible: its phrase right after the option's prefix
        let Some(rest) = l.strip_prefix(b.as_str()) else { continue };
        if !b.starts_with("FILE") && !b.starts_with("DIR") && ws.iter().any(|w| rest.starts_with(w.as_str())) {
            return None;
        }
    }
    if let Some(rest) = l.strip_prefix(&format!("{}: ", dir.display())) {
        if whole("DIR: ", rest) {
            return None;
        }
    }
    for p in inputs {
        let Some(rest) = l.strip_prefix(&format!("{}:", p.display())) else { continue };
        let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
        if digits > 0 && rest[digits..].starts_with(": ") {
            return None;
        }
        if let Some(rest) = rest.strip_prefix(' ') {
            if whole("FILE: ", rest) {
                return None;
            }
        }
        return Some("FILE: without a line".into());
    }
    Some("does not begin with an input's path".into())
}

/// The refusal checks read docs/formats.md's table as written: every
/// phrase of a cell, an option's phrase right after its prefix.
#[test]
fn refusal_checks_read_every_phrase_and_the_option_phrase_in_place() {
    let t = "<!-- fuzz: t -->\n| a | b |\n|---|---|\n| `FILE: ` (`x`) | `one` or `two` |\n<!-- end -->\n";
    assert_eq!(doc_table_of(t, "t"), [[vec!["FILE: ", "x"], vec!["one", "two"]]]);
    let dir = Path::new("/nowhere");
    let opt = whole_table().iter().find(|(b, _)| b.starts_with("axcal: ")).expect("an option's row");
    let (b, w) = (&opt.0, &opt.1[0]);
    assert_eq!(check_refusal(&format!("{b}{w}1.0 mm"), &[], dir), None);
    assert!(check_refusal(&format!("{b}something else; {w}1.0 mm"), &[], dir).is_some(), "the phrase after other words");
    let input = PathBuf::from("/nowhere/r.toml");
    for (b, ws) in whole_table().iter().filter(|(b, _)| b == "FILE: ") {
        for w in ws {
            assert_eq!(check_refusal(&format!("/nowhere/r.toml: robot: {w} (x)"), std::slice::from_ref(&input), dir), None, "{b}{w}");
        }
    }
    assert!(check_refusal("/nowhere/r.toml: robot: a phrase of no row", &[input], dir).is_some());
    // seed 5, run #17944: `iso9283 plan --result` of a robot file whose
    // nominal model the result's calibrated model does not follow (d = 4e5)
    let far = "axcal: error: invalid option: the calibrated model does not reach pose (855.9, 153.2, 400837.6): unreachable";
    assert_eq!(check_refusal(far, &[], dir), None, "the documented row");
}

/// After a mutated option, an input's refusal at its line passes (it was
/// rejected: `--decimal-comma` added to a convert of a file separated by
/// ',' is refused at FILE:2, seen in a draw); a line of no input, a
/// whole-file message of no row, a panic do not.
#[test]
fn an_option_may_make_an_input_refused_at_its_line() {
    let dir = Path::new("/nowhere");
    let input = PathBuf::from("/nowhere/sa.csv");
    let inputs = std::slice::from_ref(&input);
    let typed = b"--from spatial-analyzer --decimal-comma";
    let at2 = "/nowhere/sa.csv:2: the header is separated by ',' but --decimal-comma needs another delimiter (give --delimiter ';' or tab)";
    assert_eq!(check_options_run(at2, typed, inputs, dir), None);
    assert_eq!(check_options_run(&format!("axcal: warning: w\n{at2}\n"), typed, inputs, dir), None);
    assert!(
        check_options_run("axcal: error: invalid option: --cycles 1: must be at least 2", typed, inputs, dir).is_some(),
        "an option not typed"
    );
    let cycles = b"--cycles 1 --cube 200";
    assert_eq!(check_options_run("axcal: error: invalid option: --cycles 1: must be at least 2", cycles, inputs, dir), None);
    assert_eq!(check_options_run("axcal: invalid value 'x' for '--cube <CUBE>' (see --help)", b"--cube=x", inputs, dir), None);
    assert_eq!(check_options_run("axcal: unexpected argument '-2' found (see --help)", b"--cube -2", inputs, dir), None);
    assert_eq!(check_options_run("axcal: unexpected argument '-i' found (see --help)", b"--cube -inf", inputs, dir), None);
    assert!(check_options_run("axcal: unexpected argument '-i' found (see --help)", b"--cube 1", inputs, dir).is_some());
    assert_eq!(check_options_run("axcal: unexpected argument '-'' found (see --help)", b"-'shards 2", inputs, dir), None);
    // seed 11, run #6050 (session 15): `--=terations 2`, named '--' by the parser
    let nameless = "axcal: unexpected argument '--' found (see --help)";
    assert_eq!(check_options_run(nameless, b"--candidates 1 --=terations 2", inputs, dir), None);
    assert!(check_options_run(nameless, b"--candidates 1", inputs, dir).is_some());
    let missing = "axcal: the following required arguments were not provided: --orientation <ORIENTATION> (see --help)";
    assert_eq!(check_options_run(missing, b"--tool g", inputs, dir), None);
    // a refusal naming nothing typed: a degenerate fit's message is no option's refusal
    assert!(check_options_run("axcal: error: sweep 'j1': the targets move too little", cycles, inputs, dir).is_some());
    assert!(check_options_run("axcal: error: invalid option: --cubes 1", cycles, inputs, dir).is_some(), "a longer option's name");
    assert!(check_options_run("/nowhere/other.csv:2: x", typed, inputs, dir).is_some());
    assert!(check_options_run("/nowhere/sa.csv: a phrase of no row", typed, inputs, dir).is_some());
    assert!(check_options_run(&format!("{at2}\nthread 'main' panicked at src/x.rs:1:1"), typed, inputs, dir).is_some());
}

/// A temporary file of an atomic write (`.NAME.tmpPID`) left in `dir` or
/// a folder in it.
fn temp_file_left(dir: &Path) -> Option<String> {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).ok()?.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n.to_string_lossy().contains(".tmp")) {
                return Some(p.display().to_string());
            }
        }
    }
    None
}

/// The command line's own code (src/cli/), compiled into this test as the
/// Python wheel compiles it (python/src/lib.rs): the fuzz runs it in
/// worker processes, many runs each, instead of starting the binary once a
/// run (the start of a process, 2-3 ms, was most of a cheap run's cost).
#[allow(dead_code)]
#[path = "../src/cli/mod.rs"]
mod cli;

/// A worker process: this test binary started again with
/// `AXCAL_FUZZ_WORKER` set, running [`fuzz_worker`]. It reads one run a
/// line on standard input (the run's folder, then the arguments, as JSON),
/// points its standard output and error at `stdout` and `stderr` files in
/// that folder, calls the binary's `main_code` (what `axcal`'s `main`
/// calls) and answers with the exit status (101 for a panic, as the
/// binary's). A run that does not answer within [`HANG`] is killed with its
/// worker; a worker that dies (abort, stack overflow) names the run it died
/// in. The worker is started afresh after either, and after a panic.
struct Worker {
    child: Option<Running>,
    /// CPU time the runs took in the workers (ns), for the printed figures.
    cpu_ns: i64,
    /// Run the binary itself instead ([`binary_and_worker_agree`]).
    binary: bool,
    /// The last run's exit status.
    last: i32,
}

/// A running worker: the process, its standard input, and its answers
/// (exit status and CPU ns; None once it has gone).
type Running = (std::process::Child, std::process::ChildStdin, std::sync::mpsc::Receiver<Option<(i32, i64)>>);

/// The worker's answer line begins with this (libtest's own lines do not).
const ANSWER: &str = "@@axcal-fuzz-exit ";

impl Worker {
    fn new() -> Self {
        Worker { child: None, cpu_ns: 0, binary: false, last: -1 }
    }

    #[cfg(unix)]
    fn start() -> Running {
        use std::io::BufRead;
        let mut child = Command::new(std::env::current_exe().expect("the test binary"))
            .args(["fuzz_worker", "--exact", "--ignored", "--nocapture", "--test-threads=1", "-q"])
            .env("AXCAL_FUZZ_WORKER", "1")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start a fuzz worker");
        let (stdin, stdout) = (child.stdin.take().unwrap(), child.stdout.take().unwrap());
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(stdout).lines() {
                let Ok(l) = l else { break };
                if let Some(c) = l.strip_prefix(ANSWER) {
                    let mut w = c.split_whitespace().map(|w| w.parse::<i64>().ok());
                    let (code, ns) = (w.next().flatten(), w.next().flatten().unwrap_or(0));
                    if tx.send(code.map(|c| (c as i32, ns))).is_err() {
                        break;
                    }
                }
            }
            let _ = tx.send(None); // the worker has gone
        });
        (child, stdin, rx)
    }

    fn stop(&mut self) {
        if let Some((mut c, stdin, _)) = self.child.take() {
            drop(stdin);
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// The binary itself, once a run (and where there are no descriptors to point).
    fn run_binary(argv: &[String], so: &Path, se: &Path) -> Result<i32, String> {
        let mut child = Command::new(env!("CARGO_BIN_EXE_axcal"))
            .args(argv)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(so).unwrap())
            .stderr(std::fs::File::create(se).unwrap())
            .spawn()
            .expect("run axcal");
        let t0 = Instant::now();
        loop {
            if let Some(s) = child.try_wait().unwrap() {
                return Ok(s.code().unwrap_or(-1));
            }
            if t0.elapsed() > HANG {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("no exit after {} s: {argv:?}", HANG.as_secs()));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Runs `argv` (without argv[0]) in the worker; its exit status, or what went wrong.
    fn run(&mut self, argv: &[String], so: &Path, se: &Path) -> Result<i32, String> {
        let r = if self.binary || cfg!(not(unix)) { Self::run_binary(argv, so, se) } else { self.run_in_worker(argv, so, se) };
        self.last = *r.as_ref().unwrap_or(&-1);
        r
    }

    #[cfg(not(unix))]
    fn run_in_worker(&mut self, argv: &[String], so: &Path, se: &Path) -> Result<i32, String> {
        Self::run_binary(argv, so, se)
    }

    #[cfg(unix)]
    fn run_in_worker(&mut self, argv: &[String], so: &Path, se: &Path) -> Result<i32, String> {
        use std::io::Write;
        if self.child.is_none() {
            self.child = Some(Self::start());
        }
        let (child, stdin, rx) = self.child.as_mut().unwrap();
        let line = serde_json::json!({ "stdout": so, "stderr": se, "argv": argv }).to_string();
        if writeln!(stdin, "{line}").and_then(|_| stdin.flush()).is_err() {
            self.stop();
            return Err("the fuzz worker took no run (it had gone)".into());
        }
        let (pid, t0) = (child.id(), Instant::now());
        let c0 = proc_cpu(pid);
        let answer = loop {
            match rx.recv_timeout(Duration::from_millis(500)) {
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    let cpu = proc_cpu(pid).zip(c0).map(|(a, b)| a - b);
                    let over = match cpu {
                        Some(c) => c > HANG.as_secs_f64() || t0.elapsed() > HANG_WALL,
                        None => t0.elapsed() > HANG,
                    };
                    if over {
                        break Err(());
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break Ok(None),
                Ok(a) => break Ok(a),
            }
        };
        let died = match answer {
            Ok(Some((c, ns))) => {
                self.cpu_ns += ns;
                if c != 0 && c != 2 {
                    self.stop(); // a panic may leave the worker's state poisoned
                }
                return Ok(c);
            }
            Ok(None) => {
                let st = child.wait().ok();
                format!("the run killed its process ({st:?}): {argv:?}")
            }
            Err(()) => format!("no exit after {} s of CPU ({:.0} s wall): {argv:?}", HANG.as_secs(), t0.elapsed().as_secs_f64()),
        };
        self.stop();
        Err(died)
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Not a test: the body of a fuzz worker process ([`Worker`]), which the
/// fuzz test starts by name with `--ignored` and `AXCAL_FUZZ_WORKER` set.
/// Ignored, so that the test binary's own run never counts it as a pass;
/// run by hand without the variable it fails, saying why.
#[test]
#[ignore = "the fuzz test's worker process, started by mutated_inputs_exit_0_or_2_with_clean_output"]
fn fuzz_worker() {
    assert!(
        std::env::var_os("AXCAL_FUZZ_WORKER").is_some(),
        "fuzz_worker is the fuzz test's worker process, not a test: it reads runs on standard input when AXCAL_FUZZ_WORKER is set"
    );
    // The binary's main thread has 8 MiB of stack; libtest's threads 2.
    std::thread::Builder::new().stack_size(8 << 20).spawn(worker_loop).unwrap().join().unwrap();
}

#[cfg(unix)]
fn worker_loop() {
    use std::io::{BufRead, Write};
    use std::os::fd::{AsRawFd, FromRawFd};
    extern "C" {
        fn dup(fd: i32) -> i32;
        fn dup2(fd: i32, to: i32) -> i32;
        fn clock_gettime(clock: i32, t: *mut [i64; 2]) -> i32;
    }
    // The worker's CPU time (all its threads), ns: CLOCK_PROCESS_CPUTIME_ID.
    let cpu = || {
        let mut t = [0i64; 2];
        // SAFETY: clock_gettime(2) writes one timespec (two 64-bit fields on Linux x86-64 and aarch64).
        unsafe { clock_gettime(2, &mut t) };
        t[0] * 1_000_000_000 + t[1]
    };
    // SAFETY: dup(2) of the process's own standard descriptors.
    let (out1, err2) = unsafe { (dup(1), dup(2)) };
    assert!(out1 >= 0 && err2 >= 0, "dup");
    // SAFETY: `out1` is a descriptor this process just made and owns.
    let mut answers = unsafe { std::fs::File::from_raw_fd(out1) };
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        let v: serde_json::Value = serde_json::from_str(&line).expect("a run from the fuzz test");
        let file = |k: &str| std::fs::File::create(v[k].as_str().unwrap()).unwrap();
        let (so, se) = (file("stdout"), file("stderr"));
        let mut args: Vec<std::ffi::OsString> = vec!["axcal".into()];
        args.extend(v["argv"].as_array().unwrap().iter().map(|a| a.as_str().unwrap().into()));
        let _ = std::io::stdout().flush();
        // SAFETY: dup2(2) onto this process's descriptors 1 and 2, from files it holds open.
        unsafe {
            dup2(so.as_raw_fd(), 1);
            dup2(se.as_raw_fd(), 2);
        }
        let c0 = cpu();
        let code = std::panic::catch_unwind(|| cli::entry::main_code(args)).map_or(101, i32::from);
        let used = cpu() - c0;
        let _ = std::io::stdout().flush();
        // SAFETY: as above, back to the descriptors saved at the start.
        unsafe {
            dup2(out1, 1);
            dup2(err2, 2);
        }
        if writeln!(answers, "{ANSWER}{code} {used}").and_then(|_| answers.flush()).is_err() || code == 101 {
            break;
        }
    }
}

/// Elsewhere [`Worker`] starts the binary once a run: no worker.
#[cfg(not(unix))]
fn worker_loop() {}

/// The calling thread's CPU time (s): CLOCK_THREAD_CPUTIME_ID (0 elsewhere).
fn thread_cpu() -> f64 {
    #[cfg(unix)]
    {
        extern "C" {
            fn clock_gettime(clock: i32, t: *mut [i64; 2]) -> i32;
        }
        let mut t = [0i64; 2];
        // SAFETY: clock_gettime(2) writes one timespec (two 64-bit fields on Linux x86-64 and aarch64).
        unsafe { clock_gettime(3, &mut t) };
        t[0] as f64 + t[1] as f64 * 1e-9
    }
    #[cfg(not(unix))]
    {
        0.0
    }
}

/// Runs one mutated scenario in `dir`; a failure keeps `dir`.
fn run_one(sc: &Scenario, which: usize, mutated: &[u8], dir: &Path, worker: &mut Worker) -> Option<String> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let mut paths = Vec::new();
    for (i, inp) in sc.inputs.iter().enumerate() {
        let ext = match inp.kind {
            Kind::Csv => "csv",
            Kind::Toml => "toml",
            Kind::Json | Kind::JsonFields => "json",
            Kind::Text => "txt",
            Kind::Xml => "urdf",
        };
        let p = dir.join(format!("{}.{ext}", inp.name));
        std::fs::write(&p, if i == which { mutated } else { &inp.bytes }).unwrap();
        paths.push(p);
    }
    let out = dir.join(sc.out);
    let argv: Vec<String> = sc
        .args
        .iter()
        .flat_map(|a| {
            if let Some(name) = a.strip_prefix("{@").and_then(|r| r.strip_suffix('}')) {
                // an options input: its words (as a shell would split them)
                let k = sc.inputs.iter().position(|i| i.name == name).expect("the options input");
                let bytes: &[u8] = if k == which { mutated } else { &sc.inputs[k].bytes };
                return String::from_utf8_lossy(bytes)
                    .split(|c: char| c.is_whitespace() || c == '\0')
                    .filter(|w| !w.is_empty())
                    // U+001F joins the words of one argument (`--fix "axis 2"`)
                    .map(|w| w.replace('\u{1f}', " "))
                    .collect::<Vec<_>>();
            }
            let mut a = a.replace("{out}", out.to_str().unwrap()).replace("{dir}", dir.to_str().unwrap());
            for (inp, p) in sc.inputs.iter().zip(&paths) {
                a = a.replace(&format!("{{{}}}", inp.name), p.to_str().unwrap());
            }
            vec![a]
        })
        .collect();
    let (so, se) = (dir.join("stdout"), dir.join("stderr"));
    let status = match worker.run(&argv, &so, &se) {
        Ok(c) => c,
        Err(p) => return Some(p),
    };
    let stdout = String::from_utf8_lossy(&std::fs::read(&so).unwrap()).into_owned();
    let stderr = String::from_utf8_lossy(&std::fs::read(&se).unwrap()).into_owned();
    let problem = match status {
        0 => check_outputs(&out, &stdout, sc.out, &subcommand(&sc.args), false),
        2 if sc.inputs[which].name == OPTIONS => check_options_run(&stderr, mutated, &paths, dir),
        2 => check_refusal(&stderr, &paths, dir),
        c => Some(format!("exit {c}")),
    };
    let changed = sc.inputs.iter().enumerate().zip(&paths).find(|((i, inp), p)| {
        let want: &[u8] = if *i == which { mutated } else { &inp.bytes };
        std::fs::read(p).ok().as_deref() != Some(want)
    });
    let problem = problem.or_else(|| changed.map(|((_, inp), _)| format!("input '{}' changed", inp.name)));
    let problem = problem.or_else(|| temp_file_left(dir).map(|f| format!("temporary file left: {f}")));
    problem.map(|p| format!("{p}; stderr: {}", axcal::error::cut(stderr.trim_end(), 300)))
}

/// Every scenario unmutated, through the binary and through a worker (in
/// two halves at once, each half's scenarios in turn through one worker,
/// so that what one run leaves in the process's statics meets the next):
/// both pass the checks (exit 0 with sane
/// outputs) with the same standard output and the same output files, byte
/// for byte once run-to-run fields are masked ([`masked_outputs`]; the
/// command line is kept, argv[0] named `axcal`), so that the worker runs
/// what the binary runs.
fn binary_and_worker_agree(scen: &[Scenario], root: &Path) {
    // two halves at once (a binary and a worker each), as the runs go
    let half = scen.len().div_ceil(2);
    std::thread::scope(|t| {
        let (a, b) = scen.split_at(half);
        let h = t.spawn(|| agree_in(a, &root.join("agree0")));
        agree_in(b, &root.join("agree1"));
        if let Err(e) = h.join() {
            std::panic::resume_unwind(e);
        }
    });
}

/// [`binary_and_worker_agree`] of some scenarios, in the folder `dir`.
fn agree_in(scen: &[Scenario], dir: &Path) {
    let (mut bin, mut work) = (Worker::new(), Worker::new());
    bin.binary = true;
    // the same folder for both, so that paths and their lengths agree
    let dir = dir.to_path_buf();
    for sc in scen {
        let input = sc.inputs[0].bytes.clone();
        let label = format!("{} [{}]", sc.label, sc.args[..2].join(" "));
        let b = run_one(sc, 0, &input, &dir, &mut bin);
        assert!(b.is_none() && bin.last == 0, "{label} unmutated, the binary: exit {}, {b:?}", bin.last);
        let from_bin = masked_outputs(&dir, sc.out);
        let w = run_one(sc, 0, &input, &dir, &mut work);
        assert!(w.is_none() && work.last == 0, "{label} unmutated, a worker: exit {}, {w:?}", work.last);
        let from_worker = masked_outputs(&dir, sc.out);
        assert_eq!(
            from_bin.iter().map(|f| &f.0).collect::<Vec<_>>(),
            from_worker.iter().map(|f| &f.0).collect::<Vec<_>>(),
            "{label}: the binary and a worker wrote different files"
        );
        for ((name, a), (_, b)) in from_bin.iter().zip(&from_worker) {
            if a != b {
                let at = a.lines().zip(b.lines()).position(|(x, y)| x != y).unwrap_or(0);
                let line = |t: &str| t.lines().nth(at).unwrap_or("").chars().take(300).collect::<String>();
                panic!(
                    "{label}: {name} differs between the binary and a worker, line {}:\n  binary: {}\n  worker: {}",
                    at + 1,
                    line(a),
                    line(b)
                );
            }
        }
    }
}

/// Keys whose JSON values change from run to run (each on one line of the
/// pretty layout), as tests/corpus.rs masks them; `argv` is not among them.
const RUN_TO_RUN_KEYS: &[&str] = &["seconds", "elapsed_seconds", "date"];

/// A line with its run-to-run figures masked, the rest kept: every time
/// in seconds before ` s)` (plan's "(412 evaluations, 0.53 s)") and, on a
/// line naming SHA-256, every hash value (64 hex digits: the hash of a file
/// that holds times).
fn mask_figures(line: &str) -> String {
    let mut o = String::with_capacity(line.len());
    let mut rest = line;
    while let Some(i) = rest.find(" s)") {
        let head = &rest[..i];
        let figure = head.len() - head.trim_end_matches(|c: char| c.is_ascii_digit() || c == '.').len();
        o.push_str(&head[..head.len() - figure]);
        o.push_str(if figure > 0 { "<s>" } else { "" });
        o.push_str(" s)");
        rest = &rest[i + 3..];
    }
    o.push_str(rest);
    if !(o.contains("sha256") || o.contains("SHA-256")) {
        return o;
    }
    let mut m = String::with_capacity(o.len());
    let mut run = String::new();
    for c in o.chars().chain(std::iter::once('\0')) {
        if c.is_ascii_hexdigit() {
            run.push(c);
            continue;
        }
        m.push_str(if run.len() == 64 { "<sha256>" } else { &run });
        run.clear();
        if c != '\0' {
            m.push(c);
        }
    }
    m
}

/// The masks hide only the figure: a line that differs elsewhere (the
/// evaluation count, the file a hash is of) still differs (the whole line
/// was masked, hiding such a difference).
#[test]
fn masks_hide_the_time_and_the_hash_only() {
    let a = mask_figures("wrote p.csv and p.json (412 evaluations, 0.53 s)\n");
    assert_eq!(a, "wrote p.csv and p.json (412 evaluations, <s> s)\n");
    assert_eq!(a, mask_figures("wrote p.csv and p.json (412 evaluations, 12.0 s)\n"));
    assert_ne!(a, mask_figures("wrote p.csv and p.json (413 evaluations, 0.53 s)\n"));
    let h = |c: char| c.to_string().repeat(64);
    let j = mask_figures(&format!("    \"sha256\": \"{}\", \"path\": \"r.json\"", h('a')));
    assert_eq!(j, "    \"sha256\": \"<sha256>\", \"path\": \"r.json\"");
    assert_eq!(j, mask_figures(&format!("    \"sha256\": \"{}\", \"path\": \"r.json\"", h('0'))));
    assert_ne!(j, mask_figures(&format!("    \"sha256\": \"{}\", \"path\": \"v.json\"", h('0'))));
    // a hex run of another length, or a hash on a line not naming one, is kept
    assert_eq!(mask_figures("sha256 abc12"), "sha256 abc12");
    assert_eq!(mask_figures(&h('b')), h('b'));
}

/// Standard output and every file of the output `out` (a file, or a folder
/// and its files) in `dir`, by name, with run-to-run fields masked: the
/// keys [`RUN_TO_RUN_KEYS`], the report's times, plan's and study's
/// timings, the binary's path as argv[0] (a worker's is `axcal`), and the
/// SHA-256 values of the files that hold times ([`mask_figures`]).
fn masked_outputs(dir: &Path, out: &str) -> Vec<(String, String)> {
    let bin = env!("CARGO_BIN_EXE_axcal");
    let mask = |t: String| -> String {
        let t = t.replace(&format!("\"{bin}\""), "\"axcal\"").replace(bin, "axcal");
        let mut o = String::with_capacity(t.len());
        // the study table's last column, "ms / trial", is a time
        let mut timed_table = false;
        for line in t.split_inclusive('\n') {
            if line.starts_with("| ") && line.trim_end().ends_with("| ms / trial |") {
                timed_table = true;
            } else if !line.starts_with('|') {
                timed_table = false;
            } else if timed_table && !line.starts_with("|---") {
                let body = line.trim_end().trim_end_matches('|').trim_end();
                if let Some(i) = body.rfind('|') {
                    o.push_str(&format!("{}| <ms> |\n", &body[..i]));
                    continue;
                }
            }
            let trimmed = line.trim_start();
            let key = RUN_TO_RUN_KEYS.iter().find(|k| trimmed.starts_with(&format!("\"{k}\": ")));
            let timed = line.contains("<dt>seconds</dt>") || line.contains("report date (UTC)");
            match key {
                Some(k) => o.push_str(&format!("{}\"{k}\": <masked>\n", &line[..line.len() - trimmed.len()])),
                None if timed => o.push_str("<masked: a time>\n"),
                None => o.push_str(&mask_figures(line)),
            }
        }
        o
    };
    let text = |p: &Path| mask(String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).into_owned());
    let mut files = vec![("stdout".to_string(), text(&dir.join("stdout")))];
    let o = dir.join(out);
    if o.is_dir() {
        let mut stack = vec![o.clone()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    files.push((p.strip_prefix(dir).unwrap().display().to_string(), text(&p)));
                }
            }
        }
    } else if o.exists() {
        files.push((out.to_string(), text(&o)));
    }
    files.sort();
    files
}

#[test]
fn mutated_inputs_exit_0_or_2_with_clean_output() {
    let seed: u64 = std::env::var("AXCAL_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(11);
    let per: usize = std::env::var("AXCAL_FUZZ_PER").ok().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let root = std::env::temp_dir().join(format!("axcal-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let t_setup = Instant::now();
    let mut scen = scenarios(&root);
    // plan's multi-candidate search: "plan" (free) and "plan --targets"
    // (sweeps) run with 1 candidate and 2 iterations; each has a twin with 4
    // and 4, the same inputs, which takes every other run drawn for it
    // (chosen by the run's index after its mutation is drawn, so the seeded
    // stream and every other run are the same as without the twins).
    let n0 = scen.len();
    for i in 0..n0 {
        let label = match scen[i].label {
            "plan" => "plan (4 candidates, 4 iterations)",
            "plan --targets" => "plan --targets (4 candidates, 4 iterations)",
            _ => continue,
        };
        let mut args = scen[i].args.clone();
        for k in 1..args.len() {
            if args[k - 1] == "--candidates" || args[k - 1] == "--iterations" {
                args[k] = "4".into();
            }
        }
        assert_ne!(args, scen[i].args, "{}: no --candidates/--iterations to raise", scen[i].label);
        let twin = Scenario { label, args, inputs: scen[i].inputs.clone(), out: scen[i].out };
        scen.push(twin);
    }
    let twin_of = |s: usize| {
        (n0..scen.len()).find(|&t| {
            scen[t].inputs.len() == scen[s].inputs.len() && scen[t].label.starts_with(&format!("{} (4 candidates", scen[s].label))
        })
    };
    assert_eq!(scen.len() - n0, 2, "the plan scenarios with twins");
    println!("fuzz: setup {:.1} s", t_setup.elapsed().as_secs_f64());
    binary_and_worker_agree(&scen, &root);
    // The mutations, drawn up front from one seeded stream: the same set on
    // every machine whatever the thread count.
    let mut rng = Rng::new(seed);
    // Each subcommand gets the same share of the runs, whatever its
    // number of scenarios.
    let mut subs: Vec<String> = scen.iter().map(|s| subcommand(&s.args)).collect();
    subs.sort();
    subs.dedup();
    let options: Vec<Vec<String>> = subs.iter().map(|c| value_options(c)).collect();
    // the draw picks among the scenarios without the twins; the twins count with their subcommand's runs
    let pick_of: Vec<Vec<usize>> = subs.iter().map(|c| (0..n0).filter(|&i| subcommand(&scen[i].args) == *c).collect()).collect();
    let of_sub: Vec<Vec<usize>> = subs.iter().map(|c| (0..scen.len()).filter(|&i| subcommand(&scen[i].args) == *c).collect()).collect();
    let runs: usize = std::env::var("AXCAL_FUZZ_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(per * subs.len());
    let plan: Vec<(usize, usize, Vec<u8>, String)> = (0..runs)
        .map(|i| {
            let s = *rng.pick(&pick_of[i % subs.len()]);
            let w = rng.below(scen[s].inputs.len());
            let inp = &scen[s].inputs[w];
            let own = &options[subs.iter().position(|c| *c == subcommand(&scen[s].args)).unwrap()];
            if inp.name == OPTIONS && !own.is_empty() && rng.below(3) == 0 {
                // one of the subcommand's own options, with an edge value
                let (o, v) = (rng.pick(own), rng.pick(OPTION_VALUES));
                let mut m = inp.bytes.clone();
                m.extend_from_slice(format!(" {o} {v}").as_bytes());
                return (s, w, m, format!("added {o} {v}"));
            }
            let (m, what) = mutate::mutate(&mut rng, &inp.bytes, inp.kind);
            match twin_of(s) {
                Some(t) if (i / subs.len()) % 2 == 1 => (t, w, m, what),
                _ => (s, w, m, what),
            }
        })
        .collect();
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get()).min(8);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::<Failure>::new());
    // per run: wall s, the worker's CPU s, the harness thread's CPU s (writing and checking the files), scenario
    let times = std::sync::Mutex::new(vec![(0.0f64, 0.0f64, 0.0f64, 0usize); runs]);
    let t0 = Instant::now();
    std::thread::scope(|sc| {
        for t in 0..threads {
            let (plan, scen, next, failures, root, times) = (&plan, &scen, &next, &failures, &root, &times);
            sc.spawn(move || {
                let mut worker = Worker::new();
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((s, w, m, what)) = plan.get(i) else { break };
                    let dir = root.join(format!("w{t}"));
                    let (t1, c1, h1) = (Instant::now(), worker.cpu_ns, thread_cpu());
                    let r = run_one(&scen[*s], *w, m, &dir, &mut worker);
                    times.lock().unwrap()[i] = (t1.elapsed().as_secs_f64(), (worker.cpu_ns - c1) as f64 * 1e-9, thread_cpu() - h1, *s);
                    if let Some(p) = r {
                        let keep = root.join(format!("fail{i:05}"));
                        let _ = std::fs::rename(&dir, &keep);
                        let scn = &scen[*s];
                        failures.lock().unwrap().push(Failure {
                            what: format!(
                                "#{i} {} [{}], {} mutated: {what}: {p} (inputs in {})",
                                scn.label,
                                scn.args[..2].join(" "),
                                scn.inputs[*w].name,
                                keep.display()
                            ),
                        });
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    println!("fuzz: {runs} runs, seed {seed}, {threads} threads, {:.1} s, {} failures", t0.elapsed().as_secs_f64(), failures.len());
    for (c, list) in subs.iter().zip(&of_sub) {
        let n = plan.iter().filter(|(s, ..)| list.contains(s)).count();
        let tt = times.lock().unwrap();
        let ts: Vec<(f64, f64, f64)> = tt.iter().filter(|x| list.contains(&x.3)).map(|x| (x.0, x.1, x.2)).collect();
        let tot: f64 = ts.iter().map(|x| x.0).sum();
        let cpu: f64 = ts.iter().map(|x| x.1).sum();
        let harness: f64 = ts.iter().map(|x| x.2).sum();
        let mx = ts.iter().map(|x| x.0).fold(0.0, f64::max);
        println!("  {c}: {n} runs over {} scenarios, {tot:.1} s, cpu {cpu:.2} s (harness {harness:.2} s), max {mx:.2} s", list.len());
    }
    if std::env::var_os("AXCAL_FUZZ_SCENARIOS").is_some() {
        // per scenario: runs, the worker's CPU, the harness's CPU
        let tt = times.lock().unwrap();
        for (k, sc) in scen.iter().enumerate() {
            let ts: Vec<&(f64, f64, f64, usize)> = tt.iter().filter(|x| x.3 == k).collect();
            let (cpu, h): (f64, f64) = (ts.iter().map(|x| x.1).sum(), ts.iter().map(|x| x.2).sum());
            println!("    {} [{}]: {} runs, cpu {cpu:.2} s, harness {h:.2} s", sc.label, subcommand(&sc.args), ts.len());
        }
    }
    let mut slow: Vec<(f64, usize)> = times.lock().unwrap().iter().enumerate().map(|(i, x)| (x.0, i)).collect();
    slow.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (t, i) in slow.iter().take(5) {
        let (s, w, _, what) = &plan[*i];
        println!("  slowest: #{i} {:.2} s {} ({}: {what})", t, scen[*s].label, scen[*s].inputs[*w].name);
    }
    for f in failures.iter().take(40) {
        println!("  {}", f.what);
    }
    assert!(failures.is_empty(), "{} of {runs} mutated runs failed (seed {seed}); first: {}", failures.len(), failures[0].what);
    let _ = std::fs::remove_dir_all(&root);
}
