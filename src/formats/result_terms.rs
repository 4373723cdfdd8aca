//! The `terms` section of the result file (docs/formats.md "Joint-angle
//! terms"): the fitted set, each coefficient with its 1σ, the q-only
//! correction curves with their 1σ band, and `--terms auto`'s record.

use crate::calib::{FittedTerms, TermSet};
use crate::kin::JointKind;
use serde::{Deserialize, Serialize};

/// One coefficient, in file units: the joint's correction (degrees for R,
/// length_unit for P) per unit of φ, where φ is q in radians or mm
/// (`scale`: dimensionless), sin/cos (`harmonic*`), N·m or N (`gravity*`),
/// ±1 (`direction`): [`TermKind::coefficient_unit`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoefficientOut {
    pub joint: usize,
    pub term: String,
    pub name: String,
    pub value: f64,
    pub std: Option<f64>,
    pub unit: String,
}

/// A joint's correction from its q-only terms (scale, harmonics) over the
/// range of the calibration readings, with 1σ.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CurveOut {
    pub joint: usize,
    /// Reading grid (degrees for R, length_unit for P).
    pub q: Vec<f64>,
    /// Correction θ − q at each q (degrees for R, length_unit for P).
    pub correction: Vec<f64>,
    pub std: Vec<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PathOut {
    pub model: String,
    pub cv_mean: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CandidateOut {
    pub step: usize,
    pub joint: usize,
    pub term: String,
    pub cv_mean: f64,
    pub gain: f64,
    pub gain_se: f64,
    pub verdict: String,
}

/// The nested cross-validation's expected held-out errors (length_unit;
/// docs/formats.md "Joint-angle terms").
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NestedOut {
    pub folds: usize,
    pub points: usize,
    pub auto_mean: f64,
    pub auto_se: f64,
    pub geometric_mean: f64,
    pub geometric_se: f64,
    pub gain: f64,
    pub gain_se: f64,
    pub kept_geometric: bool,
    /// The set each outer fold chose.
    pub fold_models: Vec<String>,
    /// The expected held-out mean point error of the model returned (geometric when kept, the latent model's when chosen).
    pub expected: f64,
    pub expected_se: f64,
    /// The latent joint angles on top of each fold's selection, where the file has commanded columns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latent: Option<LatentCvOut>,
}

/// The latent model's outer-fold score (length_unit; docs/formats.md "Joint-angle terms").
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LatentCvOut {
    pub mean: f64,
    pub se: f64,
    /// The model otherwise returned minus the latent model, paired, and its standard error.
    pub gain: f64,
    pub gain_se: f64,
    /// The geometric model minus the latent model, paired, and its standard error.
    pub over_geometric: f64,
    pub over_geometric_se: f64,
    pub chosen: bool,
    pub forced: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SelectionOut {
    pub folds: usize,
    pub seed: u64,
    /// CV mean held-out point error (length_unit) of the geometric model and of each accepted step.
    pub path: Vec<PathOut>,
    pub candidates: Vec<CandidateOut>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nested: Option<NestedOut>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TermsOut {
    /// "robot file", "list" or "auto".
    pub source: String,
    /// The set, as `--terms` takes it (`none` when auto chose nothing).
    pub model: String,
    pub coefficients: Vec<CoefficientOut>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub curves: Vec<CurveOut>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<SelectionOut>,
}

/// The section for a calibration's fitted terms; `joint_range` gives each
/// joint's (min, max) physical reading (internal units) for the curves.
pub fn terms_out(t: &FittedTerms, kinds: &[JointKind], mm_per_unit: f64, joint_range: &[(f64, f64)]) -> TermsOut {
    let layout = t.layout();
    let coefficients = layout
        .iter()
        .enumerate()
        .map(|(i, (j, kind, k))| {
            let (f, unit) = kind.coefficient_unit(*j, kinds, mm_per_unit);
            CoefficientOut {
                joint: j + 1,
                term: kind.name(),
                name: kind.coefficient_name(*k),
                value: t.coefficients[i] * f,
                std: t.std.get(i).copied().flatten().map(|s| s * f),
                unit,
            }
        })
        .collect();
    let mut curves = Vec::new();
    for (j, jk) in kinds.iter().enumerate() {
        let idx: Vec<usize> = (0..layout.len()).filter(|&i| layout[i].0 == j && layout[i].1.reading_only()).collect();
        let Some(&(lo, hi)) = joint_range.get(j) else { continue };
        if idx.is_empty() || hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        let (qf, cf) = match jk {
            JointKind::Revolute => (180.0 / std::f64::consts::PI, 180.0 / std::f64::consts::PI),
            JointKind::Prismatic => (1.0 / mm_per_unit, 1.0 / mm_per_unit),
        };
        let (mut q, mut correction, mut std) = (vec![], vec![], vec![]);
        for s in 0..=50 {
            let x = lo + (hi - lo) * s as f64 / 50.0;
            // reading-only terms: φ needs neither torques nor a motion sign
            let g: Vec<f64> = idx.iter().map(|&i| layout[i].1.phi(layout[i].2, j, x, &[], 0.0, None)).collect();
            let c: f64 = idx.iter().zip(&g).map(|(&i, gi)| t.coefficients[i] * gi).sum();
            let var = t.covariance.as_ref().map_or(0.0, |cov| {
                idx.iter().zip(&g).map(|(&a, ga)| idx.iter().zip(&g).map(|(&b, gb)| ga * cov[(a, b)] * gb).sum::<f64>()).sum::<f64>()
            });
            q.push(x * qf);
            correction.push(c * cf);
            std.push(var.max(0.0).sqrt() * cf);
        }
        curves.push(CurveOut { joint: j + 1, q, correction, std });
    }
    let selection = t.selection.as_ref().map(|s| SelectionOut {
        folds: s.folds,
        seed: s.seed,
        path: s.path.iter().map(|(m, e)| PathOut { model: m.clone(), cv_mean: e / mm_per_unit }).collect(),
        candidates: s
            .candidates
            .iter()
            .map(|c| CandidateOut {
                step: c.step,
                // the drift belongs to no joint: 0
                joint: if c.label.starts_with("drift") { 0 } else { c.joint + 1 },
                term: c.label.clone(),
                cv_mean: c.cv_error / mm_per_unit,
                gain: c.gain / mm_per_unit,
                gain_se: c.gain_se / mm_per_unit,
                verdict: c.verdict.clone(),
            })
            .collect(),
        nested: s.nested.as_ref().map(|n| {
            let (expected, expected_se) = n.expected();
            NestedOut {
                folds: n.folds,
                points: n.points,
                auto_mean: n.auto_mean / mm_per_unit,
                auto_se: n.auto_se / mm_per_unit,
                geometric_mean: n.geometric_mean / mm_per_unit,
                geometric_se: n.geometric_se / mm_per_unit,
                gain: n.gain / mm_per_unit,
                gain_se: n.gain_se / mm_per_unit,
                kept_geometric: n.kept_geometric,
                fold_models: n.fold_models.clone(),
                expected: expected / mm_per_unit,
                expected_se: expected_se / mm_per_unit,
                latent: n.latent.as_ref().map(|l| LatentCvOut {
                    mean: l.mean / mm_per_unit,
                    se: l.se / mm_per_unit,
                    gain: l.gain / mm_per_unit,
                    gain_se: l.gain_se / mm_per_unit,
                    over_geometric: l.over_geometric / mm_per_unit,
                    over_geometric_se: l.over_geometric_se / mm_per_unit,
                    chosen: l.chosen,
                    forced: l.forced,
                }),
            }
        }),
    });
    TermsOut { source: t.source.clone(), model: t.label(), coefficients, curves, selection }
}

/// A `terms.model` label's pieces: its terms (as `--terms` takes them,
/// `none`), its `J:curve:…` tables (1-based joint, the item) and its
/// `drift:N` intervals (`--terms auto` names what it chose: docs/formats.md
/// "Joint-angle terms").
pub type ModelParts = (String, Vec<(usize, String)>, Option<usize>);

/// A `terms.model` label split ([`ModelParts`]).
pub fn model_parts(model: &str) -> Result<ModelParts, String> {
    let (mut terms, mut curves, mut drift) = (Vec::new(), Vec::new(), None);
    for item in model.split(',').map(str::trim).filter(|x| !x.is_empty() && *x != "none") {
        if item.starts_with("drift:") {
            // drift:N, or drift:N+step@T… with the steps --terms auto found (each a segment's start)
            match crate::calib::drift::parse_label(item) {
                Some((l, _)) if drift.is_none() => drift = Some(l),
                _ => {
                    return Err(format!(
                        "terms: model item '{}': a drift is drift:N (N ≥ 1 knot intervals, then +step@T per step found, increasing), once",
                        crate::error::cut(item, 40)
                    ))
                }
            }
        } else if let Some((j, _)) = item.split_once(':').filter(|(_, r)| r.trim_start().starts_with("curve")) {
            match j.trim().parse::<usize>() {
                Ok(j) if j >= 1 && !curves.iter().any(|c: &(usize, String)| c.0 == j) => curves.push((j, item.to_string())),
                _ => return Err(format!("terms: model item '{}': a table is J:curve:…, each joint once", crate::error::cut(item, 40))),
            }
        } else {
            terms.push(item);
        }
    }
    Ok((if terms.is_empty() { "none".into() } else { terms.join(",") }, curves, drift))
}

/// The set and internal coefficients of a result file's section (for
/// `verify` and `compensate`).
pub fn terms_in(t: &TermsOut, kinds: &[JointKind], mm_per_unit: f64) -> Result<(TermSet, Vec<f64>), String> {
    // the tables and drift the label names are in their own sections (read.rs checks they are there)
    let (terms, _, _) = model_parts(&t.model)?;
    let set = if terms == "none" { TermSet::none(kinds.len()) } else { TermSet::parse(&terms, kinds)? };
    let layout = crate::calib::terms::layout(&set);
    if layout.len() != t.coefficients.len() {
        return Err(format!("terms: model '{}' has {} coefficients, the file lists {}", t.model, layout.len(), t.coefficients.len()));
    }
    let mut c = Vec::with_capacity(layout.len());
    for ((j, kind, _), out) in layout.iter().zip(&t.coefficients) {
        if out.joint != j + 1 || out.term != kind.name() || !out.value.is_finite() {
            return Err(format!("terms: coefficient '{}' of joint {} does not match the model '{}'", out.name, out.joint, t.model));
        }
        c.push(out.value / kind.coefficient_unit(*j, kinds, mm_per_unit).0);
    }
    Ok((set, c))
}
