//! Latent joint angles (issue #21 item 3, the general form; docs/formats.md
//! "Latent joint angles", `identify --joint-angles latent`): each pose's true joint angle of
//! the latent joints is an unknown `θ = q + δ` beside its reading `q`, tied
//! to the reading and, where the file gives one, to the command `c` by two
//! prior rows per joint, `δ / σ_q` and `(δ − (c − q)) / σ_c`. The pose's
//! offsets `δ` are one eliminated block (the Schur complement takes them out
//! of the normal equations, as the joint values of poses without readings);
//! the geometry and the other terms stay global. The σs are variance
//! components ([`crate::calib::refine`]'s latent rounds, LS-VCE).
//!
//! Prediction at a new pose: the best estimate of θ from a reading and a
//! command is their precision-weighted mean, `q + w (c − q)` with
//! `w = σ_q² / (σ_q² + σ_c²)` ([`LatentFit::weight`]); with only a reading,
//! the reading.

use super::Dataset;
use crate::kin::JointKind;

/// The latent model of a fit: its joints, the priors' σs and each pose's
/// command gap.
#[derive(Clone, Debug, PartialEq)]
pub struct LatentFit {
    /// The latent joints (0-based), ascending.
    pub joints: Vec<usize>,
    /// Per latent joint: the reading's σ (rad, or mm for a prismatic joint).
    pub sigma_q: Vec<f64>,
    /// Per latent joint: the command's σ; None without commanded columns
    /// (only the reading rows).
    pub sigma_c: Option<Vec<f64>>,
    /// Per pose and latent joint: `c − q` (None without commanded columns).
    pub gap: Option<Vec<Vec<f64>>>,
    /// Per pose, the joint values without the offsets (used by
    /// `Estimate::refresh_thetas` when there are no terms or curves).
    pub base: Vec<Vec<f64>>,
    /// Per latent joint, whether the variance-component rounds that set
    /// `sigma_q` / `sigma_c` held it at its boundary (empty: none held, or
    /// not estimated yet). A fit started at these σs
    /// ([`crate::calib::terms_nested::warm_sigmas`]) keeps that boundary:
    /// a held σ starts there and is held again at its first round when
    /// its data cannot tell it from zero (`refine/variance.rs`).
    pub held_q: Vec<bool>,
    /// ... the same for `sigma_c`.
    pub held_c: Vec<bool>,
}

/// A start for the σs when the data give no better one: 10″ (reading
/// noise of industrial encoders as seen through the pose is 5-30″).
pub const LATENT_START_RAD: f64 = 10.0 / 3600.0 * std::f64::consts::PI / 180.0;
/// A prismatic joint's start (mm).
pub const LATENT_START_MM: f64 = 0.01;

impl LatentFit {
    /// The latent model of `ds` at joint values `thetas` (the estimate's,
    /// without offsets): with commanded columns, the joints whose commands
    /// differ from their readings somewhere; without, every joint. σ starts:
    /// with commands `rms(c − q) / √2` for both (floored at a thousandth
    /// of [`LATENT_START_RAD`]), else [`LATENT_START_RAD`] (mm joints
    /// [`LATENT_START_MM`]). None when no joint qualifies.
    pub fn of(ds: &Dataset, kinds: &[JointKind], thetas: &[Vec<f64>]) -> Option<LatentFit> {
        let n = kinds.len();
        let start = |j: usize| if kinds[j] == JointKind::Prismatic { LATENT_START_MM } else { LATENT_START_RAD };
        let (joints, gap, sigma_c, sigma_q) = if ds.commanded.is_some() {
            let joints: Vec<usize> = (0..n).filter(|&j| super::terms_auto::commanded_differs(ds, j)).collect();
            let gap: Vec<Vec<f64>> = (0..ds.poses.len())
                .map(|p| match (ds.commanded_of(p), &ds.poses[p].q) {
                    (Some(c), Some(q)) => joints.iter().map(|&j| c[j] - q[j]).collect(),
                    _ => vec![0.0; joints.len()],
                })
                .collect();
            let s: Vec<f64> = joints
                .iter()
                .enumerate()
                .map(|(k, &j)| {
                    let ms = gap.iter().map(|g| g[k] * g[k]).sum::<f64>() / gap.len().max(1) as f64;
                    (ms / 2.0).sqrt().max(start(j) * 1e-3)
                })
                .collect();
            (joints, Some(gap), Some(s.clone()), s)
        } else {
            let joints: Vec<usize> = (0..n).collect();
            let s = joints.iter().map(|&j| start(j)).collect();
            (joints, None, None, s)
        };
        if joints.is_empty() {
            return None;
        }
        Some(LatentFit { joints, sigma_q, sigma_c, gap, base: thetas.to_vec(), held_q: Vec::new(), held_c: Vec::new() })
    }

