//! The output corpus: every subcommand's output on a fixed set of commands,
//! compared byte for byte with the golden files in `tests/corpus/golden/`.
//!
//! Each case runs the real binary in one scratch folder (cases run in order:
//! later ones read what earlier ones wrote) and records its exit status,
//! standard output, standard error and every file it wrote or changed.
//! Fields that differ from run to run are masked (see [`mask`]): solver and
//! stage `seconds`, `argv`, input `path`s, the report's date, and the
//! folders (fixtures, inputs, scratch) as `$F`, `$I`, `$W`, `$T`.
//!
//! An output changed on purpose is re-blessed in the same commit:
//! `AXCAL_BLESS=1 cargo test --release --test corpus`, and the commit says
//! which outputs changed and why. A mismatch writes the new text beside the
//! build (`target/corpus-actual/`) for `diff -r`.
//!
//! The Barrett WAM cases read `../shared/datasets/jacobi-wam` (outside data,
//! never committed): only the SHA-256 of their masked outputs is kept
//! (`*.sha256`). When the dataset is absent they are skipped and the test
//! says so (on CI, `CI=true`, absence is a failure: common::jacobi_wam).

mod common;

use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// (name, arguments). `$F` = fixtures/, `$I` = tests/corpus/inputs/, `$W` =
/// the converted WAM data (cases named `wam-*`); other paths are relative to
/// the scratch folder.
const CASES: &[(&str, &str)] = &[
    // simulate: the datasets the later cases use
    ("simulate-sweeps", "simulate --preset industrial6 --noise 0.02 --seed 3 --poses 12 --validation 8 --out-dir s6"),
    ("simulate-readings", "simulate --preset industrial6 --noise 0.02 --seed 4 --poses 10 --readings --validation 8 --out-dir s6r"),
    ("simulate-tracker", "simulate --preset ur-like --tracker-range 0.01 --tracker-angle-urad 3 --seed 5 --poses 10 --validation 6 --out-dir tr"),
    ("simulate-outliers", "simulate --preset industrial6 --noise 0.02 --outliers 0.03 --seed 6 --poses 12 --validation 4 --out-dir out"),
    ("simulate-scara", "simulate --preset scara --noise 0.01 --seed 7 --poses 10 --readings --validation 6 --out-dir scara"),
    (
        "simulate-terms",
        "simulate --preset industrial6 --noise 0.01 --seed 9 --readings --free-poses 120 --inject 2:scale=0.002 --inject 3:harmonic1=0.02,-0.01 --inject 5:direction=0.01 --validation 20 --out-dir terms",
    ),
    // identify: every method, readings, outliers, tracker noise, SCARA, terms, importers
    ("identify-chain", "identify --robot $F/example/robot.toml --measurements $F/example/measurements.csv --out ex.json"),
    ("identify-circle", "identify --robot $F/example/robot.toml --measurements $F/example/measurements.csv --out ex-circle.json --method circle"),
    (
        "identify-closed-form",
        "identify --robot $F/example/robot.toml --measurements $F/example/measurements.csv --out ex-cf.json --method closed-form",
    ),
    ("identify-sim-sweeps", "identify --robot s6/robot.toml --measurements s6/measurements.csv --out s6.json --parallel-deg 2"),
    ("identify-readings", "identify --robot $F/example-readings/robot.toml --measurements $F/example-readings/measurements.csv --out exr.json"),
    ("identify-sim-readings", "identify --robot s6r/robot.toml --measurements s6r/measurements.csv --out s6r.json --method circle"),
    ("identify-outliers", "identify --robot out/robot.toml --measurements out/measurements.csv --out out.json"),
    ("identify-tracker", "identify --robot tr/robot.toml --measurements tr/measurements.csv --out tr.json"),
    ("identify-scara", "identify --robot scara/robot.toml --measurements scara/measurements.csv --out scara.json"),
    ("identify-terms-list", "identify --robot terms/robot.toml --measurements terms/measurements.csv --out terms.json --terms 2:scale,3:harmonic1,5:direction"),
    ("identify-terms-auto", "identify --robot terms/robot.toml --measurements terms/measurements.csv --out terms-auto.json --terms auto --cv-folds 4"),
    (
        "identify-import-sa",
        "identify --robot $F/example-readings/robot.toml --measurements $F/import/sa_export_m.txt --out sa.json --length-unit m --poses $F/import/joint_log_rad.csv --angle-unit rad",
    ),
    (
        "identify-import-sa-split",
        "identify --robot $F/example-readings/robot.toml --measurements $F/import/sa_one_name_unc.txt --out sa1.json --sa-split _ --poses $F/import/joint_log_rad.csv --angle-unit rad --quiet",
    ),
    (
        "identify-import-delimited",
        "identify --robot $F/example-readings/robot.toml --measurements $F/import/tracker_semicolon_in.csv --out semi.json --format delimited --decimal-comma --length-unit in --columns pose=Point,joint=Axis,target=SMR,x=X_[in],y=Y_[in],z=Z_[in],q1=A1,q2=A2,q3=A3,q4=A4,q5=A5,q6=A6",
    ),
    ("identify-bad-method", "identify --robot $F/example/robot.toml --measurements $F/example/measurements.csv --out bad.json --method nope"),
    ("identify-bad-input", "identify --robot $F/example/robot.toml --measurements $F/example/robot.toml --out bad.json"),
    ("wam-identify", "identify --robot $W/robot.toml --measurements $W/calibration.csv --out wam.json"),
    // verify
    (
        "verify-readings",
        "verify --robot $F/example-readings/robot.toml --result exr.json --measurements $F/example-readings/validation.csv --out exr-verify.json",
    ),
    ("verify-chain", "verify --robot $F/example/robot.toml --result ex.json --measurements $F/example/validation.csv --out ex-verify.json --worst 3"),
    ("verify-terms", "verify --robot terms/robot.toml --result terms.json --measurements terms/validation.csv"),
    ("wam-verify", "verify --robot $W/robot.toml --result wam.json --measurements $W/validation.csv --out wam-verify.json"),
    // convert: every --to
    ("convert-dh", "convert --from ex.json --to dh"),
    ("convert-dh-csv", "convert --from ex.json --to dh --format csv --out ex-dh.csv"),
    ("convert-mdh", "convert --from ex.json --to mdh"),
    ("convert-dh-deltas", "convert --from exr.json --to dh-deltas --robot $F/example-readings/robot.toml"),
    ("convert-json", "convert --from ex.json --to json --out ex-full.json"),
    ("convert-urdf", "convert --from ex.json --to urdf --frame base --robot $F/example/robot.toml"),
    ("convert-compare-nominal", "convert --from ex.json --to dh --compare-nominal --robot $F/example/robot.toml"),
    ("convert-terms-urdf", "convert --from terms.json --to urdf"),
    // compensate
    ("compensate", "compensate --robot $F/example/robot.toml --result ex.json --targets $I/targets.csv"),
    // plan: every mode
    ("plan-sweeps", "plan --robot $F/plan/robot.toml --out plan-s.csv --mode sweeps --budget 36 --validation-poses 20 --iterations 30 --candidates 8"),
    (
        "plan-sweeps-readings",
        "plan --robot $F/plan/robot.toml --out plan-sr.csv --mode sweeps-readings --budget 36 --validation-poses 20 --iterations 30 --candidates 8",
    ),
    ("plan-free", "plan --robot $F/plan/robot.toml --out plan-f.csv --mode free --budget 36 --validation-poses 20 --iterations 30 --criterion d"),
    ("simulate-plan", "simulate --robot $F/plan/robot.toml --plan plan-s.csv --out-dir psim --noise 0.01 --validation 4"),
    // study, report
    ("study", "study --config $I/study.toml --out study --threads 1"),
    ("report-verify", "report --result exr.json --verify exr-verify.json --robot $F/example-readings/robot.toml --out rep"),
    ("report-terms", "report --result terms.json --out rep-terms --tolerance 0.05"),
];

