//! The report a customer signs (#23 item 1): the sections in their order
//! (title block, verdict, accuracy, ... provenance last), the title block
//! from the robot file's `[report]` and `--meta` (every key checked, an
//! unknown one refused at FILE:LINE), the verdict qualified in plain words,
//! per-axis accuracy equal to the verification's error vectors, every table
//! and figure captioned with units; printed by Chromium to PDF, the first
//! page holds the title block and the verdict, every page has selectable
//! text and the running header, and no element runs off its page (checked
//! in the browser by a script). Without Chromium or pdftotext the browser
//! checks say so and are skipped; on CI (`CI=true`) that is a failure.

mod common;
use common::report::{example_verified, json, run};
use common::{axcal, chromium, console_errors, fixture, headless_chromium, html_table as table};

use std::path::{Path, PathBuf};

/// The page's sections in the order a customer reads them.
const ORDER: [&str; 12] = [
    "title",
    "verdict",
    "accuracy",
    "parameters",
    "validation",
    "plots",
    "outliers",
    "model",
    "flags",
    "identifiability",
    "correlation",
    "provenance",
];

const META: &str = "[report]\ncustomer = \"ACME Robotics GmbH\"\nrobot_model = \"IRB 6700-200/2.60\"\nrobot_serial = \"6700-104233\"\ncontroller = \"IRC5 M2004\"\ntracker_model = \"Leica AT960-MR\"\ntracker_serial = \"AT960-7781\"\noperator = \"J. Doe\"\ndate = 2026-12-21\ntemperature_c = 21.5\n";

fn tmp(name: &str) -> common::TempDir {
    common::report::tmp("customer", name)
}

/// The example robot with `extra` appended (a `[report]` table).
fn robot_with(d: &Path, extra: &str) -> PathBuf {
    let p = d.join("robot.toml");
    std::fs::write(&p, std::fs::read_to_string(fixture("example/robot.toml")).unwrap() + "\n" + extra).unwrap();
    p
}