    /// Adds a pose's offsets `d` (one per latent joint) to its joint values.
    pub fn add_to(&self, d: &[f64], th: &mut [f64]) {
        for (&j, v) in self.joints.iter().zip(d) {
            th[j] += v;
        }
    }

    /// A pose's reading rows as (latent coordinate, mean, σ): `δ_k / σ_q,k`.
    pub fn reading_rows(&self) -> Vec<(usize, f64, f64)> {
        self.sigma_q.iter().enumerate().map(|(k, &s)| (k, 0.0, s)).collect()
    }

    /// Pose `p`'s command rows `(δ_k − (c − q)_k) / σ_c,k` (None without commands).
    pub fn command_rows(&self, p: usize) -> Option<Vec<(usize, f64, f64)>> {
        let (g, s) = (self.gap.as_ref()?, self.sigma_c.as_ref()?);
        Some(s.iter().enumerate().map(|(k, &s)| (k, g[p][k], s)).collect())
    }

    /// Latent joint k's blend of a prediction: `σ_q² / (σ_q² + σ_c²)`
    /// (the precision-weighted mean of reading and command); 0 without commands.
    pub fn weight(&self, k: usize) -> f64 {
        match &self.sigma_c {
            Some(c) => blend(self.sigma_q[k], c[k]),
            None => 0.0,
        }
    }
}

/// The precision-weighted mean's weight on the command: `σ_q² / (σ_q² + σ_c²)`.
pub fn blend(sigma_q: f64, sigma_c: f64) -> f64 {
    let (a, b) = (sigma_q * sigma_q, sigma_c * sigma_c);
    if a + b > 0.0 {
        a / (a + b)
    } else {
        0.5
    }
}

/// `seed` with the latent model of the data (its offsets zero), or the
/// reason it cannot be had: no readings, no joint with a command that
/// differs, a repeatability component asked beside it (both are a block per
/// pose; not supported together).
pub fn with_latent(
    robot: &super::Robot,
    ds: &Dataset,
    mut seed: super::refine::Estimate,
    vc: Option<&super::variance::VcSpec>,
    warnings: &mut Vec<String>,
) -> crate::error::Result<super::refine::Estimate> {
    use crate::error::Error;
    if !ds.has_readings {
        return Err(Error::Options(
            "--joint-angles latent needs joint readings (q1..qN): without them each pose's joint values are free already".into(),
        ));
    }
    if vc.is_some_and(|v| v.has(super::variance::Component::Repeatability)) {
        return Err(Error::Options(
            "--joint-angles latent with the repeatability component is not supported: both are an unknown per pose; name the others (--variance-components isotropic, or range,angle)".into(),
        ));
    }
    if seed.terms.as_ref().is_some_and(|t| t.set.per_joint.iter().flatten().any(|k| *k == super::TermKind::Commanded)) {
        return Err(Error::Options("--joint-angles latent replaces the commanded blend: leave the commanded terms out of --terms".into()));
    }
    let Some(l) = LatentFit::of(ds, &robot.joints, &seed.thetas) else {
        return Err(Error::Options(
            "--joint-angles latent: the commanded values equal the readings on every joint and pose: there is no reading noise to model"
                .into(),
        ));
    };
    if let Some(w) = weakly_separated(ds, l.joints.len()) {
        warnings.push(w);
    } else if ds.commanded.is_none() {
        warnings.push(
            "--joint-angles latent: the measurements have no commanded columns (c1..cN): each joint angle is tied to its reading alone"
                .into(),
        );
    }
    seed.latent_values = vec![vec![0.0; l.joints.len()]; ds.poses.len()];
    seed.latent = Some(std::sync::Arc::new(l));
    Ok(seed)
}

