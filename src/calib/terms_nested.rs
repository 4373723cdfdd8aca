//! The honest estimate of `--terms auto` (issue #21 item 1, docs/theory.md
//! §8.3): nested cross-validation. The inner cross-validation of
//! [`super::terms_auto::select`] chooses the terms; the figure it reports is
//! optimistic, because it is the minimum over the candidates it tried. The
//! outer folds here score the whole procedure instead: for each outer fold
//! (by pose, seeded), the poses outside it are calibrated from scratch as
//! identify would (the geometric fit, the selection with its own inner
//! folds, the final fit of the chosen set, every fit nonlinear), and the
//! fold's points are predicted by that model and by the fold's geometric
//! fit. Their mean point errors are the expected held-out errors of `auto`
//! and of the geometric model; their standard errors count each pose as one
//! sample (a pose's points share its joint errors).
//!
//! `auto` keeps the geometric model unless its paired gain over the outer
//! folds exceeds the gain's standard error.
//!
//! The held-out poses stay in the fold's dataset without points, so every
//! pose keeps its index and its place in the measuring order (the
//! `direction` term's last-motion signs are the run's, not the fold's), its
//! time (a drift is evaluated there) and its readings (the curves' knots
//! span the run's readings).
//!
//! The selection's candidates include the curve tables and, with `--drift
//! auto`, the drift ([`super::terms_extra`]): the outer folds score their
//! choice too. With a given `--drift N` every model, the geometric one
//! included, carries that drift.
//!
//! The latent joint angles ([`super::latent`], `--joint-angles latent`)
//! are weighed here when the file has commanded columns: in each outer
//! fold the model its selection chose is fitted again, its `commanded`
//! blends left out, with each pose's angle latent between reading and
//! command (σs as variance components on the fold's poses, nonlinear, as
//! identify fits it), and the fold's poses are predicted as verify
//! predicts them, from their readings and commands (`q + w (c − q)`, w
//! from the fold's σs). It is fitted where the fold's selection chose a
//! `commanded` blend ([`latent_beside`]; elsewhere its prediction is the
//! selection's), each fold's σs started at the full data's. The latent
//! model is kept only when its paired gain over the model otherwise
//! returned (auto's, or the geometric one) exceeds [`LATENT_GAIN_SE`]
//! standard errors and [`LATENT_MIN_GAIN`] of that model's expected
//! error ([`latent_gain_kept`]); the expected held-out error printed is
//! then its own.

use super::chain_jac::ChainFrames;
use super::refine::{refine, Estimate, RefineOptions, Scope};
use super::terms::TermKind;
use super::terms_auto::{model_seed, select, AutoModel, AutoOptions, LatentCandidate};
use super::{Dataset, Robot};
use crate::error::Result;
use crate::kin::{Chain, Joint};
use rand::rngs::ChaCha8Rng;
use rand::seq::SliceRandom;
use rand::SeedableRng;

/// Separates the outer folds' shuffle from the inner folds' (same user seed).
const OUTER_SEED: u64 = 0x6E65_7374_6564_0001;

/// What the nested cross-validation measured (lengths in mm).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NestedCv {
    pub folds: usize,
    /// Expected held-out mean point error of the `auto` procedure, and its standard error.
    pub auto_mean: f64,
    pub auto_se: f64,
    /// The same for the geometric model.
    pub geometric_mean: f64,
    pub geometric_se: f64,
    /// `geometric_mean − auto_mean`, paired point by point, and its standard error.
    pub gain: f64,
    pub gain_se: f64,
    /// Whether `auto` keeps the geometric model (gain not above its standard error).
    pub kept_geometric: bool,
    /// The set each outer fold's selection chose (`--terms` form).
    pub fold_models: Vec<String>,
    /// Held-out points scored (every point of the held-out poses, the full fit's outliers too).
    pub points: usize,
    /// The latent joint angles on top of each fold's selection, where weighed (module doc).
    pub latent: Option<LatentCv>,
    /// Why the latent model, weighed, has no score (its fit failed in a fold).
    pub latent_skipped: Option<String>,
}

