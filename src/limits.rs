//! Ranges of every number that enters axcal from a file or an option, each
//! with the reason for its bounds (internal units: mm, radians). A value is
//! checked once, where it enters (`io`, the CLI); inside, the pipeline may
//! assume these ranges. `check_*` return the sentence of the refusal; the
//! caller adds the file, line and column.

/// Smallest σ of a coordinate (mm): a picometre is far below any instrument,
/// and whitened residuals `r/σ` stay far inside f64 for any residual up to
/// [`MAX_LENGTH_MM`] (a σ of 1e-300 made the cost overflow and LM loop forever).
pub const MIN_SIGMA_MM: f64 = 1e-9;

/// Largest coordinate, length or σ (mm): 1 km. The longest-range laser
/// trackers reach 160 m; beyond 1 km a value is a unit or typing mistake, and
/// the bound keeps squares and products of lengths far from overflow.
pub const MAX_LENGTH_MM: f64 = 1e6;

/// Largest nominal reach of a robot (mm; the sum of its DH rows'
/// sqrt(a² + d²)): the longest-range laser trackers reach 160 m, so a
/// robot longer than that is not calibrated with one; a row that makes
/// the reach longer is a unit or typing mistake (`d = 1e6`), named in the
/// robot file before a measurement file is blamed for its extent.
pub const MAX_REACH_MM: f64 = 160e3;

/// Smallest angular σ of a tracker (rad): a nanoradian, a thousandth of the
/// best tracker's angular noise (across-beam σ = this × distance).
pub const MIN_SIGMA_ANGLE_RAD: f64 = 1e-9;

/// Largest angular σ of a tracker (rad): a whole radian is no measurement.
pub const MAX_SIGMA_ANGLE_RAD: f64 = 1.0;

/// Largest joint angle, DH angle or home reading (deg): a hundred turns.
/// Multi-turn joints go a few turns; beyond this a value is a unit mistake,
/// and sin/cos of huge arguments lose every significant digit.
pub const MAX_ANGLE_DEG: f64 = 36_000.0;

/// The range of a pose's or tool's rx, ry, rz (degrees): a rotation needs
/// no more than a turn either way; beyond is a unit mistake (radians ×
/// 57 would still fit, but degrees given as hundredths would not).
pub const POSE_ANGLE_DEG_RANGE: (f64, f64) = (-360.0, 360.0);

/// Largest |factor| of a controller coupling: couplings are gear ratios of
/// order 1; at 1000 a reading error of 0.001° moves the coupled joint a degree.
pub const MAX_COUPLING_FACTOR: f64 = 1e3;

/// `--parallel-deg`'s range: in crate::tol, as kin (below this module) checks it too.
pub use crate::tol::PARALLEL_DEG_RANGE;

/// `compensate --tol-um` range (µm): below a nanometre the inverse
/// kinematics cannot converge in f64 at robot scale; above a metre it is no
/// tolerance.
pub const TOL_UM_RANGE: (f64, f64) = (1e-3, 1e6);

/// Most poses per simulated sweep and validation poses: a million points
/// is far beyond any measurement campaign and keeps memory bounded.
pub const MAX_SIM_POSES: usize = 100_000;

/// Smallest median distance between two targets (mm): the smallest
/// spherically mounted retro-reflectors are 1/4" (6.35 mm) balls, so two
/// reflectors cannot be closer; closer "targets" are one reflector twice.
pub const MIN_TARGET_SEPARATION_MM: f64 = 5.0;

/// Largest injected gear-ratio error (`simulate --inject J:scale=C`): 10 %
/// is far beyond any real gearbox, and keeps the simulated joint within a
/// tenth of a turn of its reading per turn.
pub const MAX_INJECTED_SCALE: f64 = 0.1;

/// Largest injected coefficient of the other terms (`simulate --inject`):
/// 10 degrees (revolute) or 10 mm (prismatic) of correction per unit of φ
/// (sin/cos, ±1, or per N·m of gravity torque); real cyclic errors and
/// backlash are arc-minutes, and larger values would not be "small" errors.
pub const MAX_INJECTED_CORRECTION: f64 = 10.0;

/// Largest simulated reading noise (arcsec, 1σ): an encoder reading off by
/// a degree is a fault, not noise (real readings: 17-30″ rms).
pub const MAX_READING_NOISE_ARCSEC: f64 = 3600.0;

