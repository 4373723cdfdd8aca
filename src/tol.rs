//! Named, justified tolerances: the thresholds that decide behaviour, each
//! with its reason (solver settings a caller may change are options:
//! `nlls::Options`, `nlls::CovarianceOptions`, `calib::RefineOptions`,
//! `calib::terms_auto::AutoOptions`). Some are re-exported where they are
//! used (`calib::short_sweep::MIN_CHORD_SIGMAS`, `report::FLAG_*`, ...).
//!
//! Kept elsewhere, each documented beside its use: the input plausibility
//! limits of the file formats (`limits`), the file size limits (`io::text`),
//! statistics' constants (`calib::refine::CHI3_MEDIAN`, the erfc fit's
//! coefficients in `calib::terms_auto::normal_tail`), Nielsen's damping
//! constants (`nlls::solver::Damper`), sizes that tune speed only
//! (`nlls::layout::CHUNK`, `linalg::SMALL`), and the plots' layout
//! (`plot`).

/// Below this chord length (mm) a pose pair is taken not to have moved.
/// A laser tracker resolves about 1 µm; 1e-6 mm is far below anything real.
pub const MIN_MOTION_MM: f64 = 1e-6;

/// sin of the angle between the two targets' chords below which the closed
/// form refuses (ERRATA eq. 17: noise gain 1/sin beta; 1e-6 would amplify
/// 10 µm of noise into 10 m).
pub const MIN_SIN_BETA: f64 = 1e-6;

/// Largest joint rotation (deg) the closed form uses for a pose pair: at 180°
/// the sense of the axis is undefined (ERRATA eq. 17 sign fix).
pub const MAX_PAIR_ANGLE_DEG: f64 = 170.0;

/// Consecutive axes closer than this angle (deg) to parallel get Hayati's
/// beta instead of a common normal: at 1° with 0.5 m between the axes the
/// common-normal feet are already 30 m away.
pub const PARALLEL_AXES_DEG: f64 = 1.0;

/// `--parallel-deg` lies strictly inside (0°, 90°): at 0 exactly parallel
/// axes have no common normal, at 90 every pair would count as parallel and a
/// perpendicular pair has no plane crossing for Hayati's frame.
pub const PARALLEL_DEG_RANGE: (f64, f64) = (0.0, 90.0);

/// A URDF's base link frame is taken as DH frame 0 when they differ by less
/// than this (mm and rad): a typed 0 is exact, and 1e-6 mm is far below
/// what a tracker resolves, so no real mounting offset hides under it.
pub const URDF_BASE_MATCH: f64 = 1e-6;

/// Two axes closer than this (mm) are taken to intersect/coincide when
/// choosing x directions.
pub const COINCIDENT_MM: f64 = 1e-9;

/// Tiny positive floor (a squared norm or pivot below it is zero): far
/// below any real quantity yet above the denormals, so 1/x stays finite.
pub const TINY: f64 = 1e-300;

/// Eigenvalues below this fraction of the largest are zero in the small
/// pseudo-inverses of the Schur elimination (C_e, and S when its Cholesky
/// fails): about 50 ε, the rounding floor of a symmetric eigen-decomposition.
pub const PINV_REL: f64 = 1e-14;

/// A held direction (nlls::Problem::set_held_directions) whose part
/// orthogonal to those before it is below this fraction of its length lies
/// in their span to rounding (Gram–Schmidt loses ~ε·κ): it is dropped.
pub const HELD_DIRECTION_MIN: f64 = 1e-8;

/// A held set the data pull by more than this many σ (score test,
/// calib::refine::held_pull) is warned about: for a direction or position
/// (χ² with 2 degrees of freedom) a pull beyond 4σ happens by chance with
/// probability e⁻⁸ ≈ 3e-4 per set, so a warning means the held value
/// disagrees with the data, not noise.
pub const HELD_PULL_SIGMA: f64 = 4.0;

/// Eigenvalues of the column-scaled (unit-diagonal) fitted information
/// below this (times its largest diagonal) are the gauge's null space in
/// the held-pull test's pseudo-inverse: the identifiability analysis'
/// relative rank tolerance (`nlls::CovarianceOptions::rel_tol`).
pub const HELD_PULL_PINV_REL: f64 = 1e-12;

