//! Noise from the data (issue #21 item 6, docs/theory.md §5.4c): variance
//! components of the chain fit estimated by LS-VCE / REML around the one
//! nlls fit. The measurement rows' noise is the tracker's range and angle
//! σ (where the robot file has a `[tracker]` model) or an isotropic σ, and
//! a per-pose robot-repeatability component: a random offset `δ_p ~ N(0,
//! σ_rep² I₃)` shared by the pose's points, fitted as an eliminated block
//! per pose with a prior row `δ_p / σ_rep` (its marginal is the correlated
//! covariance of the pose's points; the prior rows are the component's
//! observations).
//!
//! Each iteration re-weights and refits ([`super::refine`]), then takes a
//! Fisher-scoring (LS-VCE) step on the variance factors from the groups'
//! quadratic forms, redundancies and information
//! ([`crate::nlls::group_stats`]): `f = 1 + N⁻¹ (q − r) / 2`, each σ_k² ×
//! f_k, until every factor is within [`VC_FACTOR_TOL`] of 1. The
//! components' covariance is `N⁻¹` in factors: `sd(σ̂_k) = σ̂_k √(N⁻¹)_kk / 2`.

use super::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::nlls::GroupStats;
use nalgebra::{DMatrix, Matrix3};

/// The iteration stops when every variance factor is within this of 1
/// (the components' own relative uncertainty is ≥ 1e-3 on any real data set;
/// one more refit past 1e-6 moves no σ the result quotes by 1e-6).
pub const VC_FACTOR_TOL: f64 = 1e-6;
/// At most this many re-weight-and-refit rounds (Fisher scoring converges
/// in 4-8 from the robot file's or the residuals' σ).
pub const VC_MAX_ITERATIONS: usize = 60;
/// One round's σ² factor is floored at this (σ falls by at most 1000× in a
/// round: a step to zero or below, where Fisher scoring's factor is not
/// positive and Förstner's is 0, stays finite). A step that takes σ below
/// [`VC_BOUNDARY`] of its start holds it there first, so a σ never falls
/// to this fraction of its start; the rounds' floor at it is a guard only.
pub const VC_MIN_FACTOR: f64 = 1e-6;
/// A σ below this fraction of its start is at the boundary (the data put
/// it at zero): held there, not estimated, named (the one rule of every
/// component, measurement or latent joint: `refine`'s variance rounds).
/// Held at a thousandth of its start the σ still weighs its rows: a latent
/// prior row then ties the angle to that source to a thousandth of the
/// other's spread (a blend within 1e-6 of 1).
pub const VC_BOUNDARY: f64 = 1e-3;
/// The one-sided confidence of a held component's upper bound
/// ([`boundary_upper`]): what a prediction's σ uses for a σ the data could
/// not tell from zero.
pub const VC_UPPER_CONFIDENCE: f64 = 0.95;
/// Two components correlated beyond this (|ρ| of their estimates) are not
/// told apart by the data: refused, named.
pub const VC_MAX_CORRELATION: f64 = 0.999;

/// A variance component.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Component {
    /// The tracker's range σ (mm), along the beam.
    Range,
    /// The tracker's angle σ (rad; the file: µrad), across the beam × range.
    Angle,
    /// One σ (mm) per coordinate of every point without a row σ.
    Isotropic,
    /// The robot's repeatability (mm per coordinate): a random offset per
    /// pose shared by its points.
    Repeatability,
}

impl Component {
    pub const ALL: [Component; 4] = [Component::Range, Component::Angle, Component::Isotropic, Component::Repeatability];

    pub fn name(self) -> &'static str {
        match self {
            Component::Range => "range",
            Component::Angle => "angle",
            Component::Isotropic => "isotropic",
            Component::Repeatability => "repeatability",
        }
    }

    pub fn parse(s: &str) -> Option<Component> {
        Component::ALL.into_iter().find(|c| c.name() == s)
    }

    /// Whether its σ is an angle (rad; µrad in files), else a length (mm).
    pub fn is_angle(self) -> bool {
        self == Component::Angle
    }
}

/// Which components to estimate (`identify --variance-components`).
#[derive(Clone, Debug, PartialEq)]
pub struct VcSpec {
    pub components: Vec<Component>,
}

