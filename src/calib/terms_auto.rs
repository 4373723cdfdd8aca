//! `identify --terms auto` (docs/theory.md §8.3): the joint-angle terms
//! chosen per joint by k-fold cross-validation over the calibration poses.
//!
//! The chain is linearised once at the geometric fit: every inlier point's
//! residual `e` and its Jacobian over the geometry (axis tilts and shifts,
//! targets) and over every candidate coefficient (φ × the joint's screw
//! column; exact, the model is linear in c), all from
//! [`super::chain_jac::ChainFrames`] (the chain written once; the linearised
//! problem and its CV statistics are [`super::terms_cv`]). A model S (geometry plus a set
//! of candidate coefficients) fitted on the poses outside fold f is the
//! Gauss–Newton step `δ = −(J_trᵀJ_tr)⁻¹ J_trᵀ e_tr` from the geometric fit,
//! and its held-out error is `‖e + J δ‖` on the fold's points. Folds are by
//! pose (k = 5 by default), assigned by a seeded shuffle.
//!
//! Forward selection: at each step every candidate (joint, kind) not yet
//! in the model is scored by the fall of the CV mean held-out error against
//! the current model, paired point by point, and by the standard error of
//! that fall. The best candidate whose fall exceeds its standard error (two
//! for `harmonic2`) joins, unless a coefficient of it would correlate above
//! 0.95 with another parameter, or is unobservable (its column lies in the
//! span of the others: a lever too small), or its coefficient in the
//! full-data fit is not significant (|c|/σ at most the Bonferroni quantile
//! for the step's candidate coefficients, [`FALSE_ADD_RATE`]); the selection
//! stops when none qualifies. After each accepted term the chain is refitted
//! (nonlinear) with the chosen set and the next step linearises there.
//! Cost: one Jacobian and small dense solves per step, plus one fit of the
//! chain per accepted term, then the final fit of the chosen model.
//!
//! Per-joint `curve` tables and the tracker's drift (with `--drift auto`)
//! are candidates of the same steps ([`super::terms_extra`]: each joint's
//! knot spacing and penalty chosen by the same CV). Such a candidate,
//! the best of a grid, joins only when its fall exceeds twice its
//! standard error, and against a qualifying term only when it beats that
//! term's fall by more than the paired standard error of the difference
//! (the fewer coefficients win a tie); a joint's curve is offered only
//! when it beats the joint's qualifying scale or harmonic, if any, by more
//! than the paired standard error (else the parametric term goes first,
//! and the curve may follow on top of it).

use super::drift::DriftOptions;
use super::refine::Estimate;
use super::terms::{last_motion_signs, Candidate, Selection, TermContext, TermKind, TermSet};
use super::terms_cost::TermFit;
use super::terms_cv::{correlation, cv_errors, folds, linearise, mean, significance, Folds, Linear};
use super::terms_extra::{best_curve, drift_scores, ExtraScore};
use super::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::kin::JointKind;
use crate::tol;

/// Options of the selection.
#[derive(Clone, Debug)]
pub struct AutoOptions {
    pub folds: usize,
    pub seed: u64,
    /// Kinds tried on every joint (harmonics on revolute joints only;
    /// gravity only with a mass table).
    pub kinds: Vec<TermKind>,
    /// A coefficient correlating above this with another parameter is dropped.
    pub max_correlation: f64,
    /// Per-joint `curve` tables are candidates too.
    pub curves: bool,
    /// The user's `--drift`: with its intervals given, every model (the
    /// geometric one too) carries that drift; `--drift auto`: the drift is
    /// a candidate.
    pub drift: Option<DriftOptions>,
    /// The latent joint angles (`--joint-angles latent`): weighed by the
    /// nested cross-validation's outer folds where the file has commanded
    /// columns ([`super::terms_nested`]), forced, or not weighed.
    pub latent: LatentCandidate,
    /// Weigh the tracker's drift as `--drift auto` does where the
    /// measurements have a `time` or `order` column and no `--drift` was
    /// given ([`with_default_drift`]); false: `--drift none`.
    pub weigh_drift: bool,
    /// The drift candidate is [`AutoOptions::weigh_drift`]'s (no `--drift`
    /// given): the summary says so, and a drift not kept is no warning.
    pub drift_by_default: bool,
}

