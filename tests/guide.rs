//! docs/guide.md's quoted figures are the program's: each is regenerated
//! here by the guide's own commands and looked up in the guide's text
//! (whitespace folded), so a change of output that moves a figure fails
//! this test until the guide says the new figure. The WAM figures need
//! ../shared/datasets/jacobi-wam (absent: said plainly and skipped; a
//! failure on CI, common::jacobi_wam).

mod common;
use common::{axcal, fixture};

use std::path::Path;

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-guide-{name}-{}", std::process::id()))
}

/// The guide with every run of whitespace folded to one space.
fn guide() -> String {
    let t = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/guide.md")).unwrap();
    t.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn ok(args: &[&str]) {
    let o = axcal(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn says(g: &str, figure: &str) {
    assert!(g.contains(figure), "docs/guide.md should quote {figure:?} (the program's figure now)");
}

/// Sections 2 and 3: identify and verify on fixtures/example.
#[test]
fn the_example_figures_are_the_programs() {
    let d = tmpdir("example");
    let (robot, r, v) = (fixture("example/robot.toml"), d.join("result.json"), d.join("verify.json"));
    let (rs, vs) = (r.to_str().unwrap(), v.to_str().unwrap());
    ok(&["identify", "--robot", &robot, "--measurements", &fixture("example/measurements.csv"), "--out", rs]);
    ok(&["verify", "--robot", &robot, "--result", rs, "--measurements", &fixture("example/validation.csv"), "--out", vs]);
    let (res, ver) = (json(&r), json(&v));
    let g = guide();
    says(&g, &format!("residual RMS {:.4} mm", res["residuals"]["rms"].as_f64().unwrap()));
    says(&g, &format!("σ̂ = {:.4} mm", res["sigma_hat"].as_f64().unwrap()));
    says(&g, &format!("RMS {:.2} mm. After", ver["before"]["rms"].as_f64().unwrap()));
    says(&g, &format!("After: RMS {:.3} mm", ver["after"]["rms"].as_f64().unwrap()));
}

/// Sections 5 and 7: the Barrett WAM, geometric and `--terms auto`.
#[test]
fn the_wam_figures_are_the_programs() {
    let Some((_wam, robot, cal, val)) = common::jacobi_wam() else { return };
    let d = tmpdir("wam");
    let (robot, cal, val) = (robot.to_str().unwrap(), cal.to_str().unwrap(), val.to_str().unwrap());
    let run = |name: &str, extra: &[&str]| {
        let (r, v) = (d.join(format!("{name}.json")), d.join(format!("{name}-verify.json")));
        let mut args = vec!["identify", "--robot", robot, "--measurements", cal, "--out", r.to_str().unwrap(), "--quiet"];
        args.extend_from_slice(extra);
        ok(&args);
        ok(&["verify", "--robot", robot, "--result", r.to_str().unwrap(), "--measurements", val, "--out", v.to_str().unwrap()]);
        (json(&r), json(&v))
    };
    let (geo, geo_v) = run("geometric", &[]);
    let (_, auto_v) = run("auto", &["--terms", "auto"]);
    let mean = |v: &serde_json::Value, k: &str| v[k]["mean"].as_f64().unwrap();
    let g = guide();
    says(&g, &format!("nominal mean {:.2} mm", mean(&geo_v, "before")));
    says(&g, &format!("(`--terms none`, the default) {:.2} mm", mean(&geo_v, "after")));
    says(&g, &format!("`--terms auto` {:.2} mm", mean(&auto_v, "after")));
    // Section 7: what the report (and identify --verbose) flag on the geometric fit.
    let dir7 = geo["axes"][6]["direction_std_urad"].as_f64().unwrap() * 1e-6;
    says(&g, &format!("joint 7's direction (1σ = {:.2}°)", dir7.to_degrees()));
    let a6 = &geo["dh"][5];
    says(&g, &format!("DH row 6 `a` ({:.2} ± {:.2} mm)", a6["a"].as_f64().unwrap(), a6["std"]["a"].as_f64().unwrap()));
}