/// A refusal of [`VcSpec::parse_for`], by the input at fault.
#[derive(Clone, Debug, PartialEq)]
pub enum VcRefusal {
    /// The option's words (unknown, repeated or clashing components).
    Option(String),
    /// The robot file lacks what the components need (a `[tracker]`).
    Robot(String),
    /// The data lack what the components need.
    Data(String),
}

impl VcRefusal {
    /// The message alone.
    pub fn message(self) -> String {
        match self {
            VcRefusal::Option(m) | VcRefusal::Robot(m) | VcRefusal::Data(m) => m,
        }
    }
}

impl VcSpec {
    /// `auto` (the tracker's range and angle where the robot file has a
    /// `[tracker]`, else isotropic; plus repeatability where the poses have
    /// readings and some pose two or more points) or a comma list of
    /// `range`, `angle`, `isotropic`, `repeatability`.
    pub fn parse(spec: &str, robot: &Robot, ds: &Dataset) -> std::result::Result<VcSpec, String> {
        Self::parse_for(spec, robot, ds).map_err(VcRefusal::message)
    }

    /// [`VcSpec::parse`], its refusal saying which input is at fault: the
    /// option's words, the robot file (range and angle without a
    /// `[tracker]`) or the data (repeatability without a pose of two or
    /// more points with readings): a file that lacks what the option needs
    /// is named, not the option (campaign seed 19).
    pub fn parse_for(spec: &str, robot: &Robot, ds: &Dataset) -> std::result::Result<VcSpec, VcRefusal> {
        let spec = spec.trim();
        let repeat_ok = ds.has_readings && ds.poses.iter().any(|p| p.points.iter().flatten().count() >= 2);
        let components = if spec == "auto" {
            let mut c = match robot.tracker {
                Some(_) => vec![Component::Range, Component::Angle],
                None => vec![Component::Isotropic],
            };
            if repeat_ok {
                c.push(Component::Repeatability);
            }
            c
        } else {
            let mut c = Vec::new();
            for w in spec.split(',').map(str::trim) {
                let k = Component::parse(w).ok_or_else(|| {
                    VcRefusal::Option(format!(
                        "--variance-components: unknown component \"{w}\" (auto, or a list of range, angle, isotropic, repeatability)"
                    ))
                })?;
                if c.contains(&k) {
                    return Err(VcRefusal::Option(format!("--variance-components: \"{w}\" is named twice")));
                }
                c.push(k);
            }
            c.sort_by_key(|k| Component::ALL.iter().position(|a| a == k));
            c
        };
        let has = |k| components.contains(&k);
        if has(Component::Range) != has(Component::Angle) {
            return Err(VcRefusal::Option(
                "--variance-components: the tracker's range and angle are estimated together (name both)".into(),
            ));
        }
        if has(Component::Range) && robot.tracker.is_none() {
            return Err(VcRefusal::Robot(
                "has no [tracker] model: --variance-components range and angle need one (its position and starting σs); add it, or use isotropic".into(),
            ));
        }
        if has(Component::Range) && has(Component::Isotropic) {
            return Err(VcRefusal::Option(
                "--variance-components: isotropic replaces the tracker's range and angle: name one or the other".into(),
            ));
        }
        if has(Component::Repeatability) && !repeat_ok {
            let lacks = if ds.has_readings { "no pose has two or more points" } else { "no joint readings (q1..qN)" };
            return Err(VcRefusal::Data(format!("{lacks}: --variance-components repeatability (a random offset per pose) needs joint readings and two or more points on some pose: with one point a pose's offset is its measurement noise")));
        }
        if components == [Component::Repeatability] && !ds.has_noise_model(robot) {
            return Err(VcRefusal::Option(
                "--variance-components: repeatability alone needs a noise model for the points (a [tracker] or row sigma); add isotropic"
                    .into(),
            ));
        }
        Ok(VcSpec { components })
    }

    pub fn has(&self, c: Component) -> bool {
        self.components.contains(&c)
    }
}

/// One estimated component.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentEstimate {
    pub component: Component,
    /// σ (mm; rad for the angle).
    pub sigma: f64,
    /// 1σ of `sigma` (REML's information; 0 at the boundary: not estimated).
    pub std: f64,
    /// The group's redundancy `tr(D (I − H))` and its row count (at the
    /// boundary: of the last round it was estimated in).
    pub redundancy: f64,
    pub rows: f64,
    /// Held at its boundary ([`VC_BOUNDARY`] of its start): the data cannot
    /// tell it from zero.
    pub at_boundary: bool,
    /// At the boundary: its one-sided upper bound ([`boundary_upper`]), what
    /// a prediction's σ uses (None: not at the boundary, or a result file
    /// written before the bound was).
    pub upper: Option<f64>,
}