/// Whether `--terms auto` weighs the latent joint angles ([`AutoOptions::latent`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LatentCandidate {
    /// A candidate where the file has commanded columns: kept when its
    /// outer-fold gain exceeds its standard error.
    #[default]
    Weighed,
    /// `--joint-angles latent` given: always in the model (the `commanded`
    /// blends are then no candidates; the outer folds still score it).
    Forced,
    /// Not weighed (a repeatability component asked beside it: both are a
    /// block per pose).
    Off,
}

impl Default for AutoOptions {
    fn default() -> Self {
        AutoOptions {
            folds: 5,
            seed: 1,
            kinds: TermKind::AUTO.to_vec(),
            max_correlation: tol::TERMS_MAX_CORRELATION,
            curves: true,
            drift: None,
            latent: LatentCandidate::Weighed,
            weigh_drift: true,
            drift_by_default: false,
        }
    }
}

/// `--terms auto`'s drift by default: the options with the drift a
/// candidate, as `--drift auto` makes it (a cubic spline in time, the
/// knot intervals and the stiffness chosen by the same cross-validation
/// as every other family), with steps found in the data as candidates too
/// ([`super::drift::step_candidates`], [`AutoOptions::drift_by_default`]), where `--terms auto` runs with [`AutoOptions::weigh_drift`],
/// no `--drift` was given and some pose has a time (a `time` or `order`
/// column: without one the drift's clock would be the rows' order, which a
/// file need not keep). None: the options as they are. Whether a run is
/// long enough is the candidates' own rule: an interval count is weighed
/// only where each of its knot intervals keeps
/// [`super::drift::MIN_POSES_PER_INTERVAL`] poses (`terms_extra::drift_scores`).
pub fn with_default_drift(opts: &super::IdentifyOptions, ds: &Dataset) -> Option<super::IdentifyOptions> {
    let auto = opts.auto_terms.as_ref()?;
    if !auto.weigh_drift || opts.drift.is_some() || !ds.has_readings || !ds.poses.iter().any(|p| p.time.is_some()) {
        return None;
    }
    let mut o = opts.clone();
    o.drift = Some(DriftOptions::default());
    o.auto_terms = Some(AutoOptions { drift_by_default: true, ..auto.clone() });
    Some(o)
}

/// One curve `auto` chose: its joint (0-based), knot spacing (rad or mm),
/// the penalty σ of the fit's rows (`Curve::sigma_d2`: σ_Δ / σ̂) and σ_Δ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoCurve {
    pub joint: usize,
    pub spacing: f64,
    pub sigma_fit: f64,
    pub sigma_d2: f64,
}

/// A model `auto` weighs: the joint-angle terms, the curves and the drift's intervals.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoModel {
    pub set: TermSet,
    pub curves: Vec<AutoCurve>,
    pub drift: Option<usize>,
    /// Steps of the drift the selection found and kept (the default drift's
    /// candidates, [`super::drift::step_candidates`]), sorted by time: breaks of its segments.
    pub steps: Vec<super::drift::DetectedBreak>,
}

impl AutoModel {
    /// The geometric model (with the user's given drift, if any).
    pub fn base(n: usize, opts: &AutoOptions) -> AutoModel {
        AutoModel { set: TermSet::none(n), curves: vec![], drift: opts.drift.as_ref().and_then(|d| d.intervals), steps: vec![] }
    }

    /// Whether it adds nothing to `base`.
    pub fn same_as(&self, base: &AutoModel) -> bool {
        self == base
    }

    /// `--terms` style: `2:harmonic1,1:curve:4deg:30arcsec,drift:8` (`none`;
    /// a drift with steps the selection found: `drift:1+step@203`).
    pub fn describe(&self, kinds: &[JointKind]) -> String {
        let mut parts = Vec::new();
        if !self.set.is_empty() {
            parts.push(self.set.describe());
        }
        for c in &self.curves {
            parts.push(curve_label(c.joint, kinds[c.joint], c.spacing, c.sigma_d2, true));
        }
        if let Some(l) = self.drift {
            parts.push(super::drift::label(l, &self.step_times()));
        }
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join(",")
        }
    }

    /// The times of [`AutoModel::steps`].
    pub fn step_times(&self) -> Vec<f64> {
        self.steps.iter().map(|b| b.time).collect()
    }

    /// What `--terms auto` chose, the result's `terms.model`:
    /// [`AutoModel::describe`] without a drift the user gave (`--drift N`,
    /// `given_drift`: every model carries it, the drift section says so).
    pub fn chosen(&self, kinds: &[JointKind], given_drift: bool) -> String {
        AutoModel { drift: if given_drift { None } else { self.drift }, ..self.clone() }.describe(kinds)
    }
}

