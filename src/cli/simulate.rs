use axcal::calib::{AxisStd, Calibration, Method, Residuals, TrackerModel};
use axcal::error::{Error, Result};
use axcal::io::{read_robot, result_file, robot_to_toml, write_atomic, write_json_atomic, write_measurements};
use axcal::kin::Chain;
use axcal::sim::{presets, simulate, Noise, SimOptions};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Nominal robot file (TOML with [[nominal]] DH rows). Or use --preset.
    #[arg(long, required_unless_present = "preset")]
    robot: Option<PathBuf>,
    /// A built-in robot: industrial6, ur-like, scara.
    #[arg(long, conflicts_with = "robot")]
    preset: Option<String>,
    /// Folder to write robot.toml, measurements.csv, validation.csv, truth.json into.
    #[arg(long)]
    out_dir: PathBuf,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Isotropic noise, 1 sigma per coordinate (length unit of the robot).
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Laser-tracker noise instead: 1 sigma along the beam (length unit)...
    #[arg(long, requires = "tracker_angle_urad")]
    tracker_range: Option<f64>,
    /// ...and 1 sigma of each angle (µrad).
    #[arg(long, requires = "tracker_range")]
    tracker_angle_urad: Option<f64>,
    /// Fraction of points replaced by gross outliers (0.5-5 mm off).
    #[arg(long, default_value_t = 0.0)]
    outliers: f64,
    /// Number of targets on the flange (1-3).
    #[arg(long, default_value_t = 2)]
    targets: usize,
    /// Distance of the targets from the flange (length unit).
    #[arg(long, default_value_t = 100.0)]
    target_distance: f64,
    /// Poses per sweep (at least 3).
    #[arg(long, default_value_t = 20)]
    poses: usize,
    /// Sweep range of revolute joints (deg).
    #[arg(long, default_value_t = 90.0)]
    range_deg: f64,
    /// Sweep range of prismatic joints (length unit).
    #[arg(long, default_value_t = 100.0)]
    range_p: f64,
    /// Write controller readings q1..qN.
    #[arg(long)]
    readings: bool,
    /// Number of validation poses (random configurations, with readings).
    #[arg(long, default_value_t = 20)]
    validation: usize,
}

pub fn run(a: Args) -> Result<()> {
    let robot = match (&a.robot, &a.preset) {
        (Some(p), _) => read_robot(p)?,
        (None, Some(name)) => {
            presets::by_name(name).ok_or_else(|| Error::Options(format!("--preset '{name}': use one of {}", presets::NAMES.join(", "))))?
        }
        _ => unreachable!("clap requires one"),
    };
    if robot.nominal.is_none() {
        return Err(Error::input(a.robot.clone().unwrap_or_default(), None, "simulate needs a [[nominal]] DH model in the robot file"));
    }
    if a.poses < 3 || !(1..=3).contains(&a.targets) || !(0.0..1.0).contains(&a.outliers) || a.noise < 0.0 {
        return Err(Error::Options("need --poses >= 3, --targets 1..3, 0 <= --outliers < 1, --noise >= 0".into()));
    }
    let s = robot.length_unit.to_mm();
    let noise = match (a.tracker_range, a.tracker_angle_urad) {
        (Some(r), Some(ang)) => Noise::Tracker(TrackerModel { sigma_range: r * s, sigma_angle: ang * 1e-6 }),
        _ => Noise::Isotropic { sigma: a.noise * s },
    };
    let opts = SimOptions {
        seed: a.seed,
        noise,
        outlier_fraction: a.outliers,
        targets: a.targets,
        target_distance: a.target_distance * s,
        poses_per_sweep: a.poses,
        range_deg: a.range_deg,
        range_mm: a.range_p * s,
        readings: a.readings,
        validation_poses: a.validation,
        ..Default::default()
    };
    let sim = simulate(&robot, &opts);
    std::fs::create_dir_all(&a.out_dir).map_err(|source| Error::Io { path: a.out_dir.clone(), source })?;
    let comment = format!("axcal simulate --seed {} (robot '{}', noise {:?}, outliers {})", a.seed, robot.name, noise, a.outliers);
    write_atomic(&a.out_dir.join("robot.toml"), robot_to_toml(&sim.robot).as_bytes())?;
    write_atomic(&a.out_dir.join("measurements.csv"), write_measurements(&sim.dataset, &sim.robot, &comment).as_bytes())?;
    write_atomic(&a.out_dir.join("validation.csv"), write_measurements(&sim.validation, &sim.robot, &comment).as_bytes())?;
    let t = &sim.truth;
    let truth = Calibration {
        method: Method::Chain,
        chain: Chain { joints: t.chain.joints.clone() },
        reference_q: t.reference_q.clone(),
        targets: sim.dataset.targets.iter().cloned().zip(t.targets.iter().copied()).collect(),
        joint_values: sim.dataset.poses.iter().map(|p| p.id.clone()).zip(t.thetas.iter().cloned()).collect(),
        axis_std: vec![AxisStd::default(); t.chain.len()],
        residuals: Residuals::default(),
        sweeps: vec![],
        warnings: vec![],
        target_std: vec![],
        dh_std: vec![],
        identifiability: None,
        sigma_hat: None,
        nominal_rms: None,
        registration: None,
    };
    let mut file = result_file(&truth, sim.robot.length_unit, axcal::tol::PARALLEL_AXES_DEG, false)?;
    file.method = "truth".into();
    write_json_atomic(&a.out_dir.join("truth.json"), &file)?;
    println!("wrote {} ({} points, {} validation points)", a.out_dir.display(), sim.dataset.point_count(), sim.validation.point_count());
    Ok(())
}
