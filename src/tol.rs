//! Named, justified tolerances. Every threshold the library uses lives here.

/// Relative accuracy demanded of noise-free recovery (the brief's 1e-9).
pub const EXACT_REL: f64 = 1e-9;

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

/// A pair rotated more than this (deg) is refused outright.
pub const REFUSE_PAIR_ANGLE_DEG: f64 = 179.0;

/// Consecutive axes closer than this angle (deg) to parallel get Hayati's
/// beta instead of a common normal: at 1° with 0.5 m between the axes the
/// common-normal feet are already 30 m away.
pub const PARALLEL_AXES_DEG: f64 = 1.0;

/// Two axes closer than this (mm) are taken to intersect/coincide when
/// choosing x directions.
pub const COINCIDENT_MM: f64 = 1e-9;

/// Targets closer than this (mm) are coincident.
pub const COINCIDENT_TARGETS_MM: f64 = 1e-3;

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
