//! `axcal iso9283 plan|evaluate` (docs/iso9283.md).

use super::check_not_input;
use axcal::error::{Error, Result};
use axcal::formats::{read_result, read_robot};
use axcal::iso9283::evaluate::{EvalOptions, McOptions};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    sub: Sub,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// The test cube, its plane and P1..P5, with the joint values to command, as a measurement file.
    Plan(PlanArgs),
    /// AP, RP, AD, RD and drift per pose with uncertainties, before and after calibration.
    Evaluate(EvalArgs),
}

#[derive(clap::Args)]
struct EvalArgs {
    /// Robot file (TOML); its nominal model gives the "before" figures.
    #[arg(long)]
    robot: PathBuf,
    /// The measured ISO run (pose ids P<i>-c<j>), with joint readings unless --commanded is given.
    #[arg(long)]
    measurements: PathBuf,
    /// Result of `axcal identify`: adds the calibrated ("after") figures.
    #[arg(long)]
    result: Option<PathBuf>,
    /// The planned test file (`iso9283 plan --out`): its joint values are the commanded ones.
    #[arg(long)]
    commanded: Option<PathBuf>,
    /// Write the evaluation here (JSON, atomically).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the Monte Carlo.
    #[arg(long, default_value_t = 9283)]
    seed: u64,
    /// Monte Carlo trials per batch (at least 5, one shape group; docs/iso9283.md §5).
    #[arg(long, default_value_t = McOptions::default().batch)]
    mc_batch: usize,
    /// Most Monte Carlo batches (at least 2; --mc-batch x this at most 1,000,000).
    #[arg(long, default_value_t = McOptions::default().max_batches)]
    mc_max_batches: usize,
    /// Cycles per drift group at P1 (consecutive in measurement order; drift compares the first group with the last).
    #[arg(long, default_value_t = axcal::iso9283::evaluate::DRIFT_CYCLES)]
    drift_cycles: usize,
    #[command(flatten)]
    import: super::import_args::ImportArgs,
}

#[derive(clap::Args)]
struct PlanArgs {
    /// Robot file (TOML) with [[nominal]] rows; [[limits]] and a cell ([tracker] position_in_base, [[target]]) are checked when given.
    #[arg(long)]
    robot: PathBuf,
    /// Result of `axcal identify`: plan with the calibrated model (joint values and the filtered targets).
    #[arg(long)]
    result: Option<PathBuf>,
    /// The test file (CSV, measurement layout), written atomically.
    #[arg(long)]
    out: PathBuf,
    /// The cube's edge (length unit), or auto: the largest reachable (about --centre when given, else searched over the workspace).
    #[arg(long, default_value = "auto")]
    cube: String,
    /// The cube's centre x,y,z in the base frame (length unit; default: the TCP at home).
    #[arg(long)]
    centre: Option<String>,
    /// Cycles (the standard's 30).
    #[arg(long, default_value_t = 30)]
    cycles: usize,
    /// The target that is the TCP (default: the first).
    #[arg(long)]
    tcp: Option<String>,
    /// The commanded orientation of every test pose: rx,ry,rz in degrees (base frame, R = Rz(rz) Ry(ry) Rx(rx)), solved by the pose IK (default: position only).
    #[arg(long)]
    orientation: Option<String>,
    /// With --orientation: the [[tool]] whose origin is put at P1..P5 (default: the TCP target with the flange's axes).
    #[arg(long, requires = "orientation")]
    tool: Option<String>,
}

fn plan(a: PlanArgs) -> Result<()> {
    use axcal::formats::iso::{calibrated, parse_centre, parse_cube, parse_orientation, run_plan};
    use axcal::iso9283::plan::PlanOptions;
    let mut inputs = vec![a.robot.as_path()];
    inputs.extend(a.result.as_deref());
    super::one_stdin(&inputs)?;
    check_not_input(&a.out, &inputs)?;
    let robot = read_robot(&a.robot)?;
    if let Some(u) = &robot.nominal_urdf {
        check_not_input(&a.out, &[u.as_path()])?;
    }
    let k = robot.length_unit.to_mm();
    let cube = parse_cube(&a.cube, k).map_err(|e| Error::Options(format!("--{}", e.to_string().trim_start_matches("invalid option: "))))?;
    let centre = a
        .centre
        .as_deref()
        .map(|s| parse_centre(s, k).map_err(|e| Error::Options(format!("--{}", e.to_string().trim_start_matches("invalid option: ")))))
        .transpose()?;
    let res = a.result.as_ref().map(|p| read_result(p).and_then(|r| calibrated(&r, &robot, Some(p), &a.robot))).transpose()?;
    // a tool the robot file lacks: the file is named (it may have no
    // [[tool]] at all: a whole-file refusal; campaign seed 15)
    if let Some(name) = a.tool.as_deref().filter(|n| !robot.tools.iter().any(|t| t.name == *n)) {
        let known: Vec<&str> = robot.tools.iter().map(|t| t.name.as_str()).collect();
        return Err(Error::input(
            &a.robot,
            None,
            format!(
                "--tool {} is not a [[tool]] of this file ({})",
                axcal::error::quote(name),
                if known.is_empty() { "it has none".to_string() } else { axcal::error::cut(&known.join(", "), 120) }
            ),
        ));
    }
    let orientation = a
        .orientation
        .as_deref()
        .map(|s| {
            parse_orientation(s, a.tool.as_deref(), &robot)
                .map_err(|e| Error::Options(format!("--{}", e.to_string().trim_start_matches("invalid option: "))))
        })
        .transpose()?;
    let o = PlanOptions { cube, centre, cycles: a.cycles, tcp: a.tcp.clone(), orientation };
    let run = run_plan(&robot, &a.robot, res.as_ref(), &o)?;
    let p = &run.plan;
    let u = robot.length_unit.name();
    println!(
        "axcal iso9283 plan: cube edge {:.3} {u} about ({:.3}, {:.3}, {:.3}) (base frame), {} cycles x 5 poses, TCP {}",
        p.cube.edge / k,
        p.cube.centre.x / k,
        p.cube.centre.y / k,
        p.cube.centre.z / k,
        p.cycles,
        p.targets[p.tcp].0
    );
    println!("checked: {}", p.checks.join(", "));
    for w in &p.not_checked {
        eprintln!("warning: NOT checked: {w}");
    }
    for (i, q) in p.poses.iter().enumerate() {
        let x = q.position / k;
        println!(
            "  P{}: ({:.3}, {:.3}, {:.3}){}{}",
            i + 1,
            x.x,
            x.y,
            x.z,
            q.calibrated.as_ref().map_or(String::new(), |c| format!(
                " filtered ({:.3}, {:.3}, {:.3}), calibrated IK residual {:.2e} {u}",
                c.1.x / k,
                c.1.y / k,
                c.1.z / k,
                c.2 / k
            )),
            q.orientation_residual.map_or(String::new(), |(n, c)| format!(
                ", orientation left {:.1e} rad (nominal IK){}",
                n,
                c.map_or(String::new(), |c| format!(", {c:.1e} rad (calibrated IK)"))
            ))
        );
    }
    axcal::io::write_atomic(&a.out, run.csv.as_bytes())
}