/// Keys whose JSON values change from run to run (line-based: each of these
/// is written on one line).
const MASKED_KEYS: &[&str] = &["seconds", "argv", "path", "elapsed_seconds", "date"];

/// The run-to-run fields of one output masked, the folders named.
fn mask(text: &str, dirs: &[(&str, String)]) -> String {
    let mut t = text.to_string();
    for (name, d) in dirs {
        if !d.is_empty() {
            t = t.replace(d.as_str(), name);
        }
    }
    let mut out = String::with_capacity(t.len());
    // The study table's last column, "ms / trial", is a time.
    let mut timed_table = false;
    for line in t.split_inclusive('\n') {
        if line.starts_with("| ") {
            if line.trim_end().ends_with("| ms / trial |") {
                timed_table = true;
            } else if timed_table && !line.starts_with("|---") {
                let body = line.trim_end().trim_end_matches('|').trim_end();
                if let Some(i) = body.rfind('|') {
                    out.push_str(&format!("{}| <ms> |\n", &body[..i]));
                    continue;
                }
            }
        } else if !line.starts_with("|---") {
            timed_table = false;
        }
        out.push_str(&mask_line(line));
    }
    out
}

/// `text` with what follows each `start` up to `end` replaced by `with`.
fn mask_between(text: &str, start: &str, end: &str, with: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find(start) {
        let after = &rest[i + start.len()..];
        match after.find(end) {
            Some(j) => {
                out.push_str(&rest[..i + start.len()]);
                out.push_str(with);
                rest = &after[j..];
            }
            None => break,
        }
    }
    out.push_str(rest);
    out
}