/// The estimated components of a fit.
#[derive(Clone, Debug, PartialEq)]
pub struct VarianceComponents {
    pub components: Vec<ComponentEstimate>,
    /// Correlation of the components' estimates (components' order).
    pub correlation: Vec<Vec<f64>>,
    /// Re-weight-and-refit rounds.
    pub iterations: usize,
    pub converged: bool,
}

impl VarianceComponents {
    pub fn sigma(&self, c: Component) -> Option<f64> {
        self.components.iter().find(|e| e.component == c).map(|e| e.sigma)
    }

    /// The components a prediction's σ uses: each held at its boundary
    /// replaced by its upper bound where it has one ([`ComponentEstimate::upper`]).
    pub fn bounded(&self) -> VarianceComponents {
        let mut v = self.clone();
        for c in &mut v.components {
            if let (true, Some(u)) = (c.at_boundary, c.upper) {
                c.sigma = u;
            }
        }
        v
    }

    /// The noise covariance (mm²) of a measured point at `p` (not of the
    /// prediction): the estimated measurement components (the tracker's
    /// range and angle about `tracker` or isotropic; without one, `fallback`,
    /// the point's own model) plus the repeatability's σ² I.
    pub fn point_covariance(
        &self,
        p: &Vec3,
        tracker: Option<&super::TrackerModel>,
        fallback: Option<Matrix3<f64>>,
    ) -> Option<Matrix3<f64>> {
        let meas = match (self.sigma(Component::Range), self.sigma(Component::Angle), self.sigma(Component::Isotropic), tracker) {
            (Some(r), Some(a), _, Some(t)) => {
                Some(super::TrackerModel { sigma_range: r, sigma_angle: a, position: t.position }.covariance(p))
            }
            (_, _, Some(s), _) => Some(Matrix3::identity() * s * s),
            _ => fallback,
        }?;
        let rep = self.sigma(Component::Repeatability).unwrap_or(0.0);
        Some(meas + Matrix3::identity() * rep * rep)
    }
}

