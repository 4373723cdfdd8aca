//! The figures `evaluate` writes (iso.json, docs/formats.md): one struct per
//! characteristic, lengths in the robot's unit, angles in degrees, and the
//! whole document ([`Evaluation`]). The same structs are read back
//! (`formats::iso_file`, `report --iso`): each number's range is its
//! field's `deserialize_with` ([`super::bounds`]), checked at its line.

use super::bounds as b;
use serde::{Deserialize, Serialize};

/// A value with its standard uncertainty and the expanded one (k = 2).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Quoted {
    #[serde(deserialize_with = "b::length")]
    pub value: f64,
    #[serde(deserialize_with = "b::size")]
    pub u: f64,
    #[serde(rename = "U", deserialize_with = "b::size")]
    pub expanded: f64,
}

/// A [`Quoted`] angle (degrees): the mean within a turn, u and U spreads.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct QuotedAngle {
    #[serde(deserialize_with = "b::angle")]
    pub value: f64,
    #[serde(deserialize_with = "b::angle_size")]
    pub u: f64,
    #[serde(rename = "U", deserialize_with = "b::angle_size")]
    pub expanded: f64,
}

impl From<Quoted> for QuotedAngle {
    fn from(q: Quoted) -> Self {
        QuotedAngle { value: q.value, u: q.u, expanded: q.expanded }
    }
}

impl Quoted {
    pub(super) fn new(value: f64, u: f64) -> Quoted {
        Quoted { value, u, expanded: 2.0 * u }
    }
    pub(super) fn scaled(self, k: f64) -> Quoted {
        Quoted { value: self.value / k, u: self.u / k, expanded: self.expanded / k }
    }
}

/// RP from the Monte Carlo: the value, u, U (k = 2), the 95 % coverage
/// interval of the trials, how many trials, and the tracker-only RP.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RpFigure {
    #[serde(deserialize_with = "b::size")]
    pub value: f64,
    #[serde(deserialize_with = "b::size")]
    pub l_mean: f64,
    #[serde(deserialize_with = "b::size")]
    pub s_l: f64,
    #[serde(deserialize_with = "b::size")]
    pub u: f64,
    #[serde(rename = "U", deserialize_with = "b::size")]
    pub expanded: f64,
    #[serde(deserialize_with = "b::interval")]
    pub interval95: [f64; 2],
    #[serde(deserialize_with = "b::mc_trials")]
    pub mc_trials: usize,
    pub mc_stable: bool,
    /// Expected RP of n points scattered by the tracker's noise alone (None: noise unknown).
    #[serde(deserialize_with = "b::opt_size")]
    pub tracker_rp: Option<f64>,
    /// The lower end of the 95 % interval is at or below `tracker_rp`: RP is not resolved from the tracker's noise.
    pub at_tracker_noise: Option<bool>,
}

/// The figures of one pose and target under one model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PoseFigures {
    #[serde(deserialize_with = "b::pose_name")]
    pub pose: String,
    #[serde(deserialize_with = "b::target_name")]
    pub target: String,
    #[serde(deserialize_with = "b::cycles")]
    pub cycles: usize,
    #[serde(deserialize_with = "b::length3")]
    pub commanded: [f64; 3],
    #[serde(deserialize_with = "b::length3")]
    pub barycentre: [f64; 3],
    pub ap: Quoted,
    /// AP_x, AP_y, AP_z (base frame when known, else tracker frame) with their uncertainties.
    pub ap_xyz: [Quoted; 3],
    /// AP's uncertainty budget (docs/iso9283.md §5).
    pub ap_budget: ApBudget,
    pub rp: RpFigure,
}

/// The components of u(AP), each along g = (x̄ − x_c)/AP (length, or length² for variances).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ApBudget {
    /// Type A: the scatter of the barycentre, √(gᵀ (S/n) g): the robot's
    /// repeatability and the tracker's random noise together.
    #[serde(deserialize_with = "b::size")]
    pub scatter_u: f64,
    /// The part of `scatter_u` the tracker's noise model (or `sigma`)
    /// accounts for, √(gᵀ (Σ_t/n) g): inside the scatter, not added again (None: noise unknown).
    #[serde(deserialize_with = "b::opt_size")]
    pub tracker_u: Option<f64>,
    /// Variance the registration adds, gᵀ Δ g (fitted on these same points it
    /// follows part of their scatter: negative when it absorbs more than its
    /// own uncertainty adds). None: the commanded position has no fitted registration.
    #[serde(deserialize_with = "b::opt_variance")]
    pub registration_variance: Option<f64>,
    /// Variance the calibrated model's own uncertainty adds, gᵀ J Σ_θ Jᵀ g
    /// (the result's covariance of its axes and targets, linearised; length²).
    /// None: not the calibrated model, or its result holds no covariance.
    #[serde(deserialize_with = "b::opt_variance_size")]
    pub model_variance: Option<f64>,
    /// What is not propagated.
    pub not_propagated: Vec<String>,
}

