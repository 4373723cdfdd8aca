use super::check_not_input;
use super::choice_arg::choice;
use axcal::error::Result;
use axcal::formats::export::{export, prepare, ExportFrame, ExportKind, ExportOptions, TableFormat};
use axcal::formats::{read_result, read_urdf};
use axcal::io::write_atomic;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Result file (JSON); only `axes` is required.
    #[arg(long)]
    from: PathBuf,
    /// dh (standard DH), mdh (modified DH, Craig), dh-deltas (per-joint
    /// deltas to the nominal DH in Universal Robots' calibration.conf
    /// convention; base frame), urdf, json (the result with every derived field),
    /// or joint-table (the `curve` tables at their knots with 1σ: CSV).
    #[arg(long, value_parser = choice::<ExportKind>())]
    to: ExportKind,
    /// Table format for dh/mdh: md (Markdown) or csv.
    #[arg(long, value_parser = choice::<TableFormat>(), default_value = "md")]
    format: TableFormat,
    /// Write here instead of standard output (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Consecutive axes within this angle (deg) of parallel get Hayati's beta.
    #[arg(long, default_value_t = axcal::tol::PARALLEL_AXES_DEG, value_parser = super::parallel_deg)]
    parallel_deg: f64,
    /// Frame of every output: tracker, or base (the robot file's nominal base
    /// frame as registered on the calibration data and stored in the result;
    /// needs --robot). In the base frame DH/MDH tables are anchored to the base
    /// (θ₁, d₁ measured from it) at zero joint values, with a mounting row.
    #[arg(long, value_parser = choice::<ExportFrame>(), default_value = "tracker")]
    frame: ExportFrame,
    /// For --to dh: print nominal, calibrated, difference and 1σ per
    /// parameter (base frame; needs --robot with a nominal model).
    #[arg(long)]
    compare_nominal: bool,
    /// Robot file: for --frame base (its nominal model), URDF joint limits
    /// ([[limits]]) and --update.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// For --to urdf: write the calibrated kinematics into this nominal URDF
    /// (its links, visuals, inertias and names kept; only the movable joints'
    /// origins change). Implies --frame base; needs --robot.
    #[arg(long)]
    update: Option<PathBuf>,
    /// For --update: the URDF link the chain ends at (default: the leaf with
    /// the most movable joints).
    #[arg(long)]
    tip: Option<String>,
}

pub fn run(a: Args) -> Result<()> {
    let read_robot = || a.robot.as_ref().map(|p| axcal::formats::read_robot(p)).transpose();
    let mut robot = None;
    if let Some(out) = &a.out {
        // the robot's URDF too (`[nominal_urdf]`) is an input
        robot = read_robot()?;
        let urdf = robot.as_ref().and_then(|r| r.nominal_urdf.clone());
        let inputs: Vec<&std::path::Path> =
            [Some(a.from.as_path()), a.robot.as_deref(), a.update.as_deref(), urdf.as_deref()].into_iter().flatten().collect();
        check_not_input(out, &inputs)?;
    }
    let mut r = read_result(&a.from)?;
    prepare(&mut r, &a.from, a.parallel_deg)?;
    // the robot file is read only by the outputs that use it
    let uses_robot = a.frame == ExportFrame::Base || a.compare_nominal || a.to.uses_robot();
    if robot.is_none() && uses_robot {
        robot = read_robot()?;
    }
    let update = a.update.as_ref().map(|p| read_urdf(p).map(|u| (u, p.as_path()))).transpose()?;
    let e = export(
        &r,
        &a.from,
        &ExportOptions {
            to: a.to,
            format: a.format,
            frame: a.frame,
            compare_nominal: a.compare_nominal,
            parallel_deg: a.parallel_deg,
            robot: robot.as_ref().zip(a.robot.as_deref()),
            update: update.as_ref().map(|(u, p)| (u, *p)),
            tip: a.tip.as_deref(),
        },
    )?;
    if let Some(note) = &e.warning {
        eprintln!("axcal: warning: {note}");
    }
    match a.out {
        Some(out) => write_atomic(&out, e.text.as_bytes()),
        None => {
            print!("{}", e.text);
            Ok(())
        }
    }
}