/// The one-sided [`VC_UPPER_CONFIDENCE`] upper bound of a component held at
/// its boundary, from the LS-VCE statistics of the round that held it (its
/// σ there `s`, component k of `stats`), or None where they give none (its
/// redundancy or information not positive, `N` singular).
///
/// The group's scalar equivalent: n independent contrasts `u_i ~ N(0,
/// σ² + b)` (σ² the component's true variance, b what the rest of the
/// model, the other components and the fitted parameters, adds to each).
/// At weights σ² = s² the fit shrinks each row's residual to `ρ u_i`, with
/// `ρ = s² / (s² + b)` (the precision-weighted mean's share), whitened by
/// `1/s`: redundancy `r = n ρ`, own information `N_kk = n ρ² / 2`, so
/// `ρ = 2 N_kk / r` and `b = s² (1 − ρ) / ρ`. The estimate `σ̂² = s² f`
/// (f the unconstrained Fisher-scoring factor `1 + [N⁻¹ (q − r) / 2]_k`,
/// the other components estimated beside it) has variance `s⁴ (N⁻¹)_kk`;
/// taking `σ̂² + b` as `(σ² + b) χ²(ν) / ν` with that variance at σ² = s²
/// (Satterthwaite) gives `ν = 2 / (ρ² (N⁻¹)_kk)` (ν = n when the others
/// are known, `N⁻¹ = 1 / N_kk`), and with probability 0.95
/// `σ² ≤ (σ̂² + b) ν / χ²₀.₀₅(ν) − b`. With ρ = 1 (the group alone) that
/// is the textbook `σ² ≤ q s² / χ²₀.₀₅(n)`. Where poses differ, n, ρ and
/// ν are the moments' equivalents; tests/latent_mc.rs checks what the
/// bound gives a prediction by Monte Carlo.
///
/// The bound is formed at `f.max(f_hold)`, `f_hold` the factor below which
/// the rule holds the σ (1 for "within its own 1σ while falling", `(held /
/// s)²` for "fell below the boundary"), not at the realised estimate: a
/// bound of the realised estimate is applied only when that estimate is
/// low, so given the hold it would cover less than 95 %. At the threshold
/// it is a fixed number: if the true σ exceeded it, the hold (σ̂ below the
/// threshold) would have had a probability under 5 %, so it covers the true
/// σ whenever a hold was not itself a rarer than 5 % event; it can still
/// miss in those rare holds.
///
/// That limit is the bound's, not its approximation's: the guarantee is
/// over all fits (a true σ is missed with probability at most 5 %, the
/// holds that miss it included), not given that a hold happened. No bound
/// formed from the data can promise the latter: a true σ whose hold has
/// probability p < 5 % is held only on data that look like a σ near zero,
/// and covering it in 95 % of those holds, for every σ however large (p → 0),
/// would need an unbounded bound. A bound from the profile of the REML
/// likelihood does not help either: it follows the realised data, which in
/// such a hold say "small", so it lies below this one (formed at the
/// largest estimate that still holds). Measured (tests/latent_mc.rs: true
/// command σ 10″, held in 3 of 600 joints, ≈ 0.5 % each): bounds 7.8-9.0″.
pub fn boundary_upper(s: f64, k: usize, stats: &GroupStats, f_hold: f64) -> Option<f64> {
    let (r, own) = (stats.redundancy[k], stats.fisher[(k, k)]);
    if !(r > 0.0 && own > 0.0 && s > 0.0) {
        return None;
    }
    let inv = stats.fisher.clone().cholesky()?.inverse();
    let g = nalgebra::DVector::from_fn(stats.quadratic.len(), |i, _| 0.5 * (stats.quadratic[i] - stats.redundancy[i]));
    let f = (1.0 + (inv.row(k) * g)[0]).max(f_hold);
    let rho = (2.0 * own / r).min(1.0);
    let nu = 2.0 / (rho * rho * inv[(k, k)]);
    let chi = super::chi2::chi2_quantile(1.0 - VC_UPPER_CONFIDENCE, nu)?;
    let b = (1.0 - rho) / rho;
    if f + b <= 0.0 || (f + b).is_nan() {
        return None;
    }
    let v = s * s * ((f + b) * nu / chi - b);
    Some(v.max(0.0).sqrt()).filter(|v| v.is_finite())
}

/// One LS-VCE (Fisher-scoring) step from the groups' statistics at the
/// current weights: the factors each component's variance is multiplied
/// by, `f = 1 + N⁻¹ (q − r) / 2`; where that is not positive, Förstner's
/// `q_k / r_k` (the same fixed point: REML's `q_k = r_k`).
pub fn step(stats: &GroupStats) -> Result<Vec<f64>> {
    let k = stats.quadratic.len();
    for i in 0..k {
        if stats.redundancy[i].is_nan() || stats.redundancy[i] <= 0.0 {
            return Err(Error::Degenerate(format!(
                "variance components: a group has no redundancy ({:.3} of {} rows): the fit's parameters take up its rows",
                stats.redundancy[i], stats.rows[i]
            )));
        }
    }
    let g = nalgebra::DVector::from_fn(k, |i, _| 0.5 * (stats.quadratic[i] - stats.redundancy[i]));
    let scoring = stats.fisher.clone().cholesky().map(|c| c.solve(&g));
    Ok((0..k)
        .map(|i| {
            let f = scoring.as_ref().map_or(f64::NAN, |d| 1.0 + d[i]);
            if f > 0.0 {
                f
            } else {
                stats.quadratic[i] / stats.redundancy[i]
            }
        })
        .collect())
}

/// The components' covariance in factors, `N⁻¹`, or the two components
/// (their groups) the data cannot tell apart: |ρ| > [`VC_MAX_CORRELATION`],
/// or `N` singular (then the first and the last).
pub fn factor_inverse(stats: &GroupStats) -> std::result::Result<DMatrix<f64>, (usize, usize)> {
    let k = stats.fisher.nrows();
    let Some(inv) = stats.fisher.clone().cholesky().map(|c| c.inverse()) else { return Err((0, k.saturating_sub(1))) };
    for a in 0..k {
        for b in a + 1..k {
            let r = inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt();
            if r.is_nan() || r.abs() > VC_MAX_CORRELATION {
                return Err((a, b));
            }
        }
    }
    Ok(inv)
}

