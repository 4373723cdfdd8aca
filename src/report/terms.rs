//! The report's "Joint-angle terms" section: the fitted coefficients with
//! 1σ, each joint's q-only correction curve over its calibrated range with
//! the 1σ band (drawn from the result file's `terms.curves`, not
//! recomputed), and `--terms auto`'s selection record.

use super::table::{c, esc, sig, Table};
use super::{figure, Ctx, Part};
use crate::formats::ResultFile;
use crate::kin::JointKind;
use crate::plot::{Chart, Style};

/// File name of joint `j`'s (1-based) correction plot.
pub fn curve_plot_name(j: usize) -> String {
    format!("terms_correction_joint_{j}.svg")
}

/// The section, None when the result carries no terms.
pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let r: &ResultFile = cx.r;
    let t = r.terms.as_ref()?;
    let u = &r.length_unit;
    let unit_of = |j: usize| match r.axes.get(j.wrapping_sub(1)).map(|a| a.kind) {
        Some(JointKind::Prismatic) => u.clone(),
        _ => "deg".to_string(),
    };
    let mut tables = Vec::new();
    let mut plots = Vec::new();
    let mut tc = Table::new(
        "terms",
        &format!("Joint-angle term coefficients ({}: {}; each value in the unit of its row)", esc(&t.source), esc(&t.model)),
        &["joint", "term", "coefficient", "value", "1σ", "unit"],
    );
    for k in &t.coefficients {
        let unit = if k.unit == "length_unit" { u.clone() } else { k.unit.replace("length_unit", u) };
        tc.rows.push(vec![
            c(k.joint.to_string()),
            c(k.term.clone()),
            c(k.name.clone()),
            c(sig(k.value, 5)),
            c(k.std.map_or("—".into(), |s| sig(s, 4))),
            c(unit),
        ]);
    }
    tables.push(tc);
    // Every curve point at full precision (shortest round-trip decimal): the CSV is the plot's data.
    let mut tcur = Table::new(
        "terms-curves",
        "Correction curves: θ − q at each reading q with 1σ (deg for revolute, length unit for prismatic joints)",
        &["joint", "q", "correction", "1σ"],
    );
    for cv in &t.curves {
        let unit = unit_of(cv.joint);
        let mut ch = Chart::new(
            &format!("joint {}: fitted correction θ − q with ±1σ", cv.joint),
            &format!("joint reading q ({unit})"),
            &format!("correction θ − q ({unit})"),
        );
        ch.width = 560.0;
        ch.height = 340.0;
        let pts: Vec<(f64, f64)> = cv.q.iter().copied().zip(cv.correction.iter().copied()).collect();
        let band: Vec<(f64, f64, f64)> = pts.iter().zip(&cv.std).map(|(&(q, y), s)| (q, y - s, y + s)).collect();
        let s = ch.add("correction (band ±1σ)", pts, Style::Line);
        s.band = band;
        plots.push((curve_plot_name(cv.joint), ch.render()));
        for ((q, y), s) in cv.q.iter().zip(&cv.correction).zip(&cv.std) {
            tcur.rows.push(vec![c(cv.joint.to_string()), c(format!("{q}")), c(format!("{y}")), c(format!("{s}"))]);
        }
    }
    let has_curves = !t.curves.is_empty();
    tables.push(tcur);
    let mut h = String::from("<section id=\"terms\"><h2>Joint-angle terms</h2>\n");
    h.push_str(&format!(
        "<p>Model <code>{}</code> ({}): the joint angle the chain uses is θ = q + Σ c·φ(q, …) for each joint's terms (docs/formats.md \"Joint-angle terms\").</p>\n",
        esc(&t.model),
        match t.source.as_str() {
            "auto" => "chosen by --terms auto",
            "list" => "given by --terms",
            _ => "from the robot file",
        }
    ));
    if t.coefficients.is_empty() {
        h.push_str("<p>No term was fitted.</p>\n");
    } else {
        h.push_str(&tables[0].html());
    }
    if has_curves {
        h.push_str("<p>Each joint's correction from its reading-only terms (scale, harmonics) over the range of the calibration readings; the band is ±1σ from the coefficients' covariance. Gravity and direction terms depend on the pose and the motion, not on q alone, and are not drawn.</p>\n<div class=\"plots\">");
        for (cv, (n, svg)) in t.curves.iter().zip(&plots) {
            let unit = unit_of(cv.joint);
            let caption = format!(
                "Joint {}: fitted correction θ − q ({unit}) with its ±1σ band against the reading q ({unit}); data: terms-curves.csv.",
                cv.joint
            );
            h.push_str(&figure(n, svg, &caption));
        }
        h.push_str("</div>\n");
    }
    if let Some(sel) = &t.selection {
        let mut tp = Table::new(
            "terms-selection",
            &format!(
                "--terms auto: {}-fold cross-validation by pose (seed {}), mean held-out point error ({u}) of each step",
                sel.folds, sel.seed
            ),
            &["model", &format!("CV mean ({u})")],
        );
        for p in &sel.path {
            tp.rows.push(vec![c(p.model.clone()), c(sig(p.cv_mean, 5))]);
        }
        let mut tcand = Table::new(
            "terms-candidates",
            &format!("--terms auto: every candidate tried (gain = CV mean before − after, {u}, with its standard error)"),
            &["step", "joint", "term", &format!("CV mean ({u})"), "gain", "gain SE", "verdict"],
        );
        for k in &sel.candidates {
            tcand.rows.push(vec![
                c(k.step.to_string()),
                c(k.joint.to_string()),
                c(k.term.clone()),
                c(sig(k.cv_mean, 5)),
                c(sig(k.gain, 4)),
                c(sig(k.gain_se, 4)),
                c(k.verdict.clone()),
            ]);
        }
        h.push_str(&tp.html());
        h.push_str(&tcand.html());
        tables.push(tp);
        tables.push(tcand);
        if let Some(n) = &sel.nested {
            let mut tn = Table::new(
                "terms-nested",
                &format!(
                    "--terms auto, the honest estimate: {}-fold nested cross-validation (each outer fold calibrated from scratch and its poses predicted; {} points), expected held-out mean point error ({u}) ± 1 standard error; {}",
                    n.folds,
                    n.points,
                    if n.kept_geometric { "the gain is not above its standard error: the geometric model is kept" } else { "the terms are kept" }
                ),
                &["model", &format!("expected held-out ({u})"), "1 SE"],
            );
            tn.rows.push(vec![c("auto".to_string()), c(sig(n.auto_mean, 5)), c(sig(n.auto_se, 3))]);
            tn.rows.push(vec![c("geometric".to_string()), c(sig(n.geometric_mean, 5)), c(sig(n.geometric_se, 3))]);
            tn.rows.push(vec![c("gain".to_string()), c(sig(n.gain, 4)), c(sig(n.gain_se, 3))]);
            if let Some(l) = &n.latent {
                let what = if l.forced {
                    "auto with latent joint angles (asked: returned)"
                } else if l.chosen {
                    "auto with latent joint angles (returned: gain above 2 SE and 1 % of the error)"
                } else {
                    "auto with latent joint angles (not kept)"
                };
                tn.rows.push(vec![c(what.to_string()), c(sig(l.mean, 5)), c(sig(l.se, 3))]);
                tn.rows.push(vec![c("latent angles' gain over the model above".to_string()), c(sig(l.gain, 4)), c(sig(l.gain_se, 3))]);
            }
            h.push_str(&tn.html());
            tables.push(tn);
        }
    }
    h.push_str("</section>\n");
    Some(Part { plots, tables, html: h })
}
