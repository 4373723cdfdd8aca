//! The report's "Parameter correlations" section: the most strongly
//! correlated pairs of fitted coordinates in words, the table of the
//! strongest, and the correlation matrix as a heat map.

use super::table::{bad, c, esc, Table};
use super::{strongest_pairs, Ctx, Part, FLAG_CORRELATION};
use crate::plot::heatmap;
use std::fmt::Write as _;

pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let r = cx.r;
    let id = r.identifiability.as_ref()?;
    let mut p = Part::default();
    if !id.correlation.is_empty() {
        let names: Vec<String> = id.parameter_names.iter().map(|c| c.to_string()).collect();
        p.plots
            .push(("correlation.svg".into(), heatmap("correlation of the fitted coordinates", &names, &id.correlation, FLAG_CORRELATION)));
    }
    let mut t =
        Table::new("correlations", "Strongest correlations between fitted coordinates (ρ, dimensionless)", &["coordinate", "with", "ρ"]);
    for (a, b, rho) in strongest_pairs(r, 8) {
        t.rows.push(vec![c(a), c(b), bad(format!("{rho:.3}"), rho.abs() > FLAG_CORRELATION)]);
    }
    p.tables.push(t);
    let mut h = String::new();
    let _ = writeln!(h, "<section id=\"correlation\"><h2>Parameter correlations</h2>");
    let pairs = strongest_pairs(r, 3);
    if !pairs.is_empty() {
        let words: Vec<String> = pairs.iter().map(|(a, b, rho)| format!("{a} with {b} (ρ = {rho:.3})")).collect();
        let _ = writeln!(
            h,
            "<p>Most strongly correlated: {}. |ρ| near 1 means the data determine only a combination of the two coordinates.</p>",
            esc(&words.join("; "))
        );
    }
    h.push_str(&p.table("correlations"));
    h.push_str(&p.figure(
        "correlation.svg",
        &format!("Correlation ρ between the fitted coordinates (dimensionless, −1 blue to +1 red); pairs with |ρ| > {FLAG_CORRELATION} outlined."),
    ));
    h.push_str("</section>\n");
    p.html = h;
    Some(p)
}