/// Held-out errors against the noise the components predict and the
/// calibration's own uncertainty (`axcal verify`): the errors `e` of all N
/// points (3N) and their covariance `C = V + B Bᵀ`, `V` block-diagonal per
/// pose (each point's measurement covariance, plus the repeatability's σ²
/// shared by the pose's points) and `B Bᵀ = J Σ_p Jᵀ` the result's
/// parameter covariance propagated to the points
/// ([`super::predict_cov::prediction_factor`]; shared by all poses, so `C`
/// is full). `ratio = √(eᵀC⁻¹e / 3N)`: the RMS of the errors in units of
/// their predicted 1σ (1 when the noise and the calibration's uncertainty
/// are as estimated; `3N ratio²` is then χ²(3N), whose 95 % band `band`
/// gives). `eᵀC⁻¹e = eᵀV⁻¹e − gᵀ(I + BᵀV⁻¹B)⁻¹g`, `g = BᵀV⁻¹e` (Woodbury).
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseRatio {
    pub ratio: f64,
    /// The same with `V` alone (the calibration's uncertainty left out).
    pub noise_only: f64,
    /// Whether the parameter covariance is in `ratio` (else `ratio == noise_only`).
    pub with_parameters: bool,
    pub points: usize,
    pub poses: usize,
    /// The 95 % band of `ratio` for χ²(3N) (Wilson–Hilferty).
    pub band: [f64; 2],
    /// Whether a σ in it is the upper bound of one held at its boundary:
    /// then the ratio is conservative and only the band's top judges it.
    pub upper_bounds: bool,
}

/// [`NoiseRatio`] of the errors `errors` (measured − predicted, mm, one per
/// point in the order of `ds`'s poses and targets) under components `vc`
/// and, when given, the factor `factor` (3N × r) of the prediction's
/// covariance; None without points, where a pose's covariance is not
/// positive definite or the factor's rows do not match the points.
pub fn noise_ratio(
    vc: &VarianceComponents,
    robot: &Robot,
    ds: &Dataset,
    errors: &[[f64; 3]],
    factor: Option<&DMatrix<f64>>,
) -> Option<NoiseRatio> {
    noise_ratio_with(vc, robot, ds, errors, factor, None)
}

/// [`noise_ratio`] with each pose's block of `V` also holding `F_p F_pᵀ`,
/// `F_p` the pose's rows of `per_pose` (3N × L, the latent joint angles'
/// share: [`super::predict_cov::latent_factor`]); None also where its rows
/// do not match the points.
pub fn noise_ratio_with(
    vc: &VarianceComponents,
    robot: &Robot,
    ds: &Dataset,
    errors: &[[f64; 3]],
    factor: Option<&DMatrix<f64>>,
    per_pose: Option<&DMatrix<f64>>,
) -> Option<NoiseRatio> {
    let rep = vc.sigma(Component::Repeatability).unwrap_or(0.0);
    let r = factor.map_or(0, |b| b.ncols());
    if factor.is_some_and(|b| b.nrows() != 3 * errors.len()) || per_pose.is_some_and(|f| f.nrows() != 3 * errors.len()) {
        return None;
    }
    let (mut sum, mut points, mut poses) = (0.0, 0usize, 0usize);
    let mut g = nalgebra::DVector::<f64>::zeros(r);
    let mut m = DMatrix::<f64>::zeros(r, r);
    let mut next = errors.iter();
    for pose in &ds.poses {
        let pts: Vec<&super::Point> = pose.points.iter().flatten().collect();
        if pts.is_empty() {
            continue;
        }
        let k = pts.len();
        let mut v = DMatrix::zeros(3 * k, 3 * k);
        let mut e = nalgebra::DVector::zeros(3 * k);
        for (a, p) in pts.iter().enumerate() {
            let fallback = p.sigma.map(|s| Matrix3::identity() * s * s);
            let c = vc.point_covariance(&p.pos, robot.tracker.as_ref(), fallback)? - Matrix3::identity() * rep * rep;
            v.view_mut((3 * a, 3 * a), (3, 3)).copy_from(&c);
            for b in 0..k {
                for d in 0..3 {
                    v[(3 * a + d, 3 * b + d)] += rep * rep;
                }
            }
            e.rows_mut(3 * a, 3).copy_from_slice(next.next()?);
        }
        if let Some(f) = per_pose {
            let fp = f.rows(3 * points, 3 * k);
            v += fp * fp.transpose();
        }
        let ch = v.cholesky()?;
        let ve = ch.solve(&e);
        sum += e.dot(&ve);
        if let Some(b) = factor {
            let bp = b.rows(3 * points, 3 * k);
            g += bp.transpose() * &ve;
            let vb = ch.solve(&bp.clone_owned());
            m += bp.transpose() * vb;
        }
        points += k;
        poses += 1;
    }
    if points == 0 || next.next().is_some() {
        return None;
    }
    let dof = 3.0 * points as f64;
    let noise_only = (sum / dof).sqrt();
    let with = if r > 0 {
        let im = DMatrix::<f64>::identity(r, r) + m;
        let w = im.cholesky()?.solve(&g);
        sum - g.dot(&w)
    } else {
        sum
    };
    // Wilson–Hilferty: χ²_p(k) ≈ k (1 − 2/(9k) + z_p √(2/(9k)))³, z = ±1.959964
    let q = |z: f64| {
        let c = 2.0 / (9.0 * dof);
        (1.0 - c + z * c.sqrt()).powi(3).max(0.0).sqrt()
    };
    Some(NoiseRatio {
        ratio: (with.max(0.0) / dof).sqrt(),
        noise_only,
        with_parameters: factor.is_some(),
        points,
        poses,
        band: [q(-1.959_964), q(1.959_964)],
        upper_bounds: false,
    })
}