fn mask_line(line: &str) -> String {
    // The report's provenance, as HTML: times, and the hashes of files that
    // hold times and absolute paths (identify's result, verify's file).
    let line = &mask_between(line, "<dt>seconds</dt><dd>", "</dd>", "<masked>");
    let line = &if line.contains("<dt>result file</dt>") || line.contains("<dt>verification file</dt>") {
        mask_between(line, "SHA-256 ", "<", "<masked>")
    } else {
        line.to_string()
    };
    // plan: "(102 evaluations, 0.08 s)".
    let line = &mask_between(line, " evaluations, ", " s)", "<masked>");
    let trimmed = line.trim_start();
    for k in MASKED_KEYS {
        let key = format!("\"{k}\": ");
        if let Some(rest) = trimmed.strip_prefix(key.as_str()) {
            let indent = &line[..line.len() - trimmed.len()];
            let comma = if rest.trim_end().ends_with(',') { "," } else { "" };
            let nl = if line.ends_with('\n') { "\n" } else { "" };
            return format!("{indent}{key}\"<masked>\"{comma}{nl}");
        }
    }
    // A date and time, as the report writes it: "2026-12-24 03:57:42 UTC".
    let b = line.as_bytes();
    let pat = b"dddd-dd-dd dd:dd:dd UTC";
    if let Some(i) = (0..b.len().saturating_sub(pat.len() - 1))
        .find(|&i| pat.iter().zip(&b[i..]).all(|(p, c)| if *p == b'd' { c.is_ascii_digit() } else { p == c }))
    {
        return format!("{}<date>{}", &line[..i], &line[i + pat.len()..]);
    }
    line.to_string()
}

/// Every file under `dir`, by path relative to it, with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut m = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                m.insert(p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    m
}

