use super::check_not_input;
use super::choice_arg::choice;
use axcal::error::{Error, Result};
use axcal::formats::plan::PlanRequest;
use axcal::formats::{read_robot, read_targets, write_json_atomic};
use axcal::io::write_atomic;
use axcal::plan::{Criterion, Mode};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Robot file (TOML) with [[nominal]], [[limits]] for every joint,
    /// [tracker] (sigma_range, sigma_angle_urad, position_in_base, optional
    /// max_range) and [[target]] tables.
    #[arg(long)]
    robot: PathBuf,
    /// The plan (CSV, the measurement file's layout; x/y/z predicted). The
    /// summary goes beside it with the extension .json.
    #[arg(long)]
    out: PathBuf,
    /// sweeps (no readings: one home, each sweep moving one joint up from it),
    /// sweeps-readings, or free (poses with readings).
    #[arg(long, value_parser = choice::<Mode>(), default_value = "sweeps")]
    mode: Mode,
    /// Poses in all (default 20 per joint).
    #[arg(long)]
    budget: Option<usize>,
    /// Targets file (TOML, [[target]] tables) instead of the robot file's.
    #[arg(long)]
    targets: Option<PathBuf>,
    /// Where the accuracy matters: "limits" (the whole joint box) or
    /// per-joint intervals overriding it, e.g. "1=-90:90,2=-60:30"
    /// (degrees / length unit).
    #[arg(long, default_value = "limits")]
    validation_region: String,
    /// Configurations sampled from the validation region.
    #[arg(long, default_value_t = 200)]
    validation_poses: usize,
    /// i (mean squared position error over the region) or d (determinant).
    #[arg(long, value_parser = choice::<Criterion>(), ignore_case = true, default_value = "i")]
    criterion: Criterion,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Nelder–Mead iterations per continuous refinement.
    #[arg(long, default_value_t = 150)]
    iterations: usize,
    /// Random admissible homes tried by the greedy start.
    #[arg(long, default_value_t = 32)]
    candidates: usize,
}

pub fn run(a: Args) -> Result<()> {
    let mut robot = read_robot(&a.robot)?;
    if let Some(u) = &robot.nominal_urdf {
        check_not_input(&a.out, &[u.as_path()])?;
        check_not_input(&a.out.with_extension("json"), &[u.as_path()])?;
    }
    if let Some(t) = &a.targets {
        robot.cell.targets = read_targets(t, robot.length_unit)?;
    }
    let summary_path = a.out.with_extension("json");
    let mut inputs = vec![a.robot.as_path()];
    if let Some(t) = &a.targets {
        inputs.push(t.as_path());
    }
    check_not_input(&a.out, &inputs)?;
    check_not_input(&summary_path, &inputs)?;
    if summary_path == a.out {
        return Err(Error::Options("--out must not end in .json: the summary goes beside it as .json".into()));
    }
    let req = PlanRequest {
        mode: a.mode,
        budget: a.budget,
        criterion: a.criterion,
        seed: a.seed,
        validation_region: a.validation_region,
        validation_poses: a.validation_poses,
        iterations: a.iterations,
        candidates: a.candidates,
        plan_file: a.out.file_name().map(|f| f.to_string_lossy().to_string()),
    };
    // What the search cannot do (no admissible or no regular design) is a
    // property of the cell the robot file describes: named at that file.
    // With --targets the cell is the robot file's and the targets file's:
    // both named (the targets' normals and cones are in the second).
    let p = axcal::formats::plan::run(&robot, &a.robot, &req).map_err(|e| match (&a.targets, e) {
        (Some(t), e @ (Error::Unidentifiable(_) | Error::Degenerate(_))) => {
            Error::input(&a.robot, None, format!("{e} (the targets, their normals and cones from {})", t.display()))
        }
        (_, e) => e.located(&a.robot, None),
    })?;
    write_atomic(&a.out, p.csv.as_bytes())?;
    write_json_atomic(&summary_path, &p.summary)?;
    print!("{}", p.text);
    println!(
        "wrote {} and {} ({} evaluations, {:.2} s)",
        a.out.display(),
        summary_path.display(),
        p.summary["search"]["evaluations"],
        p.summary["search"]["seconds"].as_f64().unwrap_or(0.0)
    );
    Ok(())
}