/// The reference lever (mm) at which the identifiability decision is the
/// information's own in mm and rad (calib::refine::build::decision_units):
/// the metre a tilt in rad and a drift rotation (calib::drift::DRIFT_LEVER_MM)
/// are arcs at; each angle is brought from its own lever (the points'
/// distance from its axis, at least their spread; the spread for a drift
/// rotation) to it, so
/// the decision does not depend on the unit of length (docs/theory.md §5.4a).
pub const RANK_SPREAD_MM: f64 = 1000.0;

/// A posterior σ above this fraction of its prior's marks the parameter
/// prior-dominated ("the data add little to the data sheet"): σ_post/σ_0 =
/// (1 + I_data σ_0²)^(-1/2) > 0.9 means the data's information about it is
/// under a quarter (0.235) of the prior's.
pub const PRIOR_DOMINATED_RATIO: f64 = 0.9;

/// With priors, the measurement rows' σ̂ (which weighs them against the
/// priors) is refitted until it moves by less than this, relative: the
/// posterior's mean and σ then follow σ̂ to ~1e-12 (each refit starts at
/// the solution and takes 1-2 iterations; the fixed point contracts by the
/// priors' share of the information per refit).
pub const PRIOR_SIGMA_REL: f64 = 1e-12;

/// LM damping μ beyond which no step can be accepted: the trust region is
/// then smaller than ε of any parameter (μ·diag(H) ≫ 1/ε² of the curvature).
pub const MU_MAX: f64 = 1e32;

/// Condition number of the profiled Jacobian above which its singular values
/// are decomposed from J itself instead of as √eig(JᵀJ): the latter lose
/// ε·κ² relative, 1e-4 at κ = 1e6.
pub const PROFILED_KAPPA: f64 = 1e6;

/// Triggs' loss correction is used while its discriminant `D = 1 + 2sρ″/ρ′`
/// exceeds this: the corrected residual is scaled by `√ρ′/√D`, which
/// amplifies rounding by `1/√D` (here at most 1e3; at D = ±ε, Huber's outer
/// branch, by 1e8). Below it, plain `√ρ′` re-weighting, as where D ≤ 0.
pub const TRIGGS_MIN_D: f64 = 1e-6;

/// Robust (Cauchy) scale of the nominal registration, mm: a nominal model
/// misses real data by millimetres, so points a few times beyond this are
/// blunders, not model error (it seeds free poses and the "before" figure).
pub const REGISTER_CAUCHY_MM: f64 = 5.0;

/// Relative cost change at which the registration's coarse pass (every
/// k-th pose) stops: it only has to bring the start within the full pass's
/// quadratic region.
pub const REGISTER_COARSE_FTOL: f64 = 1e-4;

/// Relative cost change at which the registration stops: its residuals are
/// millimetres of model error, so the step left is ~1e-5 mm (it serves the
/// "before" figures and a base frame, not a calibration).
pub const REGISTER_FTOL: f64 = 1e-7;

/// Poses in the registration's coarse pass (every k-th, k = poses / this):
/// enough to fix 6 base and 3 target parameters per target many times over.
pub const REGISTER_COARSE_POSES: usize = 64;

/// A parameter block whose tangent lies at least this fraction in the null
/// space is reported as unidentified as a whole (the remainder of a null
/// direction is then rounding or a weak coupling).
pub const NULL_BLOCK_FRACTION: f64 = 0.99;

/// A coordinate with less than this share of a null direction's squared
/// weight is not named in the identifiability message (only the
/// coordinates that make up the combination are).
pub const NULL_SHARE_MIN: f64 = 0.05;

// ---- refinement (calib::refine) ----------------------------------------

/// Relative cost change at which the robust (Cauchy) stage and the plain
/// least-squares stage before it stop: they only have to come close enough
/// for the outlier tests; the least-squares rounds after them run to the
/// solver's full `function_tolerance`.
pub const ROBUST_STAGE_FTOL: f64 = 1e-6;

/// Relative parameter change at which those stages stop (same reason; a
/// 1 m lever moves by 1e-5 mm at 1e-8 relative).
pub const ROBUST_STAGE_PTOL: f64 = 1e-8;

