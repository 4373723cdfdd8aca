//! `identify --method chain --terms auto`: the selection's branch of the
//! chain fit ([`super::method_chain`]). Steps of the drift first (with
//! `--drift-breaks auto`), the geometric fit, the forward selection
//! ([`super::terms_auto::select`]), the latent joint angles fitted on all
//! the data where the procedure weighs them, the nested cross-validation
//! ([`super::terms_nested`]) that scores the whole procedure and decides
//! between the selection's model, its latent variant and the geometric
//! model; the seed of the final fit from the model returned.

use super::drift::DetectedBreak;
use super::latent::LatentFit;
use super::refine::{refine, Estimate, RefineOptions, Scope};
use super::terms::{Selection, TermSet};
use super::terms_auto::{AutoModel, AutoOptions};
use super::SolverStage;
use super::{Dataset, IdentifyOptions, Robot};
use crate::error::{Error, Result};
use std::sync::Arc;

/// What `--terms auto` returned to the chain fit.
pub(super) struct AutoChoice {
    /// The final fit's seed: the model returned, from its fit in the selection.
    pub seed: Estimate,
    /// The terms of the model returned (None: no term).
    pub set: Option<TermSet>,
    /// The selection's record, the nested cross-validation's figure in it.
    pub selection: Selection,
    /// The model returned (terms, curves, drift).
    pub model: AutoModel,
    /// The steps `--drift-breaks auto` found (in the model's drift).
    pub detected: Vec<DetectedBreak>,
    /// The latent joint angles were chosen (not asked by `--joint-angles latent`).
    pub latent: bool,
    /// The latent model's σs fitted on all the data (the final fit's rounds start there).
    pub latent_start: Option<Arc<LatentFit>>,
}