/// The case the latent σs and the points' σ are told apart least, named
/// before the rounds: no commanded columns and at most one target on every
/// pose. Each pose then gives 3 coordinates for `joints` unknown angles
/// tied to their readings alone: after the angles are eliminated the pose's
/// residual is 3-dimensional with covariance `σ_m² I + Σ_k σ_q,k² j_k j_kᵀ`
/// (`j_k` joint k's screw at the point), so a joint's reading noise differs
/// from the points' noise only in how the posture turns `j_k` from pose to
/// pose. Not degenerate (the information stays regular: the rounds run and
/// quote their 1σ), but a joint whose lever to the target is short (the
/// wrist's) looks like point noise: its σ may end at the boundary with the
/// measurement σ taking its share (measured: UR-like, 60 poses, 20″ on
/// every joint, 0.005 mm points: joints 4-6 at the boundary, isotropic
/// 0.0165 ± 0.0062 mm). No refusal: the fitted pair still describes the
/// noise the pose shows (verify's ratio uses both), but the split is the
/// weak part, said.
pub fn weakly_separated(ds: &Dataset, joints: usize) -> Option<String> {
    let one_target = ds.poses.iter().all(|p| p.points.iter().flatten().count() <= 1);
    (ds.commanded.is_none() && one_target && joints > 0).then(|| {
        format!(
            "--joint-angles latent: one target per pose and no commanded columns (c1..cN): each pose gives 3 coordinates for {joints} joint angles tied to their readings alone, so a joint's reading noise and the points' noise are told apart only by how the posture turns that joint's screw from pose to pose; a joint with a short lever to the target (the wrist's) looks like point noise: its reading σ may end at its boundary and the measurement σ take its share. The split of the noise between readings and points is weakly determined (their sum is not); measure two or more targets per pose, or give the commanded columns, to separate them"
        )
    })
}

/// The boundary of a latent σ: the one rule of every variance component.
pub use super::variance::VC_BOUNDARY as LATENT_BOUNDARY;

/// One latent joint's estimated σs (rad, or mm for a prismatic joint).
#[derive(Clone, Debug, PartialEq)]
pub struct JointSigma {
    /// 0-based.
    pub joint: usize,
    pub sigma_q: f64,
    /// 1σ of `sigma_q` (None: at the boundary, or the σs not told apart).
    pub sigma_q_std: Option<f64>,
    /// `sigma_q` is held at the boundary.
    pub q_boundary: bool,
    /// At the boundary: `sigma_q`'s one-sided upper bound
    /// ([`super::variance::boundary_upper`]), what a prediction's σ uses.
    pub sigma_q_upper: Option<f64>,
    /// The command's σ (None without commanded columns).
    pub sigma_c: Option<f64>,
    pub sigma_c_std: Option<f64>,
    pub c_boundary: bool,
    pub sigma_c_upper: Option<f64>,
    /// The correlation of the `sigma_q` and `sigma_c` estimates (LS-VCE's
    /// `N⁻¹`; None unless both are estimated with a 1σ). Told apart by the
    /// points alone (their sum by `c − q`), the two are usually negatively
    /// correlated, which widens the blend's uncertainty
    /// ([`AngleSigma::effective`]).
    pub qc_correlation: Option<f64>,
}

impl JointSigma {
    /// The prediction's blend toward the command, `σ_q² / (σ_q² + σ_c²)`
    /// (None without commands).
    pub fn weight(&self) -> Option<f64> {
        self.sigma_c.map(|c| blend(self.sigma_q, c))
    }

    /// The σs a prediction's angle error carries.
    pub fn angle_sigma(&self) -> AngleSigma {
        AngleSigma {
            joint: self.joint,
            sigma_q: self.sigma_q,
            sigma_c: self.sigma_c,
            sigma_q_upper: self.sigma_q_upper,
            sigma_c_upper: self.sigma_c_upper,
            sigma_q_std: self.sigma_q_std,
            sigma_c_std: self.sigma_c_std,
            qc_correlation: self.qc_correlation,
        }
    }
}

