use axcal::error::{Error, Result};
use axcal::io::report::build_report;
use axcal::io::{read_result, read_text, write_atomic};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Result of `axcal identify` (JSON).
    #[arg(long)]
    result: PathBuf,
    /// Verification of `axcal verify --out` (JSON), for before/after plots.
    #[arg(long)]
    verify: Option<PathBuf>,
    /// Folder to write report.html and the SVG plots into.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let r = read_result(&a.result)?;
    let v = match &a.verify {
        Some(p) => {
            let text = read_text(p)?;
            Some(
                serde_json::from_str::<serde_json::Value>(&text)
                    .map_err(|e| Error::input(p, Some(e.line()), format!("verification JSON: {e}")))?,
            )
        }
        None => None,
    };
    let rep = build_report(&r, v.as_ref());
    std::fs::create_dir_all(&a.out).map_err(|source| Error::Io { path: a.out.clone(), source })?;
    for (name, svg) in &rep.plots {
        write_atomic(&a.out.join(name), svg.as_bytes())?;
    }
    write_atomic(&a.out.join("report.html"), rep.html.as_bytes())?;
    println!("wrote {} ({} plots)", a.out.join("report.html").display(), rep.plots.len());
    Ok(())
}