/// The latent model's outer-fold score (lengths in mm).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LatentCv {
    /// Expected held-out mean point error of the selection with latent angles, and its standard error.
    pub mean: f64,
    pub se: f64,
    /// The error of the model otherwise returned (auto's, or geometric when kept) minus the latent's, paired, and its standard error.
    pub gain: f64,
    pub gain_se: f64,
    /// The geometric model's error minus the latent's, paired, and its standard error.
    pub over_geometric: f64,
    pub over_geometric_se: f64,
    /// Whether the latent model is returned: its gain above its standard error, or asked for (`forced`).
    pub chosen: bool,
    /// `--joint-angles latent` given with `--terms auto`: returned whatever its gain.
    pub forced: bool,
}

impl NestedCv {
    /// The expected held-out mean point error of the model returned, and
    /// its standard error: the latent model's when chosen, else auto's, or
    /// the geometric model's when kept.
    pub fn expected(&self) -> (f64, f64) {
        match &self.latent {
            Some(l) if l.chosen => (l.mean, l.se),
            _ if self.kept_geometric => (self.geometric_mean, self.geometric_se),
            _ => (self.auto_mean, self.auto_se),
        }
    }

    /// Whether the latent joint angles are in the model returned.
    pub fn latent_chosen(&self) -> bool {
        self.latent.as_ref().is_some_and(|l| l.chosen)
    }
}

/// `model` without its `commanded` blends (the latent angles replace them).
pub fn without_blends(model: &AutoModel) -> AutoModel {
    let mut m = model.clone();
    for v in m.set.per_joint.iter_mut() {
        v.retain(|k| *k != TermKind::Commanded);
    }
    m
}

/// Whether `--terms auto` weighs the latent model on `ds`: asked (not
/// [`LatentCandidate::Off`]), readings with commanded columns, and a joint
/// whose command differs from its reading somewhere.
pub fn weighs_latent(ds: &Dataset, robot: &Robot, auto: &AutoOptions) -> bool {
    auto.latent != LatentCandidate::Off
        && ds.has_readings
        && ds.commanded.is_some()
        && (0..robot.joints.len()).any(|j| super::terms_auto::commanded_differs(ds, j))
}

/// Whether the latent model is fitted beside a selection's `model`: asked
/// ([`LatentCandidate::Forced`]), or the selection chose a `commanded`
/// blend (the latent model predicts by a blend too; where the selection
/// finds none worth its coefficient, the data show no reading noise the
/// commands explain, and the latent model's prediction is the reading's).
pub fn latent_beside(model: &AutoModel, auto: &AutoOptions) -> bool {
    auto.latent == LatentCandidate::Forced || model.set.per_joint.iter().flatten().any(|k| *k == TermKind::Commanded)
}

/// The latent model's gain over the model otherwise returned must exceed
/// this many standard errors: it is weighed after the selection, on the
/// same outer folds that score it, so no outer level covers the choice
/// (one-sided 2.3 % false choice; the curve and drift candidates ask the
/// same of their grids).
pub const LATENT_GAIN_SE: f64 = 2.0;

/// ... and exceed this fraction of the held-out error of the model
/// otherwise returned: a tenth of the smallest margin by which a model is
/// judged (an expert's fit within 10 %, the printed estimate within
/// ±20 %), so a gain below it is no gain a user can see, while the latent
/// model doubles the fit's cost and makes the prediction depend on two
/// more σs per joint (exact commands gave 0.06 % at 2.3 SE on 2,800 poses).
pub const LATENT_MIN_GAIN: f64 = 0.01;

/// Whether the latent model's paired `gain` (standard error `gain_se`)
/// over the model otherwise returned, whose expected error is `other`,
/// keeps it: above [`LATENT_GAIN_SE`] standard errors and above
/// [`LATENT_MIN_GAIN`] of `other` (a NaN never keeps it).
pub fn latent_gain_kept(gain: f64, gain_se: f64, other: f64) -> bool {
    use std::cmp::Ordering::Greater;
    gain.partial_cmp(&(LATENT_GAIN_SE * gain_se)) == Some(Greater) && gain.partial_cmp(&(LATENT_MIN_GAIN * other)) == Some(Greater)
}