/// `--cv-folds` range: two folds are the fewest that cross-validate; beyond
/// 100 a fold holds too few poses to predict from and each fold is a fit.
pub const CV_FOLDS_RANGE: (usize, usize) = (2, 100);

/// Most poses a plan may design (`plan --budget`): twenty times the largest
/// public campaign (1,000 UR5 poses); the greedy search is linear in it
/// (about 2.5 ms a pose measured), so the bound keeps a run near a minute.
pub const MAX_PLAN_POSES: usize = 20_000;

/// Most Nelder–Mead iterations per refinement and random homes tried by
/// `plan` (`--iterations`, `--candidates`): each costs one design evaluation;
/// a million is hours, not a plan.
pub const MAX_PLAN_SEARCH: usize = 1_000_000;

/// Most point evaluations (a target's position and Jacobian at one
/// configuration) of `plan`'s search, counted before it starts
/// (`formats::plan::plan_work`: per random home and Nelder–Mead
/// evaluation the proxy design's poses × targets, and under the
/// I-criterion without readings, where each design has its own home, the
/// validation poses × targets too; the D-criterion and the readings modes
/// form the validation moment once). About 4-7 µs each on one core, the
/// sweeps' construction included (plan fixture, 3 targets, session 14 at
/// load 8: 2,000 candidates with 200 validation poses, 1.3e6, 5.5 s;
/// 20,000 candidates under `--criterion d`, 1.1e6, 7.5 s; the defaults
/// 2.6e5, 1.2 s), so 3e6 is about 20 s. (Session 13 counted every
/// evaluation at its validation poses, and refused `--criterion d
/// --validation-poses 100000`, a 6 s run.)
pub const MAX_PLAN_WORK: f64 = 3e6;

/// About how many CPU seconds [`MAX_PLAN_WORK`] is (said in its refusal).
pub const PLAN_WORK_SECONDS: u32 = 20;

/// Most trials per grid point of a study: a million trials measure an RMS
/// to 0.07 %, far past any question a study answers.
pub const MAX_STUDY_TRIALS: usize = 1_000_000;

/// Most grid points of a study (the product of its lists' lengths): each is
/// a row of the table and a set of trials; ten thousand rows is no table.
pub const MAX_STUDY_GRID: usize = 10_000;

/// Most simulated poses a study fits (trials × estimators × poses per
/// trial, validation poses and [`STUDY_FIT_OVERHEAD_POSES`] a fit
/// included; an adaptive study counted at its cap, `max_trials` or
/// 1e6): one fit costs about 16 µs a pose on one core (industrial6,
/// chain, 120 poses in 2.6 ms, 600 in 10 ms; session 14, load 1), so 1e10
/// is about two CPU-days, a cluster's study; beyond it a typo
/// (`trials = 1e12`) or an adaptive study whose cap was not thought of.
pub const MAX_STUDY_WORK: f64 = 1e10;

/// A study fit's fixed cost, in fitted poses: the part of a fit's time
/// that does not grow with its poses (the seeding, the covariance, the
/// bound), counted beside the poses themselves. Measured (session 15, one
/// thread, load 6-7, the three estimators of industrial6 alike, each trial
/// a simulate and its fit): fits of 20, 62 and 242 poses (3, 10 and 40 a
/// sweep, 2 validation poses) took 0.55, 1.09 and 3.2 ms, a line of
/// 11.7 µs a pose plus 0.36 ms, 31 poses' time. (Session 14 counted 50,
/// the whole cost of a 20-pose fit, on top of its 20 poses: 40 % over.)
/// A study of few poses and many trials is so counted at what it costs
/// (`--trials auto` on 4 poses a sweep ran 70 s uncounted).
pub const STUDY_FIT_OVERHEAD_POSES: usize = 30;

/// CPU seconds of one fitted pose of a study (the slope measured for
/// [`STUDY_FIT_OVERHEAD_POSES`], 11.7 µs): what a study's warning of its
/// length says its work costs.
pub const STUDY_SECONDS_PER_POSE: f64 = 11.7e-6;

/// A study whose most work (an adaptive one at its cap) exceeds this many
/// fitted poses, about ten CPU-minutes, says so before its first trial
/// (within [`MAX_STUDY_WORK`] it runs: the budget bounds the work, the
/// warning says how long it may be).
pub const STUDY_WARN_WORK: f64 = 5e7;

