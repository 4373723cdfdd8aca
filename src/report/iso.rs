//! The report's "ISO 9283 acceptance" section (`report --iso iso.json`):
//! the table per pose (AP and RP with U, k = 2, before and after
//! calibration), distance accuracy, the measuring plane with P1..P5 and the
//! attained points (deviations magnified), and the verdict against a data
//! sheet's RP and a user-given AP tolerance. Read from `iso9283 evaluate`'s
//! JSON (docs/formats.md), nothing recomputed.

use super::table::{bad, c, esc, sig, Table};
use super::{figure, Ctx, Part};
use crate::formats::iso_file::Evaluation;
use std::fmt::Write as _;

/// The limits the verdict is taken against (the iso.json's length unit).
#[derive(Clone, Debug, Default)]
pub struct IsoLimits {
    /// The data sheet's pose repeatability RP.
    pub rp: Option<f64>,
    /// The accepted pose accuracy AP.
    pub ap: Option<f64>,
}

/// Conformance with the uncertainty as a guard band: "pass" when value + U
/// is within the limit, "FAIL" when the value is beyond it, "not proven" between.
fn verdict(value: f64, u: f64, limit: f64) -> &'static str {
    if value + u <= limit {
        "pass"
    } else if value > limit {
        "FAIL"
    } else {
        "not proven"
    }
}

/// The measuring plane as (u, v): u along x, v along (y + z)/√2 from the centre.
fn plane_uv(p: &[f64; 3], c: &[f64; 3]) -> (f64, f64) {
    (p[0] - c[0], ((p[1] - c[1]) + (p[2] - c[2])) / 2f64.sqrt())
}

/// The plane, P1..P5 and the attained points of the first target, deviations magnified.
fn plane_svg(iso: &Evaluation) -> Option<String> {
    let target = iso.targets.first()?.clone();
    let cmd: Vec<(String, [f64; 3])> =
        iso.commanded_base.as_ref()?.iter().filter(|e| e.target == target).map(|e| (e.pose.clone(), e.base)).collect();
    let p1 = cmd.iter().find(|e| e.0 == "P1")?.1;
    let p2 = cmd.iter().find(|e| e.0 == "P2")?.1;
    // the cube from P1 and P2 (P2 = P1 + 0.8 (C − P1), |C − P1| = L √3 / 2)
    let half_diag = ((p2[0] - p1[0]).powi(2) + (p2[1] - p1[1]).powi(2) + (p2[2] - p1[2]).powi(2)).sqrt() / 0.8;
    let edge = 2.0 * half_diag / 3f64.sqrt();
    if edge.is_nan() || edge <= 0.0 {
        return None;
    }
    let att: Vec<(String, [f64; 3])> =
        iso.attained_base.as_ref()?.iter().filter(|e| e.target == target).map(|e| (e.pose.clone(), e.base)).collect();
    let dev = |a: &[f64; 3], pose: &str| -> Option<(f64, f64)> {
        let c0 = cmd.iter().find(|e| e.0 == pose)?.1;
        let (u0, v0) = plane_uv(&c0, &p1);
        let (u1, v1) = plane_uv(a, &p1);
        Some((u1 - u0, v1 - v0))
    };
    let max_dev = att.iter().filter_map(|(p, a)| dev(a, p)).map(|(du, dv)| du.hypot(dv)).fold(0.0f64, f64::max);
    let mag = if max_dev > 0.0 { 0.08 * edge / max_dev } else { 1.0 };
    let (w, h) = (640.0, 640.0 / 2f64.sqrt() + 75.0);
    let (hu, hv) = (edge / 2.0, edge / 2f64.sqrt());
    let sx = |u: f64| 40.0 + (u + hu) / (2.0 * hu) * (w - 80.0);
    let sy = |v: f64| 30.0 + (hv - v) / (2.0 * hv) * (h - 75.0);
    let mut s = String::new();
    let _ = writeln!(s, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\" font-family=\"sans-serif\" font-size=\"12\">");
    let _ = writeln!(
        s,
        "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#f4f7fb\" stroke=\"#345\"/>",
        sx(-hu),
        sy(hv),
        sx(hu) - sx(-hu),
        sy(-hv) - sy(hv)
    );
    let _ = writeln!(
        s,
        "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#9ab\" stroke-dasharray=\"4 3\"/>",
        sx(-hu),
        sy(-hv),
        sx(hu),
        sy(hv)
    );
    let _ = writeln!(
        s,
        "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#9ab\" stroke-dasharray=\"4 3\"/>",
        sx(hu),
        sy(-hv),
        sx(-hu),
        sy(hv)
    );
    for (pose, p) in &cmd {
        let (u, v) = plane_uv(p, &p1);
        for (_, a) in att.iter().filter(|e| &e.0 == pose) {
            if let Some((du, dv)) = dev(a, pose) {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{:.2}\" cy=\"{:.2}\" r=\"1.6\" fill=\"#c33\" fill-opacity=\"0.6\"/>",
                    sx(u + mag * du),
                    sy(v + mag * dv)
                );
            }
        }
        let _ = writeln!(s, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"none\" stroke=\"#024\" stroke-width=\"1.5\"/>", sx(u), sy(v));
        let _ = writeln!(s, "<text x=\"{:.1}\" y=\"{:.1}\">{}</text>", sx(u) + 7.0, sy(v) - 7.0, esc(pose));
    }
    let u = iso.length_unit.as_str();
    let _ = writeln!(
        s,
        "<text x=\"40\" y=\"{:.0}\">measuring plane (x across, (y+z)/√2 up) through P1 of {}, edge {} {} as its P1–P2 imply;</text>",
        h - 22.0,
        esc(&target),
        sig(edge, 4),
        esc(u)
    );
    let _ = writeln!(
        s,
        "<text x=\"40\" y=\"{:.0}\">attained points (red) about the commanded (circles), deviations × {}</text>",
        h - 8.0,
        sig(mag, 3)
    );
    s.push_str("</svg>\n");
    Some(s)
}