/// `est` (with latent angles) started at the σs of `from` where both have
/// the same latent joints (a fit of the same data, or a fold of them): the
/// variance-component rounds then begin near their end.
pub fn warm_sigmas(est: &mut Estimate, from: Option<&super::latent::LatentFit>) {
    let (Some(l), Some(f)) = (est.latent.as_ref(), from) else { return };
    if l.joints != f.joints || l.sigma_c.is_some() != f.sigma_c.is_some() {
        return;
    }
    let mut l = (**l).clone();
    l.sigma_q = f.sigma_q.clone();
    l.sigma_c = f.sigma_c.clone();
    est.latent = Some(std::sync::Arc::new(l));
}

/// A fold's latent fit started at `from`'s σs (as [`warm_sigmas`]), where
/// also a σ `from`'s rounds held at its boundary keeps that boundary (its
/// held value), not one 10⁻³ below it, and its first round holds it again
/// when the fold's data cannot tell it from zero (`refine/variance.rs`).
/// Started from the held value with a boundary of its own below it, a
/// fold's first Fisher step multiplied its σ² by 940-2,100 and took 4-5
/// rounds to fall back (docs/benchmarks.md, session 15). Folds only: their
/// score uses the blend, not a held σ's upper bound (which, formed at the
/// held value, would be far below the one formed where its fall crossed
/// the hold threshold; the final fit's rounds form it so). One check and
/// one copy of the fit for both.
fn warm_fold(est: &mut Estimate, from: Option<&super::latent::LatentFit>) {
    let (Some(l), Some(f)) = (est.latent.as_ref(), from) else { return };
    if l.joints != f.joints || l.sigma_c.is_some() != f.sigma_c.is_some() {
        return;
    }
    let mut l = (**l).clone();
    l.sigma_q = f.sigma_q.clone();
    l.sigma_c = f.sigma_c.clone();
    l.held_q = f.held_q.clone();
    l.held_c = f.held_c.clone();
    est.latent = Some(std::sync::Arc::new(l));
}

/// The chain fitted on `ds` with `model`'s blends left out and latent
/// angles (their σs estimated, started at `start`'s where given), from
/// the fit `warm` of `model` (`base` the geometric fit), least squares as
/// `ropts` without covariance.
#[allow(clippy::too_many_arguments)]
pub fn fit_latent(
    ds: &Dataset,
    robot: &Robot,
    base: &Estimate,
    warm: &Estimate,
    model: &AutoModel,
    ropts: &RefineOptions,
    auto: &AutoOptions,
    start: Option<&super::latent::LatentFit>,
) -> Result<Estimate> {
    let m = without_blends(model);
    let s = model_seed(ds, robot, base, warm, &m, auto.drift.as_ref())?;
    let mut s = super::latent::with_latent(robot, ds, s, None, &mut Vec::new())?;
    warm_fold(&mut s, start);
    Ok(refine(ds, robot, &s, Scope::Chain, &RefineOptions { covariance: false, ..ropts.clone() })?.estimate)
}

/// Mean of `e` (per point) and its standard error with the points of one
/// pose (`pose[i]`) as one cluster.
pub fn clustered_mean(e: &[f64], pose: &[usize]) -> (f64, f64) {
    let n = e.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = e.iter().sum::<f64>() / n as f64;
    let mut sums: std::collections::BTreeMap<usize, (f64, f64)> = Default::default();
    for (x, p) in e.iter().zip(pose) {
        let s = sums.entry(*p).or_default();
        s.0 += x;
        s.1 += 1.0;
    }
    let k = sums.len();
    if k < 2 {
        return (mean, f64::NAN);
    }
    let ss: f64 = sums.values().map(|(s, m)| (s - m * mean).powi(2)).sum();
    (mean, (ss * k as f64 / (k - 1) as f64).sqrt() / n as f64)
}