/// Most axes of a study's partials: no serial robot has more than a few
/// dozen joints; the bound keeps an edited partials file's vectors small.
pub const MAX_JOINTS: usize = 64;

/// Most `[[target]]` tables of a cell (robot file, `plan --targets`): a
/// flange plate carries one to a dozen reflectors, and `plan`'s time grows
/// faster than the square of the count (measured at load 8 on 2 cores, free
/// mode: 3 targets 0.45 s, 8 2.0 s, 16 7.0 s, 32 27 s; 100 took 84 s and
/// 343 MB, 300 more than 150 s).
pub const MAX_TARGETS: usize = 16;

/// Most worker threads (`--threads`, Python's `threads`): far beyond any
/// machine's cores; more only costs memory.
pub const MAX_THREADS: usize = 1024;

/// Most shards of one study (`study plan --shards`, `--shard I/N`): a
/// shard is at least one block of trials and a spec file; 100,000 spec
/// files are more than any batch system's array takes.
pub const MAX_SHARDS: usize = 100_000;

/// A number for a message: plain where that is short, else with an exponent
/// (1e-308 is not three hundred zeros).
pub fn show(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A finite number, else the sentence saying it is not.
pub fn check_finite(v: f64, what: &str) -> Result<f64, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{what} is {v}, not a finite number"))
    }
}

/// A length (mm) with |v| ≤ [`MAX_LENGTH_MM`]; `shown` is the value as the
/// user wrote it (for the message).
pub fn check_length(mm: f64, shown: f64, what: &str) -> Result<f64, String> {
    check_finite(mm, what)?;
    if mm.abs() > MAX_LENGTH_MM {
        return Err(format!("{what} is {}, beyond ±{MAX_LENGTH_MM} mm (1 km): a unit or typing mistake?", show(shown)));
    }
    Ok(mm)
}

/// A σ (mm) in [[`MIN_SIGMA_MM`], [`MAX_LENGTH_MM`]].
pub fn check_sigma(mm: f64, shown: f64, what: &str) -> Result<f64, String> {
    check_finite(mm, what)?;
    if mm <= 0.0 {
        return Err(format!("{what} is {}: not positive (a σ must be positive)", show(shown)));
    }
    if !(MIN_SIGMA_MM..=MAX_LENGTH_MM).contains(&mm) {
        return Err(format!("{what} is {}: a σ must lie in [{}, {MAX_LENGTH_MM}] mm", show(shown), show(MIN_SIGMA_MM)));
    }
    Ok(mm)
}

/// An angle in degrees with |v| ≤ [`MAX_ANGLE_DEG`].
pub fn check_angle_deg(deg: f64, what: &str) -> Result<f64, String> {
    check_finite(deg, what)?;
    if deg.abs() > MAX_ANGLE_DEG {
        return Err(format!("{what} is {} deg, beyond ±{MAX_ANGLE_DEG} deg (a hundred turns): a unit mistake?", show(deg)));
    }
    Ok(deg)
}

/// A joint value in file units (degrees for R, `mm_per_unit` for P).
pub fn check_joint_value(kind: crate::kin::JointKind, v: f64, mm_per_unit: f64, what: &str) -> Result<f64, String> {
    match kind {
        crate::kin::JointKind::Revolute => check_angle_deg(v, what),
        crate::kin::JointKind::Prismatic => check_length(v * mm_per_unit, v, what).map(|_| v),
    }
}

/// `--parallel-deg` (or any parallel threshold) inside [`PARALLEL_DEG_RANGE`].
pub fn check_parallel_deg(deg: f64) -> Result<f64, String> {
    let (lo, hi) = PARALLEL_DEG_RANGE;
    if deg.is_finite() && deg > lo && deg < hi {
        Ok(deg)
    } else {
        Err(format!("--parallel-deg {}: must lie strictly between {lo} and {hi} degrees", show(deg)))
    }
}

/// A value in the closed range `[lo, hi]`.
pub fn check_range(v: f64, (lo, hi): (f64, f64), what: &str) -> Result<f64, String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(format!("{what} {}: must lie in [{}, {}]", show(v), show(lo), show(hi)))
    }
}

