use axcal::error::{Error, Result};
use axcal::formats::{read_robot, robot_to_toml, truth_file, write_json_atomic, write_measurements, SimulateArgs};
use axcal::io::write_atomic;
use axcal::sim::presets::Preset;
use axcal::sim::simulate;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Nominal robot file (TOML with [[nominal]] DH rows). Or use --preset.
    #[arg(long, required_unless_present = "preset")]
    robot: Option<PathBuf>,
    /// A built-in robot: industrial6, ur-like, scara.
    #[arg(long, value_parser = super::choice_arg::choice::<Preset>(), conflicts_with = "robot")]
    preset: Option<Preset>,
    /// Folder to write robot.toml, measurements.csv, validation.csv, truth.json into.
    #[arg(long)]
    out_dir: PathBuf,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Isotropic noise, 1 sigma per coordinate (length unit of the robot).
    #[arg(long, default_value_t = 0.0, value_parser = super::non_negative)]
    noise: f64,
    /// Laser-tracker noise instead: 1 sigma along the beam (length unit)...
    #[arg(long, requires = "tracker_angle_urad", value_parser = super::positive)]
    tracker_range: Option<f64>,
    /// ...and 1 sigma of each angle (µrad).
    #[arg(long, requires = "tracker_range", value_parser = super::positive)]
    tracker_angle_urad: Option<f64>,
    /// Fraction of points replaced by gross outliers (0.5-5 mm off).
    #[arg(long, default_value_t = 0.0, value_parser = super::non_negative)]
    outliers: f64,
    /// Number of targets on the flange (1-3).
    #[arg(long, default_value_t = 2)]
    targets: usize,
    /// Distance of the targets from the flange (length unit).
    #[arg(long, default_value_t = 100.0, value_parser = super::non_negative)]
    target_distance: f64,
    /// Poses per sweep (at least 3).
    #[arg(long, default_value_t = 20)]
    poses: usize,
    /// Sweep range of revolute joints (deg).
    #[arg(long, default_value_t = 90.0, value_parser = super::positive)]
    range_deg: f64,
    /// Sweep range of prismatic joints (length unit).
    #[arg(long, default_value_t = 100.0, value_parser = super::positive)]
    range_p: f64,
    /// Write controller readings q1..qN.
    #[arg(long)]
    readings: bool,
    /// With --readings: this many random free poses (every joint within
    /// ±range/2 of home, uniformly) instead of the one-joint sweeps.
    #[arg(long, default_value_t = 0, requires = "readings")]
    free_poses: usize,
    /// Inject a joint-angle error term into the true robot, `J:TERM=VALUE`
    /// (repeatable): `J:scale=C` (gear-ratio error, dimensionless),
    /// `J:harmonic1=S,C` / `J:harmonic2=S,C` (deg per sin/cos), `J:gravity=C`
    /// and `J:gravity@K=C` (deg per N·m of gravity torque, from the robot
    /// file's [[mass]] table), `J:direction=C` (deg per ±1 sign of the last
    /// motion), `J:curve=A,P[,PHASE]` (a smooth table `A·sin(360° q/P + PHASE)`
    /// in the joint's own reading, A, P and PHASE in deg); length_unit
    /// instead of deg on prismatic joints. The units of
    /// `identify`'s result file; truth.json records them. Needs --readings.
    #[arg(long = "inject", value_name = "J:TERM=VALUE", requires = "readings")]
    inject: Vec<String>,
    /// Reading noise the pose does not follow, 1 sigma (arcsec) on every
    /// revolute joint: the files get commanded columns c1..cN (the planned
    /// configuration) beside readings q = c + noise, and the true angle is
    /// q + w (c - q), w = 1 unless `--inject J:commanded=W` (dimensionless).
    #[arg(long, default_value_t = 0.0, requires = "readings", value_parser = super::non_negative)]
    reading_noise_arcsec: f64,
    /// The robot's repeatability in the calibration and validation data: a
    /// random offset per pose, 1 sigma per coordinate (length unit), shared
    /// by the pose's points (what `identify --variance-components`
    /// estimates as `repeatability`; --repeatability is the ISO run's).
    #[arg(long, default_value_t = 0.0, value_parser = super::non_negative)]
    pose_repeatability: f64,
    /// A drift of the tracker: a warm-up of this size (length unit) along
    /// (0.6, 0, 0.8), 1 - exp(-t/tau) with t the pose's place in the run;
    /// the files then carry a `time` column (calibration poses 0, 1, ...,
    /// validation poses spread between them).
    #[arg(long, default_value_t = 0.0, value_parser = super::non_negative)]
    drift_mm: f64,
    /// The warm-up's rotation about (0, 0.6, 0.8) through the tracker (µrad).
    #[arg(long, default_value_t = 0.0, value_parser = super::non_negative)]
    drift_urad: f64,
    /// The warm-up's time constant tau (poses).
    #[arg(long, default_value_t = 100.0, value_parser = super::positive)]
    drift_poses: f64,
    /// A step of the tracker (length unit) along (0, 0.6, -0.8) at --drift-step-at.
    #[arg(long, default_value_t = 0.0, requires = "drift_step_at", value_parser = super::non_negative)]
    drift_step_mm: f64,
    /// The pose (its place in the run) where the step happens.
    #[arg(long, requires = "drift_step_mm", value_parser = super::non_negative)]
    drift_step_at: Option<f64>,
    /// Number of validation poses (random configurations, with readings).
    #[arg(long, default_value_t = 20)]
    validation: usize,
    /// Measure this plan (`axcal plan`'s CSV) instead of the regular sweeps:
    /// the robot file's cell places the tracker and targets; validation
    /// poses from the joint limits. With --readings the data carry q.
    #[arg(long, requires = "robot")]
    plan: Option<PathBuf>,
    /// Also measure this ISO 9283 test file (`iso9283 plan --out`) on the
    /// true robot: iso.csv and iso_truth.json (docs/iso9283.md §6).
    #[arg(long, requires = "repeatability")]
    iso: Option<PathBuf>,
    /// ISO run: the robot's repeatability, 1 sigma per coordinate of the flange's translation (length unit).
    #[arg(long, requires = "iso", value_parser = super::non_negative)]
    repeatability: Option<f64>,
    /// ISO run: a per-pose bias of this size (length unit) in a random direction, added to the attained mean.
    #[arg(long, default_value_t = 0.0, requires = "iso", value_parser = super::non_negative)]
    bias: f64,
    /// ISO run: a per-pose rotation of the flange of this size (µrad) about a random axis, about the first target's true position.
    #[arg(long, default_value_t = 0.0, requires = "iso", value_parser = super::non_negative)]
    rotation_bias_urad: f64,
    /// ISO run: a random rotation of the flange per cycle, 1 sigma per axis (µrad), about the same point.
    #[arg(long, default_value_t = 0.0, requires = "iso", value_parser = super::non_negative)]
    rotation_repeatability_urad: f64,
}