/// The points of pose `p` predicted by `est`: (target, error norm) of each
/// measured one. With latent angles, as verify predicts a new pose: the
/// pose's joint values without offsets, each latent joint blended toward
/// its command by the fit's weight (the reading alone without a command).
fn pose_errors(ds: &Dataset, robot: &Robot, est: &Estimate, p: usize, out: &mut Vec<(usize, f64)>) {
    let chain = Chain { joints: est.lines.iter().zip(&robot.joints).map(|(l, k)| Joint { kind: *k, line: *l }).collect() };
    let mut theta = est.thetas[p].clone();
    if let Some(l) = &est.latent {
        if let Some(d) = est.latent_values.get(p) {
            for (&j, v) in l.joints.iter().zip(d) {
                theta[j] -= v;
            }
        }
        if let (Some(c), Some(q)) = (ds.commanded_of(p), &ds.poses[p].q) {
            for (k, &j) in l.joints.iter().enumerate() {
                theta[j] += l.weight(k) * (c[j] - q[j]);
            }
        }
    }
    let f = ChainFrames::of_chain(&chain, &theta, false);
    let mut s = Vec::new();
    for (t, pt) in ds.poses[p].points.iter().enumerate() {
        if let Some(pt) = pt {
            out.push((t, (est.drifted(p, f.point(&est.targets[t], &mut s)) - pt.pos).norm()));
        }
    }
}

/// The chain fitted on `ds` with `model` from the base fit `start` (its
/// joint values the base values; [`model_seed`]), least squares as `ropts`
/// without covariance.
fn fit_with(
    ds: &Dataset,
    robot: &Robot,
    start: &Estimate,
    model: &AutoModel,
    ropts: &RefineOptions,
    auto: &AutoOptions,
) -> Result<super::refine::Refined> {
    let s = model_seed(ds, robot, start, start, model, auto.drift.as_ref())?;
    refine(ds, robot, &s, Scope::Chain, &RefineOptions { covariance: false, ..ropts.clone() })
}

/// One outer fold's held-out point errors (geometric, auto, the latent
/// model's where weighed, their poses) and the model its selection chose.
struct FoldOut {
    geo: Vec<f64>,
    auto: Vec<f64>,
    /// Err: the latent fit failed on this fold (the reason).
    latent: std::result::Result<Vec<f64>, String>,
    pose: Vec<usize>,
    model: String,
}

/// Outer fold `fold` of [`nested_cv`]: the poses `order[i]` with `i % k == fold` held out.
#[allow(clippy::too_many_arguments)]
fn outer_fold(
    ds: &Dataset,
    robot: &Robot,
    geo: &Estimate,
    ropts: &RefineOptions,
    auto: &AutoOptions,
    order: &[usize],
    fold: usize,
    latent_start: Option<&super::latent::LatentFit>,
) -> Result<FoldOut> {
    let k = auto.folds;
    let held: Vec<usize> = order.iter().enumerate().filter(|(i, _)| i % k == fold).map(|(_, p)| *p).collect();
    let mut train = ds.clone();
    for &p in &held {
        train.poses[p].points.iter_mut().for_each(|x| *x = None);
    }
    let base = AutoModel::base(robot.joints.len(), auto);
    let g = fit_with(&train, robot, geo, &base, ropts, auto)?;
    let refit = |m: &AutoModel| -> Result<(Estimate, Vec<(usize, usize)>)> {
        let r = fit_with(&train, robot, &g.estimate, m, ropts, auto)?;
        Ok((r.estimate, r.outliers))
    };
    // the selection's last refit is the chosen model's fit
    let (chosen, _, model) = select(&train, robot, &g.estimate, &g.outliers, auto, &refit)?;
    // the latent model beside the fold's selection where the procedure fits it (else its prediction is the selection's)
    let latent = (weighs_latent(ds, robot, auto) && latent_beside(&chosen, auto))
        .then(|| fit_latent(&train, robot, &g.estimate, &model, &chosen, ropts, auto, latent_start).map_err(|e| e.to_string()));
    let mut out = FoldOut { geo: vec![], auto: vec![], latent: Ok(vec![]), pose: vec![], model: chosen.describe(&robot.joints) };
    if let Some(Err(e)) = &latent {
        out.latent = Err(e.clone());
    }
    let latent = latent.and_then(|l| l.ok());
    let (mut buf, mut geo_errors, mut lat) = (Vec::new(), Vec::new(), Vec::new());
    for &p in &held {
        geo_errors.clear();
        pose_errors(ds, robot, &g.estimate, p, &mut geo_errors);
        buf.clear();
        pose_errors(ds, robot, &model, p, &mut buf);
        lat.clear();
        if let Some(l) = &latent {
            pose_errors(ds, robot, l, p, &mut lat);
        }
        // every point of the held-out pose is scored, the full fit's outliers too: verify scores
        // every point of a pose it never saw, and the run's gross points recur there at their rate
        for (i, ((_, eg), (_, ea))) in geo_errors.iter().zip(&buf).enumerate() {
            out.geo.push(*eg);
            out.auto.push(*ea);
            if let Ok(v) = &mut out.latent {
                v.push(if latent.is_some() { lat.get(i).map_or(f64::NAN, |x| x.1) } else { *ea });
            }
            out.pose.push(p);
        }
    }
    Ok(out)
}

