//! Memory proportional to the input, and outputs that stay atomic when the
//! disk refuses them (issue #25 item 12).

mod common;
#[path = "common/peak.rs"]
mod peak;
use common::{axcal, fixture};
use std::process::Command;

fn tmp(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-mem-{}-{name}", std::process::id()))
}

/// `verify --out` on 500,000 rows (78 MB) peaked at 1.08 GB, 13.7x the
/// file (a serde_json::Value per point); now the points are serialised as
/// they are written: peak RSS (the kernel's, wait4) within 4x the file.
#[test]
fn verify_peak_rss_is_within_4x_of_its_input() {
    if let Some(why) = peak::unavailable() {
        println!("skipped: {why}");
        return;
    }
    let d = tmp("verify");
    let robot = fixture("example-readings/robot.toml");
    let res = d.join("r.json");
    let o = axcal(&[
        "identify",
        "--robot",
        &robot,
        "--measurements",
        &fixture("example-readings/measurements.csv"),
        "--out",
        res.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = peak::validation_file(&d, 500_000);
    let size = std::fs::metadata(&file).unwrap().len();
    let out = d.join("v.json");
    let (code, rss, err) = peak::run_peak(Command::new(env!("CARGO_BIN_EXE_axcal")).args([
        "verify",
        "--robot",
        &robot,
        "--result",
        res.to_str().unwrap(),
        "--measurements",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(v["points"].as_array().map(Vec::len), Some(500_000), "every point written");
    println!("verify on {size} bytes (500,000 rows): peak RSS {rss} bytes, {:.2}x the file", rss as f64 / size as f64);
    assert!(rss <= 4 * size, "peak RSS {rss} bytes > 4 x the file's {size} bytes");
    let _ = std::fs::remove_dir_all(&d);
}

/// `identify` on 500,000 rows of calibration data with readings (78 MB):
/// 415 MB peak RSS, 5.3x the file (a `serde_json::Value` per joint value of
/// the result, 72 bytes each; the nominal registration's per-point copy of
/// its pose's flange; an 80-byte whitening per point; the last round's
/// problem alive beside the next); now within 4x (3.85x when this test was
/// written). glibc's moving mmap threshold made the peak timing-dependent
/// (3.93x on most runs, 4.17x on one in six, session 17's CI); with the
/// threshold fixed (src/main.rs) it is 3.73x on every run. The result is
/// checked to be a real fit of every row.
#[test]
fn identify_peak_rss_is_within_4x_of_its_input() {
    if let Some(why) = peak::unavailable() {
        println!("skipped: {why}");
        return;
    }
    let d = tmp("identify");
    let rows = 500_000;
    let file = peak::calibration_file(&d, rows);
    let size = std::fs::metadata(&file).unwrap().len();
    let out = d.join("i.json");
    let (code, rss, err) = peak::run_peak(Command::new(env!("CARGO_BIN_EXE_axcal")).args([
        "identify",
        "--quiet",
        "--robot",
        &fixture("example-readings/robot.toml"),
        "--measurements",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(v["residuals"]["points"].as_array().map(Vec::len), Some(rows), "every point fitted");
    assert_eq!(v["joint_values"].as_object().map(|m| m.len()), Some(rows / 2), "every pose (two targets each)");
    println!("identify on {size} bytes ({rows} rows): peak RSS {rss} bytes, {:.2}x the file", rss as f64 / size as f64);
    assert!(rss <= 4 * size, "peak RSS {rss} bytes > 4 x the file's {size} bytes");
    let _ = std::fs::remove_dir_all(&d);
}

/// Runs `script` in bash (skipped, saying so, without bash): exit code and stderr.
fn bash(script: &str) -> Option<(i32, String)> {
    let o = Command::new("bash").arg("-c").arg(script).output().ok()?;
    Some((o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned()))
}

/// Under `ulimit -f` a write beyond the limit raised SIGXFSZ, which killed
/// axcal (exit 153) with `.r.json.tmpPID` left beside the output, and
/// `report` left 13 of its 16 files. Now SIGXFSZ is ignored, the write fails
/// with EFBIG, axcal exits 1 naming the file, and nothing is left: no
/// temporary file, no partial report folder.
#[test]
fn a_write_beyond_the_file_size_limit_leaves_nothing() {
    let d = tmp("efbig");
    let res = d.join("r.json");
    let (robot, meas) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    let bin = env!("CARGO_BIN_EXE_axcal");
    // 8 KiB (bash counts -f in KiB): the result file is ~190 KiB
    let Some((code, err)) =
        bash(&format!("ulimit -f 8 && exec '{bin}' identify --robot '{robot}' --measurements '{meas}' --out '{}' --quiet", res.display()))
    else {
        println!("skipped: no bash for ulimit");
        return;
    };
    assert_eq!(code, 1, "identify under ulimit -f 8: {err}");
    assert!(err.contains("r.json"), "names the file: {err}");
    let left: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(left.is_empty(), "nothing left: {left:?}");
    // the result written whole, then the report under the limit
    let o = axcal(&["identify", "--robot", &robot, "--measurements", &meas, "--out", res.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success());
    for (dir, existing) in [("new", false), ("old", true)] {
        let rep = d.join(dir);
        if existing {
            std::fs::create_dir_all(&rep).unwrap();
            std::fs::write(rep.join("keep.txt"), "mine").unwrap();
        }
        let (code, err) =
            bash(&format!("ulimit -f 8 && exec '{bin}' report --result '{}' --out '{}'", res.display(), rep.display())).unwrap();
        assert_eq!(code, 1, "report under ulimit -f 8: {err}");
        if existing {
            let left: Vec<String> =
                std::fs::read_dir(&rep).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
            assert_eq!(left, ["keep.txt"], "only the folder's own file is left");
        } else {
            assert!(!rep.exists(), "the folder the run made is gone");
        }
    }
    let left: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(left.len(), 2, "r.json and old/: {left:?}");
    let _ = std::fs::remove_dir_all(&d);
}
