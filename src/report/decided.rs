//! The report's "What the data decided and what came from you" section
//! (issue #24): the coordinates held instead of fitted (their value, and
//! where it came from: the seed, the nominal or the gauge) and every
//! `[[prior]]` against its posterior, prior-dominated ones said in plain
//! words. Left out when nothing was held and no prior given.

use super::table::{c, sig, Table};
use super::{Ctx, Part};
use crate::calib::uncertainty::GAUGE_BY;
use crate::calib::HoldFrom;
use std::fmt::Write as _;

/// A held coordinate's value as the result states it: an axis' direction
/// or point (the whole line: a held pair's tangent coordinates have no
/// value of their own), a target's coordinate; None for the rest (term
/// coefficients are in the result's `terms`, a gauge combination has none).
fn held_value(cx: &Ctx, name: &str) -> Option<String> {
    let w: Vec<&str> = name.split_whitespace().collect();
    match w.as_slice() {
        ["axis", j, what, ..] => {
            let a = cx.r.axes.get(j.parse::<usize>().ok()?.checked_sub(1)?)?;
            let v = if *what == "direction" { a.direction } else { a.point };
            let unit = if *what == "direction" { "" } else { cx.u.as_str() };
            Some(format!("({}, {}, {}) {unit}", sig(v[0], 7), sig(v[1], 7), sig(v[2], 7)).trim_end().to_string())
        }
        ["target", t, k] => {
            let i = ["x", "y", "z"].iter().position(|x| x == k)?;
            let v = cx.r.targets.get(*t)?.as_array()?.get(i)?.as_f64()?;
            Some(format!("{} {}", sig(v, 8), cx.u))
        }
        _ => None,
    }
}

/// "axis 2 direction (tilt 1)" → "axis 2 direction": a pair held together is one row.
fn group(name: &str) -> &str {
    match name.find(" (") {
        Some(i) if name.starts_with("axis ") => &name[..i],
        _ => name,
    }
}

pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let id = cx.r.identifiability.as_ref()?;
    if id.held.is_empty() && id.priors.is_empty() {
        return None;
    }
    let u = &cx.u;
    let mut p = Part::default();
    let mut held = Table::new(
        "held",
        &format!("Coordinates held, not fitted (value as the result states it: {u}; a direction as a unit vector, dimensionless): their σ 0 means held, never determined"),
        &["parameter", "held at", "value from", "held by"],
    );
    let (mut gauge, mut user) = (0usize, 0usize);
    let mut last: Option<(String, HoldFrom, String)> = None;
    for h in &id.held {
        let is_gauge = h.by == GAUGE_BY;
        let name = if is_gauge { h.parameter.clone() } else { group(&h.parameter).to_string() };
        let key = (name.clone(), h.from, h.by.clone());
        if last.as_ref() == Some(&key) {
            continue;
        }
        last = Some(key);
        let from = if is_gauge {
            gauge += 1;
            "the seed: the gauge (not determined by these data)".to_string()
        } else {
            user += 1;
            match h.from {
                HoldFrom::Nominal => "the nominal model registered to the tracker".to_string(),
                HoldFrom::Seed => "the seed (where the fit started)".to_string(),
            }
        };
        let by = if is_gauge { "axcal (identify --free-unidentifiable fits it)".to_string() } else { format!("you: {}", h.by) };
        let value = held_value(cx, &name).unwrap_or_else(|| "—".into());
        held.rows.push(vec![c(name), c(value), c(from), c(by)]);
    }
    let mut priors = Table::new(
        "priors",
        &format!("Priors against posteriors (each in its unit: {u} or deg; ratio = posterior σ / prior σ, dimensionless)"),
        &["parameter", "unit", "prior", "prior σ", "posterior", "posterior σ", "ratio", "who decided"],
    );
    let mut dominated = Vec::new();
    for q in &id.priors {
        let who = if q.ratio.is_none() {
            "none: its DH row cannot be formed from the fitted axes (see the warnings)"
        } else if q.prior_dominated {
            dominated.push(q.parameter.clone());
            "PRIOR-DOMINATED: the data add little to the data sheet"
        } else if q.ratio.is_some_and(|r| r > 0.5) {
            "both: the data sharpened the data sheet"
        } else {
            "the data (the prior hardly mattered)"
        };
        priors.rows.push(vec![
            c(q.parameter.clone()),
            c(q.unit.clone()),
            c(sig(q.prior_value, 7)),
            c(sig(q.prior_sigma, 3)),
            c(sig(q.posterior_value.unwrap_or(f64::NAN), 7)),
            c(sig(q.posterior_sigma.unwrap_or(f64::NAN), 3)),
            c(sig(q.ratio.unwrap_or(f64::NAN), 3)),
            c(who),
        ]);
    }
    p.tables.push(held);
    p.tables.push(priors);
    let mut h = String::new();
    let _ = writeln!(h, "<section id=\"decided\"><h2>What the data decided and what came from you</h2>");
    let _ = writeln!(
        h,
        "<p>The data determined {} parameters. {} held at a value you chose, {} held by the gauge because these data cannot determine {}, and {} with a prior you gave.</p>",
        id.parameters,
        count(user, "coordinate (or axis pair) was", "coordinates (or axis pairs) were"),
        gauge,
        if gauge == 1 { "it" } else { "them" },
        count(id.priors.len(), "parameter was fitted", "parameters were fitted")
    );
    if !p.tables[0].rows.is_empty() {
        h.push_str(&p.table("held"));
    }
    if !id.priors.is_empty() {
        h.push_str(&p.table("priors"));
        if dominated.is_empty() {
            h.push_str("<p>No posterior is prior-dominated: for every prior the data added information of their own.</p>\n");
        } else {
            let _ = writeln!(
                h,
                "<p><b>Prior-dominated:</b> {}. For these the posterior σ is above 0.9 of the prior's: the data carry under a quarter of the prior's information, so the value reported is mostly the data sheet's, not a measurement.</p>",
                super::table::esc(&dominated.join(", "))
            );
        }
    }
    h.push_str("</section>\n");
    p.html = h;
    Some(p)
}

fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}