/// Nested cross-validation (module doc) of the selection `auto` on `ds`
/// (readings), starting every fold's fits from the full geometric fit
/// `geo` (base joint values, no terms; the given drift, if any); every
/// held-out point is scored, the full fit's outliers too (a scorer's
/// verify of poses it never saw scores every point; leaving them out made
/// the estimate 0.75-0.81 of the error measured on a run with 2 % gross
/// points, tests/terms_outliers.rs). `latent_start`: the latent
/// model's fit on all of `ds` (its σs start each fold's variance-component
/// rounds near their end; each fold estimates its own).
pub fn nested_cv(
    ds: &Dataset,
    robot: &Robot,
    geo: &Estimate,
    ropts: &RefineOptions,
    auto: &AutoOptions,
    latent_start: Option<&super::latent::LatentFit>,
) -> Result<NestedCv> {
    let k = auto.folds;
    let mut order: Vec<usize> = (0..ds.poses.len()).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(auto.seed ^ OUTER_SEED));
    // the outer folds are independent: in parallel, combined in fold order
    use rayon::prelude::*;
    let per_fold: Vec<FoldOut> =
        (0..k).into_par_iter().map(|fold| outer_fold(ds, robot, geo, ropts, auto, &order, fold, latent_start)).collect::<Result<_>>()?;
    let (mut e_geo, mut e_auto, mut pose_of) = (Vec::new(), Vec::new(), Vec::new());
    let mut e_latent: std::result::Result<Vec<f64>, String> = Ok(Vec::new());
    let mut fold_models = Vec::with_capacity(k);
    for f in per_fold {
        e_geo.extend(f.geo);
        e_auto.extend(f.auto);
        pose_of.extend(f.pose);
        fold_models.push(f.model);
        match (&mut e_latent, f.latent) {
            (Ok(v), Ok(l)) => v.extend(l),
            (Ok(_), Err(e)) => e_latent = Err(e),
            (Err(_), _) => {}
        }
    }
    let (geometric_mean, geometric_se) = clustered_mean(&e_geo, &pose_of);
    let (auto_mean, auto_se) = clustered_mean(&e_auto, &pose_of);
    let d: Vec<f64> = e_geo.iter().zip(&e_auto).map(|(a, b)| a - b).collect();
    let (gain, gain_se) = clustered_mean(&d, &pose_of);
    // a NaN standard error (a single pose) never lets the terms in
    let kept_geometric = gain.partial_cmp(&gain_se) != Some(std::cmp::Ordering::Greater);
    let forced = auto.latent == LatentCandidate::Forced;
    let mut latent_skipped = None;
    let latent = match e_latent {
        _ if !weighs_latent(ds, robot, auto) => None,
        Err(e) if forced => {
            return Err(crate::error::Error::Degenerate(format!("--joint-angles latent in an outer fold of --terms auto: {e}")))
        }
        // a fold where the latent fit fails: the latent model is not weighed (identify says so)
        Err(e) => {
            latent_skipped = Some(e);
            None
        }
        Ok(e_lat) if e_lat.len() != e_geo.len() || e_lat.iter().any(|e| !e.is_finite()) => {
            latent_skipped = Some("a fold's latent model predicted fewer points".into());
            None
        }
        Ok(e_lat) => {
            let (mean, se) = clustered_mean(&e_lat, &pose_of);
            let (other, other_mean) = if kept_geometric { (&e_geo, geometric_mean) } else { (&e_auto, auto_mean) };
            let d: Vec<f64> = other.iter().zip(&e_lat).map(|(a, b)| a - b).collect();
            let (gain, gain_se) = clustered_mean(&d, &pose_of);
            let chosen = forced || latent_gain_kept(gain, gain_se, other_mean);
            let dg: Vec<f64> = e_geo.iter().zip(&e_lat).map(|(a, b)| a - b).collect();
            let (over_geometric, over_geometric_se) = clustered_mean(&dg, &pose_of);
            Some(LatentCv { mean, se, gain, gain_se, over_geometric, over_geometric_se, chosen, forced })
        }
    };
    Ok(NestedCv {
        folds: k,
        auto_mean,
        auto_se,
        geometric_mean,
        geometric_se,
        gain,
        gain_se,
        kept_geometric,
        fold_models,
        points: e_geo.len(),
        latent,
        latent_skipped,
    })
}

