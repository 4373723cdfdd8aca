//! The report's joint-table and drift sections (issue #21 item 7): a
//! simulated run with a smooth table on joint 2 and a warm-up with a step
//! of the tracker, identified with `--terms 2:curve…` and `--drift`; the
//! sections come after the terms, their figures are captioned with units,
//! their CSVs hold the result file's numbers (read here with serde_json, not
//! the engine), the range bracket and the break are drawn where the file
//! says.
mod common;
use common::html_table;
use common::report::{run, tables_and_drift};

fn tmp() -> common::TempDir {
    common::report::tmp("report-tables", "run")
}

#[test]
fn joint_table_and_drift_sections() {
    let d = tmp();
    let (robot, res) = tables_and_drift(&d);
    let out = d.join("report");
    run(&["report", "--result", res.to_str().unwrap(), "--robot", robot.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    // order: parameters, (terms,) joint tables, drift, then the rest
    let at = |id: &str| html.find(&format!("<section id=\"{id}\">")).unwrap_or_else(|| panic!("section {id} missing"));
    assert!(at("parameters") < at("joint-tables") && at("joint-tables") < at("drift") && at("drift") < at("provenance"));
    // the table: every knot's shape and 1σ in the CSV, arcsec = 3600 × the file's degrees
    let t = &r["joint_tables"]["tables"][0];
    assert_eq!(t["joint"], 2);
    let rows: Vec<&serde_json::Value> = t["table"].as_array().unwrap().iter().collect();
    let csv = std::fs::read_to_string(out.join("joint-tables.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(lines.len(), rows.len());
    for (l, row) in lines.iter().zip(&rows) {
        let f: Vec<f64> = l.split(',').skip(1).map(|v| v.parse().unwrap()).collect();
        assert_eq!(f[0], row["q"].as_f64().unwrap());
        assert!((f[2] - 3600.0 * row["shape"].as_f64().unwrap()).abs() <= 1e-9 * f[2].abs().max(1.0));
        assert!((f[3] - 3600.0 * row["std"].as_f64().unwrap()).abs() <= 1e-9 * f[3].abs().max(1.0));
    }
    // the injected 0.02° (72″) amplitude is seen: shape peak to peak within 25 % of the truth's 144″
    let summary = html_table(&html, "joint-tables-summary");
    let ptp: f64 = summary[0][7].parse().unwrap();
    assert!((110.0..170.0).contains(&ptp), "peak to peak {ptp}″ (injected 144″, sampled at 5° knots: ≥ cos 22.5° of it)");
    let range = t["range"].as_array().unwrap();
    let (lo, hi) = (range[0].as_f64().unwrap(), range[1].as_f64().unwrap());
    assert!(html.contains("Joint 2: fitted correction table's shape (arcsec) with its ±1σ band against the reading q (deg)"), "caption");
    let svg = std::fs::read_to_string(out.join("joint_table_2.svg")).unwrap();
    assert!(svg.contains("calibrated range") && svg.contains("correction (arcsec)") && svg.contains("joint reading q (deg)"));
    assert!(html.contains(&format!("{}..{} deg", axcal::report::sig(lo, 5), axcal::report::sig(hi, 5))), "the range in the caption");
    // drift: both plots captioned with units, the break named where the file has it
    let segs = r["drift"]["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 2);
    let brk = segs[1]["start"].as_f64().unwrap();
    assert_eq!(brk, 200.0);
    assert!(html.contains("Size of the drift's translation (mm)") && html.contains("Size of the drift's rotation (µrad"));
    assert!(html.contains("the vertical red lines mark the breaks at 200"), "the break in the caption");
    for f in ["drift_translation.svg", "drift_rotation.svg"] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.contains("measurement time") && svg.contains("#C00000"), "{f}: axis label and break line");
    }
    // the end transform's table is the file's last coefficient row
    let end = html_table(&html, "drift-end");
    let last = r["drift"]["coefficients"].as_array().unwrap().last().unwrap().as_array().unwrap().clone();
    let tx: f64 = end[0][1].parse().unwrap();
    assert!((tx - last[0].as_f64().unwrap()).abs() <= 1e-3 * last[0].as_f64().unwrap().abs() + 1e-12, "{tx} vs {}", last[0]);
    let m = r["drift"]["magnitude"]["max_translation"].as_f64().unwrap();
    assert!(html.contains(&format!("reached {} mm", axcal::report::sig(m, 3))), "the magnitude in the text");
    // without tables or drift the sections are absent
    let plain = d.join("plain");
    run(&[
        "identify",
        "--robot",
        robot.to_str().unwrap(),
        "--measurements",
        &format!("{}/measurements.csv", d.display()),
        "--out",
        d.join("g.json").to_str().unwrap(),
        "--quiet",
    ]);
    run(&["report", "--result", d.join("g.json").to_str().unwrap(), "--out", plain.to_str().unwrap()]);
    let h = std::fs::read_to_string(plain.join("report.html")).unwrap();
    assert!(!h.contains("<section id=\"joint-tables\">") && !h.contains("<section id=\"drift\">"));
    let _ = std::fs::remove_dir_all(&d);
}
