use super::check_not_input;
use axcal::calib::{ErrorStats, Verification};
use axcal::error::Result;
use axcal::formats::verify::VerifyFile;
use axcal::formats::{read_result, read_robot, write_json_atomic};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Robot file (TOML); its nominal model gives the "before" figures.
    #[arg(long)]
    robot: PathBuf,
    /// Result of `axcal identify` (JSON).
    #[arg(long)]
    result: PathBuf,
    /// Validation poses with joint readings (CSV), not used in the fit.
    #[arg(long)]
    measurements: PathBuf,
    #[command(flatten)]
    import: super::import_args::ImportArgs,
    /// Also write the verification as JSON here (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// How many of the worst points to list.
    #[arg(long, default_value_t = 5)]
    worst: usize,
}

pub fn run(a: Args) -> Result<()> {
    let mut inputs = vec![a.robot.as_path(), a.result.as_path(), a.measurements.as_path()];
    inputs.extend(a.import.poses.as_deref());
    super::one_stdin(&inputs)?;
    if let Some(out) = &a.out {
        check_not_input(out, &inputs)?;
    }
    let robot = read_robot(&a.robot)?;
    if let (Some(out), Some(u)) = (&a.out, &robot.nominal_urdf) {
        check_not_input(out, &[u.as_path()])?;
    }
    let res = read_result(&a.result)?;
    res.check_robot(&robot, &a.result, &a.robot)?;
    let ds = axcal::formats::import::read_points(&a.measurements, &robot, &a.import.options()?)?;
    let checked = axcal::formats::verify::verify_result(&res, &robot, &ds)?;
    for w in &checked.warnings {
        eprintln!("axcal: warning: {w}");
    }
    let v = checked.verification;
    let k = robot.length_unit.to_mm();
    let u = robot.length_unit.name();
    print_table(&v, k, u);
    if let Some(r) = &checked.noise_ratio {
        println!(
            "errors / predicted 1σ (the result's variance components{}): RMS {:.3} over {} points of {} poses ({:.3}-{:.3} is the 95 % band were the noise as estimated{}){}",
            if r.with_parameters { " and the calibration's parameter covariance" } else { "" },
            r.ratio,
            r.points,
            r.poses,
            r.band[0],
            r.band[1],
            if r.upper_bounds { "; some σs are upper bounds of held ones, so only the band's top applies" } else { "" },
            if r.with_parameters { format!("; with the noise alone {:.3}", r.noise_only) } else { "; the calibration's own uncertainty is not in the σ".into() }
        );
    }
    let worst = axcal::formats::verify::worst_points(&v, a.worst);
    println!("worst points after calibration:");
    for p in &worst {
        println!(
            "  pose {} target {}: {:.4} {u}{}",
            p.pose,
            p.target,
            p.after / k,
            p.before.map_or(String::new(), |b| format!(" (nominal {:.4})", b / k))
        );
    }
    if let Some(out) = &a.out {
        let mut doc = VerifyFile::of(&v, u, k, &worst);
        doc.noise_ratio = checked.noise_ratio.as_ref().map(|r| axcal::formats::verify::NoiseRatioOut {
            rms_error_over_sigma: r.ratio,
            noise_only: r.with_parameters.then_some(r.noise_only),
            with_parameter_covariance: r.with_parameters,
            points: r.points,
            poses: r.poses,
            band_95: r.band,
            upper_bounds: r.upper_bounds,
        });
        write_json_atomic(out, &doc)?;
    }
    Ok(())
}

fn print_table(v: &Verification, k: f64, u: &str) {
    println!("axcal verify: {} points ({u})", v.after.count);
    println!("{:<12} {:>10} {:>10} {:>10} {:>10}", "", "mean", "rms", "p95", "max");
    let row = |name: &str, s: &ErrorStats| {
        println!("{:<12} {:>10.4} {:>10.4} {:>10.4} {:>10.4}", name, s.mean / k, s.rms / k, s.p95 / k, s.max / k)
    };
    if let Some(b) = &v.before {
        row("before", b);
    }
    row("after", &v.after);
    if v.per_target.len() > 1 {
        for (n, a, b) in &v.per_target {
            if let Some(b) = b {
                row(&format!("{n} before"), b);
            }
            row(&format!("{n} after"), a);
        }
    }
    if v.before.is_none() {
        println!("(no 'before' figures: the robot file has no [[nominal]] model, or the result holds no registration)");
    }
}