/// identify + verify on the example, then report with `--robot ROBOT EXTRA…`: (verify JSON, HTML, folder).
fn report(d: &Path, robot: &Path, extra: &[&str]) -> (serde_json::Value, String, PathBuf) {
    let (r, v) = example_verified(d);
    let mut args = vec!["--robot", robot.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (html, out) = common::report::report(d, &r, &v, &args);
    (json(&v), html, out)
}

/// The text of every `<open ...>…</close>` element, tags inside stripped.
fn texts(html: &str, open: &str, close: &str) -> Vec<String> {
    html.split(open)
        .skip(1)
        .map(|s| {
            let s = &s[s.find('>').unwrap() + 1..];
            let s = &s[..s.find(close).unwrap()];
            let mut out = String::new();
            let mut inside = false;
            for ch in s.chars() {
                match ch {
                    '<' => inside = true,
                    '>' => inside = false,
                    c if !inside => out.push(c),
                    _ => {}
                }
            }
            out
        })
        .collect()
}

fn section_ids(html: &str) -> Vec<String> {
    html.split("<section id=\"").skip(1).map(|s| s[..s.find('"').unwrap()].to_string()).collect()
}

#[test]
fn sections_in_order_title_block_captions_and_per_axis_accuracy() {
    let d = tmp("order");
    let robot = robot_with(&d, META);
    let (v, html, out) = report(&d, &robot, &["--tolerance", "0.1"]);
    // the order: title block, verdict, accuracy ... provenance last (ISO and terms are absent here)
    let ids = section_ids(&html);
    let want: Vec<&str> = ORDER.to_vec();
    assert_eq!(ids, want, "sections in the customer's order");
    // the title block, every key of [report]
    let title = table(&html, "title");
    let get = |k: &str| title.iter().find(|r| r[0] == k).unwrap_or_else(|| panic!("title block row {k}"))[1].clone();
    assert_eq!(get("customer"), "ACME Robotics GmbH");
    assert_eq!(get("robot model"), "IRB 6700-200/2.60");
    assert_eq!(get("robot serial number"), "6700-104233");
    assert_eq!(get("controller"), "IRC5 M2004");
    assert_eq!(get("laser tracker"), "Leica AT960-MR");
    assert_eq!(get("tracker serial number"), "AT960-7781");
    assert_eq!(get("operator"), "J. Doe");
    assert_eq!(get("measured on"), "2026-12-21");
    assert_eq!(get("temperature (°C)"), "21.5");
    // every value is words, aligned left like the rest (a number is not
    // right-aligned in the title block)
    assert!(html.contains("<td class=\"t\">21.5</td>"), "the temperature is aligned as text");
    // the running header quotes it
    assert!(html.contains(
        "@top-left{content:\"Calibration report · ACME Robotics GmbH · IRB 6700-200/2.60 s/n 6700-104233 · measured 2026-12-21\""
    ));
    assert!(html.contains("counter(page)") && html.contains("counter(pages)"), "page numbers");
    // the verdict with what it was tested on, right after the title block
    let verdict = &html[html.find("<section id=\"verdict\">").unwrap()..html.find("<section id=\"accuracy\">").unwrap()];
    assert!(verdict.contains("<b>PASS</b>: 40 of 40 held-out points within 0.1000 mm"), "{verdict}");
    assert!(verdict.contains("Tested on 40 held-out points"), "{verdict}");
    assert!(verdict.contains("Tolerance: 0.1000 mm"), "{verdict}");
    // accuracy: the verification's statistics, then per axis from its error vectors, computed here
    let summary = table(&html, "validation-summary");
    assert_eq!(summary[1][0], "after calibration");
    let after_rms: f64 = summary[1][3].parse().unwrap();
    assert!((after_rms / v["after"]["rms"].as_f64().unwrap() - 1.0).abs() < 1e-3);
    let axes = table(&html, "accuracy-axes");
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 40);
    let mut sum_sq = 0.0;
    for (k, row) in axes.iter().enumerate() {
        assert_eq!(row[0], ["x", "y", "z"][k]);
        for (col, key) in [(1, "before_xyz"), (4, "after_xyz")] {
            let e: Vec<f64> = pts.iter().map(|p| p[key][k].as_f64().unwrap()).collect();
            let n = e.len() as f64;
            let (mean, rms, max) = (
                e.iter().sum::<f64>() / n,
                (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
                e.iter().fold(0.0f64, |m, x| m.max(x.abs())),
            );
            let close = |text: &str, want: f64, what: &str| {
                let x: f64 = text.parse().unwrap();
                assert!((x - want).abs() <= 5e-3 * want.abs().max(1e-4), "axis {} {key} {what}: table {x}, points {want}", row[0]);
            };
            close(&row[col], mean, "mean");
            close(&row[col + 1], rms, "RMS");
            close(&row[col + 2], max, "max");
            if key == "after_xyz" {
                sum_sq += rms * rms;
            }
        }
    }
    // the vectors are the errors whose lengths the file states: Σ RMS² over x, y, z = RMS² of |e|
    assert!((sum_sq.sqrt() / v["after"]["rms"].as_f64().unwrap() - 1.0).abs() < 1e-9, "per-axis RMS adds up to the 3-D RMS");
    for p in pts {
        let e: f64 = (0..3).map(|k| p["after_xyz"][k].as_f64().unwrap().powi(2)).sum::<f64>().sqrt();
        assert!((e - p["after"].as_f64().unwrap()).abs() < 1e-9 * (1.0 + e), "|after_xyz| = after");
    }
    // every table and figure has a caption with a unit (mm, deg, °C, or says it is dimensionless)
    let units = ["mm", "deg", "°C", "dimensionless", "µrad"];
    let n_tables = html.matches("<table ").count();
    let captions = texts(&html, "<caption", "</caption>");
    assert_eq!(captions.len(), n_tables, "one caption per table");
    for (k, cap) in captions.iter().enumerate() {
        assert!(cap.starts_with(&format!("Table {}. ", k + 1)), "numbered: {cap}");
        assert!(units.iter().any(|u| cap.contains(u)), "caption without a unit: {cap}");
    }
    let n_fig = html.matches("<figure ").count();
    let figcaps = texts(&html, "<figcaption", "</figcaption>");
    assert_eq!(figcaps.len(), n_fig, "one caption per figure");
    assert!(n_fig >= 7);
    for (k, cap) in figcaps.iter().enumerate() {
        assert!(cap.starts_with(&format!("Figure {}. ", k + 1)), "numbered: {cap}");
        assert!(units.iter().any(|u| cap.contains(u)), "figure caption without a unit: {cap}");
        assert!(cap.len() > 60, "a caption says what is drawn, not only the file name: {cap}");
    }
    // the small defects: nothing escaped twice, no empty rejected-points table
    assert!(!html.contains("&amp;amp;") && html.contains("(Sun &amp; Hollerbach)"), "escaped once");
    assert!(!html.contains("<table id=\"t-outliers\""), "no point rejected: no empty table");
    assert!(html.contains("No point was rejected."));
    assert!(out.join("outliers.csv").exists(), "the CSV is still written");
    let corr = std::fs::read_to_string(out.join("correlation.svg")).unwrap();
    assert!(corr.contains(">|ρ| &gt; 0.95</text>"), "the legend's limit whole");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn title_block_keys_are_checked_and_meta_replaces_the_robot_files() {
    let d = tmp("meta");
    // --meta's keys replace the robot file's one by one
    let robot = robot_with(&d, "[report]\ncustomer = \"Old Customer\"\noperator = \"A. Smith\"\n");
    let meta = d.join("meta.toml");
    std::fs::write(&meta, "[report]\ncustomer = \"New Customer\"\ntemperature_c = 19\n").unwrap();
    let (_, html, _) = report(&d, &robot, &["--meta", meta.to_str().unwrap()]);
    let title = table(&html, "title");
    let get = |k: &str| title.iter().find(|r| r[0] == k).unwrap()[1].clone();
    assert_eq!(
        (get("customer").as_str(), get("operator").as_str(), get("temperature (°C)").as_str()),
        ("New Customer", "A. Smith", "19.0")
    );
    assert_eq!(get("robot serial number"), "not given");
    // refusals: FILE:LINE, exit 2, from report --meta, and from the robot file for identify too
    let r = d.join("r.json");
    let cases: [(&str, &str, &str); 5] = [
        ("[report]\ncustomer = \"A\"\ncustomr = \"B\"\n", ":3: unknown field `customr`", "unknown key"),
        ("[report]\ndate = \"2026-13-01\"\n", ":2: [report] date = \"2026-13-01\": must be a calendar date", "bad date"),
        ("[report]\n\ntemperature_c = 250\n", ":3: [report] temperature_c = 250", "temperature"),
        ("[report]\noperator = \"\"\n", ":2: [report] operator is empty", "empty"),
        ("customer = \"A\"\n", ":1: unknown field `customer`", "not in [report]"),
    ];
    for (text, want, what) in cases {
        std::fs::write(&meta, text).unwrap();
        let o =
            axcal(&["report", "--result", r.to_str().unwrap(), "--meta", meta.to_str().unwrap(), "--out", d.join("bad").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(&format!("{}{want}", meta.display())), "{what}: {err}");
        assert!(!d.join("bad").exists(), "{what}: nothing written");
    }
    // in the robot file, the same check for every command that reads it
    let bad_robot = robot_with(&d, "[report]\ncustomer = \"A\"\nserial = \"x\"\n");
    let line = std::fs::read_to_string(&bad_robot).unwrap().lines().position(|l| l.starts_with("serial")).unwrap() + 1;
    let o = axcal(&[
        "identify",
        "--robot",
        bad_robot.to_str().unwrap(),
        "--measurements",
        &fixture("example/measurements.csv"),
        "--out",
        d.join("x.json").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:{line}: unknown field `serial`", bad_robot.display())), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_verdict_is_qualified_in_plain_words_on_the_wam() {
    let Some((_wam, robot, cal, val)) = common::jacobi_wam() else { return };
    let d = tmp("wam");
    let (r, v, out) = (d.join("wam.json"), d.join("v.json"), d.join("report"));
    run(&["identify", "--robot", robot.to_str().unwrap(), "--measurements", cal.to_str().unwrap(), "--out", r.to_str().unwrap()]);
    run(&[
        "verify",
        "--robot",
        robot.to_str().unwrap(),
        "--result",
        r.to_str().unwrap(),
        "--measurements",
        val.to_str().unwrap(),
        "--out",
        v.to_str().unwrap(),
    ]);
    run(&["report", "--result", r.to_str().unwrap(), "--verify", v.to_str().unwrap(), "--tolerance", "5", "--out", out.to_str().unwrap()]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let verdict = &html[html.find("<section id=\"verdict\">").unwrap()..html.find("<section id=\"accuracy\">").unwrap()];
    assert!(verdict.contains("What qualifies the verdict"), "{verdict}");
    // the WAM's tables and its 40-coordinate correlation map fit the printed page too
    if let Some(chrome) = browser_and_pdftotext() {
        let bad = overflowing(chrome, &html, &d, "wam");
        assert!(bad.is_empty(), "WAM report: elements overflow the printed page: {bad:?}");
    }
    assert!(
        verdict.contains("joint 7&#39;s axis direction is not determined by these data (1σ = ")
            || verdict.contains("joint 7's axis direction is not determined by these data (1σ = "),
        "{verdict}"
    );
    assert!(verdict.contains("the verdict holds for the tested poses only"), "{verdict}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Chromium and pdftotext, or None after saying so (a failure on CI).
fn browser_and_pdftotext() -> Option<&'static str> {
    let ci = std::env::var("CI").as_deref() == Ok("true");
    let Some(chrome) = chromium() else {
        assert!(!ci, "CI=true and chromium is absent: .ci/run installs it");
        println!("NOT CHECKED in a browser: chromium is not installed here (apt-get install -y chromium)");
        return None;
    };
    if std::process::Command::new("pdftotext").arg("-v").output().is_err() {
        assert!(!ci, "CI=true and pdftotext is absent: .ci/run installs poppler-utils");
        println!("NOT CHECKED as PDF: pdftotext is not installed here (apt-get install -y poppler-utils)");
        return None;
    }
    Some(chrome)
}

fn pdf_page_text(pdf: &Path, page: usize) -> String {
    let o = std::process::Command::new("pdftotext")
        .args(["-f", &page.to_string(), "-l", &page.to_string(), "-layout", pdf.to_str().unwrap(), "-"])
        .output()
        .unwrap();
    assert!(o.status.success(), "pdftotext: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// The script the overflow check runs in the page: every element whose box
/// ends right of the body's (the page's printable width), and every figure,
/// table row or verdict taller than a page, written into the DOM as JSON.
const OVERFLOW_SCRIPT: &str = "<script>(function(){\
var W=document.body.getBoundingClientRect().right,H=PAGE_H,bad=[];\
var all=document.body.getElementsByTagName('*');\
for(var i=0;i<all.length;i++){var e=all[i],r=e.getBoundingClientRect();if(r.width==0&&r.height==0)continue;\
var name=e.tagName+(e.id?'#'+e.id:'');\
if(r.right>W+0.5)bad.push(name+' ends at '+r.right.toFixed(1)+' px, the page at '+W.toFixed(1));\
if((e.tagName=='FIGURE'||e.tagName=='TR'||e.className.indexOf&&e.className.indexOf('verdict')>=0)&&r.height>H)bad.push(name+' is '+r.height.toFixed(0)+' px tall, a page '+H);}\
var p=document.createElement('pre');p.id='overflow-result';p.textContent=JSON.stringify(bad);document.body.appendChild(p);})();</script>";

/// The print layout checked on screen: the print rules applied to all
/// media, the window as wide as A4's printable width (210 − 2 × 12 mm at
/// 96 px per inch). Returns the elements that run off the page.
fn overflowing(chrome: &str, html: &str, d: &Path, name: &str) -> Vec<String> {
    let width_px = ((210.0 - 24.0) / 25.4 * 96.0_f64).floor() as u32;
    let height_px = ((297.0 - 30.0) / 25.4 * 96.0_f64).floor() as u32;
    assert!(html.contains("@media print{"), "the print rules");
    let page = html
        .replace("@media print{", "@media all{")
        .replace("</body>", &(OVERFLOW_SCRIPT.replace("PAGE_H", &height_px.to_string()) + "</body>"));
    let file = d.join(format!("{name}.html"));
    std::fs::write(&file, page).unwrap();
    let o = headless_chromium(chrome, &d.join(format!("profile-{name}")))
        .arg(format!("--window-size={width_px},{height_px}"))
        .arg("--dump-dom")
        .arg(format!("file://{}", file.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&o.stdout);
    let tag = "<pre id=\"overflow-result\">";
    let start = dom.find(tag).unwrap_or_else(|| panic!("the overflow script did not run: {}", String::from_utf8_lossy(&o.stderr)));
    let json_text = &dom[start + tag.len()..];
    let json_text = json_text[..json_text.find("</pre>").unwrap()]
        .replace("&gt;", ">")
        .replace("&lt;", "<")
        .replace("&amp;", "&")
        .replace("&quot;", "\"");
    serde_json::from_str(&json_text).unwrap()
}

#[test]
fn printed_to_pdf_the_first_page_holds_the_title_block_and_the_verdict() {
    let Some(chrome) = browser_and_pdftotext() else { return };
    let d = tmp("pdf");
    let robot = robot_with(&d, META);
    let (_, html, out) = report(&d, &robot, &["--tolerance", "0.1"]);
    let pdf = d.join("report.pdf");
    let o = headless_chromium(chrome, &d.join("profile-pdf"))
        .arg("--no-pdf-header-footer")
        .arg(format!("--print-to-pdf={}", pdf.display()))
        .arg(format!("file://{}", out.join("report.html").display()))
        .output()
        .unwrap();
    let errors = console_errors(&o.stderr);
    assert!(errors.is_empty(), "console errors: {errors:?}");
    let bytes = std::fs::read(&pdf).unwrap_or_else(|_| panic!("no PDF written: {}", String::from_utf8_lossy(&o.stderr)));
    assert!(bytes.starts_with(b"%PDF-"));
    let info = std::process::Command::new("pdfinfo").arg(&pdf).output().unwrap();
    let info = String::from_utf8_lossy(&info.stdout);
    let pages: usize = info.lines().find_map(|l| l.strip_prefix("Pages:")).unwrap().trim().parse().unwrap();
    assert!(pages >= 3, "{pages} pages");
    let fold = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let first = fold(&pdf_page_text(&pdf, 1));
    for want in [
        "Calibration report",
        "ACME Robotics GmbH",
        "IRB 6700-200/2.60",
        "6700-104233",
        "IRC5 M2004",
        "Leica AT960-MR",
        "AT960-7781",
        "J. Doe",
        "2026-12-21",
        "21.5",
        "Verdict",
        "PASS: 40 of 40 held-out points within 0.1000 mm",
        "Tested on 40 held-out points",
        &format!("page 1 of {pages}"),
    ] {
        assert!(first.contains(want), "page 1 lacks '{want}':\n{first}");
    }
    // every page: selectable text, the running header and its number
    for k in 1..=pages {
        let t = fold(&pdf_page_text(&pdf, k));
        assert!(t.len() > 200, "page {k} has no selectable text: {t}");
        assert!(t.contains("Calibration report · ACME Robotics GmbH · IRB 6700-200/2.60 s/n 6700-104233"), "page {k}: running header: {t}");
        assert!(t.contains(&format!("page {k} of {pages}")), "page {k}: number: {t}");
    }
    // the appendix last, on its own pages
    let texts: Vec<String> = (1..=pages).map(|k| fold(&pdf_page_text(&pdf, k))).collect();
    let appendix = texts.iter().position(|t| t.contains("Appendix: provenance")).expect("the provenance appendix printed");
    assert!(appendix > 0 && !texts[appendix].contains("Parameter correlations"), "the appendix on a page of its own");
    assert!(texts[appendix + 1..].iter().all(|t| !t.contains("Parameter correlations") && !t.contains("Verdict")), "the appendix last");
    // no element runs off its page; and the check itself catches one that does
    let bad = overflowing(chrome, &html, &d, "report");
    assert!(bad.is_empty(), "elements overflow the printed page: {bad:?}");
    // a result with joint-angle terms (their tables and correction curves)
    let (_, terms_html, _) = common::report::terms_report(&d.join("terms"));
    assert!(terms_html.contains("<section id=\"terms\">"));
    let bad = overflowing(chrome, &terms_html, &d, "terms");
    assert!(bad.is_empty(), "terms report: elements overflow the printed page: {bad:?}");
    // a result with a curve table and a drift with a break (their sections' figures and tables)
    let (_, rd) = common::report::tables_and_drift(&d.join("tables"));
    let outd = d.join("tables-report");
    run(&["report", "--result", rd.to_str().unwrap(), "--out", outd.to_str().unwrap()]);
    let tables_html = std::fs::read_to_string(outd.join("report.html")).unwrap();
    assert!(tables_html.contains("<section id=\"joint-tables\">") && tables_html.contains("<section id=\"drift\">"));
    let bad = overflowing(chrome, &tables_html, &d, "tables");
    assert!(bad.is_empty(), "joint-table and drift report: elements overflow the printed page: {bad:?}");
    let wide = html.replace("<section id=\"verdict\">", "<section id=\"verdict\"><div style=\"width:1200px\">wide</div>");
    let bad = overflowing(chrome, &wide, &d, "wide");
    assert!(bad.iter().any(|b| b.starts_with("DIV ends at")), "the overflow check finds a 1200 px element: {bad:?}");
    let _ = std::fs::remove_dir_all(&d);
}