/// The latent joints' σs of a fit (`identify --joint-angles latent`).
#[derive(Clone, Debug, PartialEq)]
pub struct LatentComponents {
    pub joints: Vec<JointSigma>,
    /// Re-weight-and-refit rounds.
    pub iterations: usize,
    pub converged: bool,
    /// What the rounds could not estimate (boundaries, σs not told apart).
    pub warnings: Vec<String>,
}

/// A latent joint's angle σs in internal units (rad, or mm for a prismatic
/// joint): what the prediction's angle error carries (read from a result by
/// `formats::result_latent::angle_sigmas_in`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AngleSigma {
    /// 0-based.
    pub joint: usize,
    /// The fitted σs (they set the prediction's blend).
    pub sigma_q: f64,
    /// None without commands at the fit.
    pub sigma_c: Option<f64>,
    /// A σ held at its boundary: its upper bound (what the error's σ uses
    /// for it; None: estimated, or a file without the bound).
    pub sigma_q_upper: Option<f64>,
    pub sigma_c_upper: Option<f64>,
    /// Both estimated: their 1σ and the correlation of the two estimates
    /// (None: held, an older file, or not told apart).
    pub sigma_q_std: Option<f64>,
    pub sigma_c_std: Option<f64>,
    pub qc_correlation: Option<f64>,
}

impl AngleSigma {
    /// The σ of the predicted angle's error. With a command, the fit's blend
    /// `w = σ_q² / (σ_q² + σ_c²)` of reading and command (independent
    /// errors): `√((1 − w)² σ̄_q² + w² σ̄_c²)`, σ̄ each σ or, held at its
    /// boundary, its upper bound. With both estimated that is the
    /// precision-weighted mean's `σ_q σ_c / √(σ_q² + σ_c²)` at the estimated
    /// σs, which is the least error variance over every blend, so it
    /// under-quotes the error of the blend the estimates chose: that blend
    /// is off the true one by `dw = 2 w (1 − w)(ε_q − ε_c)` (ε the σs'
    /// relative errors, sd r = 1σ / σ, correlation ρ), which adds
    /// `E[dw²] (σ_q² + σ_c²)` with `E[dw²] = 4 w² (1 − w)² (r_q² + r_c² −
    /// 2 ρ r_q r_c)` (Kackar & Harville's correction of a prediction with
    /// estimated variance components, to second order); an older file
    /// without ρ takes ρ = 0. With the reading alone (no command at the
    /// pose, or none at the fit), σ̄_q.
    pub fn effective(&self, has_command: bool) -> f64 {
        let q = self.sigma_q_upper.unwrap_or(self.sigma_q);
        match self.sigma_c.filter(|_| has_command) {
            Some(c) => {
                let w = blend(self.sigma_q, c);
                let cu = self.sigma_c_upper.unwrap_or(c);
                if self.sigma_q_upper.is_none() && self.sigma_c_upper.is_none() {
                    let (q2, c2) = (q * q, c * c);
                    let misweighted = match (self.sigma_q_std, self.sigma_c_std) {
                        (Some(sq), Some(sc)) => {
                            let (rq, rc) = (sq / q, sc / c);
                            let rho = self.qc_correlation.unwrap_or(0.0);
                            4.0 * (w * (1.0 - w)).powi(2) * (rq * rq + rc * rc - 2.0 * rho * rq * rc).max(0.0) * (q2 + c2)
                        }
                        _ => 0.0,
                    };
                    return (q2 * c2 / (q2 + c2) + misweighted).sqrt();
                }
                ((1.0 - w) * (1.0 - w) * q * q + w * w * cu * cu).sqrt()
            }
            None => q,
        }
    }

    /// Whether a σ it uses is an upper bound (a σ held at its boundary).
    pub fn bounded(&self) -> bool {
        self.sigma_q_upper.is_some() || self.sigma_c_upper.is_some()
    }
}