fn sha256_hex(b: &[u8]) -> String {
    Sha256::digest(b).iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn outputs_match_the_golden_files() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let golden = root.join("tests/corpus/golden");
    let bless = std::env::var("AXCAL_BLESS").as_deref() == Ok("1");
    let scratch = std::env::temp_dir().join(format!("axcal-corpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch).unwrap();
    let scratch = scratch.canonicalize().unwrap();
    let wam_files = common::jacobi_wam();
    let wam = wam_files.as_ref().map(|(_, robot, _, _)| robot.parent().unwrap().to_path_buf());
    if wam.is_none() {
        println!("the WAM dataset is absent: the {} wam-* cases are not run", CASES.iter().filter(|c| c.0.starts_with("wam-")).count());
    }
    let fixtures = root.join("fixtures").to_string_lossy().into_owned();
    let inputs = root.join("tests/corpus/inputs").to_string_lossy().into_owned();
    let wam_s = wam.as_ref().map(|w| w.to_string_lossy().into_owned()).unwrap_or_default();
    // Longest first, so that no folder's name replaces part of another's.
    let bin = env!("CARGO_BIN_EXE_axcal").to_string();
    let mut dirs = vec![
        ("$AXCAL", bin),
        ("$F", fixtures.clone()),
        ("$I", inputs.clone()),
        ("$W", wam_s.clone()),
        ("$T", scratch.to_string_lossy().into_owned()),
    ];
    dirs.sort_by_key(|d| std::cmp::Reverse(d.1.len()));
    let actual_dir = root.join("target/corpus-actual");
    let _ = std::fs::remove_dir_all(&actual_dir);

    let mut failed = Vec::new();
    let mut seen = Vec::new();
    let started = std::time::Instant::now();
    for (name, args) in CASES {
        let is_wam = name.starts_with("wam-");
        if is_wam && wam.is_none() {
            // Keep its golden hash: absent data is no reason to drop it.
            seen.push(format!("{name}.sha256"));
            continue;
        }
        let argv: Vec<String> = args
            .split_whitespace()
            .map(|a| a.replace("$F", &fixtures).replace("$I", &inputs).replace("$W", &wam_s).replace("_[", " ["))
            .collect();
        let before = snapshot(&scratch);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_axcal")).args(&argv).current_dir(&scratch).output().expect("run axcal");
        let after = snapshot(&scratch);
        let mut text = format!("$ axcal {args}\nexit {:?}\n", o.status.code());
        let utf8 = |b: &[u8], what: &str| String::from_utf8(b.to_vec()).unwrap_or_else(|_| panic!("{name}: {what} is not UTF-8"));
        text += &format!("--- stdout\n{}", utf8(&o.stdout, "stdout"));
        text += &format!("--- stderr\n{}", utf8(&o.stderr, "stderr"));
        for (p, bytes) in &after {
            if before.get(p) != Some(bytes) {
                text += &format!("--- file {}\n{}", p.display(), utf8(bytes, &p.display().to_string()));
            }
        }
        let text = mask(&text, &dirs);
        let (file, want_bytes) = if is_wam {
            (format!("{name}.sha256"), format!("{}\n", sha256_hex(text.as_bytes())).into_bytes())
        } else {
            (format!("{name}.txt"), text.clone().into_bytes())
        };
        seen.push(file.clone());
        let path = golden.join(&file);
        if bless {
            std::fs::create_dir_all(&golden).unwrap();
            if std::fs::read(&path).ok().as_ref() != Some(&want_bytes) {
                println!("blessed {file}");
                std::fs::write(&path, &want_bytes).unwrap();
            }
            continue;
        }
        match std::fs::read(&path) {
            Ok(g) if g == want_bytes => {}
            other => {
                std::fs::create_dir_all(&actual_dir).unwrap();
                std::fs::write(actual_dir.join(format!("{name}.txt")), &text).unwrap();
                let why = match other {
                    Err(_) => "no golden file".to_string(),
                    Ok(g) if is_wam => {
                        format!("hash {} != golden {}", String::from_utf8_lossy(&want_bytes).trim(), String::from_utf8_lossy(&g).trim())
                    }
                    Ok(g) => {
                        let g = String::from_utf8_lossy(&g);
                        let line =
                            g.lines().zip(text.lines()).position(|(a, b)| a != b).unwrap_or(g.lines().count().min(text.lines().count()));
                        format!(
                            "first difference at line {}: golden {:?} vs now {:?}",
                            line + 1,
                            g.lines().nth(line).unwrap_or("<end>"),
                            text.lines().nth(line).unwrap_or("<end>")
                        )
                    }
                };
                failed.push(format!("{name}: {why}"));
            }
        }
    }
    if bless {
        // Goldens of cases no longer in the list.
        for e in std::fs::read_dir(&golden).unwrap() {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            if !seen.contains(&n) {
                println!("removed {n}");
                std::fs::remove_file(golden.join(&n)).unwrap();
            }
        }
    }
    println!("{} cases in {:.1} s", CASES.len(), started.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&scratch);
    assert!(
        failed.is_empty(),
        "{} of {} outputs differ from tests/corpus/golden (new text in {}; bless an intended change with AXCAL_BLESS=1):\n{}",
        failed.len(),
        CASES.len(),
        actual_dir.display(),
        failed.join("\n")
    );
}