/// Relative cost change at which the circle fits that seed the chain stop:
/// a seed needs to be in the chain's basin, not at its own minimum.
pub const CIRCLE_SEED_FTOL: f64 = 1e-4;

/// Gauss–Newton iterations of a pose's angle refit before the outlier tests
/// (one angle, quadratic convergence from a fitted start: 2-3 are used).
pub const POSE_REFIT_ITERATIONS: usize = 10;

/// Angle step (rad) at which a pose's angle refit stops: it moves a point
/// 1 m from the axis by 0.1 nm.
pub const POSE_REFIT_STEP_RAD: f64 = 1e-13;

/// Gauss–Newton iterations of the whitened foot on a circle (anisotropic
/// tracker only; the Euclidean foot starts within the across-beam σ).
pub const CIRCLE_FOOT_ITERATIONS: usize = 8;

/// Angle step (rad) at which the whitened foot on a circle stops (10 pm at
/// 1 m radius: below rounding of the millimetre coordinates).
pub const CIRCLE_FOOT_STEP_RAD: f64 = 1e-14;

/// Below this (mm) no residual is called an outlier: a nanometre is far
/// below any tracker's resolution, and above rounding at zero noise.
pub const MIN_OUTLIER_MM: f64 = 1e-6;

/// A sweep's home point farther than this (mm) from the mean home is
/// reported (robot or tracker moved): 0.1 mm is 5× the σ of a good tracker
/// point and far below any bump of the stand.
pub const HOME_MOVED_MM: f64 = 0.1;

// ---- geometry and kinematics -------------------------------------------

/// |sin|² of the angle between two chords below which three points are
/// collinear (no circle): sin below 1e-9 puts the circumcentre 1e9 chord
/// lengths away.
pub const COLLINEAR_SIN2: f64 = 1e-18;

/// |cos| of the angle between a line and a plane's normal below which the
/// line is parallel to the plane (the intersection would be 1e12 lever
/// arms away).
pub const PARALLEL_PLANE_COS: f64 = 1e-12;

/// A line direction whose norm differs from 1 by more than this is refused
/// by the DH extraction (a normalised f64 direction is within a few ε).
pub const UNIT_NORM_TOL: f64 = 1e-9;

/// Norm below which the base x axis projected on the plane of z₀ is taken
/// as vanishing (z₀ along the base x): the projection is then of y instead.
pub const PROJECTION_MIN: f64 = 1e-6;

/// Distance (mm) from the tracker below which a point's range is floored
/// (its beam direction is undefined; 1 nm is inside any tracker's head).
pub const MIN_RANGE_MM: f64 = 1e-9;

// ---- finite differences --------------------------------------------------

/// Central-difference step of the DH σ propagation for a direction or a
/// line's direction coordinates (rad): √ε-scale for a second-order
/// difference of quantities of order 1.
pub const FD_STEP_RAD: f64 = 1e-7;

/// Central-difference step of the DH σ propagation for a line's point
/// coordinates (mm): 1e-4 mm on lengths of metres keeps the truncation
/// below the rounding of the DH extraction (which is ~1e-12 relative).
pub const FD_STEP_MM: f64 = 1e-4;

// ---- inverse kinematics (calib::compensate) ------------------------------

/// Initial Levenberg damping μ of the IK (`JᵀJ + μI`, (mm/rad)²): tiny
/// against any link's squared lever (≥ 1e2), so the first step is nearly
/// Gauss–Newton (λ = 1e-3 mm/rad of the hand-written LM it replaced, μ = λ²).
pub const IK_MU_START: f64 = 1e-6;

/// σ of the IK's prior on the joint values (rad or mm; calib::solve_ik):
/// weight 1e-6 against the position rows' (≥ 1e4 (mm/rad)² on any arm's
/// reachable pose), so it picks among redundant solutions without pulling
/// on the reached point (≈ 1e-9 mm before the re-anchored second solve),
/// and keeps the normal equations' condition ≤ 1e13 (ε·cond ≈ 1e-3).
pub const IK_ANCHOR_SIGMA: f64 = 1e3;

/// The IK stops when a step is below this fraction of ‖q‖ (nlls'
/// parameter tolerance): 10 ε, rounding of joint values of order 1 rad.
pub const IK_STEP_TOLERANCE: f64 = 1e-15;

