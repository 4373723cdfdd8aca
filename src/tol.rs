//! Named, justified tolerances: the thresholds that decide behaviour, each
//! with its reason (solver settings a caller may change are options:
//! `nlls::Options`, `nlls::CovarianceOptions`, `calib::RefineOptions`).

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
