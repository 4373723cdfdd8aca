//! What a researcher does in a notebook without going through the CLI
//! (issue #23 item 4): the DH/MDH tables, dh-deltas and URDF `axcal
//! convert` writes, and the verification file `axcal verify --out` writes.
//! Each calls the library function the CLI calls (`formats::export::export`,
//! `formats::verify::verify_result`), so the bytes are the CLI's. Points
//! predicted at given joint values are in `models.rs`
//! (`calibration_predict_at`, which also takes drift times).

use crate::{lib, options_err, Calibration, Dataset, R};
use axcal::choice::Choice;
use axcal::formats::export::{export, prepare, ExportFrame, ExportKind, ExportOptions, TableFormat};
use axcal::formats::verify::{verify_result, worst_points, VerifyFile};
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

/// The name errors give the in-memory result and robot.
const RESULT: &str = "<calibration>";
const ROBOT: &str = "<robot>";

/// The variant of a closed choice `w` names, else "what: 'w' is not one of ...".
fn one_of<T: Choice>(what: &str, w: &str) -> R<T> {
    T::ALL.iter().copied().find(|c| c.words().contains(&w)).ok_or_else(|| {
        let names: Vec<&str> = T::ALL.iter().map(|c| c.name()).collect();
        options_err(format!("{what}: '{w}' is not one of {}", names.join(", ")))
    })
}

/// `axcal convert --from RESULT --to TO` of this calibration: (text,
/// warning or None). `robot_path`: the robot file named in messages (the
/// in-memory robot is used); `update`: a nominal URDF to write into.
#[pyfunction]
#[pyo3(signature = (cal, to, csv=false, frame="tracker", compare_nominal=false, parallel_deg=None, update=None, tip=None))]
#[allow(clippy::too_many_arguments)]
pub fn calibration_export(
    py: Python<'_>,
    cal: &Calibration,
    to: &str,
    csv: bool,
    frame: &str,
    compare_nominal: bool,
    parallel_deg: Option<f64>,
    update: Option<PathBuf>,
    tip: Option<String>,
) -> R<(String, Option<String>)> {
    let to: ExportKind = one_of("to", to)?;
    let frame: ExportFrame = one_of("frame", frame)?;
    let parallel_deg = parallel_deg.unwrap_or(axcal::tol::PARALLEL_AXES_DEG);
    axcal::limits::check_parallel_deg(parallel_deg).map_err(|e| options_err(e.replace("--parallel-deg ", "parallel_deg: ")))?;
    let frame = if update.is_some() { ExportFrame::Base } else { frame };
    lib(py.detach(|| {
        let mut r = cal.file.clone();
        let from = Path::new(RESULT);
        prepare(&mut r, from, parallel_deg)?;
        let u = update.as_ref().map(|p| axcal::formats::read_urdf(p).map(|u| (u, p.as_path()))).transpose()?;
        let e = export(
            &r,
            from,
            &ExportOptions {
                to,
                format: if csv { TableFormat::Csv } else { TableFormat::Md },
                frame,
                compare_nominal,
                parallel_deg,
                robot: Some((&cal.robot, Path::new(ROBOT))),
                update: u.as_ref().map(|(u, p)| (u, *p)),
                tip: tip.as_deref(),
            },
        )?;
        Ok((e.text, e.warning))
    }))
}

/// `axcal verify --out`'s file for this calibration on `data` (JSON text,
/// byte for byte; the `worst` largest errors listed), and the warnings
/// verify prints.
#[pyfunction]
#[pyo3(signature = (cal, data, worst=5))]
pub fn calibration_verify_json(py: Python<'_>, cal: &Calibration, data: &Dataset, worst: usize) -> R<(String, Vec<String>)> {
    lib(py.detach(|| {
        let c = verify_result(&cal.file, &cal.robot, &data.inner)?;
        let u = cal.robot.length_unit;
        let w = worst_points(&c.verification, worst);
        let doc = VerifyFile::of(&c.verification, u.name(), u.to_mm(), &w);
        if let Some(field) = axcal::io::json::first_non_finite(&doc) {
            return Err(axcal::error::Error::Degenerate(format!("the verification's {field} is not a finite number")));
        }
        let text = axcal::io::json::to_string(&doc).map_err(|e| axcal::error::Error::Options(e.to_string()))? + "\n";
        Ok((text, c.warnings))
    }))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(calibration_export, m)?)?;
    m.add_function(wrap_pyfunction!(calibration_verify_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_command, m)?)?;
    Ok(())
}

/// Runs one `axcal` command line in this process (argv without the program
/// name), raising the library's error as the CLI would report it (file,
/// line, message) instead of printing it and exiting.
#[pyfunction]
pub fn run_command(py: Python<'_>, argv: Vec<String>) -> R<()> {
    use clap::Parser;
    let cli = crate::cli::Cli::try_parse_from(std::iter::once("axcal".to_string()).chain(argv))
        .map_err(|e| options_err(crate::cli::entry::usage_line(&e.render().to_string())))?;
    lib(py.detach(|| crate::cli::run(cli)))
}