/// The section, None without `report --iso`.
pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let (iso, limits) = cx.o.iso.as_ref()?;
    evaluation(iso, limits)
}

/// The section (None when the evaluation has no model: the reader refuses that).
fn evaluation(iso: &Evaluation, limits: &IsoLimits) -> Option<Part> {
    let u = iso.length_unit.clone();
    let models = &iso.models;
    let judged = models.iter().find(|m| m.model == "calibrated").or(models.first())?;
    let names: Vec<String> = models.iter().map(|m| m.model.clone()).collect();
    let mut head = vec!["pose".to_string(), "target".into(), "cycles".into()];
    for n in &names {
        head.push(format!("AP {n} ± U ({u})"));
        head.push(format!("RP {n} ± U ({u})"));
    }
    head.push("AP verdict".into());
    head.push("RP verdict".into());
    let head_ref: Vec<&str> = head.iter().map(|s| s.as_str()).collect();
    let mut t = Table::new(
        "iso9283-poses",
        &format!("ISO 9283 pose accuracy AP and repeatability RP per pose ({}; k = 2; verdicts on the {} model)", u, esc(&judged.model)),
        &head_ref,
    );
    let first = &models[0].poses;
    let (mut n_fail, mut n_open, mut n_checked) = (0, 0, 0);
    let mut unresolved = false;
    for (k, p) in first.iter().enumerate() {
        let mut row = vec![c(&p.pose), c(&p.target), c(p.cycles.to_string())];
        // (every model lists the same poses in the same order: the reader checks it)
        for m in models {
            let q = &m.poses[k];
            let star = if q.rp.at_tracker_noise == Some(true) {
                unresolved = true;
                " *"
            } else {
                ""
            };
            row.push(c(format!("{} ± {}", sig(q.ap.value, 4), sig(q.ap.expanded, 2))));
            row.push(c(format!("{} ± {}{star}", sig(q.rp.value, 4), sig(q.rp.expanded, 2))));
        }
        let j = &judged.poses[k];
        for (lim, (value, expanded)) in [(limits.ap, (j.ap.value, j.ap.expanded)), (limits.rp, (j.rp.value, j.rp.expanded))] {
            match lim {
                Some(l) => {
                    let v = verdict(value, expanded, l);
                    n_checked += 1;
                    n_fail += usize::from(v == "FAIL");
                    n_open += usize::from(v == "not proven");
                    row.push(bad(v, v != "pass"));
                }
                None => row.push(c("—")),
            }
        }
        t.rows.push(row);
    }
    let mut td = Table::new(
        "iso9283-distances",
        &format!("Distance accuracy AD (± U) and repeatability RD between P2 and P4, the standard's pair ({u})"),
        &["model", "from", "to", "target", "commanded", "AD ± U", "RD"],
    );
    for m in models {
        for d in &m.distances {
            td.rows.push(vec![
                c(&m.model),
                c(&d.from),
                c(&d.to),
                c(&d.target),
                c(sig(d.commanded, 6)),
                c(format!("{} ± {}", sig(d.ad.value, 4), sig(d.ad.expanded, 2))),
                c(sig(d.rd, 4)),
            ]);
        }
    }
    let mut h = String::new();
    let _ = writeln!(h, "<section id=\"iso9283\"><h2>ISO 9283 acceptance</h2>");
    let _ = writeln!(
        h,
        "<p>{} poses × {} cycles ({}). Uncertainties: {}; {}. Formulas and their limits: docs/iso9283.md.</p>",
        iso.poses,
        iso.cycles,
        esc(&iso.measurements),
        esc(&iso.uncertainty.ap),
        esc(&iso.uncertainty.rp)
    );
    for m in models {
        let _ = writeln!(h, "<p><b>{}</b>: {}</p>", esc(&m.model), esc(&m.commanded_from));
    }
    let lim_text = format!(
        "data-sheet RP {}, AP tolerance {}",
        limits.rp.map_or("not given (report --iso-rp)".into(), |v| format!("{} {u}", sig(v, 4))),
        limits.ap.map_or("not given (report --iso-ap)".into(), |v| format!("{} {u}", sig(v, 4)))
    );
    if n_checked == 0 {
        let _ = writeln!(h, "<p class=\"verdict none\"><b>NO ISO VERDICT</b>: {}</p>", esc(&lim_text));
    } else {
        let (cls, word) = if n_fail > 0 {
            ("fail", "FAIL")
        } else if n_open > 0 {
            ("none", "NOT PROVEN")
        } else {
            ("pass", "PASS")
        };
        let _ = writeln!(
            h,
            "<p class=\"verdict {cls}\"><b>{word}</b> ({}): {} of {} checks pass with their expanded uncertainty inside the limit, {} fail, {} are not proven (the value is inside, value + U is not).</p>",
            esc(&lim_text),
            n_checked - n_fail - n_open,
            n_checked,
            n_fail,
            n_open
        );
    }
    h.push_str(&t.html());
    if unresolved {
        h.push_str(
            "<p>* RP not resolved from the tracker's own noise: its 95 % interval reaches the RP the tracker noise alone would give.</p>\n",
        );
    }
    let mut plots = Vec::new();
    if let Some(svg) = plane_svg(iso) {
        h.push_str(&figure(
            "iso9283_plane.svg",
            &svg,
            &format!("ISO 9283 measuring plane ({u}): P1..P5 commanded (circles) and the attained points (red), deviations magnified as the picture states."),
        ));
        plots.push(("iso9283_plane.svg".to_string(), svg));
    }
    if !td.rows.is_empty() {
        h.push_str(&td.html());
    }
    h.push_str("</section>\n");
    Some(Part { plots, tables: vec![t, td], html: h })
}