#[cfg(test)]
mod tests {
    use super::step;
    use crate::nlls::{group_stats, CostFunction, GroupStats, Loss, Manifold, Problem, Whitening};
    use nalgebra::{DMatrix, DVector};
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::StandardNormal;

    /// [`super::boundary_upper`] against the textbook bound: one group alone
    /// (ρ = 1: redundancy n, information n/2) gives `σ² ≤ q s² / χ²₀.₀₅(n)`
    /// with R's `qchisq(0.05, 10)` = 3.940299 typed in, at the estimate and,
    /// where the estimate is below it, at the hold's threshold; a group
    /// sharing its rows (ρ = ½, b = 1) gives `s² ((f + b) n / χ² − b)`.
    #[test]
    fn the_boundary_bound_is_the_textbook_one_at_the_threshold() {
        let chi = 3.940_299;
        let group = |r: f64, own: f64, q: f64| GroupStats {
            rows: vec![10.0],
            quadratic: vec![q],
            redundancy: vec![r],
            fisher: DMatrix::from_element(1, 1, own),
        };
        let (s, n) = (2.0_f64, 10.0_f64);
        let close = |got: Option<f64>, want2: f64| {
            let got = got.expect("a bound");
            assert!((got - want2.sqrt()).abs() <= 1e-6 * want2.sqrt(), "bound {got}, want {}", want2.sqrt());
        };
        // q = 5: f = q/n = 0.5 above a 0.25 threshold: the estimate's bound
        close(super::boundary_upper(s, 0, &group(n, n / 2.0, 5.0), 0.25), s * s * 5.0 / chi);
        // the same data held by the 1σ rule (threshold f = 1): the bound at σ̂ = s
        close(super::boundary_upper(s, 0, &group(n, n / 2.0, 5.0), 1.0), s * s * n / chi);
        // ρ = ½: r = nρ = 5, N = nρ²/2 = 1.25, ν = 2N/ρ² = n, b = 1; q = 2.5 → f = 0, held at 0.1
        close(super::boundary_upper(s, 0, &group(5.0, 1.25, 2.5), 0.1), s * s * ((0.1 + 1.0) * n / chi - 1.0));
        // no information: none
        assert!(super::boundary_upper(s, 0, &group(0.0, 0.0, 1.0), 1.0).is_none());
    }

    /// A linear 3-row residual `r = A_g x + a_z z − y` over a global block
    /// `x` and (some blocks) a per-"pose" block `z` that nlls eliminates.
    struct Lin {
        ag: DMatrix<f64>,
        /// the block's columns on its pose's eliminated unknown (3 × its dimension)
        az: Option<DMatrix<f64>>,
        y: DVector<f64>,
    }