/// `J:curve:4deg:30arcsec` (prismatic: mm and µm); without the joint when `joint` is false.
fn curve_label(j: usize, kind: JointKind, spacing: f64, sigma: f64, joint: bool) -> String {
    let body = match kind {
        JointKind::Revolute => format!("curve:{:.3}deg:{:.3}arcsec", spacing.to_degrees(), sigma.to_degrees() * 3600.0),
        JointKind::Prismatic => format!("curve:{:.3}mm:{:.3}um", spacing, sigma * 1e3),
    };
    let body = body.replace(".000", "");
    if joint {
        format!("{}:{body}", j + 1)
    } else {
        body
    }
}

/// The estimate to fit `model` from: the base (geometric) fit `geo` (its
/// joint values the base values, no terms; with a given drift, its drift)
/// with the geometry of `warm`, the model's terms, drift and curves at zero
/// (a drift of `warm`'s size keeps `warm`'s coefficients).
pub fn model_seed(
    ds: &Dataset,
    robot: &Robot,
    geo: &Estimate,
    warm: &Estimate,
    model: &AutoModel,
    drift: Option<&DriftOptions>,
) -> Result<Estimate> {
    let mut s = geo.clone();
    s.lines = warm.lines.clone();
    s.targets = warm.targets.clone();
    s.curve = None;
    s.curve_coefficients.clear();
    if model.set.is_empty() {
        s.terms = None;
        s.coefficients.clear();
    } else {
        s.terms = Some(std::sync::Arc::new(term_fit(robot, ds, &model.set, &geo.thetas).normalised()));
        s.coefficients = vec![0.0; model.set.coefficient_count()];
    }
    match (model.drift, drift) {
        (Some(l), Some(opts)) => {
            let fresh = super::drift::with_drift(&s, ds, &super::drift::with_steps(opts, &model.step_times()), l);
            let same = warm.drift.as_ref().zip(fresh.drift.as_ref()).is_some_and(|(a, b)| a.basis == b.basis);
            s = fresh;
            if same {
                s.drift_coefficients = warm.drift_coefficients.clone();
            }
        }
        _ => {
            s.drift = None;
            s.drift_coefficients.clear();
        }
    }
    if !model.curves.is_empty() {
        let resolved: Vec<super::curve_fit::Resolved> = model.curves.iter().map(|c| (c.joint, c.spacing, c.sigma_fit)).collect();
        let cs = super::curve_fit::curves(robot, ds, &resolved, Some(&model.set))?;
        s = super::curve_fit::with_curves(ds, &s, cs);
    }
    s.refresh_thetas();
    Ok(s)
}

/// Family-wise rate of adding an absent term at one selection step (the
/// reason is at [`tol::FALSE_ADD_RATE`]).
pub use crate::tol::FALSE_ADD_RATE;

