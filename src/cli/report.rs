use axcal::error::{Error, Result};
use axcal::formats::{read_result, read_robot};
use axcal::io::read_text;
use axcal::report::{build_report, sha256_hex, utc_now, ReportOptions};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Result of `axcal identify` (JSON).
    #[arg(long)]
    result: PathBuf,
    /// Verification of `axcal verify --out` (JSON), for the validation tables, plots and verdict.
    #[arg(long)]
    verify: Option<PathBuf>,
    /// The robot file (TOML), for its name and hash in the report's header,
    /// and its nominal model for the nominal-vs-calibrated table in the base frame.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Pass/fail limit of each validation point's error, in millimetres (also the
    /// limit for flagging poorly determined parameters; default for those: 1 mm).
    #[arg(long, value_name = "MM")]
    tolerance: Option<f64>,
    /// `axcal iso9283 evaluate --out` (JSON): adds the ISO 9283 acceptance section.
    #[arg(long)]
    iso: Option<PathBuf>,
    /// The data sheet's pose repeatability RP (the iso file's length unit), for the ISO verdict.
    #[arg(long, requires = "iso", value_parser = super::positive)]
    iso_rp: Option<f64>,
    /// The accepted pose accuracy AP (the iso file's length unit), for the ISO verdict.
    #[arg(long, requires = "iso", value_parser = super::positive)]
    iso_ap: Option<f64>,
    /// The title block (customer, robot model and serial, controller, tracker
    /// model and serial, operator, date, temperature_c): a TOML file with a
    /// `[report]` table; its keys replace those of the robot file's `[report]`.
    #[arg(long, value_name = "FILE")]
    meta: Option<PathBuf>,
    /// Folder to write report.html, the SVG plots and the CSV tables into.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(t) = a.tolerance {
        if !(t.is_finite() && t > 0.0) {
            return Err(Error::Options(format!("--tolerance {t}: must be a positive number of millimetres")));
        }
    }
    axcal::io::check_out_dir(&a.out)?;
    let urdf = match &a.robot {
        Some(p) => read_robot(p)?.nominal_urdf,
        None => None,
    };
    let in_paths: Vec<&std::path::Path> = std::iter::once(a.result.as_path())
        .chain(a.verify.as_deref())
        .chain(a.iso.as_deref())
        .chain(a.robot.as_deref())
        .chain(a.meta.as_deref())
        .chain(urdf.as_deref())
        .collect();
    // (a folder that does not exist yet holds no input)
    let check = |name: &str| {
        let p = a.out.join(name);
        if a.out.is_dir() {
            super::check_not_input(&p, &in_paths)
        } else {
            super::check_not_input_path(&p, &in_paths)
        }
    };
    check("report.html")?;
    // Before the inputs are read (the robot file aside, for its URDF) or any
    // part built: a file of the folder the
    // report may replace (report.html, a plot *.svg, a table *.csv; their
    // exact names are known only once the report is built) that is an
    // input, however named (a link, a hard link, through a linked folder).
    // The exact names are checked again below, as written.
    if let Ok(entries) = std::fs::read_dir(&a.out) {
        let mut names: Vec<std::ffi::OsString> = entries.filter_map(|e| e.ok().map(|e| e.file_name())).collect();
        names.sort();
        for n in names.iter().filter_map(|n| n.to_str()) {
            if n == "report.html" || n.ends_with(".svg") || n.ends_with(".csv") {
                super::check_not_input_path(&a.out.join(n), &in_paths)?;
            }
        }
    }
    let mut r = read_result(&a.result)?;
    let text = read_text(&a.result)?;
    let mut inputs = vec![("result file".to_string(), a.result.display().to_string(), sha256_hex(text.as_bytes()))];
    let raw = serde_json::from_str::<serde_json::Value>(&text).ok();
    let v = match &a.verify {
        Some(p) => {
            let text = read_text(p)?;
            inputs.push(("verification file".into(), p.display().to_string(), sha256_hex(text.as_bytes())));
            let v = axcal::formats::verify::parse_verify(&text, p)?;
            if v.length_unit != r.length_unit {
                let vu = serde_json::Value::from(v.length_unit.as_str());
                let line = text.find("\"length_unit\"").map(|o| axcal::io::text::line_of_offset(&text, o));
                return Err(Error::input(p, line, format!("verification is in {vu}, the result in {}", r.length_unit)));
            }
            Some(v)
        }
        None => None,
    };
    let iso = match &a.iso {
        Some(p) => {
            let text = read_text(p)?;
            inputs.push(("ISO 9283 evaluation".into(), p.display().to_string(), sha256_hex(text.as_bytes())));
            // every number bounded at its line, in the result's unit (formats::iso_file)
            let v = axcal::formats::iso_file::parse_evaluation(&text, p, Some(&r.length_unit))?;
            Some((v, axcal::report::IsoLimits { rp: a.iso_rp, ap: a.iso_ap }))
        }
        None => None,
    };
    let mut base_note = None;
    let mut meta = axcal::formats::report_meta::ReportMeta::default();
    let (robot_name, nominal) = match &a.robot {
        Some(p) => {
            let robot = read_robot(p)?;
            let text = read_text(p)?;
            inputs.push(("robot file".into(), p.display().to_string(), sha256_hex(text.as_bytes())));
            meta = axcal::formats::report_meta::robot_report_meta(&text, p)?.unwrap_or_default();
            if robot.joints.len() != r.axes.len() {
                return Err(Error::input(
                    p,
                    None,
                    format!("the robot file has {} joints, the result {} axes", robot.joints.len(), r.axes.len()),
                ));
            }
            // An identify result carries no base-frame DH: form it here as
            // `convert --to json --frame base` does (the same library code).
            if r.base_frame.is_none() && robot.nominal.is_some() {
                let mut derived = r.clone();
                derived.fill_derived(axcal::tol::PARALLEL_AXES_DEG).map_err(|e| e.located(&a.result, None))?;
                match axcal::formats::base_frame::BaseModel::new(robot.clone(), p, &derived, &a.result) {
                    Ok(b) => r.base_frame = Some(b.section(&derived, axcal::tol::PARALLEL_AXES_DEG)?),
                    Err(e) => base_note = Some(format!("Nominal vs calibrated: not available ({e}).")),
                }
            }
            (Some(robot.name), robot.nominal)
        }
        None => (None, None),
    };
    if let Some(p) = &a.meta {
        let text = read_text(p)?;
        inputs.push(("title block file".into(), p.display().to_string(), sha256_hex(text.as_bytes())));
        meta = meta.overridden_by(axcal::formats::report_meta::parse_meta(&text, p)?);
    }
    let opts = ReportOptions {
        tolerance: a.tolerance.map(|t| t / r.unit().to_mm()),
        robot_name,
        inputs,
        raw,
        date: utc_now(),
        nominal,
        base_note,
        iso,
        meta,
    };
    let rep = build_report(&r, v.as_ref(), &opts);
    let report_html = "report.html".to_string();
    for (name, _) in rep.plots.iter().chain(&rep.tables) {
        check(name)?;
    }
    // All or nothing: every file is written into a folder of its own
    // beside the others, then renamed into place (a rename allocates no
    // space); on any error the folder goes, and so does --out if this run
    // made it. A full disk or `ulimit -f` left 13 files of 16 (issue #25 item 12).
    let made = !a.out.exists();
    std::fs::create_dir_all(&a.out).map_err(|source| Error::Io { path: a.out.clone(), source })?;
    let stage = a.out.join(format!(".report.tmp{}", std::process::id()));
    let files: Vec<(&String, &String)> =
        rep.plots.iter().chain(&rep.tables).map(|(n, b)| (n, b)).chain(std::iter::once((&report_html, &rep.html))).collect();
    let written = (|| -> Result<()> {
        std::fs::create_dir(&stage).map_err(|source| Error::Io { path: stage.clone(), source })?;
        for (name, body) in &files {
            let p = stage.join(name);
            std::fs::write(&p, body.as_bytes()).map_err(|source| Error::Io { path: a.out.join(name), source })?;
        }
        for (name, _) in &files {
            std::fs::rename(stage.join(name), a.out.join(name)).map_err(|source| Error::Io { path: a.out.join(name), source })?;
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&stage);
    if written.is_err() && made {
        let _ = std::fs::remove_dir(&a.out);
    }
    written?;
    println!("wrote {} ({} plots, {} tables as CSV)", a.out.join("report.html").display(), rep.plots.len(), rep.tables.len());
    Ok(())
}