    impl CostFunction for Lin {
        fn num_residuals(&self) -> usize {
            3
        }
        fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
            let x = DVector::from_column_slice(p[0]);
            let mut v = &self.ag * x - &self.y;
            if let Some(az) = &self.az {
                v += az * DVector::from_column_slice(p[1]);
            }
            r.copy_from_slice(v.as_slice());
            if let Some(j) = jac {
                for i in 0..3 {
                    for c in 0..self.ag.ncols() {
                        j[0][i * self.ag.ncols() + c] = self.ag[(i, c)];
                    }
                    if let Some(az) = &self.az {
                        for c in 0..az.ncols() {
                            j[1][i * az.ncols() + c] = az[(i, c)];
                        }
                    }
                }
            }
            true
        }
    }

    /// The LS-VCE step and the groups' statistics of nlls against Teunissen
    /// & Amiri-Simkooei's formulas written out densely here, on a linear
    /// model with groups of rows of known variance: each 3-row block split
    /// by an orthonormal frame (e₁, e₂, e₃) of its own into the groups'
    /// projectors (two groups: e₁e₁ᵀ and I − e₁e₁ᵀ; three: each eₖeₖᵀ),
    /// half the blocks also on an eliminated per-pose unknown of dimension
    /// 1 or 3 (the latent fit's blocks are 6: a dimension above 1 is what
    /// can show a transpose or a block-index error in group_stats' products,
    /// review of fad511a). With `Q_y = Σ σ_k² Q_k`, `P = W − W A (AᵀWA)⁻¹
    /// AᵀW` (W = Q_y⁻¹): `N_kl = ½ tr(P Q_k P Q_l)`, `l_k = ½ yᵀ P Q_k P y`,
    /// the estimate `σ̂² = N⁻¹ l`; the redundancy `σ_k² tr(P Q_k)`.
    /// Agreement to 1e-10 relative (on draws whose dense normal matrix is
    /// conditioned below 1e6, asserted).
    #[test]
    fn ls_vce_step_matches_the_dense_formulas_on_a_linear_model() {
        for (dz, groups, seed) in [(1, 2, 21), (3, 2, 23), (3, 3, 23), (3, 3, 24)] {
            ls_vce_against_dense(dz, groups, seed);
        }
    }

    fn ls_vce_against_dense(dz: usize, ng: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let g = |rng: &mut ChaCha8Rng| -> f64 { rng.sample(StandardNormal) };
        let (nx, blocks, poses) = (4, 40, 12);
        let truth = [0.3, 1.7, 0.8]; // the true σs
        let start = [0.5, 1.1, 1.4]; // the weights' σs the step starts from
                                     // group k's basis vectors of a block's frame
        let sets: Vec<Vec<usize>> = if ng == 2 { vec![vec![0], vec![1, 2]] } else { vec![vec![0], vec![1], vec![2]] };
        let xt = DVector::from_fn(nx, |_, _| g(&mut rng));
        let zt: Vec<DVector<f64>> = (0..poses).map(|_| DVector::from_fn(dz, |_, _| g(&mut rng))).collect();
        let mut rows = Vec::new();
        for b in 0..blocks {
            let ag = DMatrix::from_fn(3, nx, |_, _| g(&mut rng));
            let az = (b % 2 == 0).then(|| DMatrix::from_fn(3, dz, |_, _| g(&mut rng)));
            let frame = DMatrix::from_fn(3, 3, |_, _| g(&mut rng)).qr().q();
            let proj: Vec<DMatrix<f64>> = sets
                .iter()
                .map(|set| set.iter().fold(DMatrix::zeros(3, 3), |acc, &c| acc + frame.column(c) * frame.column(c).transpose()))
                .collect();
            let noise = proj.iter().zip(truth).fold(DVector::zeros(3), |acc, (q, s)| acc + q * DVector::from_fn(3, |_, _| s * g(&mut rng)));
            let pose = b / 2 % poses;
            let mut y = &ag * &xt + noise;
            if let Some(a) = &az {
                y += a * &zt[pose];
            }
            rows.push((ag, az, y, proj, pose));
        }
        // dense: A over (x, z_0..z_p), the cofactors Q_k, y
        let (m, n) = (3 * blocks, nx + dz * poses);
        let mut a = DMatrix::zeros(m, n);
        let mut y = DVector::zeros(m);
        let mut q = vec![DMatrix::zeros(m, m); ng];
        for (b, (ag, az, yb, proj, pose)) in rows.iter().enumerate() {
            a.view_mut((3 * b, 0), (3, nx)).copy_from(ag);
            if let Some(v) = az {
                a.view_mut((3 * b, nx + dz * pose), (3, dz)).copy_from(v);
            }
            y.rows_mut(3 * b, 3).copy_from(yb);
            for k in 0..ng {
                q[k].view_mut((3 * b, 3 * b), (3, 3)).copy_from(&proj[k]);
            }
        }
        let ws: Vec<f64> = start[..ng].iter().map(|w| w * w).collect();
        let qy = (0..ng).fold(DMatrix::zeros(m, m), |acc, k| acc + &q[k] * ws[k]);
        let w = qy.clone().try_inverse().unwrap();
        let normal = a.transpose() * &w * &a;
        // 1e-10 holds while the normal matrix is conditioned below 1e6 (these seeds: 5.7e3-5.7e4,
        // errors ≤ 1.1e-13); a draw at 1.4e7 (seed 22, three groups) agreed to 2.1e-10, its
        // rounding (≈ 70 ε·cond), which is why the seeds are chosen and the premise asserted
        let sv = normal.clone().singular_values();
        let cond = sv.max() / sv.min();
        assert!(cond < 1e6, "seed {seed}: the dense reference's condition {cond:e} is beyond the tolerance's premise");
        let nrm = normal.try_inverse().unwrap();
        let xhat = &nrm * a.transpose() * &w * &y;
        let p = &w - &w * &a * &nrm * a.transpose() * &w;
        let py = &p * &y;
        let l = DVector::from_fn(ng, |k, _| 0.5 * (py.transpose() * &q[k] * &py)[(0, 0)]);
        let nn = DMatrix::from_fn(ng, ng, |k, j| 0.5 * (&p * &q[k] * &p * &q[j]).trace());
        let dense = nn.clone().try_inverse().unwrap() * &l;
        // nlls at the dense solution (set, not solved: the comparison is of the statistics)
        let mut prob = Problem::new();
        let x = prob.add_parameter_block(&vec![0.0; nx], Manifold::Euclidean(nx));
        prob.set_values(x, xhat.rows(0, nx).as_slice());
        let z: Vec<_> = (0..poses)
            .map(|k| {
                let id = prob.add_parameter_block(xhat.rows(nx + dz * k, dz).as_slice(), Manifold::Euclidean(dz));
                prob.set_eliminated(id, true);
                id
            })
            .collect();
        for (ag, az, yb, proj, pose) in &rows {
            let sqrt_info = (0..ng).fold(DMatrix::zeros(3, 3), |acc, k| acc + &proj[k] / start[k]);
            let wh = Whitening::SqrtInformation(sqrt_info.transpose().as_slice().to_vec());
            let cost = Box::new(Lin { ag: ag.clone(), az: az.clone(), y: yb.clone() });
            match az {
                Some(_) => prob.add_residual_block(cost, &[x, z[*pose]], Loss::Trivial, wh),
                None => prob.add_residual_block(cost, &[x], Loss::Trivial, wh),
            };
        }
        let stats = group_stats(&prob, None, ng, |i, _, out| {
            for (k, pk) in rows[i].3.iter().enumerate() {
                out.push((k, pk.transpose().as_slice().to_vec()));
            }
        })
        .unwrap();
        let f = step(&stats).unwrap();
        let what = format!("eliminated blocks of {dz}, {ng} groups, seed {seed}");
        let close = |a: f64, b: f64, it: &str| assert!((a - b).abs() <= 1e-10 * b.abs().max(1e-300), "{what}: {it}: {a:e} vs dense {b:e}");
        for k in 0..ng {
            close(f[k] * ws[k], dense[k], &format!("σ̂²_{k}"));
            close(stats.redundancy[k], ws[k] * (&p * &q[k]).trace(), &format!("redundancy {k}"));
            close(stats.quadratic[k], 2.0 * ws[k] * l[k], &format!("quadratic {k}"));
            for j in 0..ng {
                close(stats.fisher[(k, j)], ws[k] * ws[j] * nn[(k, j)], &format!("information {k}{j}"));
            }
        }
        close(stats.redundancy.iter().sum::<f64>(), (m - n) as f64, "total redundancy m − n");
        println!("LS-VCE one step ({what}): σ̂ = {:?} (true {:?})", dense.iter().map(|v| v.sqrt()).collect::<Vec<_>>(), &truth[..ng]);
    }
}
