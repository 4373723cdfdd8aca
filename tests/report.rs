//! report: files written, and the page loads in a real headless browser.

mod common;
use common::{axcal, fixture, identify_example};

use std::path::Path;
use std::process::Command;

fn chromium() -> Option<&'static str> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"].into_iter().find(|p| Path::new(p).exists())
}

#[test]
fn report_is_written_and_renders_in_chromium() {
    let d = std::env::temp_dir().join(format!("axcal-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let (r, v, out) = (d.join("r.json"), d.join("v.json"), d.join("report"));
    assert!(identify_example(&r, &["--quiet"]).status.success());
    assert!(axcal(&[
        "verify",
        "--robot",
        &fixture("example/robot.toml"),
        "--result",
        r.to_str().unwrap(),
        "--measurements",
        &fixture("example/validation.csv"),
        "--out",
        v.to_str().unwrap()
    ])
    .status
    .success());
    let o = axcal(&["report", "--result", r.to_str().unwrap(), "--verify", v.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for f in [
        "residuals_sweep_1.svg",
        "polar_sweep_2.svg",
        "verify_histogram_after.svg",
        "verify_histogram_before.svg",
        "verify_points.svg",
        "singular_values.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{f}");
        assert!(html.contains(&format!("id=\"{f}\"")), "{f} inlined");
    }
    assert!(
        !html.contains("http://") || html.matches("http://").all(|_| html.contains("xmlns=\"http://www.w3.org/2000/svg\"")),
        "no network resources"
    );
    assert!(!html.contains("<script"), "no scripts");
    let Some(chrome) = chromium() else {
        println!("skipped the browser check: chromium is not installed (apt-get install -y chromium)");
        return;
    };
    let shot = d.join("shot.png");
    let profile = d.join("chrome-profile");
    let o = Command::new(chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1300,2400",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", out.join("report.html").display()))
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stderr);
    let console_errors: Vec<&str> =
        log.lines().filter(|l| l.contains("CONSOLE") || l.contains("Uncaught") || l.contains("net::ERR")).collect();
    assert!(console_errors.is_empty(), "console errors: {console_errors:?}");
    let png = std::fs::read(&shot).expect("screenshot written");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // A blank 1300×2400 page compresses to about 10 kB; tables and plots to
    // several hundred.
    assert!(png.len() > 60_000, "screenshot looks blank: {} bytes", png.len());
}