/// One drift group: AP and RP of consecutive cycles in measurement order.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct DriftGroup {
    /// First and last cycle number of the group, and their `order` (time or file order).
    #[serde(deserialize_with = "b::cycle_numbers2")]
    pub cycles: [usize; 2],
    pub order: [f64; 2],
    #[serde(deserialize_with = "b::size")]
    pub ap: f64,
    #[serde(deserialize_with = "b::size")]
    pub rp: f64,
}

/// Drift of the pose characteristics at the drift pose (P1) for one target:
/// dAP = |AP_first − AP_last|, dRP = |RP_first − RP_last| between the first
/// and the last group (docs/iso9283.md §4).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriftFigures {
    #[serde(deserialize_with = "b::pose_name")]
    pub pose: String,
    #[serde(deserialize_with = "b::target_name")]
    pub target: String,
    #[serde(deserialize_with = "b::drift_cycles")]
    pub group_cycles: usize,
    pub groups: Vec<DriftGroup>,
    #[serde(deserialize_with = "b::size")]
    pub dap: f64,
    #[serde(deserialize_with = "b::size")]
    pub drp: f64,
}

/// Orientation of the flange frame from three or more SMRs (degrees).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OrientationFigures {
    #[serde(deserialize_with = "b::pose_name")]
    pub pose: String,
    #[serde(deserialize_with = "b::paired_cycles")]
    pub cycles: usize,
    pub ap_abc_deg: [QuotedAngle; 3],
    #[serde(deserialize_with = "b::angle_size3")]
    pub rp_abc_deg: [f64; 3],
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DistanceFigures {
    #[serde(deserialize_with = "b::pose_name")]
    pub from: String,
    #[serde(deserialize_with = "b::pose_name")]
    pub to: String,
    #[serde(deserialize_with = "b::target_name")]
    pub target: String,
    #[serde(deserialize_with = "b::paired_cycles")]
    pub cycles: usize,
    #[serde(deserialize_with = "b::size")]
    pub commanded: f64,
    pub ad: Quoted,
    #[serde(deserialize_with = "b::length3")]
    pub ad_xyz: [f64; 3],
    #[serde(deserialize_with = "b::size")]
    pub rd: f64,
}

/// Everything evaluated under one model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelFigures {
    pub model: String,
    pub commanded_from: String,
    pub frame: String,
    pub poses: Vec<PoseFigures>,
    pub orientation: Vec<OrientationFigures>,
    pub distances: Vec<DistanceFigures>,
    /// Drift at P1 per target (empty: fewer cycles than two groups).
    pub drift: Vec<DriftFigures>,
}

/// The Monte Carlo's settings as the file states them (`McOptions`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct McSettings {
    pub seed: u64,
    #[serde(deserialize_with = "b::mc_batch")]
    pub batch: usize,
    #[serde(deserialize_with = "b::mc_batches")]
    pub max_batches: usize,
    #[serde(deserialize_with = "b::mc_digits")]
    pub digits: i32,
}

/// How the uncertainties were formed (in words) and the Monte Carlo's settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct UncertaintyMethods {
    #[serde(deserialize_with = "b::coverage")]
    pub coverage_factor: u32,
    pub ap: String,
    pub rp: String,
    pub mc: McSettings,
}

/// An attained point in the nominal registration's base frame (for drawing).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AttainedBase {
    #[serde(deserialize_with = "b::pose_name")]
    pub pose: String,
    #[serde(deserialize_with = "b::target_name")]
    pub target: String,
    #[serde(deserialize_with = "b::cycle_number")]
    pub cycle: usize,
    #[serde(deserialize_with = "b::length3")]
    pub base: [f64; 3],
}

/// A nominal commanded position in the base frame (for drawing).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CommandedBase {
    #[serde(deserialize_with = "b::pose_name")]
    pub pose: String,
    #[serde(deserialize_with = "b::target_name")]
    pub target: String,
    #[serde(deserialize_with = "b::length3")]
    pub base: [f64; 3],
}

/// The whole evaluation, iso.json (fields in the file's order).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Evaluation {
    pub axcal_version: String,
    /// `"iso9283"`.
    pub kind: String,
    pub standard: String,
    /// The robot's length unit (`mm` or `m`); every length is in it.
    pub length_unit: String,
    /// The measurement file.
    pub measurements: String,
    #[serde(deserialize_with = "b::pose_count")]
    pub poses: usize,
    /// The most cycles of any pose.
    #[serde(deserialize_with = "b::cycles")]
    pub cycles: usize,
    pub targets: Vec<String>,
    pub uncertainty: UncertaintyMethods,
    #[serde(deserialize_with = "b::drift_cycles")]
    pub drift_cycles: usize,
    pub models: Vec<ModelFigures>,
    /// None: no registration gives the base frame.
    pub attained_base: Option<Vec<AttainedBase>>,
    /// None: no nominal registration.
    pub commanded_base: Option<Vec<CommandedBase>>,
}
