//! Turning a fit's covariance into the numbers a result reports: axis
//! direction / position 1σ at the reported point, target 1σ, DH 1σ by
//! linear propagation, and identifiability (docs/theory.md §5.4).

use super::params::{axis_manifold, Family};
use super::refine::Refined;
use super::{AxisStd, DhStd, Identifiability};
use crate::geom::{tangent_basis, AxisLine, Motion, Vec3};
use crate::kin::{dh_from_chain, Chain, DhRow, JointKind};
use crate::nlls::{Covariance, Manifold, ParamId};
use nalgebra::{DMatrix, DVector};

/// A coordinate counts among the N of "spread over N coordinates" (a null
/// direction no coordinate holds [`crate::tol::NULL_SHARE_MIN`] of) when it
/// holds more than this share of the direction's squared weight (a
/// component above 2.2 % of the unit direction): a direction spread evenly
/// over m coordinates gives each 1/m, so every one is counted for m up to
/// 2,000 (a drift spline has far fewer knots), while the rounding-level
/// components of coordinates outside it (~1e-16 squared) never are.
const NULL_SPREAD_SHARE_MIN: f64 = 5e-4;

/// Moves a line's point to the foot of `at` (where the axis matters), and
/// returns the signed distance moved along the line.
pub fn relocate(line: &AxisLine, at: &Vec3) -> (AxisLine, f64) {
    let s = line.dir.dot(&(at - line.point));
    (AxisLine { point: line.point + line.dir * s, dir: line.dir }, s)
}

/// 1σ of an axis from its tangent covariance. For a Line block
/// `[tilt1, tilt2, across1, across2]` at the stored point, the position at a
/// point `s` further along the line moves by `across + s·tilt`.
pub fn axis_std(kind: JointKind, cov: &DMatrix<f64>, s: f64) -> AxisStd {
    let dir = (cov[(0, 0)] + cov[(1, 1)]).max(0.0).sqrt();
    match kind {
        JointKind::Revolute => {
            let a = DMatrix::from_row_slice(2, 4, &[s, 0.0, 1.0, 0.0, 0.0, s, 0.0, 1.0]);
            let p = &a * cov * a.transpose();
            AxisStd { direction: Some(dir), point: Some((p[(0, 0)] + p[(1, 1)]).max(0.0).sqrt()) }
        }
        JointKind::Prismatic => AxisStd { direction: Some(dir), point: None },
    }
}

