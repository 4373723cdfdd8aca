//! report: every section and file written; the tables' numbers are the result
//! JSON's (parsed back from the HTML); outliers listed with their size and
//! drawn apart; poorly determined parameters flagged (the WAM) and none on
//! the well-determined example; the page loads in headless Chromium without
//! console errors (a failure on CI when the browser is absent).

mod common;
use common::report::{example_verified, json, report, run};
use common::{axcal, chromium, console_errors, fixture, headless_chromium, html_table as table, identify_example};

use std::path::{Path, PathBuf};

const SECTIONS: [&str; 11] =
    ["title", "verdict", "accuracy", "parameters", "validation", "plots", "model", "flags", "identifiability", "correlation", "provenance"];

fn tmp(name: &str) -> common::TempDir {
    common::report::tmp("report", name)
}

/// `text` is `want` as printed: equal within half a unit of its last digit.
fn same(text: &str, want: f64, what: &str) {
    let x: f64 = text.parse().unwrap_or_else(|_| panic!("{what}: '{text}' is not a number"));
    let (mant, exp) = match text.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().unwrap()),
        None => (text, 0),
    };
    let decimals = mant.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
    let half = 0.5 * 10f64.powi(exp - decimals) * (1.0 + 1e-9);
    assert!((x - want).abs() <= half, "{what}: printed {text}, JSON {want}");
}

fn example_report(d: &Path, extra: &[&str]) -> (serde_json::Value, serde_json::Value, String, PathBuf) {
    let (r, v) = example_verified(d);
    let (html, out) = report(d, &r, &v, extra);
    (json(&r), json(&v), html, out)
}