/// Most cycles of an ISO 9283 test (`iso9283 plan --cycles`, the standard's
/// 30): five poses a cycle, so the test is at most [`MAX_SIM_POSES`] poses,
/// a run `simulate --iso` can simulate (100 million cycles planned for
/// minutes toward a file of gigabytes).
pub const MAX_ISO_CYCLES: usize = MAX_SIM_POSES / 5;

/// Most commanded poses of an ISO 9283 run (`P<i>` of a pose id, i ≤ this):
/// the standard's test has five; a thousand is far beyond any test, and
/// bounds the run's table of poses × targets, made before a missing pose is
/// found (a pose id `P1000000000-c01` asked for a billion rows of it).
pub const MAX_ISO_POSES: usize = 1000;

/// Largest sum a study's partials file may hold in a block (sums of squared
/// errors in mm² or rad², seconds): far above any study (a million trials
/// of errors of a kilometre sum to 1e18 mm²), far below overflow, so that
/// merging up to [`MAX_SHARDS`] files and scaling for the output stays
/// finite (1e308 seconds printed as `inf` ms per trial).
pub const MAX_PARTIAL_SUM: f64 = 1e100;

/// Largest 1σ of a fitted coordinate a result file may give
/// (`identifiability.parameter_std`, internal units: mm, rad, or a term's
/// own unit): [`MAX_LENGTH_MM`], since a σ wider than the range any length
/// may have is no fit's (a coordinate the data cannot determine is held,
/// σ 0), and it keeps verify's Σ_p = diag(σ) C diag(σ) and the predictions'
/// J Σ_p Jᵀ far from overflow (a σ of 1e300 was read and squared to inf).
pub const MAX_PARAMETER_STD: f64 = MAX_LENGTH_MM;

/// Largest |correlation| a result file may give: 1 and the rounding of a
/// correlation written in shortest round-trip form from σs formed apart
/// (an entry of a positive semi-definite covariance divided by the product
/// of its σs lands above 1 by a few ulp; 1e-6 leaves room for files a user
/// rounded to 7 digits, and anything wider is not a correlation).
pub const MAX_CORRELATION_ABS: f64 = 1.0 + 1e-6;

/// A count option in the closed range `[lo, hi]`.
pub fn check_count(v: usize, (lo, hi): (usize, usize), what: &str) -> Result<usize, String> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{what} {v}: must lie in [{lo}, {hi}]"))
    }
}

/// A dataset whose extent (bounding-box diagonal) is below the nominal reach
/// over this factor is taken for a file in metres read as millimetres. Points
/// on a robot lie within its reach of its base, so a file in metres spans
/// at most 2·reach/1000 (the reach over 500); a real calibration spans at
/// least the circle of one wrist sweep, about a twentieth of the reach. 100
/// sits between the two (a factor of 5 from each).
pub const UNIT_REACH_FACTOR_SMALL: f64 = 100.0;

/// A dataset whose extent exceeds the nominal reach times this factor is
/// taken for a file in millimetres read as metres (or inches). A real one
/// spans at most 2·(reach + tool) ≈ 4·reach; millimetres read as metres span
/// 1000 times a twentieth of the reach (50·reach) or more. 15 sits between.
pub const UNIT_REACH_FACTOR_LARGE: f64 = 15.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_what_they_say() {
        assert!(check_sigma(1e-308, 1e-308, "sigma").is_err());
        assert!(check_sigma(MIN_SIGMA_MM, 1.0, "sigma").is_ok());
        assert!(check_length(1e100, 1e100, "x").is_err());
        assert!(check_length(f64::NAN, f64::NAN, "x").is_err());
        assert!(check_length(-MAX_LENGTH_MM, 0.0, "x").is_ok());
        assert!(check_parallel_deg(90.0).is_err());
        assert!(check_count(1, CV_FOLDS_RANGE, "--cv-folds").is_err());
        assert!(check_count(2, CV_FOLDS_RANGE, "--cv-folds").is_ok());
        assert!(check_count(MAX_PLAN_POSES + 1, (1, MAX_PLAN_POSES), "--budget").is_err());
        assert!(check_parallel_deg(0.0).is_err());
        assert!(check_parallel_deg(f64::NAN).is_err());
        assert!(check_parallel_deg(89.9).is_ok());
        assert!(check_angle_deg(1e300, "q1").is_err());
    }
}