pub fn run(a: Args) -> Result<()> {
    match a.sub {
        Sub::Evaluate(e) => evaluate(e),
        Sub::Plan(p) => plan(p),
    }
}

fn evaluate(a: EvalArgs) -> Result<()> {
    // options first: refused before any input is read
    let mc = McOptions::asked(a.seed, a.mc_batch, a.mc_max_batches).map_err(Error::Options)?;
    let mut inputs = vec![a.robot.as_path(), a.measurements.as_path()];
    inputs.extend(a.result.as_deref());
    inputs.extend(a.commanded.as_deref());
    inputs.extend(a.import.poses.as_deref());
    super::one_stdin(&inputs)?;
    check_not_input(&a.out, &inputs)?;
    let robot = read_robot(&a.robot)?;
    if let Some(u) = &robot.nominal_urdf {
        check_not_input(&a.out, &[u.as_path()])?;
    }
    if robot.nominal.is_none() && a.result.is_none() {
        // what the robot file lacks as a whole: no line holds it
        return Err(Error::input(
            &a.robot,
            None,
            "has no [[nominal]] model and no --result was given: nothing gives the commanded positions",
        ));
    }
    let ds = axcal::formats::import::read_points(&a.measurements, &robot, &a.import.options()?)?;
    let commanded = a.commanded.as_ref().map(|p| axcal::formats::read_measurements(p, &robot)).transpose()?;
    let res = a
        .result
        .as_ref()
        .map(|p| read_result(p).and_then(|r| axcal::formats::iso::calibrated(&r, &robot, Some(p), &a.robot)))
        .transpose()?;
    let o = EvalOptions { mc, drift_cycles: a.drift_cycles };
    let (doc, text) = axcal::formats::iso::run_evaluate(&robot, &ds, res.as_ref(), commanded.as_ref(), &o).map_err(|e| match e {
        Error::Options(m) if m.starts_with("drift cycles") => Error::Options(format!("--{}", m.replacen(' ', "-", 1))),
        e => e,
    })?;
    print_table(&doc);
    axcal::io::write_atomic(&a.out, text.as_bytes())
}

fn print_table(doc: &serde_json::Value) {
    let u = doc["length_unit"].as_str().unwrap_or("mm");
    println!("axcal iso9283 evaluate: {} poses x {} cycles ({u}; value ± U, k = 2)", doc["poses"], doc["cycles"]);
    let models = doc["models"].as_array().cloned().unwrap_or_default();
    let head: Vec<String> = models
        .iter()
        .map(|m| {
            format!(
                "{:>24} {:>24}",
                format!("AP {}", m["model"].as_str().unwrap_or("")),
                format!("RP {}", m["model"].as_str().unwrap_or(""))
            )
        })
        .collect();
    println!("{:<5} {:<8} {}", "pose", "target", head.join(" "));
    let first = models.first().and_then(|m| m["poses"].as_array()).cloned().unwrap_or_default();
    for (k, p) in first.iter().enumerate() {
        let mut cells = Vec::new();
        for m in &models {
            let q = &m["poses"][k];
            let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
            cells.push(format!(
                "{:>24} {:>24}",
                format!("{:.4} ± {:.4}", f(&q["ap"]["value"]), f(&q["ap"]["U"])),
                format!(
                    "{:.4} ± {:.4}{}",
                    f(&q["rp"]["value"]),
                    f(&q["rp"]["U"]),
                    if q["rp"]["at_tracker_noise"] == true { "*" } else { "" }
                )
            ));
        }
        println!("{:<5} {:<8} {}", p["pose"].as_str().unwrap_or(""), p["target"].as_str().unwrap_or(""), cells.join(" "));
    }
    if models.iter().any(|m| m["poses"].as_array().is_some_and(|v| v.iter().any(|q| q["rp"]["at_tracker_noise"] == true))) {
        println!("* RP not resolved from the tracker's own noise (its 95 % interval reaches the RP of the tracker noise alone)");
    }
    for m in &models {
        println!("{}: {}", m["model"].as_str().unwrap_or(""), m["commanded_from"].as_str().unwrap_or(""));
    }
}