#[test]
fn report_tables_carry_the_result_numbers() {
    let d = tmp("numbers");
    let robot = fixture("example/robot.toml");
    let (r, v, html, out) = example_report(&d, &["--robot", &robot, "--tolerance", "0.05"]);
    for s in SECTIONS {
        assert!(html.contains(&format!("<section id=\"{s}\">")), "section {s} missing");
    }
    for f in [
        "residuals_sweep_1.svg",
        "polar_sweep_2.svg",
        "verify_histogram_after.svg",
        "verify_histogram_before.svg",
        "verify_points.svg",
        "singular_values.svg",
        "correlation.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{f}");
        assert!(html.contains(&format!("id=\"{f}\"")), "{f} inlined");
    }
    // self-contained: no scripts, no resources fetched
    assert!(!html.contains("<script"), "no scripts");
    assert!(html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "").matches("http").count() == 0, "no network resources");
    assert!(html.contains("@media print"), "print stylesheet");
    // axes
    let axes = table(&html, "axes");
    assert_eq!(axes.len(), r["axes"].as_array().unwrap().len());
    for (row, a) in axes.iter().zip(r["axes"].as_array().unwrap()) {
        assert_eq!(row[0], a["joint"].to_string());
        for k in 0..3 {
            same(&row[2 + k], a["point"][k].as_f64().unwrap(), "axis point");
            same(&row[5 + k], a["direction"][k].as_f64().unwrap(), "axis direction");
        }
        same(&row[8], a["direction_std_urad"].as_f64().unwrap(), "direction σ");
        same(&row[9], (a["direction_std_urad"].as_f64().unwrap() * 1e-6).to_degrees(), "direction σ (deg)");
        same(&row[10], a["point_std"].as_f64().unwrap(), "point σ");
    }
    // DH with 1σ
    let dh = table(&html, "dh");
    assert_eq!(dh.len(), r["dh"].as_array().unwrap().len());
    for (row, d) in dh.iter().zip(r["dh"].as_array().unwrap()) {
        for (col, key) in [(1, "theta"), (3, "d"), (5, "a"), (7, "alpha")] {
            same(&row[col], d[key].as_f64().unwrap(), key);
            same(&row[col + 1], d["std"][key].as_f64().unwrap(), &format!("{key} σ"));
        }
        if let Some(b) = d["beta"].as_f64() {
            same(&row[9], b, "beta");
            same(&row[10], d["std"]["beta"].as_f64().unwrap(), "beta σ");
        }
    }
    // MDH with 1σ (the guide promises them)
    let mdh = table(&html, "mdh");
    for (row, d) in mdh.iter().zip(r["mdh"].as_array().unwrap()) {
        for (col, key) in [(1, "alpha"), (3, "a"), (7, "theta"), (9, "d")] {
            same(&row[col], d[key].as_f64().unwrap(), key);
            same(&row[col + 1], d["std"][key].as_f64().unwrap(), &format!("MDH {key} σ"));
        }
    }
    // targets
    for row in table(&html, "targets") {
        let t = &r["targets"][&row[0]];
        for k in 0..3 {
            same(&row[1 + k], t[k].as_f64().unwrap(), "target");
        }
        same(&row[4], r["target_std"][&row[0]].as_f64().unwrap(), "target σ");
    }
    // validation per point, and the verdict against the tolerance
    let val = table(&html, "validation");
    let pts = v["points"].as_array().unwrap();
    assert_eq!(val.len(), pts.len());
    let mut fails = 0;
    for (row, p) in val.iter().zip(pts) {
        assert_eq!((row[0].as_str(), row[1].as_str()), (p["pose"].as_str().unwrap(), p["target"].as_str().unwrap()));
        same(&row[2], p["before"].as_f64().unwrap(), "before");
        same(&row[3], p["after"].as_f64().unwrap(), "after");
        let fail = p["after"].as_f64().unwrap() > 0.05;
        assert_eq!(row[4], if fail { "FAIL" } else { "pass" });
        fails += fail as usize;
    }
    assert!(fails > 0, "the example's max error is 0.064 mm: some points exceed 0.05 mm");
    assert!(html.contains(&format!("<b>FAIL</b>: {} of {} held-out points within", pts.len() - fails, pts.len())));
    // the observability indices, named
    let obs = table(&html, "observability");
    for (k, row) in obs.iter().enumerate() {
        assert_eq!(row[0], format!("O{}", k + 1));
        let want = r["identifiability"]["observability"][k].as_f64().unwrap();
        assert!((row[1].parse::<f64>().unwrap() / want - 1.0).abs() < 1e-3, "O{}", k + 1);
        assert!(row[2].len() > 20, "O{} explained", k + 1);
    }
    // tables also as CSV beside the page, the same numbers
    let csv = std::fs::read_to_string(out.join("dh.csv")).unwrap();
    let line2: Vec<&str> = csv.lines().nth(2).unwrap().split(',').collect();
    same(line2[5], r["dh"][1]["a"].as_f64().unwrap(), "dh.csv a");
    // a tolerance they all meet: PASS
    let d2 = tmp("pass");
    let (_, _, html, _) = example_report(&d2, &["--tolerance", "0.1"]);
    assert!(html.contains("<b>PASS</b>: 40 of 40 held-out points within 0.1000 mm"), "PASS verdict");
    let d3 = tmp("noflags");
    let (_, _, html, _) = example_report(&d3, &[]);
    assert!(html.contains("None: every fitted parameter is determined"), "the example has no poorly determined parameter at 1 mm");
    assert!(html.contains("<b>NO VERDICT</b>: no tolerance given"));
    let _ = std::fs::remove_dir_all(&d3);
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&d2);
}