/// An IK that ran out of iterations counts as converged (then unreachable,
/// not "not converged") when its cost fell by less than this fraction over
/// its last [`IK_STALL_ITERATIONS`]: a reachable goal's cost falls by
/// orders of magnitude per iteration near it.
pub const IK_STALL_REL: f64 = 1e-6;

/// The window of [`IK_STALL_REL`] (iterations).
pub const IK_STALL_ITERATIONS: usize = 10;

/// Weight of orientation against position in the pose IK (mm per rad): 1
/// mrad counts as 1 mm, a tool's orientation error as its position error
/// at a metre's lever. Decides only the compromise of a pose that cannot
/// be reached; a reachable one is reached exactly.
pub const IK_ORIENTATION_MM_PER_RAD: f64 = 1000.0;

/// How far from 1 a quaternion's norm may be in a pose or `[[tool]]`
/// (then normalised): robot programs write them to 4-6 decimals (a norm
/// off by ≤ 2e-4); beyond 1e-3 it is a typo or a wrong order, refused.
pub const QUATERNION_NORM: f64 = 1e-3;

/// Iterations of the IK (quadratic near the solution: ~5 from a nominal
/// seed; 200 only bound a solve that wanders).
pub const IK_MAX_ITERATIONS: usize = 200;

/// Central-difference step of the IK's and the singularity test's Jacobian
/// (rad or mm), √ε-scale.
pub const IK_FD_STEP: f64 = 1e-7;

/// Central-difference step of the position Jacobian whose smallest singular
/// value flags a near-singularity (a coarser step: only its order matters).
pub const SINGULARITY_FD_STEP: f64 = 1e-6;

/// A term's φ counts as zero on a pose at or below this (its own unit: rad
/// or mm for `scale`, N·m or N for gravity, ±1 for direction): a gravity
/// torque about an axis along gravity is exactly zero up to rounding
/// (1e-15 N·m), while a gram at a millimetre already gives 1e-5 N·m.
pub const TERM_PHI_ZERO: f64 = 1e-9;

// ---- pipeline checks (calib, calib::short_sweep, calib::terms) ----------

/// Beyond this factor of the noise model a fit's residuals are refused.
/// Real robots' non-geometric errors reach 10²: the cable-driven Barrett
/// WAM (fixtures/jacobi-wam) fits to 148× its tracker model, and is kept
/// with a warning. Four orders of magnitude (10⁸ in the weights) is no
/// robot: a unit mistake in `sigma` or `[tracker]` (µm given as mm), or data
/// of something else; the quoted σ's and the 5σ outlier test rest on the
/// noise model, so no number of such a fit can be trusted.
pub const MAX_NOISE_FACTOR: f64 = 1e4;

/// Beyond this factor of the noise model a fit is kept with a warning (the
/// chain scales its uncertainties by σ̂; non-geometric errors typically give
/// 2-10×).
pub const WARN_NOISE_FACTOR: f64 = 3.0;

/// Fewest noise σ's the farthest-moving target must travel across the best
/// sweep of a joint. A sweep's axis direction is known to about σ/chord per
/// pair of poses (the rotation of a rigid set of points by a small angle
/// is measured to σ/lever, its axis to that over the angle); below 10 σ's
/// that is beyond 0.1 rad, outside the linear regime the quoted σ rests on.
pub const MIN_CHORD_SIGMAS: f64 = 10.0;

/// Largest fraction of a sweep's points the outlier rejection may drop.
/// Outliers are a minority by definition (a robust fit breaks down at half
/// the data): beyond half, the fit failed on that sweep (one coordinate 1.2 m
/// off pulled the chain into a minimum that rejected 117 of sweep 6's 120
/// points and left axis 6 undetermined), and its axis rests on the rest.
pub const MAX_REJECTED_FRACTION: f64 = 0.5;

/// A joint counts as moved between two poses when its reading changes by
/// more than this (rad or mm): readings are printed to far finer steps, and
/// a repeated reading of a joint held still must not count as a motion.
pub const MOVED_EPS: f64 = 1e-9;

// ---- joint-angle term selection (calib::terms_auto) ----------------------

