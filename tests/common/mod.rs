#![allow(dead_code)]
//! Helpers shared by the integration tests.

pub mod run;
pub mod tempdir;
#[allow(unused_imports)]
pub use tempdir::TempDir;

use axcal::geom::{angle_between, Vec3};
use axcal::kin::{Chain, JointKind};

/// Per axis: (direction error rad, position error mm). The position error is
/// the distance between the lines at the point of the true line nearest `at`
/// (the targets' centroid: where the axis matters).
pub fn axis_errors(truth: &Chain, est: &Chain, at: &Vec3) -> Vec<(f64, f64)> {
    truth
        .joints
        .iter()
        .zip(&est.joints)
        .map(|(t, e)| {
            let dir = angle_between(&t.line.dir, &e.line.dir);
            let pos = if t.kind == JointKind::Prismatic { 0.0 } else { e.line.distance(&t.line.foot(at)) };
            (dir, pos)
        })
        .collect()
}

pub fn centroid(p: &[Vec3]) -> Vec3 {
    p.iter().sum::<Vec3>() / p.len() as f64
}

/// Exact recovery at zero noise: every axis, target and joint value of `cal`
/// to 1e-9 relative to the robot's 3 m.
pub fn assert_exact(s: &axcal::sim::Simulation, cal: &axcal::calib::Calibration, label: &str) {
    let scale = 3000.0;
    let at = centroid(&s.truth.targets);
    for (j, (d, p)) in axis_errors(&s.truth.chain, &cal.chain, &at).into_iter().enumerate() {
        assert!(d < 1e-9 && p < 1e-9 * scale, "{label} joint {}: {d:e} rad {p:e} mm", j + 1);
    }
    for ((_, e), t) in cal.targets.iter().zip(&s.truth.targets) {
        assert!((e - t).norm() < 1e-9 * scale, "{label}: target {e} vs {t}");
    }
    for ((_, e), t) in cal.joint_values.iter().zip(&s.truth.thetas) {
        for (a, b) in e.iter().zip(t) {
            assert!((a - b).abs() < 1e-9, "{label}: joint value {a} vs {b}");
        }
    }
}

pub mod iso;
pub mod report;
pub mod terms;

/// Runs the real `axcal` binary.
pub fn axcal(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_axcal")).args(args).output().expect("run axcal")
}

/// Absolute path of a file under `fixtures/`.
pub fn fixture(p: &str) -> String {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures").join(p).to_string_lossy().into_owned()
}

/// `axcal identify` on the shipped example, writing `out`, with `extra` arguments.
pub fn identify_example(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let (robot, meas) = (fixture("example/robot.toml"), fixture("example/measurements.csv"));
    let mut args = vec!["identify", "--robot", robot.as_str(), "--measurements", meas.as_str(), "--out", out.to_str().expect("utf-8 path")];
    args.extend_from_slice(extra);
    axcal(&args)
}

/// The Barrett WAM laser-tracker data (P. Jacobi, MIT licence) read from
/// `../shared/datasets/jacobi-wam` and converted here (our own code; the
/// repository keeps no copy): measured = desired + difference, every row a
/// free pose with readings q1..q7 (degrees) and one target S1, in the
/// robot's base frame. Returns (robot.toml, calibration.csv,
/// validation.csv) in a temporary folder, or None, saying so, when the
/// dataset is absent; on CI (`CI=true`) an absent dataset is a failure.
///
/// The first item is the folder's guard: hold it while the files are used
/// (it removes the folder when dropped).
pub fn jacobi_wam() -> Option<(TempDir, std::path::PathBuf, std::path::PathBuf, std::path::PathBuf)> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("../shared/datasets/jacobi-wam");
    let grid = src.join("3D_WAM_uncalibrated_grid_cleaned.csv");
    let random = src.join("3D_WAM_uncalibrated_random_cleaned.csv");
    if !grid.exists() || !random.exists() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI: the WAM dataset is missing at {}", src.display());
        eprintln!("SKIPPED: the WAM dataset is absent ({} not found)", src.display());
        return None;
    }
    let dir = TempDir::new(&format!("axcal-wam-{}-{:?}", std::process::id(), std::thread::current().id()));
    let convert = |from: &std::path::Path, to: &std::path::Path| {
        let text = std::fs::read_to_string(from).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').map(str::trim).collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap_or_else(|| panic!("WAM data: no column {n}"));
        let mut out = String::from("pose,joint,target,x,y,z,q1,q2,q3,q4,q5,q6,q7\n");
        for l in lines.filter(|l| !l.trim().is_empty()) {
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            let v = |n: &str| f[col(n)].parse::<f64>().unwrap();
            let step: usize = f[col("step_order")].parse().unwrap();
            let (x, y, z) = (v("x_t") + v("x_dif"), v("y_t") + v("y_dif"), v("z_t") + v("z_dif"));
            let q: Vec<&str> = (1..=7).map(|k| f[col(&format!("joint_{k}"))]).collect();
            out.push_str(&format!("p{step:03},0,S1,{x:.9},{y:.9},{z:.9},{}\n", q.join(",")));
        }
        std::fs::write(to, out).unwrap();
    };
    let (cal, val) = (dir.join("calibration.csv"), dir.join("validation.csv"));
    convert(&grid, &cal);
    convert(&random, &val);
    let robot = dir.join("robot.toml");
    std::fs::copy(root.join("fixtures/jacobi-wam/robot.toml"), &robot).unwrap();
    Some((dir, robot, cal, val))
}

/// The headless Chromium the browser tests drive (Debian's package), or
/// `None` where it is not installed (each test then says so, or fails on CI).
pub fn chromium() -> Option<&'static str> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"].into_iter().find(|p| std::path::Path::new(p).exists())
}

/// Chromium headless with a fresh profile in `profile` and the flags this
/// closed network needs (no background networking, no component updates,
/// no sync), its console logged to standard error; add the page and mode.
pub fn headless_chromium(chrome: &str, profile: &std::path::Path) -> std::process::Command {
    let mut c = std::process::Command::new(chrome);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// The page's console errors, uncaught exceptions and failed loads in
/// Chromium's standard error.
pub fn console_errors(stderr: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(stderr)
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught") || l.contains("net::ERR"))
        .map(String::from)
        .collect()
}

/// The cells of the report table `<table id="t-ID">` (its tbody), row by
/// row, with `&amp;` and the minus sign `−` written plainly.
pub fn html_table(html: &str, id: &str) -> Vec<Vec<String>> {
    let start = html.find(&format!("<table id=\"t-{id}\"")).unwrap_or_else(|| panic!("table {id} missing"));
    let body = &html[start..start + html[start..].find("</table>").unwrap()];
    let body = &body[body.find("<tbody>").unwrap()..];
    body.split("<tr>")
        .skip(1)
        .map(|row| {
            row.split("<td")
                .skip(1)
                .map(|c| {
                    let c = &c[c.find('>').unwrap() + 1..];
                    c[..c.find("</td>").unwrap()].replace("&amp;", "&").replace('−', "-")
                })
                .collect()
        })
        .collect()
}