/// The files simulate writes into --out-dir.
const OUTPUTS: [&str; 4] = ["robot.toml", "measurements.csv", "validation.csv", "truth.json"];

pub fn run(a: Args) -> Result<()> {
    let robot = match (&a.robot, &a.preset) {
        (Some(p), _) => read_robot(p)?,
        (None, Some(p)) => p.robot(),
        _ => unreachable!("clap requires one"),
    };
    if robot.nominal.is_none() {
        return Err(Error::input(a.robot.clone().unwrap_or_default(), None, "simulate needs a [[nominal]] DH model in the robot file"));
    }
    axcal::io::check_out_dir(&a.out_dir)?;
    // No output is an input: the robot file, its URDF, the plan, the ISO test file.
    let inputs: Vec<&std::path::Path> =
        a.robot.as_deref().into_iter().chain(robot.nominal_urdf.as_deref()).chain(a.plan.as_deref()).chain(a.iso.as_deref()).collect();
    let iso_outputs: &[&str] = if a.iso.is_some() { &["iso.csv", "iso_truth.json"] } else { &[] };
    for name in OUTPUTS.iter().chain(iso_outputs) {
        let p = a.out_dir.join(name);
        // (a folder that does not exist yet holds no file to check)
        if a.out_dir.is_dir() {
            super::check_not_input(&p, &inputs)?;
        } else {
            super::check_not_input_path(&p, &inputs)?;
        }
    }
    let args = SimulateArgs {
        seed: a.seed,
        noise: a.noise,
        tracker: a.tracker_range.zip(a.tracker_angle_urad),
        outliers: a.outliers,
        targets: a.targets,
        target_distance: a.target_distance,
        poses: a.poses,
        range_deg: a.range_deg,
        range_p: a.range_p,
        readings: a.readings,
        validation: a.validation,
    };
    let mut opts = args.options(&robot)?;
    opts.free_poses = a.free_poses;
    opts.reading_noise = (a.reading_noise_arcsec / 3600.0).to_radians();
    opts.repeatability = a.pose_repeatability * robot.length_unit.to_mm();
    axcal::limits::check_length(opts.repeatability, a.pose_repeatability, "--pose-repeatability").map_err(Error::Options)?;
    if a.drift_mm > 0.0 || a.drift_urad > 0.0 || a.drift_step_mm > 0.0 {
        let (s, r) = (robot.length_unit.to_mm(), a.drift_urad * 1e-6);
        let steps = match a.drift_step_at {
            Some(at) => vec![(at, [0.0, 0.6 * a.drift_step_mm * s, -0.8 * a.drift_step_mm * s, 0.0, 0.0, 0.0])],
            None => vec![],
        };
        let (d, tau) = (a.drift_mm * s, a.drift_poses);
        for (v, what) in [(d, "--drift-mm"), (a.drift_step_mm * s, "--drift-step-mm")] {
            axcal::limits::check_length(v, v / s, what).map_err(Error::Options)?;
        }
        if r > 0.01 {
            return Err(Error::Options(format!("--drift-urad {}: at most 10000 µrad", a.drift_urad)));
        }
        opts.drift = Some(axcal::sim::SimDrift {
            centre: axcal::geom::Vec3::zeros(),
            warmup: [0.6 * d, 0.0, 0.8 * d, 0.0, 0.6 * r, 0.8 * r],
            shape: axcal::sim::DriftShape::Exponential { tau },
            steps,
        });
    }
    axcal::sim::check_options(&opts, robot.length_unit.to_mm(), axcal::sim::OptionNames::Cli).map_err(|(_, m)| Error::Options(m))?;
    if a.free_poses > 0 && a.plan.is_some() {
        return Err(Error::Options("--free-poses and --plan are two designs: give one".into()));
    }
    opts.terms = axcal::formats::injected_terms(&a.inject, &robot)?;
    opts.curves = axcal::formats::injected_curves(&a.inject, &robot)?;
    let mut robot = robot;
    if let Some(plan) = &a.plan {
        // (--preset has no cell: the plan's tracker and targets are in a robot file)
        let rp = a.robot.as_deref().ok_or_else(|| {
            Error::Options("--plan needs --robot FILE (the robot file's cell places the tracker and targets), not --preset".into())
        })?;
        let setup = axcal::plan::Setup::new(&robot, rp)?;
        let region = axcal::plan::Region { bounds: setup.limits.clone(), poses: a.validation, seed: a.seed }.sample();
        let (design, r) = axcal::formats::load_plan(plan, &robot, rp, a.readings, region)?;
        opts.design = Some(design);
        robot = r;
    }
    let noise = opts.noise;
    let sim = simulate(&robot, &opts);
    std::fs::create_dir_all(&a.out_dir).map_err(|source| Error::Io { path: a.out_dir.clone(), source })?;
    let comment = format!("axcal simulate --seed {} (robot '{}', noise {:?}, outliers {})", a.seed, robot.name, noise, a.outliers);
    write_atomic(&a.out_dir.join("robot.toml"), robot_to_toml(&sim.robot).as_bytes())?;
    write_atomic(&a.out_dir.join("measurements.csv"), write_measurements(&sim.dataset, &sim.robot, &comment).as_bytes())?;
    write_atomic(&a.out_dir.join("validation.csv"), write_measurements(&sim.validation, &sim.robot, &comment).as_bytes())?;
    let file = truth_file(&sim)?;
    write_json_atomic(&a.out_dir.join("truth.json"), &file)?;
    println!("wrote {} ({} points, {} validation points)", a.out_dir.display(), sim.dataset.point_count(), sim.validation.point_count());
    if let Some(iso) = &a.iso {
        if opts.terms.is_some() || !opts.curves.is_empty() {
            return Err(Error::Options("--iso with --inject: the ISO run does not apply joint-angle terms".into()));
        }
        iso_run(&a, iso, &sim, noise, &comment)?;
    }
    Ok(())
}