/// Family-wise rate of adding an absent term at one selection step: a
/// candidate's coefficient must also differ from zero by more than the
/// two-sided Bonferroni quantile z = Φ⁻¹(1 − α / (2m)) of its 1σ over the m
/// candidate coefficients of the step (z ≈ 3.1 for 24). The CV rule alone
/// added an absent term in 97 % of simulated null trials (24 candidates,
/// each passing its one standard error often; tests/terms_sim.rs).
pub const FALSE_ADD_RATE: f64 = 0.05;

/// Default `AutoOptions::max_correlation`: a coefficient correlated above
/// 0.95 with another has its σ inflated more than 1/√(1 − 0.95²) ≈ 3.2×, and
/// the data determine only its combination with the other.
pub const TERMS_MAX_CORRELATION: f64 = 0.95;

/// 1 − R² below which a candidate coefficient's column counts as lying in
/// the span of the other parameters' (unobservable: its profiled
/// information is a millionth of its own).
pub const TERM_UNOBSERVABLE: f64 = 1e-6;

/// Ridge added to the term selection's normal matrices, relative to their
/// largest diagonal: it makes a gauge direction of the geometry solvable
/// and moves a well-posed solution by about 1e-12·κ relative (κ its
/// condition number, ≪ 1e12 for anything the selection keeps).
pub const TERMS_RIDGE_REL: f64 = 1e-12;

/// Rotation angle (rad) below which the SO(3) left Jacobian's coefficients
/// (1 − cos t)/t² and (t − sin t)/t³ are taken from their series: the closed
/// forms lose ε/t² ≈ 2e-8 relative at 1e-4, the series' first omitted term
/// is t⁴/720 ≈ 1e-19.
pub const SO3_SERIES_RAD: f64 = 1e-4;

/// Bracket width at which `normal_quantile`'s bisection stops: far below
/// the 1.2e-7 relative accuracy of the tail function it inverts.
pub const QUANTILE_BISECTION: f64 = 1e-12;

// ---- experiment design (plan, plan::search) -------------------------------

/// A parameter whose variance inflation `Σᵢᵢ Fᵢᵢ` exceeds this is reported
/// "weak": its σ is more than 10× what it would be were it alone.
pub const WEAK_INFLATION: f64 = 100.0;

/// A joint value this far (rad or mm) beyond its limit still counts as
/// within: a value the search clamps to the limit, mapped to the unit box
/// and back, lands on it only to rounding.
pub const LIMIT_SLACK: f64 = 1e-12;

/// Condition number of the correlation-scaled information (from its
/// Cholesky factor's diagonal, squared) beyond which `plan` counts a design
/// as singular: its σ's would carry ε·κ ≈ 2 % of rounding.
pub const PLAN_MAX_CONDITION: f64 = 1e14;

/// Without readings every sweep of a plan file must start at one home: its
/// first readings may differ by this (rad or mm), the rounding of one value
/// written to the file and read back in its unit.
pub const PLAN_HOME_MATCH: f64 = 1e-9;

/// The design search's value for an inadmissible or unidentifiable design:
/// finite, so that Nelder–Mead keeps moving, and above any criterion value.
pub const PLAN_BAD_VALUE: f64 = 1e30;

/// Edge of the design search's initial Nelder–Mead simplex in the unit box
/// of each variable (a span or home in [0, 1]): large enough to leave a
/// random start's basin, stepping back from the box's far edge.
pub const PLAN_SIMPLEX_STEP: f64 = 0.15;

/// Nelder–Mead stops when the simplex's values spread less than this
/// (relative criterion units: a 1e-7 change of the predicted error is far
/// below what the design's σ's resolve).
pub const PLAN_SIMPLEX_SD: f64 = 1e-7;

/// A design change (pose exchange, swap) is taken only when it lowers the
/// criterion by more than this fraction: ties and rounding must not make
/// the greedy passes cycle.
pub const PLAN_MIN_GAIN: f64 = 1e-9;

/// The pose tour's 2-opt takes a reversal only when it shortens the path by
/// more than this (rad-equivalent): rounding of equal paths must not cycle.
pub const TOUR_MIN_GAIN: f64 = 1e-12;

