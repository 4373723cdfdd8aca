//! What identification produces, in internal units.

use crate::geom::Vec3;
use crate::kin::Chain;

crate::choice! {
    /// Which estimator produced a result (`identify --method`, a study's
    /// `estimators`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Method ("--method", "closed-form, circle or chain") {
        ClosedForm => ["closed-form"],
        Circle => ["circle"],
        Chain => ["chain"],
    }
}

/// 1σ uncertainty of one axis: direction (rad, root-sum-square across the
/// axis) and point (mm, across the axis at the reported point).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxisStd {
    pub direction: Option<f64>,
    pub point: Option<f64>,
}

/// Residual statistics of the final model over every measured point (mm).
#[derive(Clone, Debug, Default)]
pub struct Residuals {
    pub count: usize,
    pub rms: f64,
    pub max: f64,
    /// (pose id, target name) of points rejected as outliers.
    pub outlier_points: Vec<(String, String)>,
    /// Every measured point's residual, prediction − measurement (mm), with
    /// whether it was rejected: (pose index, target index, residual, outlier).
    pub points: Vec<(usize, usize, crate::geom::Vec3, bool)>,
}

/// One sweep's summary.
#[derive(Clone, Debug)]
pub struct SweepReport {
    pub label: String,
    pub joint: usize,
    pub poses: usize,
    /// Total signed motion first → last pose (rad or mm).
    pub range: f64,
    /// RMS of the sweep's residuals (mm).
    pub rms: f64,
    /// Ids of its poses, in order.
    pub pose_ids: Vec<String>,
}

/// How well the data determine the parameters (from the whitened Jacobian of
/// the final fit with the per-pose joint values profiled out).
#[derive(Clone, Debug, Default)]
pub struct Identifiability {
    /// Singular values of the whitened Jacobian, descending (units: whitened
    /// residual per rad of direction, per mm of position).
    pub singular_values: Vec<f64>,
    pub condition_number: f64,
    /// Observability indices O1-O5 (Sun & Hollerbach 2008) from the singular values.
    pub observability: [f64; 5],
    /// Plain sentences naming each combination the data cannot determine.
    pub unidentifiable: Vec<String>,
    pub num_residuals: usize,
    pub num_parameters: usize,
    /// The fitted (tangent) coordinates, in covariance order (their
    /// `Display` is the result file's `parameter_names`).
    pub coordinates: Vec<super::params::Coord>,
    /// 1σ of each coordinate (rad for directions, mm for positions).
    pub parameter_std: Vec<f64>,
    /// Correlation matrix of the coordinates (row-major, `coordinates` order).
    pub correlation: Vec<Vec<f64>>,
    /// The coordinates held instead of fitted (`[[fix]]`, `--fix`): name,
    /// where the value came from (the seed, the nominal) and which entry held it.
    pub held: Vec<Held>,
    /// Every `[[prior]]`: prior against posterior.
    pub priors: Vec<PriorReport>,
}

/// A `[[prior]]` against what the fit made of it, in the result's units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PriorReport {
    pub parameter: String,
    pub unit: String,
    pub prior_value: f64,
    pub prior_sigma: f64,
    /// None (null in the result, with a warning) when the prior's DH
    /// entry cannot be formed from the fitted axes.
    pub posterior_value: Option<f64>,
    pub posterior_sigma: Option<f64>,
    /// posterior σ / prior σ above [`crate::tol::PRIOR_DOMINATED_RATIO`]:
    /// the data add little to the data sheet.
    pub prior_dominated: bool,
    pub source: String,
}

/// A coordinate held instead of fitted (σ 0: the data decided nothing).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Held {
    pub name: String,
    pub from: super::HoldFrom,
    /// The `[[fix]]` / `--fix` entry: its name and where it was given.
    pub by: String,
}

/// 1σ of one DH row (radians / mm), propagated from the axes' covariance.
#[derive(Clone, Copy, Debug, Default)]
pub struct DhStd {
    pub theta: f64,
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    pub beta: Option<f64>,
}

/// One solver run of the fit (for the result's provenance).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolverStage {
    pub stage: String,
    pub iterations: usize,
    /// Why it stopped (the solver's termination reason).
    pub termination: String,
    pub converged: bool,
    pub initial_cost: f64,
    pub final_cost: f64,
    pub seconds: f64,
}

impl SolverStage {
    /// From an nlls summary.
    pub fn from_summary(stage: String, s: &crate::nlls::Summary) -> SolverStage {
        SolverStage {
            stage,
            iterations: s.iterations.len(),
            termination: format!("{:?}", s.termination),
            converged: s.converged(),
            initial_cost: s.initial_cost,
            final_cost: s.final_cost,
            seconds: s.total_time.as_secs_f64(),
        }
    }
}

/// An identified model: everything the result file holds.
#[derive(Clone, Debug)]
pub struct Calibration {
    pub method: Method,
    /// Axes at the reference configuration, tracker frame.
    pub chain: Chain,
    /// Controller readings of the reference configuration (rad / mm).
    pub reference_q: Vec<f64>,
    pub targets: Vec<(String, Vec3)>,
    /// Per pose θ relative to the reference (rad / mm).
    pub joint_values: Vec<(String, Vec<f64>)>,
    pub axis_std: Vec<AxisStd>,
    pub residuals: Residuals,
    pub sweeps: Vec<SweepReport>,
    /// Plain sentences about what the data could not give, or looks wrong.
    pub warnings: Vec<String>,
    /// 1σ of each target position (mm, root-sum-square of x, y, z).
    pub target_std: Vec<Option<f64>>,
    /// Per DH row, propagated 1σ (chain and circle methods).
    pub dh_std: Vec<DhStd>,
    pub identifiability: Option<Identifiability>,
    /// A-posteriori scale of the whitened residuals (1 when the noise model is right;
    /// in mm when no noise model is given).
    pub sigma_hat: Option<f64>,
    /// RMS (mm) of the registered nominal model on the calibration data, where one was used.
    pub nominal_rms: Option<f64>,
    /// The nominal model registered on the calibration data (for `verify`).
    pub registration: Option<super::Registration>,
    /// The nonlinear solves of the fit, in order (empty for closed forms).
    pub solver: Vec<SolverStage>,
    /// The joint-angle terms fitted with the chain (None: geometric model).
    pub terms: Option<super::FittedTerms>,
    /// The tracker's drift over the run (None: not modelled).
    pub drift: Option<super::drift::FittedDrift>,
    /// The `curve` tables fitted with the chain (None: none).
    pub curves: Option<super::curve::FittedCurves>,
    /// The variance components the chain fit estimated and weighed its
    /// rows with (`identify --variance-components`; None: the robot file's
    /// noise model, scaled by σ̂).
    pub variance: Option<super::variance::VarianceComponents>,
    /// With latent joint angles (`identify --joint-angles latent`): each
    /// latent joint's reading and command σs, estimated (`calib::latent`).
    pub joint_angles: Option<super::latent::LatentComponents>,
}