/// Identifiability from the fit's profiled singular values and null space;
/// the held coordinates (`robot.fix`) listed as held.
pub fn identifiability(r: &Refined, robot: &super::Robot) -> Identifiability {
    let sv = r.covariance.singular_values.clone();
    let l = sv.len();
    let m = r.covariance.num_residuals as f64;
    let (first, last) = (sv.first().copied().unwrap_or(0.0), sv.last().copied().unwrap_or(0.0));
    let o1 = if l > 0 && last > 0.0 { (sv.iter().map(|v| v.ln()).sum::<f64>() / l as f64).exp() / m.sqrt() } else { 0.0 };
    let o5 = if last > 0.0 { 1.0 / sv.iter().map(|v| 1.0 / v).sum::<f64>() } else { 0.0 };
    let observability = [o1, if first > 0.0 { last / first } else { 0.0 }, last, if first > 0.0 { last * last / first } else { 0.0 }, o5];
    let unidentifiable = name_null_space(r);
    let c = &r.covariance.matrix;
    // (the curve tables' coefficients, last in the table's order, carry their
    // covariance in the tables: Family::own_table)
    let n = c.nrows().min(r.coordinates.iter().take_while(|c| !c.family().own_table()).count());
    let parameter_std: Vec<f64> = (0..n).map(|i| c[(i, i)].max(0.0).sqrt()).collect();
    let correlation = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let d = parameter_std[i] * parameter_std[j];
                    if i == j {
                        1.0
                    } else if d > 0.0 {
                        (c[(i, j)] / d).clamp(-1.0, 1.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    // the fit's drift rotation coordinates are ρ·DRIFT_LEVER_MM (a rotation
    // of the size of a translation): their σ in rad, as the drift section's
    // and the model's coefficients; a term coefficient is fitted normalised
    // (the physical one times TermFit::scale): its σ in the physical unit,
    // as the terms section's and the model's (the correlations are unchanged)
    let term_scale = r.estimate.terms.as_ref().map_or_else(Vec::new, |t| t.scale.clone());
    let mut term_at = 0;
    let parameter_std: Vec<f64> = parameter_std
        .iter()
        .zip(&r.coordinates[..n])
        .map(|(s, c)| match c {
            super::params::Coord::Drift { c, .. } if *c >= 3 => s / super::drift::DRIFT_LEVER_MM,
            super::params::Coord::Term { .. } => {
                term_at += 1;
                s / term_scale.get(term_at - 1).copied().unwrap_or(1.0)
            }
            _ => *s,
        })
        .collect();
    Identifiability {
        coordinates: r.coordinates[..n].to_vec(),
        parameter_std,
        correlation,
        condition_number: r.covariance.condition_number(),
        singular_values: sv,
        observability,
        unidentifiable,
        num_residuals: r.covariance.num_residuals,
        num_parameters: r.covariance.num_parameters,
        held: r
            .coordinates
            .iter()
            .zip(&r.held)
            .filter_map(|(c, h)| {
                let fix = &robot.fix[(*h)?];
                Some(super::Held { name: c.to_string(), from: fix.from, by: format!("\"{}\" ({})", fix.name, fix.source) })
            })
            .chain(describe(r, &r.gauge).into_iter().map(|d| super::Held {
                name: d.name,
                from: super::HoldFrom::Seed,
                by: GAUGE_BY.into(),
            }))
            .collect(),
        priors: r.priors.clone(),
    }
}

/// Who holds a gauge direction, as the result and the summary say it.
pub const GAUGE_BY: &str = "the gauge: not determined by these data (identify --free-unidentifiable fits it)";

/// Plain sentences for the null space: a parameter block wholly inside it
/// (all four coordinates of an axis, say) is named once with a hint; the
/// rest of the null space is named as combinations of coordinates.
fn name_null_space(r: &Refined) -> Vec<String> {
    describe(r, &r.covariance.null_space)
        .into_iter()
        .map(|d| match d.whole {
            Some((t, hint)) => format!("the data cannot identify {} at all ({t} parameters){hint}", d.name),
            None => format!("the data cannot identify this {}", d.name),
        })
        .collect()
}

/// The warnings of a gauge: the null-space sentences of its directions,
/// each saying it is held.
pub fn gauge_warnings(r: &Refined) -> Vec<String> {
    let mut sentences = describe(r, &r.gauge)
        .into_iter()
        .map(|d| match d.whole {
            Some((t, hint)) => format!("the data cannot identify {} at all ({t} parameters){hint}", d.name),
            None => format!("the data cannot identify this {}", d.name),
        })
        .collect::<Vec<_>>();
    sentences.iter_mut().for_each(|w| w.push_str(": held at the seed (the gauge; identify --free-unidentifiable fits it)"));
    sentences
}

/// A part of a set of directions over the coordinates, named: a whole
/// parameter block (`whole`: its size and hint), or one direction as
/// "combination: axis 6 position (across 2) (74%), …" (its coordinates'
/// shares of its squared weight, those above [`crate::tol::NULL_SHARE_MIN`]).
pub struct Described {
    pub name: String,
    pub whole: Option<(usize, String)>,
}

/// Names the span of `dirs` (unit vectors over `r.coordinates`): blocks
/// wholly inside it first, then the directions they do not explain.
pub fn describe(r: &Refined, dirs: &[DVector<f64>]) -> Vec<Described> {
    if dirs.is_empty() {
        return Vec::new();
    }
    let n = r.coordinates.len();
    let mut proj = DMatrix::<f64>::zeros(n, n);
    for v in dirs {
        proj += v * v.transpose();
    }
    let mut out = Vec::new();
    let mut covered = vec![false; n];
    let mut whole = 0;
    for (_, off, t) in &r.covariance.blocks {
        let frac = (0..*t).map(|k| proj[(off + k, off + k)]).sum::<f64>() / *t as f64;
        if frac > crate::tol::NULL_BLOCK_FRACTION {
            let block = r.coordinates[*off].block();
            out.push(Described { name: block.to_string(), whole: Some((*t, block.hint())) });
            (0..*t).for_each(|k| covered[off + k] = true);
            whole += t;
        }
    }
    // The dimensions that whole blocks do not explain, as combinations.
    let mut rest: Vec<(f64, &DVector<f64>)> = dirs
        .iter()
        .map(|v| ((0..n).filter(|&i| !covered[i]).map(|i| v[i] * v[i]).sum::<f64>(), v))
        .filter(|x| x.0 > crate::tol::NULL_SHARE_MIN)
        .collect();
    rest.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, v) in rest.into_iter().take(dirs.len().saturating_sub(whole)) {
        let mut parts: Vec<(f64, String)> = (0..n)
            .filter(|&i| !covered[i])
            .map(|i| (v[i] * v[i], r.coordinates[i].to_string()))
            .filter(|(w, _)| *w > crate::tol::NULL_SHARE_MIN)
            .collect();
        parts.sort_by(|a, b| b.0.total_cmp(&a.0));
        let list: Vec<String> = parts.iter().map(|(w, nm)| format!("{nm} ({:.0}%)", 100.0 * w)).collect();
        if list.is_empty() {
            // spread so thin that no coordinate holds NULL_SHARE_MIN of it
            // (a fine drift spline): the largest three named, and how many share it
            let mut all: Vec<(f64, usize)> = (0..n).filter(|&i| !covered[i]).map(|i| (v[i] * v[i], i)).collect();
            all.sort_by(|a, b| b.0.total_cmp(&a.0));
            let spread = all.iter().filter(|x| x.0 > NULL_SPREAD_SHARE_MIN).count();
            let top: Vec<String> = all.iter().take(3).map(|&(w, i)| format!("{} ({:.1}%)", r.coordinates[i], 100.0 * w)).collect();
            out.push(Described {
                name: format!(
                    "combination: spread over {spread} coordinates (none holds {:.0}%), the largest {}",
                    100.0 * crate::tol::NULL_SHARE_MIN,
                    top.join(", ")
                ),
                whole: None,
            });
            continue;
        }
        out.push(Described { name: format!("combination: {}", list.join(", ")), whole: None });
    }
    out
}

/// DH 1σ by linear propagation, `J Σ Jᵀ`: J the DH conversion's Jacobian
/// over every axis' tangent coordinates ([`dh_jacobian`]), Σ the axes'
/// joint covariance.
pub fn dh_std(chain: &Chain, r: &Refined, parallel_deg: f64) -> Vec<DhStd> {
    dh_std_of(chain, &r.covariance, r.blocks.of(Family::Axis), parallel_deg)
}

/// [`dh_std`] from a covariance and each axis' block in it (also for a
/// predicted covariance, `axcal plan`).
pub fn dh_std_of(chain: &Chain, covariance: &Covariance, axis_blocks: &[Option<ParamId>], parallel_deg: f64) -> Vec<DhStd> {
    let n = chain.len();
    // (joint, offset in covariance, tangent size)
    let mut coords = Vec::new();
    for j in 0..n {
        if let Some(id) = axis_blocks[j] {
            if let Some((off, t)) = covariance.offset(id) {
                coords.push((j, off, t));
            }
        }
    }
    let Ok(base) = dh_from_chain(chain, parallel_deg) else { return vec![] };
    let joints: Vec<usize> = coords.iter().map(|c| c.0).collect();
    let jac = dh_jacobian(chain, &joints, parallel_deg, &DhOf::Own);
    let idx: Vec<usize> = coords.iter().flat_map(|&(_, off, t)| off..off + t).collect();
    let total = idx.len();
    let sigma = DMatrix::from_fn(total, total, |a, b| covariance.matrix[(idx[a], idx[b])]);
    let v = &jac * sigma * jac.transpose();
    base.rows
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let sd = |k: usize| v[(5 * i + k, 5 * i + k)].max(0.0).sqrt();
            DhStd { theta: sd(0), d: sd(1), a: sd(2), alpha: sd(3), beta: row.beta.map(|_| sd(4)) }
        })
        .collect()
}