/// The standard normal quantile Φ⁻¹(p), p in (0, 1) (bisection on
/// [`normal_tail`], to [`tol::QUANTILE_BISECTION`]).
///
/// ```
/// use axcal::calib::terms_auto::normal_quantile;
/// assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-5);
/// assert!((normal_quantile(1.0 - 0.05 / 48.0) - 3.0781).abs() < 1e-3);
/// ```
pub fn normal_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 1.0 - normal_tail(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < tol::QUANTILE_BISECTION {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The upper tail 1 − Φ(x) of the standard normal (erfc by Numerical
/// Recipes' Chebyshev fit, relative error below 1.2e-7).
pub fn normal_tail(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.26551223
        + t * (1.00002368
            + t * (0.37409196
                + t * (0.09678418
                    + t * (-0.18628806 + t * (0.27886807 + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 {
        0.5 * erfc
    } else {
        1.0 - 0.5 * erfc
    }
}

/// Whether the data give joint `j` (0-based) commanded values that differ
/// from its readings somewhere (else the blend has no column).
pub fn commanded_differs(ds: &Dataset, j: usize) -> bool {
    ds.poses.iter().enumerate().any(|(pi, p)| match (ds.commanded_of(pi), &p.q) {
        (Some(c), Some(q)) => (c[j] - q[j]).abs() > tol::TERM_PHI_ZERO,
        _ => false,
    })
}

/// The per-pose data the fit of `set` needs (base values `base`, readings, φ).
pub fn term_fit(robot: &Robot, ds: &Dataset, set: &TermSet, base: &[Vec<f64>]) -> TermFit {
    let ctx = TermContext::of(robot);
    let dirs = last_motion_signs(ds);
    let phi = ds
        .poses
        .iter()
        .zip(&dirs)
        .enumerate()
        .map(|(pi, (p, d))| p.q.as_ref().map(|q| ctx.phi(set, q, d, ds.commanded_of(pi))).unwrap_or_default().into())
        .collect();
    TermFit { set: set.clone(), base: base.to_vec(), phi, scale: vec![1.0; set.coefficient_count()] }
}

/// The chain fitted with a model: its estimate and outliers (see [`select`]).
pub type Refit<'a> = dyn Fn(&AutoModel) -> Result<(Estimate, Vec<(usize, usize)>)> + 'a;

/// Paired fall of the mean from `before` to `after` (per point), and its standard error.
fn paired(before: &[f64], after: &[f64]) -> (f64, f64) {
    let d: Vec<f64> = before.iter().zip(after).map(|(a, b)| a - b).collect();
    let g = mean(&d);
    let var = d.iter().map(|x| (x - g).powi(2)).sum::<f64>() / (d.len().max(2) - 1) as f64;
    (g, (var / d.len().max(1) as f64).sqrt())
}

/// What a step can add.
#[derive(Clone, Debug)]
enum Pick {
    Term(usize),
    Curve(usize, ExtraScore),
    Drift(ExtraScore, Vec<super::drift::DetectedBreak>),
}

/// Chooses the model (module doc) from the base fit `est` (the geometric
/// model, with the user's given drift) with its outliers; returns the
/// chosen model, the record of the selection and the chosen model's fit
/// (the base fit when nothing was added). `refit(model)` is the
/// nonlinear fit of the chain with `model` (its estimate and outliers):
/// after each accepted candidate the selection relinearises there, because
/// one Gauss–Newton step from the geometric fit leaves the error of a model
/// with large terms far above the noise (0.075 vs 0.016 mm in simulation),
/// and the nonlinearity left over then passes for further terms.
pub fn select(
    ds: &Dataset,
    robot: &Robot,
    est: &Estimate,
    outliers: &[(usize, usize)],
    opts: &AutoOptions,
    refit: &Refit,
) -> Result<(AutoModel, Selection, Estimate)> {
    let n = robot.joints.len();
    if opts.folds < 2 {
        return Err(Error::Options(format!("--terms auto needs at least 2 folds for cross-validation, not {}", opts.folds)));
    }
    if ds.poses.len() < 2 * opts.folds {
        // what the data lack, not the option: named at the data's header (campaign seed 18)
        return Err(Error::input(
            &ds.source,
            Some(ds.header_line.max(1)),
            format!(
                "{} poses: --terms auto needs at least {} poses for {}-fold cross-validation (measure more poses, or give fewer --cv-folds)",
                ds.poses.len(),
                2 * opts.folds,
                opts.folds
            ),
        ));
    }
    let has_masses = !robot.masses.is_empty() && robot.nominal.is_some();
    let moved = last_motion_signs(ds);
    let mut candidates: Vec<(usize, TermKind)> = Vec::new();
    let mut kinds = opts.kinds.clone();
    // the robot file's named cross terms are candidates too
    for (j, v) in robot.terms.per_joint.iter().enumerate() {
        for t in v {
            if !kinds.contains(t) || matches!(t, TermKind::GravityOf(_)) {
                candidates.push((j, *t));
            }
        }
    }
    kinds.retain(|k| !matches!(k, TermKind::GravityOf(_)));
    for j in 0..n {
        for &k in &kinds {
            let ok = match k {
                TermKind::Harmonic1 | TermKind::Harmonic2 => k.applies_to(robot.joints[j]),
                TermKind::Gravity | TermKind::GravityOf(_) => has_masses,
                TermKind::Direction => moved.iter().any(|d| d[j] != 0.0),
                TermKind::Scale => true,
                TermKind::Commanded => commanded_differs(ds, j),
            };
            if ok && !candidates.contains(&(j, k)) {
                candidates.push((j, k));
            }
        }
    }
    candidates.retain(|(_, k)| !k.needs_masses() || has_masses);
    // the latent angles replace the blends
    if opts.latent == LatentCandidate::Forced {
        candidates.retain(|(_, k)| *k != TermKind::Commanded);
    }
    let poses = ds.poses.iter().filter(|p| p.q.is_some() && p.points.iter().any(Option::is_some)).count();
    let drift_candidate = opts.drift.as_ref().filter(|d| d.intervals.is_none() && ds.has_readings);
    let mut sel = Selection { folds: opts.folds, seed: opts.seed, path: vec![], candidates: vec![], nested: None };
    let mut model = AutoModel::base(n, opts);
    let mut at = (est.clone(), outliers.to_vec());
    let mut left: Vec<usize> = (0..candidates.len()).collect();
    for step in 1.. {
        // linearise at the fit of the current model: the chosen groups' columns correct their fitted coefficients
        let lin = linearise(ds, robot, &at.0, &at.1, &candidates);
        let f = folds(&lin, ds, opts.folds, opts.seed);
        let mut cols: Vec<usize> = (0..lin.geometry).collect();
        for g in lin.groups.iter().filter(|g| model.set.of(g.0).contains(&g.1)) {
            cols.extend((0..g.3).map(|k| lin.geometry + g.2 + k));
        }
        let current = cv_errors(&lin, &f, &cols).ok_or_else(|| Error::Degenerate("the current model is singular on a fold".into()))?;
        sel.path.push((if step == 1 { "geometric".into() } else { model.describe(&robot.joints) }, mean(&current)));
        // a curved joint's reading-only terms would repeat its table
        left.retain(|&g| {
            let (j, k, _, _) = lin.groups[g];
            !(model.curves.iter().any(|c| c.joint == j) && k.reading_only())
        });
        let first_row = sel.candidates.len();
        let qualifying = step_of(&lin, &f, &cols, &current, &left, step, opts, &mut sel)?;
        let dense = qualifying.iter().max_by(|a, b| a.1.total_cmp(&b.1)).cloned();
        // the whitened residual σ of the current fit: the curves' penalty grid is relative to it
        let rss: f64 = lin.ew.iter().map(|e| e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sum();
        let sigma_hat = (rss / (3 * lin.ew.len()).saturating_sub(cols.len()).max(1) as f64).sqrt();
        let mut extra: Option<(Pick, f64, Vec<f64>)> = None;
        let mut offer = |pick: Pick, score: &ExtraScore, sel: &mut Selection, joint: usize, label: String| {
            let (gain, se) = paired(&current, &score.errors);
            let ok = gain.partial_cmp(&(2.0 * se)) == Some(std::cmp::Ordering::Greater);
            let verdict = if ok {
                "qualifies".to_string()
            } else {
                format!("CV error falls {gain:.4} mm, not more than 2× its standard error {se:.4} mm (the best of its grid)")
            };
            sel.candidates.push(Candidate { step, joint, kind: None, label, cv_error: score.cv, gain, gain_se: se, verdict });
            if ok && extra.as_ref().is_none_or(|e| gain > e.1) {
                extra = Some((pick, gain, score.errors.clone()));
            }
        };
        if opts.curves && ds.has_readings {
            use rayon::prelude::*;
            let joints: Vec<usize> = (0..n).filter(|&j| !model.curves.iter().any(|c| c.joint == j)).collect();
            let scores: Vec<(usize, Option<ExtraScore>)> = joints
                .par_iter()
                .map(|&j| {
                    let hold_linear = model.set.of(j).contains(&TermKind::Scale);
                    (j, best_curve(&lin, &f, &cols, ds, robot.joints[j], j, hold_linear, sigma_hat, poses))
                })
                .collect();
            for (j, sc) in scores {
                let Some(sc) = sc else { continue };
                let label = curve_label(j, robot.joints[j], sc.spacing, sc.sigma_d2, false);
                // a parametric term of the joint that qualifies goes first unless the table beats it by more than the paired SE
                let rival = qualifying
                    .iter()
                    .filter(|q| lin.groups[q.0].0 == j && lin.groups[q.0].1.reading_only())
                    .max_by(|a, b| a.1.total_cmp(&b.1));
                if let Some(r) = rival {
                    let (d, se) = paired(&r.2, &sc.errors);
                    if d.partial_cmp(&se) != Some(std::cmp::Ordering::Greater) {
                        let (gain, gse) = paired(&current, &sc.errors);
                        let verdict = format!(
                            "beats joint {}'s {} by {d:.4} mm, not more than the paired standard error {se:.4} mm (the term goes first)",
                            j + 1,
                            lin.groups[r.0].1.name()
                        );
                        sel.candidates.push(Candidate { step, joint: j, kind: None, label, cv_error: sc.cv, gain, gain_se: gse, verdict });
                        continue;
                    }
                }
                offer(Pick::Curve(j, sc.clone()), &sc, &mut sel, j, label);
            }
        }
        // the smooth drift's pick at this step (a step must beat it)
        let mut smooth: Option<(usize, Vec<f64>)> = None;
        if let (Some(d), None) = (drift_candidate, model.drift) {
            let scores = drift_scores(&lin, &f, &cols, ds, d);
            // the fewest intervals within one standard error of the best
            if let Some(best) = scores.iter().min_by(|a, b| a.cv.total_cmp(&b.cv)) {
                let se = paired(&current, &best.errors).1;
                let pick = scores.iter().find(|s| s.cv <= best.cv + se).unwrap_or(best);
                smooth = Some((pick.intervals, pick.errors.clone()));
                for s in &scores {
                    if s.intervals == pick.intervals {
                        offer(Pick::Drift(s.clone(), vec![]), s, &mut sel, 0, format!("drift:{}", s.intervals));
                    } else {
                        let (gain, gse) = paired(&current, &s.errors);
                        let verdict =
                            format!("not the fewest intervals within one standard error of the best ({} intervals)", pick.intervals);
                        sel.candidates.push(Candidate {
                            step,
                            joint: 0,
                            kind: None,
                            label: format!("drift:{}", s.intervals),
                            cv_error: s.cv,
                            gain,
                            gain_se: gse,
                            verdict,
                        });
                    }
                }
            }
        }
        // steps of the default drift found in the data (binary segmentation, one per step)
        let steps_open = model.steps.len() < super::drift::MAX_DETECTED_BREAKS && opts.drift_by_default;
        if let Some(c) =
            drift_candidate.filter(|_| steps_open).and_then(|d| super::drift::step_candidates(&lin, &f, &cols, ds, d, &model.step_times()))
        {
            let mut steps = model.steps.clone();
            steps.push(c.found.clone());
            steps.sort_by(|a, b| a.time.total_cmp(&b.time));
            let times: Vec<f64> = steps.iter().map(|b| b.time).collect();
            let best = c.scores.iter().min_by(|a, b| a.cv.total_cmp(&b.cv)).expect("a step candidate");
            let se = paired(&current, &best.errors).1;
            let pick = c.scores.iter().find(|s| s.cv <= best.cv + se).unwrap_or(best);
            for s in &c.scores {
                let label = super::drift::label(s.intervals, &times);
                let (gain, gse) = paired(&current, &s.errors);
                let row = |verdict: String| Candidate {
                    step,
                    joint: 0,
                    kind: None,
                    label: label.clone(),
                    cv_error: s.cv,
                    gain,
                    gain_se: gse,
                    verdict,
                };
                if s.intervals != pick.intervals {
                    sel.candidates.push(row(format!(
                        "not the fewest intervals within one standard error of the best ({} intervals)",
                        pick.intervals
                    )));
                    continue;
                }
                // beside the smooth drift of this step: only if it beats it by more than the paired standard error
                if let Some((l, e)) = &smooth {
                    let (d, dse) = paired(e, &s.errors);
                    if d.partial_cmp(&dse) != Some(std::cmp::Ordering::Greater) {
                        sel.candidates.push(row(format!(
                            "beats drift:{l} by {d:.4} mm, not more than the paired standard error {dse:.4} mm (the step at time {} is not needed)",
                            c.found.time
                        )));
                        continue;
                    }
                }
                offer(Pick::Drift(s.clone(), steps.clone()), s, &mut sel, 0, label);
            }
        }
        // a curve or drift against a qualifying term: it must beat it by more than the paired standard error
        let pick = match (dense, extra) {
            (None, None) => break,
            (Some((g, _, _)), None) => Pick::Term(g),
            (None, Some((x, _, _))) => x,
            (Some((g, _, de)), Some((x, _, xe))) => {
                let (d, se) = paired(&de, &xe);
                if d.partial_cmp(&se) == Some(std::cmp::Ordering::Greater) {
                    x
                } else {
                    Pick::Term(g)
                }
            }
        };
        let mark = |sel: &mut Selection, joint: usize, kind: Option<TermKind>, label: Option<&str>| {
            for c in
                sel.candidates[first_row..].iter_mut().filter(|c| c.joint == joint && c.kind == kind && label.is_none_or(|l| c.label == l))
            {
                c.verdict = "added".into();
            }
        };
        match pick {
            Pick::Term(g) => {
                let (j, kind, _, _) = lin.groups[g];
                mark(&mut sel, j, Some(kind), None);
                model.set.insert(j, kind);
                left.retain(|&x| x != g);
            }
            Pick::Curve(j, sc) => {
                mark(&mut sel, j, None, Some(&curve_label(j, robot.joints[j], sc.spacing, sc.sigma_d2, false)));
                model.curves.push(AutoCurve { joint: j, spacing: sc.spacing, sigma_fit: sc.sigma_fit, sigma_d2: sc.sigma_d2 });
                model.curves.sort_by_key(|c| c.joint);
            }
            Pick::Drift(sc, steps) => {
                let times: Vec<f64> = steps.iter().map(|b| b.time).collect();
                mark(&mut sel, 0, None, Some(&super::drift::label(sc.intervals, &times)));
                model.drift = Some(sc.intervals);
                if !steps.is_empty() {
                    model.steps = steps;
                }
            }
        }
        at = refit(&model)?;
    }
    Ok((model, sel, at.0))
}

/// One forward step over the terms: scores every candidate group in `left`
/// (indices into `lin.groups`) against the model `cols` with held-out
/// errors `current`, records them in `sel`, and returns the qualifying
/// ones (group, fall, its held-out errors).
#[allow(clippy::too_many_arguments)]
fn step_of(
    lin: &Linear,
    f: &Folds,
    cols: &[usize],
    current: &[f64],
    left: &[usize],
    step: usize,
    opts: &AutoOptions,
    sel: &mut Selection,
) -> Result<Vec<(usize, f64, Vec<f64>)>> {
    let name_of = |c: usize| -> String {
        if c < lin.geometry {
            return "the geometry".into();
        }
        lin.groups
            .iter()
            .find(|g| c >= lin.geometry + g.2 && c < lin.geometry + g.2 + g.3)
            .map_or("?".into(), |g| format!("joint {} {}", g.0 + 1, g.1.name()))
    };
    let mut qualifying: Vec<(usize, f64, Vec<f64>)> = Vec::new();
    let m: usize = left.iter().map(|&g| lin.groups[g].3).sum();
    let z_need = normal_quantile(1.0 - FALSE_ADD_RATE / (2.0 * m.max(1) as f64));
    for &g in left.iter() {
        let (j, kind, c0, w) = lin.groups[g];
        let new: Vec<usize> = (0..w).map(|k| lin.geometry + c0 + k).collect();
        let mut trial = cols.to_vec();
        trial.extend(&new);
        let (corr, free, with) = correlation(f, &trial, &new);
        let errs = cv_errors(lin, f, &trial);
        let (cv, gain, se) = match &errs {
            Some(e) => {
                let (g, se) = paired(current, e);
                (mean(e), g, se)
            }
            None => (f64::NAN, f64::NAN, f64::NAN),
        };
        let need = kind.auto_gain_se();
        let verdict = if errs.is_none() || free < tol::TERM_UNOBSERVABLE {
            "unobservable (its lever is too small: the data cannot tell it from the geometry)".to_string()
        } else if corr > opts.max_correlation {
            format!("correlated {corr:.3} with {}", name_of(with))
        } else if gain.partial_cmp(&(need * se)) != Some(std::cmp::Ordering::Greater) {
            format!("CV error falls {gain:.4} mm, not more than {need}× its standard error {se:.4} mm")
        } else {
            let z = significance(lin, f, &trial, &new);
            if z > z_need {
                "qualifies".to_string()
            } else {
                format!("coefficient not significant: |c|/σ = {z:.2}, not above {z_need:.2} (Bonferroni over {m} coefficients)")
            }
        };
        if verdict == "qualifies" {
            qualifying.push((g, gain, errs.clone().unwrap_or_default()));
        }
        sel.candidates.push(Candidate { step, joint: j, kind: Some(kind), label: kind.name(), cv_error: cv, gain, gain_se: se, verdict });
    }
    Ok(qualifying)
}
