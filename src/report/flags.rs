//! "Poorly determined" parameters ([`poorly_determined`], also printed by
//! `identify`) and the report's section that lists them: a length whose 1σ
//! exceeds the limit L, an angle whose 1σ moves a point at the robot's
//! reach R by more than L (σ·R > L), or two fitted coordinates correlated
//! beyond [`FLAG_CORRELATION`]. L is the report's tolerance when given,
//! else [`FLAG_LENGTH_MM`](crate::tol::FLAG_LENGTH_MM); R is the largest distance of a target from
//! axis 1's point ([`reach`]).

use super::table::{esc, sig};
use super::{Ctx, Part};
use crate::formats::ResultFile;
use crate::kin::JointKind;
use crate::tol;
use crate::tol::FLAG_CORRELATION;
use std::fmt::Write as _;

/// One poorly determined parameter (or pair).
#[derive(Clone, Debug, PartialEq)]
pub struct Flag {
    /// "axis 7 direction", "DH row 6 a", "axis 7 position (across 1) / axis 7 direction (tilt 1)".
    pub what: String,
    /// Plain sentence with the numbers.
    pub why: String,
    /// How far beyond the limit (its effect / the limit; > 1), for ordering.
    pub severity: f64,
}

impl Flag {
    /// The flag as a customer reads it beside the verdict: what is not
    /// determined, its numbers, and what that means for the verdict.
    pub fn in_plain_words(&self) -> String {
        let w = self.what.as_str();
        let subject = if let Some((a, b)) = w.split_once(" / ") {
            format!("{a} and {b} are determined only in combination, not each")
        } else if let Some((j, part)) = w.strip_prefix("axis ").and_then(|r| r.split_once(' ')) {
            format!("joint {j}'s axis {part} is not determined by these data")
        } else if let Some((j, part)) = w.strip_prefix("DH row ").and_then(|r| r.split_once(' ')) {
            format!("joint {j}'s DH parameter {part} is not determined by these data")
        } else if let Some(t) = w.strip_prefix("target ") {
            format!("the position of target {t} is not determined by these data")
        } else {
            format!("{w} is not determined by these data")
        };
        format!("{subject} ({}): the verdict holds for the tested poses only", self.why)
    }
}

/// The robot's reach for the angle rule: the largest distance of a target
/// from axis 1's point over the poses of the data (or at the reference
/// configuration when the result holds no joint values), length unit.
pub fn reach(r: &ResultFile) -> f64 {
    let s = r.unit().to_mm();
    let model = r.model();
    let Some(p0) = model.chain.joints.first().map(|j| j.line.point) else { return tol::REPORT_MIN_REACH };
    let kinds: Vec<JointKind> = r.axes.iter().map(|a| a.kind).collect();
    let mut best = model.targets.iter().map(|(_, t)| (t - p0).norm()).fold(0.0f64, f64::max);
    for v in r.joint_values.values() {
        let th: Vec<f64> = v.iter().zip(&kinds).map(|(x, k)| k.value_from_file(*x, s)).collect();
        if th.len() != kinds.len() {
            continue;
        }
        for (_, t) in &model.targets {
            best = best.max((model.chain.predict(&th, t) - p0).norm());
        }
    }
    (best / s).max(tol::REPORT_MIN_REACH)
}