/// A DH table as one vector, per row `[θ, d, a, α, β]` (β 0 where none):
/// the layout of [`dh_jacobian`] (entries `5 i + 1`, `5 i + 2` lengths, the
/// rest angles).
pub fn dh_flat(rows: &[crate::kin::DhRow]) -> Vec<f64> {
    rows.iter().flat_map(|r| [r.theta, r.d, r.a, r.alpha, r.beta.unwrap_or(0.0)]).collect()
}

/// Which DH table [`dh_jacobian`] differentiates.
pub enum DhOf<'a> {
    /// `kin::dh_from_chain` of the chain itself (the DH σ).
    Own,
    /// `kin::dh_in_base` of the chain moved by `base_from_tracker`, laid
    /// out like `nominal` (the DH priors).
    InBase { base_from_tracker: &'a Motion, nominal: &'a [DhRow] },
}

/// The Jacobian of a chain's DH table ([`dh_flat`]'s layout, 5 entries a
/// row, the last row's zero) over the tangent coordinates of the axes
/// `joints` (each its manifold's: a revolute line's two tilts and two
/// moves across at its stored point, a prismatic direction's two tilts),
/// in closed form: the conversion differentiated step by step
/// (calib::dh_tangent, forward mode), so the DH σ (`J Σ Jᵀ`) and the DH
/// priors' rows (calib::priors) are exact to rounding. All zero where the
/// table cannot be formed.
pub fn dh_jacobian(chain: &Chain, joints: &[usize], parallel_deg: f64, of: &DhOf) -> DMatrix<f64> {
    use super::dh_tangent::{dh_in_base, dh_rows, L};
    let n = chain.len();
    let kinds: Vec<JointKind> = chain.joints.iter().map(|j| j.kind).collect();
    let total: usize = joints.iter().map(|&j| axis_manifold(kinds[j]).tangent_size()).sum();
    let mut jac = DMatrix::zeros(5 * n, total);
    let mut col = 0;
    let zero = Vec3::zeros();
    for &j in joints {
        let man = axis_manifold(kinds[j]);
        let (b1, b2) = tangent_basis(&chain.joints[j].line.dir);
        for c in 0..man.tangent_size() {
            // ∂(x ⊞ δ)/∂δ_c at 0 (nlls::Manifold::plus_jacobian): a tilt
            // turns the direction along b_c, a move shifts the point
            let (dp, dn) = match (man, c) {
                (Manifold::Line, 2) => (b1, zero),
                (Manifold::Line, 3) => (b2, zero),
                (_, 0) => (zero, b1),
                _ => (zero, b2),
            };
            let lines: Vec<L> = chain
                .joints
                .iter()
                .enumerate()
                .map(|(i, jt)| if i == j { L::new(&jt.line, dp, dn) } else { L::new(&jt.line, zero, zero) })
                .collect();
            let rows = match of {
                DhOf::Own => dh_rows(&lines, &kinds, parallel_deg, false),
                DhOf::InBase { base_from_tracker, nominal } => {
                    let moved: Vec<L> = lines.iter().map(|l| l.transformed(base_from_tracker)).collect();
                    dh_in_base(&moved, &kinds, nominal, parallel_deg)
                }
            };
            for (i, r) in rows.iter().flatten().enumerate() {
                for (k, v) in r.derivatives().into_iter().enumerate() {
                    jac[(5 * i + k, col)] = v;
                }
            }
            col += 1;
        }
    }
    jac
}