/// `--terms auto` (`auto`, the options' selection) on the chain seeded by
/// `seed` (module doc); the solver stages and warnings are appended in
/// the order the fits run.
#[allow(clippy::too_many_arguments)]
pub(super) fn choose(
    robot: &Robot,
    ds: &Dataset,
    opts: &IdentifyOptions,
    auto: &AutoOptions,
    seed: &Estimate,
    ropts: &RefineOptions,
    stages: &mut Vec<SolverStage>,
    warnings: &mut Vec<String>,
) -> Result<AutoChoice> {
    let n = robot.joints.len();
    let mut detected = Vec::new();
    // --terms auto chose the latent angles (the nested CV's outer folds)
    let mut auto_latent = false;
    if opts.drift.is_some() && !ds.has_readings {
        return Err(Error::Options("--drift needs joint readings (q1..qN): without them each pose's joint value is free".into()));
    }
    let mut drift = opts.drift.clone();
    if let (true, Some(d)) = (opts.drift_detect, drift.as_mut()) {
        // Steps first, at the geometric fit with the smooth drift (the
        // given intervals, one under `auto`): the selection then weighs
        // every model, and every drift candidate, with them known. A
        // step is a jump in time; the terms are functions of the angles:
        // where a run visits the angles in no order of time, leaving
        // them out widens the scan's σ̂ (fewer steps found). A program
        // that moves a joint steadily with time could make a term's
        // error look like a step; the scan's 1 % false-alarm rate does
        // not cover that case.
        detected = super::drift::detect_breaks(ds, robot, seed, d, ropts, d.intervals.unwrap_or(1))?;
        d.breaks.extend(detected.iter().map(|b| b.time));
        d.breaks.sort_by(f64::total_cmp);
        super::method_chain::break_warnings(&detected, warnings);
    }
    use super::terms_auto::LatentCandidate;
    // the latent angles: asked (then always in the model), or weighed by the nested CV; never beside a repeatability component
    let latent = if opts.refine.variance.as_ref().is_some_and(|v| v.has(super::variance::Component::Repeatability)) {
        LatentCandidate::Off
    } else if opts.latent {
        LatentCandidate::Forced
    } else {
        auto.latent
    };
    let auto = super::terms_auto::AutoOptions { drift, latent, ..auto.clone() };
    let base = super::terms_auto::AutoModel::base(n, &auto);
    // The geometric fit first (with a given drift): the selection
    // linearises at it, and the final fit starts from it.
    let start = super::terms_auto::model_seed(ds, robot, seed, seed, &base, auto.drift.as_ref())?;
    let geo = refine(ds, robot, &start, Scope::Chain, &RefineOptions { covariance: false, ..ropts.clone() })?;
    let k = geo.summaries.len();
    for (i, sum) in geo.summaries.iter().enumerate() {
        stages.push(SolverStage::from_summary(format!("chain LM, geometric (for --terms auto) {}/{k}", i + 1), sum));
    }
    // the chain refitted with a candidate model, from the geometric fit (the selection relinearises there)
    let refits = std::cell::RefCell::new(Vec::new());
    let refit = |m: &super::terms_auto::AutoModel| -> Result<(Estimate, Vec<(usize, usize)>)> {
        let s = super::terms_auto::model_seed(ds, robot, &geo.estimate, &geo.estimate, m, auto.drift.as_ref())?;
        let r = refine(ds, robot, &s, Scope::Chain, &RefineOptions { covariance: false, ..ropts.clone() })?;
        let k = r.summaries.len();
        for (i, sum) in r.summaries.iter().enumerate() {
            let name = format!("chain LM, --terms auto step with {} {}/{k}", m.describe(&robot.joints), i + 1);
            refits.borrow_mut().push(SolverStage::from_summary(name, sum));
        }
        Ok((r.estimate, r.outliers))
    };
    let (mut chosen, mut sel, mut warm) = super::terms_auto::select(ds, robot, &geo.estimate, &geo.outliers, &auto, &refit)?;
    stages.extend(refits.into_inner());
    // the honest figure: the whole selection scored on poses it never saw
    // the latent model beside the selection on all the data first: its σs start the folds' and the final fit's rounds
    let weighs = super::terms_nested::weighs_latent(ds, robot, &auto) && super::terms_nested::latent_beside(&chosen, &auto);
    let full = if weighs {
        // (a start from the selection's blends, σ_q² = w ms(c − q), σ_c² = (1 − w) ms, was tried: 60 rounds against 31 on 2,800 poses, a σ started near zero crawls)
        match super::terms_nested::fit_latent(ds, robot, &geo.estimate, &warm, &chosen, ropts, &auto, None) {
            Ok(e) => e.latent,
            Err(e) if opts.latent => return Err(e),
            Err(e) => {
                warnings.push(format!("--terms auto: the latent joint angles were not weighed: their fit on all the poses failed ({e})"));
                None
            }
        }
    } else {
        None
    };
    let latent_start = full.clone();
    // the full data's procedure weighs the latent model only beside a chosen blend: the
    // outer folds then score that procedure, else the latent model is not a candidate (review)
    let nested = if !weighs || full.is_none() {
        let no = super::terms_auto::AutoOptions { latent: LatentCandidate::Off, ..auto.clone() };
        super::terms_nested::nested_cv(ds, robot, &geo.estimate, ropts, &no, None)?
    } else {
        super::terms_nested::nested_cv(ds, robot, &geo.estimate, ropts, &auto, full.as_deref())?
    };
    if let Some(why) = &nested.latent_skipped {
        warnings.push(format!("--terms auto: the latent joint angles were not weighed: their fit failed in an outer fold ({why})"));
    }
    if let Some(l) = nested.latent.as_ref().filter(|l| l.chosen) {
        if !l.forced {
            warnings.push(format!(
                "--terms auto: the latent joint angles (each pose's angle between its reading and its command, as --joint-angles latent) predict held-out poses better by {:.4} mm (nested cross-validation, standard error {:.4} mm): kept, the commanded blends replaced by them",
                l.gain, l.gain_se
            ));
            auto_latent = true;
        }
        // the outer folds scored the selection's model with the latent angles: it is returned so, whatever the geometric model's score
        chosen = super::terms_nested::without_blends(&chosen);
    } else if nested.kept_geometric && !chosen.same_as(&base) {
        warnings.push(format!(
            "--terms auto: the model chosen ({}) gains {:.4} mm over the geometric model in nested cross-validation, not more than its standard error {:.4} mm: the geometric model is kept",
            chosen.describe(&robot.joints),
            nested.gain,
            nested.gain_se
        ));
        chosen = base.clone();
        warm = geo.estimate.clone();
    }
    // (a drift weighed by default and not kept is said in the summary, not warned)
    if auto.drift.as_ref().is_some_and(|d| d.intervals.is_none()) && chosen.drift.is_none() && !auto.drift_by_default {
        warnings.push("--drift auto with --terms auto: the selection kept the model without drift (no interval count predicted held-out poses better by more than twice its standard error)".into());
        if !detected.is_empty() {
            warnings.push(format!(
                "--drift-breaks auto with --terms auto: the {} step(s) found above are not in the model (it has no drift to carry them); to fit them, give --drift N with the terms",
                detected.len()
            ));
        }
    }
    sel.nested = Some(nested);
    // the steps the selection kept, sized by the chosen model's fit (each a segment's start)
    if let (Some(d), false) = (warm.drift.as_ref().filter(|_| chosen.drift.is_some()), chosen.steps.is_empty()) {
        let sizes = super::drift::step_sizes(&d.basis, &warm.drift_coefficients, &chosen.step_times());
        for (b, size) in chosen.steps.iter_mut().zip(sizes) {
            if let Some((t, r)) = size {
                (b.translation, b.rotation) = (t, r);
            }
        }
    }
    detected.extend(chosen.steps.iter().cloned());
    detected.sort_by(|a, b| a.time.total_cmp(&b.time));
    Ok(AutoChoice {
        seed: super::terms_auto::model_seed(ds, robot, &geo.estimate, &warm, &chosen, auto.drift.as_ref())?,
        set: (!chosen.set.is_empty()).then(|| chosen.set.clone()),
        selection: sel,
        model: chosen,
        detected,
        latent: auto_latent,
        latent_start,
    })
}