#[cfg(test)]
mod tests {
    use super::{clustered_mean, latent_gain_kept, LATENT_GAIN_SE, LATENT_MIN_GAIN};

    /// The latent model's rule, both sides of each bound: a gain must beat
    /// 2 SE and 1 % of the other model's error; the 2,800-pose exact-command
    /// case of docs/benchmarks.md (9.0e-6 ± 4.2e-6 mm over 0.0160 mm: 2.15 SE
    /// but 0.06 %) is not kept; 60 poses with 30″ + 30″ noise (0.0076 ± 0.0033 over 0.1019) is.
    #[test]
    fn latent_gain_needs_both_significance_and_size() {
        assert_eq!((LATENT_GAIN_SE, LATENT_MIN_GAIN), (2.0, 0.01));
        assert!(!latent_gain_kept(9.0e-6, 4.2e-6, 0.0160));
        assert!(latent_gain_kept(0.0076, 0.0033, 0.1019));
        // significant but under 1 % of the error / over 1 % but not significant
        assert!(!latent_gain_kept(0.0009, 0.0001, 0.1));
        assert!(latent_gain_kept(0.0011, 0.0001, 0.1));
        assert!(!latent_gain_kept(0.01, 0.0051, 0.1));
        assert!(latent_gain_kept(0.01, 0.0049, 0.1));
        assert!(!latent_gain_kept(f64::NAN, 0.001, 0.1) && !latent_gain_kept(0.01, f64::NAN, 0.1));
    }

    /// The clustered standard error against its definition worked by hand:
    /// poses {0: 1, 3}, {1: 2}, {2: 6}; mean 3; cluster residual sums
    /// (4 − 6, 2 − 3, 6 − 3) = (−2, −1, 3), Σ² = 14, × 3/2 = 21, √21 / 4.
    #[test]
    fn clustered_standard_error() {
        let (m, se) = clustered_mean(&[1.0, 3.0, 2.0, 6.0], &[0, 0, 1, 2]);
        assert!((m - 3.0).abs() < 1e-15);
        assert!((se - 21f64.sqrt() / 4.0).abs() < 1e-15, "{se}");
        assert!(clustered_mean(&[1.0, 2.0], &[5, 5]).1.is_nan());
    }
}