#[test]
fn outliers_are_listed_with_their_size_and_drawn_apart() {
    let d = tmp("outliers");
    let sim = d.join("sim");
    run(&[
        "simulate",
        "--preset",
        "industrial6",
        "--noise",
        "0.01",
        "--outliers",
        "0.03",
        "--seed",
        "5",
        "--out-dir",
        sim.to_str().unwrap(),
    ]);
    let r = d.join("r.json");
    run(&[
        "identify",
        "--robot",
        sim.join("robot.toml").to_str().unwrap(),
        "--measurements",
        sim.join("measurements.csv").to_str().unwrap(),
        "--out",
        r.to_str().unwrap(),
        "--quiet",
    ]);
    let out = d.join("report");
    assert!(axcal(&["report", "--result", r.to_str().unwrap(), "--out", out.to_str().unwrap()]).status.success());
    let rj = json(&r);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let listed = table(&html, "outliers");
    let rejected: Vec<&serde_json::Value> = rj["residuals"]["points"].as_array().unwrap().iter().filter(|p| p["outlier"] == true).collect();
    assert!(!rejected.is_empty(), "3 % outliers: some rejected");
    assert_eq!(listed.len(), rejected.len());
    let sigma = rj["residuals"]["rms"].as_f64().unwrap() / 3f64.sqrt();
    for (row, p) in listed.iter().zip(&rejected) {
        let n = p["r"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap().powi(2)).sum::<f64>().sqrt();
        assert_eq!(row[0], p["pose"].as_str().unwrap());
        same(&row[2], n, "outlier size mm");
        assert!((row[3].parse::<f64>().unwrap() / (n / sigma) - 1.0).abs() < 5e-3, "outlier size in σ");
        assert!(n / sigma > 5.0, "a rejected point is beyond 5σ");
    }
    // rejected points are their own series, and the y range is the kept points'
    let sweeps_with_rejects: Vec<String> = rejected
        .iter()
        .filter_map(|p| {
            rj["sweeps"].as_array().unwrap().iter().find(|s| s["pose_ids"].as_array().unwrap().iter().any(|id| id == &p["pose"]))
        })
        .map(|s| s["sweep"].as_str().unwrap().to_string())
        .collect();
    let svg = std::fs::read_to_string(out.join(format!("residuals_sweep_{}.svg", sweeps_with_rejects[0]))).unwrap();
    assert!(svg.contains("rejected (outlier"), "rejected points in their own series");
    assert!(svg.contains("off scale"), "outliers beyond the kept points' range marked at the edge");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn poorly_determined_parameters_are_flagged_on_the_wam() {
    // the real data are converted from ../shared/datasets on the fly (absent: said and skipped)
    let Some((_wam, robot, cal, _)) = common::jacobi_wam() else { return };
    let d = tmp("wam");
    let r = d.join("wam.json");
    let stdout = run(&[
        "identify",
        "--robot",
        robot.to_str().unwrap(),
        "--measurements",
        cal.to_str().unwrap(),
        "--out",
        r.to_str().unwrap(),
        "--verbose",
    ]);
    assert!(!stdout.contains("every fitted parameter is determined"), "{stdout}");
    assert!(stdout.contains("POORLY DETERMINED") && stdout.contains("axis 7 direction: 1σ = "), "{stdout}");
    let out = d.join("report");
    assert!(axcal(&["report", "--result", r.to_str().unwrap(), "--out", out.to_str().unwrap()]).status.success());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let rj = json(&r);
    // DH row 6 a: 8.66 ± 22.98 mm in red
    let dh = table(&html, "dh");
    let a6 = rj["dh"][5]["std"]["a"].as_f64().unwrap();
    assert!(a6 > 10.0, "WAM DH row 6 a σ {a6}");
    assert!(html.contains(&format!("<td class=\"bad\">{}</td>", dh[5][6])), "DH row 6 a σ in red");
    assert!(dh[5][11].contains('a'), "row 6 flagged: {:?}", dh[5]);
    let axes = table(&html, "axes");
    assert!(axes[6][11].contains("direction"), "axis 7 direction flagged: {:?}", axes[6]);
    assert!(html.contains("<li class=\"flag\"><b>axis 7 direction</b>"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn report_renders_in_headless_chromium() {
    let d = tmp("chromium");
    let (_, _, _, out) = example_report(&d, &["--tolerance", "0.1"]);
    let Some(chrome) = chromium() else {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI=true and chromium is absent: .ci/run installs it (apt-get install chromium)"
        );
        println!("NOT CHECKED in a browser: chromium is not installed here (apt-get install -y chromium); on CI this test fails instead");
        return;
    };
    let run_page = |page: &Path, extra: &[String]| {
        let profile = d.join(format!("profile-{}-{}", extra.len(), page.display().to_string().len()));
        let o = headless_chromium(chrome, &profile)
            .arg("--window-size=1300,2400")
            .args(extra)
            .arg(format!("file://{}", page.display()))
            .output()
            .unwrap();
        let errors = console_errors(&o.stderr);
        assert!(errors.is_empty(), "console errors: {errors:?}");
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let run = |extra: &[String]| run_page(&out.join("report.html"), extra);
    // the DOM as the browser built it: every section and table there
    let dom = run(&["--dump-dom".to_string()]);
    for s in SECTIONS {
        assert!(dom.contains(&format!("<section id=\"{s}\">")), "section {s} missing from the rendered DOM");
    }
    for t in ["axes", "dh", "mdh", "targets", "observability", "validation"] {
        assert!(dom.contains(&format!("<table id=\"t-{t}\"")), "table {t} missing from the rendered DOM");
    }
    // a result with joint-angle terms: the terms section and its curves render too
    let (_, _, terms_out) = terms_report(&d.join("terms"));
    let dom = run_page(&terms_out.join("report.html"), &["--dump-dom".to_string()]);
    assert!(dom.contains("<section id=\"terms\">"), "terms section missing from the rendered DOM");
    for id in ["t-terms", "terms_correction_joint_2.svg", "terms_correction_joint_3.svg"] {
        assert!(dom.contains(&format!("id=\"{id}\"")), "{id} missing from the rendered DOM");
    }
    let shot = d.join("shot.png");
    run(&[format!("--screenshot={}", shot.display())]);
    let png = std::fs::read(&shot).expect("screenshot written");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // A blank 1300×2400 page compresses to about 10 kB; tables and plots to several hundred.
    assert!(png.len() > 60_000, "screenshot looks blank: {} bytes", png.len());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn nominal_vs_calibrated_in_the_base_frame() {
    let d = tmp("nominal");
    let (r, rb, out) = (d.join("r.json"), d.join("rb.json"), d.join("report"));
    let robot = fixture("example/robot.toml");
    assert!(identify_example(&r, &["--quiet"]).status.success());
    run(&["convert", "--from", r.to_str().unwrap(), "--to", "json", "--frame", "base", "--robot", &robot, "--out", rb.to_str().unwrap()]);
    assert!(axcal(&["report", "--result", rb.to_str().unwrap(), "--robot", &robot, "--out", out.to_str().unwrap()]).status.success());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let j = json(&rb);
    let rows = table(&html, "nominal");
    let nominal: toml::Value = toml::from_str(&std::fs::read_to_string(&robot).unwrap()).unwrap();
    let mut checked = 0;
    for row in rows.iter().filter(|r| r[0] != "mounting") {
        let i: usize = row[0].parse::<usize>().unwrap() - 1;
        let key = match row[1].as_str() {
            "θ" => "theta",
            "α" => "alpha",
            k => k,
        };
        if key == "β" {
            continue;
        }
        let cal = j["base_frame"]["dh"][i][key].as_f64().unwrap();
        let nom = nominal["nominal"][i][key].as_float().or_else(|| nominal["nominal"][i][key].as_integer().map(|v| v as f64)).unwrap();
        same(&row[3], nom, "nominal");
        same(&row[4], cal, "calibrated");
        let diff = if key == "theta" || key == "alpha" { (cal - nom + 180.0).rem_euclid(360.0) - 180.0 } else { cal - nom };
        same(&row[5], diff, "difference");
        if let Some(sd) = j["base_frame"]["dh"][i]["std"][key].as_f64() {
            same(&row[6], sd, "1σ");
        }
        checked += 1;
    }
    assert_eq!(checked, 24, "θ, d, a, α of six rows");
    let _ = std::fs::remove_dir_all(&d);
}

/// The example with readings identified with terms, and its report:
/// (result JSON, report HTML, report folder).
fn terms_report(d: &Path) -> (serde_json::Value, String, PathBuf) {
    let (r, html, out) = common::report::terms_report(d);
    (json(&r), html, out)
}

/// A tick label as the plots print it ("−0.002", "2.5×10⁻⁶", "10³") as a number.
fn label_value(s: &str) -> Option<f64> {
    let s = s.replace('−', "-");
    let sup = |c: char| "⁰¹²³⁴⁵⁶⁷⁸⁹".chars().position(|d| d == c).map(|k| char::from(b'0' + k as u8)).or((c == '⁻').then_some('-'));
    let split = s.find("10").filter(|&i| s[i + 2..].chars().next().is_some_and(|c| sup(c).is_some()));
    match split {
        Some(i) => {
            let mant = s[..i].trim_end_matches('×');
            let mant: f64 = if mant.is_empty() {
                1.0
            } else if mant == "-" {
                -1.0
            } else {
                mant.parse().ok()?
            };
            let exp: String = s[i + 2..].chars().map(sup).collect::<Option<String>>()?;
            Some(mant * 10f64.powi(exp.parse().ok()?))
        }
        None => s.parse().ok(),
    }
}

/// Attribute `name` of an SVG element's text.
fn attr(el: &str, name: &str) -> Option<f64> {
    let k = el.find(&format!(" {name}=\""))? + name.len() + 3;
    el[k..k + el[k..].find('"')?].parse().ok()
}

/// The pixel ↔ data map of a linear axis, from its labelled ticks (independent
/// of the plotting code): (pixel of value 0, pixels per unit), and the tick count.
fn axis_map(svg: &str, anchor: &str) -> ((f64, f64), usize) {
    let mut ticks: Vec<(f64, f64)> = Vec::new();
    for el in svg.split("<text").skip(1) {
        if !el.contains(&format!("text-anchor=\"{anchor}\"")) || el.contains("transform") {
            continue;
        }
        let label = &el[el.find('>').unwrap() + 1..el.find("</text>").unwrap()];
        let Some(v) = label_value(label) else { continue };
        // y ticks: the label's baseline sits 4 px below the tick; x ticks: the x position
        let px = if anchor == "end" { attr(el, "y").unwrap() - 4.0 } else { attr(el, "x").unwrap() };
        ticks.push((v, px));
    }
    assert!(ticks.len() >= 2, "axis ({anchor}) has at least two labelled ticks: {ticks:?}");
    let (a, b) = (ticks[0], ticks[ticks.len() - 1]);
    let scale = (b.1 - a.1) / (b.0 - a.0);
    ((a.1 - a.0 * scale, scale), ticks.len())
}

fn svg_points(s: &str) -> Vec<(f64, f64)> {
    s.split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

#[test]
fn terms_correction_curves_are_the_result_files() {
    let d = tmp("terms");
    let (r, html, out) = terms_report(&d);
    assert!(html.contains("<section id=\"terms\">"), "terms section");
    // the coefficient table is the JSON's
    let rows = table(&html, "terms");
    let coef = r["terms"]["coefficients"].as_array().unwrap();
    assert_eq!(rows.len(), coef.len());
    assert_eq!(rows.len(), 5, "scale + sin/cos on joint 2, sin/cos on joint 3");
    for (row, k) in rows.iter().zip(coef) {
        assert_eq!(row[0], k["joint"].to_string());
        assert_eq!(row[2], k["name"].as_str().unwrap());
        same(&row[3], k["value"].as_f64().unwrap(), "coefficient");
        same(&row[4], k["std"].as_f64().unwrap(), "coefficient σ");
    }
    let curves = r["terms"]["curves"].as_array().unwrap();
    assert_eq!(curves.len(), 2, "joints 2 and 3 have q-only terms");
    // the curves' CSV holds every point exactly (shortest round-trip decimals)
    let csv = std::fs::read_to_string(out.join("terms-curves.csv")).unwrap();
    let mut lines = csv.lines().skip(1);
    for cv in curves {
        let j = cv["joint"].as_u64().unwrap();
        let (q, y, s) = (cv["q"].as_array().unwrap(), cv["correction"].as_array().unwrap(), cv["std"].as_array().unwrap());
        assert!(q.len() > 10);
        for k in 0..q.len() {
            let f: Vec<f64> = lines.next().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(f, vec![j as f64, q[k].as_f64().unwrap(), y[k].as_f64().unwrap(), s[k].as_f64().unwrap()], "curve {j} point {k}");
        }
        // the plot: the line's pixels, mapped back through the axes' labelled ticks,
        // are the JSON's points; the band's edges are correction ± 1σ
        let svg = std::fs::read_to_string(out.join(format!("terms_correction_joint_{j}.svg"))).unwrap();
        assert!(html.contains(&format!("id=\"terms_correction_joint_{j}.svg\"")), "curve {j} inlined");
        let ((x0, sx), _) = axis_map(&svg, "middle");
        let ((y0, sy), ny) = axis_map(&svg, "end");
        assert!(ny >= 3, "readable y ticks");
        let line = &svg[svg.find("<polyline points=\"").unwrap() + 18..];
        let line = svg_points(&line[..line.find('"').unwrap()]);
        let band = &svg[svg.find("<polygon points=\"").unwrap() + 17..];
        let band = svg_points(&band[..band.find('"').unwrap()]);
        assert_eq!(line.len(), q.len(), "one vertex per curve point");
        assert_eq!(band.len(), 2 * q.len(), "upper and lower edge of the band");
        // pixels are printed to 0.1 and the ticks' too: 0.2 px, in data units
        let (tx, ty) = (0.2 / sx.abs(), 0.2 / sy.abs());
        for k in 0..q.len() {
            let (qv, yv, sv) = (q[k].as_f64().unwrap(), y[k].as_f64().unwrap(), s[k].as_f64().unwrap());
            let (px, py) = line[k];
            assert!(((px - x0) / sx - qv).abs() <= tx, "curve {j} point {k}: x {} vs q {qv}", (px - x0) / sx);
            assert!(((py - y0) / sy - yv).abs() <= ty, "curve {j} point {k}: y {} vs {yv}", (py - y0) / sy);
            let (up, lo) = (band[k].1, band[2 * q.len() - 1 - k].1);
            assert!(((up - y0) / sy - (yv + sv)).abs() <= ty, "curve {j} point {k}: band top");
            assert!(((lo - y0) / sy - (yv - sv)).abs() <= ty, "curve {j} point {k}: band bottom");
        }
    }
    assert!(lines.next().is_none(), "no extra curve rows");
    // a result without terms has no terms section
    std::fs::create_dir_all(d.join("plain")).unwrap();
    let (_, _, plain, _) = example_report(&d.join("plain"), &[]);
    assert!(!plain.contains("<section id=\"terms\">"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn nominal_table_from_an_identify_result_equals_convert_compare_nominal() {
    let d = tmp("nominal-direct");
    let (r, out) = (d.join("r.json"), d.join("report"));
    let robot = fixture("example/robot.toml");
    assert!(identify_example(&r, &["--quiet"]).status.success());
    // straight from identify's result (no base_frame section in it)
    assert!(json(&r)["base_frame"].is_null(), "identify writes no base_frame");
    run(&["report", "--result", r.to_str().unwrap(), "--robot", &robot, "--out", out.to_str().unwrap()]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let rows = table(&html, "nominal");
    let text = run(&["convert", "--from", r.to_str().unwrap(), "--to", "dh", "--compare-nominal", "--robot", &robot, "--format", "csv"]);
    let want: Vec<Vec<&str>> = text.lines().filter(|l| !l.starts_with('#')).skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), want.len(), "one row per compare-nominal row");
    assert!(rows.len() > 6 + 6 * 4, "mounting x y z roll pitch yaw, θ d a α of six joints and β of the parallel pair");
    for (row, w) in rows.iter().zip(&want) {
        let name = match row[1].as_str() {
            "θ" => "theta",
            "α" => "alpha",
            "β" => "beta",
            k => k,
        };
        assert_eq!((row[0].as_str(), name, row[2].as_str()), (w[0], w[1], w[2]), "row labels");
        for (col, what) in [(3, "nominal"), (4, "calibrated"), (5, "difference")] {
            same(&row[col], w[col].parse().unwrap(), &format!("{} {} {what}", w[0], w[1]));
        }
        match w[6] {
            "" => assert_eq!(row[6], "—", "{} {}: no 1σ", w[0], w[1]),
            sd => same(&row[6], sd.parse().unwrap(), &format!("{} {} 1σ", w[0], w[1])),
        }
    }
    // a robot without a nominal model: the report still runs and says why there is no table
    let bare = d.join("bare.toml");
    let text = std::fs::read_to_string(&robot).unwrap();
    let cut = text.find("[[nominal]]").expect("the example robot has a nominal model");
    std::fs::write(&bare, &text[..cut]).unwrap();
    let out2 = d.join("report2");
    run(&["report", "--result", r.to_str().unwrap(), "--robot", bare.to_str().unwrap(), "--out", out2.to_str().unwrap()]);
    let html = std::fs::read_to_string(out2.join("report.html")).unwrap();
    assert!(!html.contains("<table id=\"t-nominal\""), "no nominal model: no table");
    assert!(html.contains("give the robot file with its nominal model"));
    let _ = std::fs::remove_dir_all(&d);
}