fn iso_run(a: &Args, iso: &std::path::Path, sim: &axcal::sim::Simulation, noise: axcal::sim::Noise, comment: &str) -> Result<()> {
    use axcal::geom::Vec3;
    use axcal::iso9283::simulate::{measure, planned, IsoSim};
    use rand::{RngExt, SeedableRng};
    let robot = &sim.robot;
    let s = robot.length_unit.to_mm();
    let repeatability = a.repeatability.expect("clap requires it") * s;
    axcal::limits::check_length(repeatability, repeatability / s, "--repeatability").map_err(Error::Options)?;
    axcal::limits::check_length(a.bias * s, a.bias, "--bias").map_err(Error::Options)?;
    let (commanded, cycles) = planned(&axcal::formats::read_measurements(iso, robot)?)?;
    let t = &sim.truth;
    let truth = |q: &[f64], k: usize| t.chain_zero.predict(q, &t.targets_zero[k]);
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(a.seed ^ 0x0150_9283);
    let bias: Vec<Vec3> = commanded
        .iter()
        .map(|_| {
            let d = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            if d.norm() > 0.0 {
                d.normalize() * a.bias * s
            } else {
                Vec3::zeros()
            }
        })
        .collect();
    // rotation biases drawn only when asked: a run without keeps its numbers
    let rotation_bias: Vec<Vec3> = if a.rotation_bias_urad > 0.0 {
        commanded
            .iter()
            .map(|_| {
                let d = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                d.try_normalize(1e-12).unwrap_or_else(Vec3::z) * a.rotation_bias_urad * 1e-6
            })
            .collect()
    } else {
        Vec::new()
    };
    let run = IsoSim {
        truth: &truth,
        targets: sim.dataset.targets.clone(),
        commanded: commanded.clone(),
        cycles,
        bias: bias.clone(),
        repeatability,
        noise,
        rotation_bias: rotation_bias.clone(),
        rotation_repeatability: a.rotation_repeatability_urad * 1e-6,
        pivot: 0,
    };
    let ds = measure(&run, &mut rng);
    write_atomic(
        &a.out_dir.join("iso.csv"),
        write_measurements(&ds, robot, &format!("{comment}; ISO 9283 run of {}", iso.display())).as_bytes(),
    )?;
    let poses: Vec<serde_json::Value> = commanded
        .iter()
        .zip(&bias)
        .enumerate()
        .map(|(i, (q, b))| {
            let means: serde_json::Map<String, serde_json::Value> = run
                .targets
                .iter()
                .enumerate()
                .map(|(k, n)| {
                    let rot = nalgebra::Rotation3::from_scaled_axis(rotation_bias.get(i).copied().unwrap_or_else(Vec3::zeros));
                    let pivot = truth(q, 0);
                    let m = (pivot + rot * (truth(q, k) - pivot) + b) / s;
                    (n.clone(), serde_json::json!([m.x, m.y, m.z]))
                })
                .collect();
            let mut p = serde_json::json!({"pose": format!("P{}", i + 1), "bias": [b.x / s, b.y / s, b.z / s], "bias_norm": b.norm() / s, "true_mean": means});
            if let Some(r) = rotation_bias.get(i) {
                p["rotation_bias_rad"] = serde_json::json!([r.x, r.y, r.z]);
            }
            p
        })
        .collect();
    let doc =
        serde_json::json!({"length_unit": robot.length_unit.name(), "repeatability": repeatability / s, "cycles": cycles, "poses": poses});
    write_json_atomic(&a.out_dir.join("iso_truth.json"), &doc)?;
    println!("wrote {} and iso_truth.json ({} poses x {cycles} cycles)", a.out_dir.join("iso.csv").display(), commanded.len());
    Ok(())
}