/// Prismatic travel (mm) counted like one radian of revolute travel when
/// ordering poses: about a radian's time on a typical arm.
pub const TRAVEL_MM_PER_RAD: f64 = 100.0;

// ---- input checks (formats::robot, formats::urdf, formats::result) ---------

/// A direction typed in a robot file or a URDF (a target's normal, gravity,
/// a joint axis) with a norm below this is the zero vector: typed
/// directions have norms of order 1.
pub const ZERO_DIRECTION: f64 = 1e-9;

/// Heaviest link mass (kg): the largest industrial robots' links weigh a few
/// tonnes; beyond 1e5 kg a value is a unit mistake (and the gravity torques
/// it gives would swamp every other term).
pub const MAX_LINK_KG: f64 = 1e5;

/// Two descriptions of one nominal robot (a URDF and the robot file's
/// model) agree to this (mm at their axes): URDF files round lengths to
/// about 1e-6 m, and any real disagreement (a zero offset, a sense) is far larger.
pub const NOMINAL_MATCH_MM: f64 = 1e-2;

// ---- report ----------------------------------------------------------------

/// Default length limit (mm) for "poorly determined": a parameter whose 1σ
/// alone moves a point by a millimetre is not calibrated, for a tracker-based
/// calibration whose points carry 0.01-0.1 mm.
pub const FLAG_LENGTH_MM: f64 = 1.0;

/// |ρ| above which two fitted coordinates are flagged: the data determine
/// (nearly) only a combination of the two.
pub const FLAG_CORRELATION: f64 = 0.95;

/// A direction read from a result file (an axis, the registration's
/// quaternion) whose norm is outside this range is refused: axcal writes
/// them unit to 17 digits, so only a hand edit that is no direction fails.
pub const UNIT_READ_NORM: (f64, f64) = (0.5, 1.5);

/// Floor of the reach (result length unit) in the report's angle rule
/// (limit / reach): a result without targets or joints has no lever, and
/// the floor keeps the division finite.
pub const REPORT_MIN_REACH: f64 = 1e-9;

/// A predicted point this close (mm) to its joint's axis has no radial
/// direction: the report's polar residual plot leaves it out.
pub const ON_AXIS_MM: f64 = 1e-9;

// ---- the per-column gradient checker (nlls::check_columns) ---------------

/// Central-difference step relative to a tangent coordinate's magnitude:
/// with Richardson extrapolation the truncation is ≈ h⁴ ≈ 1e-12 of the
/// column and the rounding ≈ ε/h ≈ 2e-13 of the coordinate's scale.
pub const FD_COLUMN_STEP: f64 = 1e-3;

/// A coordinate of magnitude below this (1 mm or 1 rad in axcal's units) is
/// stepped as if of this magnitude: a step proportional to a value near 0
/// would be lost in the rounding of the residual's other terms.
pub const FD_MAGNITUDE_FLOOR: f64 = 1.0;

/// Column error allowed relative to the numeric column's norm: what the
/// rounding and extrapolation parts below miss (the step's own rounding,
/// ≈ ε/FD_COLUMN_STEP ≈ 2e-13, curvature beyond h⁴), two decades below the
/// 1e-5 column errors the checks must catch (measured: right columns agree
/// to ≤ 1.7e-9 of their norm on the simulated robots).
pub const FD_COLUMN_REL: f64 = 1e-7;

/// Rounding floor of a difference quotient, in units of ε · size / h
/// (`size`: the scale of the terms the residual adds up): the extrapolated
/// quotient (4 D(h/2) − D(h)) / 3 amplifies an evaluation's rounding by
/// ≈ 1.5, and an evaluation rounds several times; measured ≤ 1.04 on right
/// columns of the simulated robots, so 16 leaves a factor 15.
pub const FD_ROUNDING_ULPS: f64 = 16.0;

/// Factor on the extrapolation's own error estimate ‖R(h) − R(h/2)‖ (the
/// extrapolations from steps (h, h/2) and (h/2, h/4)): it bounds the
/// truncation of R(h) with a factor 16 to spare and the rounding of R(h)
/// statistically by ≈ 2; 4 keeps a margin on the second.
pub const FD_EXTRAPOLATION_SAFETY: f64 = 4.0;