/// Parameters the data determine poorly (the module doc's rule), worst
/// first; `limit` in the result's length unit.
pub fn poorly_determined(r: &ResultFile, limit: f64) -> Vec<Flag> {
    let u = &r.length_unit;
    let reach = reach(r);
    let mut out = Vec::new();
    let ang = |what: String, sd_rad: f64, out: &mut Vec<Flag>| {
        if sd_rad * reach > limit {
            out.push(Flag {
                what,
                severity: sd_rad * reach / limit,
                why: format!(
                    "1σ = {}° moves a point at the reach ({} {u}) by {} {u} > {} {u}",
                    sig(sd_rad.to_degrees(), 3),
                    sig(reach, 4),
                    sig(sd_rad * reach, 3),
                    sig(limit, 3)
                ),
            });
        }
    };
    let len = |what: String, v: f64, sd: f64, out: &mut Vec<Flag>| {
        if sd > limit {
            out.push(Flag { what, why: format!("{} ± {} {u}: 1σ > {} {u}", sig(v, 4), sig(sd, 3), sig(limit, 3)), severity: sd / limit });
        }
    };
    for a in &r.axes {
        if let Some(d) = a.direction_std_urad {
            ang(format!("axis {} direction", a.joint), d * 1e-6, &mut out);
        }
        if let Some(p) = a.point_std {
            if p > limit {
                out.push(Flag {
                    what: format!("axis {} position", a.joint),
                    why: format!("1σ = {} {u} > {} {u}", sig(p, 3), sig(limit, 3)),
                    severity: p / limit,
                });
            }
        }
    }
    for d in &r.dh {
        let Some(sd) = &d.std else { continue };
        ang(format!("DH row {} θ", d.joint), sd.theta.to_radians(), &mut out);
        len(format!("DH row {} d", d.joint), d.d, sd.d, &mut out);
        len(format!("DH row {} a", d.joint), d.a, sd.a, &mut out);
        ang(format!("DH row {} α", d.joint), sd.alpha.to_radians(), &mut out);
        if let Some(b) = sd.beta {
            ang(format!("DH row {} β", d.joint), b.to_radians(), &mut out);
        }
    }
    for (name, v) in &r.target_std {
        if let Some(sd) = v.as_f64() {
            if sd > limit {
                out.push(Flag {
                    what: format!("target {name}"),
                    why: format!("1σ = {} {u} > {} {u}", sig(sd, 3), sig(limit, 3)),
                    severity: sd / limit,
                });
            }
        }
    }
    for (a, b, rho) in strongest_pairs(r, usize::MAX).into_iter().filter(|p| p.2.abs() > FLAG_CORRELATION) {
        out.push(Flag {
            what: format!("{a} / {b}"),
            why: format!("correlation ρ = {rho:.3}: the data determine only a combination of the two (|ρ| > {FLAG_CORRELATION})"),
            severity: rho.abs() / FLAG_CORRELATION,
        });
    }
    // worst first
    out.sort_by(|a, b| b.severity.total_cmp(&a.severity));
    out
}

/// The rule of [`poorly_determined`] in one sentence.
pub fn flag_rule(r: &ResultFile, limit: f64) -> String {
    let u = &r.length_unit;
    format!(
        "a length with 1σ above {} {u}, an angle whose 1σ moves a point at the reach ({} {u}: the farthest target from axis 1 in these data) by more than {} {u} (1σ above {}°), or two fitted coordinates with |ρ| > {FLAG_CORRELATION}",
        sig(limit, 3),
        sig(reach(r), 4),
        sig(limit, 3),
        sig((limit / reach(r)).to_degrees(), 3)
    )
}

/// Pairs of fitted coordinates by decreasing |ρ| (at most `n`).
pub fn strongest_pairs(r: &ResultFile, n: usize) -> Vec<(String, String, f64)> {
    let Some(id) = &r.identifiability else { return vec![] };
    let (names, c) = (&id.parameter_names, &id.correlation);
    let mut p: Vec<(String, String, f64)> = Vec::new();
    for i in 0..names.len().min(c.len()) {
        for j in 0..i.min(c[i].len()) {
            p.push((names[i].to_string(), names[j].to_string(), c[i][j]));
        }
    }
    p.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    p.truncate(n);
    p
}

/// The section "Poorly determined parameters": the rule, each flag, and
/// the combinations the identifiability analysis found undetermined.
pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let (r, flags) = (cx.r, &cx.flags);
    let mut h = String::new();
    let _ = writeln!(h, "<section id=\"flags\"><h2>Poorly determined parameters</h2><p>Rule: {}.</p>", esc(&flag_rule(r, cx.limit)));
    if flags.is_empty() {
        h.push_str("<p>None: every fitted parameter is determined within these limits.</p>\n");
    } else {
        h.push_str("<ul>\n");
        for f in flags {
            let _ = writeln!(h, "<li class=\"flag\"><b>{}</b>: {}</li>", esc(&f.what), esc(&f.why));
        }
        h.push_str("</ul>\n");
    }
    if let Some(id) = &r.identifiability {
        for s in &id.unidentifiable {
            let _ = writeln!(h, "<p class=\"flag\">{}</p>", esc(s));
        }
    }
    h.push_str("</section>\n");
    Some(Part::html(h))
}
