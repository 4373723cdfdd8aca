//! The report's "Calibrated parameters" section: the nominal against the
//! calibrated DH in the robot's base frame with the difference and 1σ
//! (when the robot file gives a nominal), cells of poorly determined
//! parameters in red; otherwise what to give for it. The tracker-frame
//! model is the section "model" (model.rs).

use super::table::{bad, c, esc, fixed, sig, Table};
use super::{Ctx, Part};
use std::fmt::Write as _;

pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let (r, o, u, s) = (cx.r, cx.o, cx.u.clone(), cx.s);
    let flagged = |what: &str| cx.flagged(what);
    let mut p = Part::default();
    let tables = &mut p.tables;
    if let (Some(bf), Some(nom)) = (&r.base_frame, &o.nominal) {
        let wrap = |d: f64| crate::geom::wrap_pi(d.to_radians()).to_degrees();
        let mut t = Table::new(
            "nominal",
            &format!("Nominal vs calibrated DH in the robot's base frame (deg, {u}; difference = calibrated − nominal)"),
            &["joint", "parameter", "unit", "nominal", "calibrated", "difference", "1σ", "poorly determined"],
        );
        for (k, nm) in ["x", "y", "z"].iter().enumerate() {
            t.rows.push(vec![
                c("mounting"),
                c(*nm),
                c(u.clone()),
                c("0"),
                c(fixed(bf.mounting.xyz[k], 4)),
                c(fixed(bf.mounting.xyz[k], 4)),
                c("—"),
                c(""),
            ]);
        }
        for (k, nm) in ["roll", "pitch", "yaw"].iter().enumerate() {
            t.rows.push(vec![
                c("mounting"),
                c(*nm),
                c("deg"),
                c("0"),
                c(fixed(bf.mounting.rpy_deg[k], 5)),
                c(fixed(wrap(bf.mounting.rpy_deg[k]), 5)),
                c("—"),
                c(""),
            ]);
        }
        for (row, n) in bf.dh.iter().zip(nom) {
            let sd = row.std.as_ref();
            let j = row.joint.to_string();
            let mut push = |p: &str, unit: &str, nv: f64, cv: f64, diff: f64, s1: Option<f64>, key: &str, prec: usize| {
                // the flags are the tracker frame's; a base-frame row without a σ is not that quantity
                let f = s1.is_some() && flagged(&format!("DH row {} {key}", row.joint));
                t.rows.push(vec![
                    c(j.clone()),
                    c(p),
                    c(unit),
                    c(fixed(nv, prec)),
                    c(fixed(cv, prec)),
                    c(fixed(diff, prec)),
                    bad(s1.map_or("—".into(), |v| sig(v, 3)), f),
                    bad(if f { "yes" } else { "" }, f),
                ]);
            };
            let (nt, nd, na, nal) = (n.theta.to_degrees(), n.d / s, n.a / s, n.alpha.to_degrees());
            push("θ", "deg", nt, row.theta, wrap(row.theta - nt), sd.map(|x| x.theta), "θ", 5);
            push("d", &u, nd, row.d, row.d - nd, sd.map(|x| x.d), "d", 4);
            push("a", &u, na, row.a, row.a - na, sd.map(|x| x.a), "a", 4);
            push("α", "deg", nal, row.alpha, wrap(row.alpha - nal), sd.map(|x| x.alpha), "α", 5);
            if row.beta.is_some() || n.beta.is_some() {
                let nb = n.beta.unwrap_or(0.0).to_degrees();
                let b = row.beta.unwrap_or(0.0);
                push("β", "deg", nb, b, b - nb, sd.and_then(|x| x.beta), "β", 5);
            }
        }
        tables.push(t);
    }
    let mut h = String::new();
    let _ = writeln!(h, "<section id=\"parameters\"><h2>Calibrated parameters against the nominal</h2>");
    match (&r.base_frame, &o.nominal) {
        (Some(bf), Some(_)) => {
            let _ = writeln!(h, "<p>{}</p>", esc(&bf.note));
            h.push_str(&p.table("nominal"));
        }
        (Some(_), None) => h.push_str("<p>Nominal vs calibrated: give the robot file (report --robot R.toml) for the nominal rows.</p>\n"),
        (None, Some(_)) if o.base_note.is_some() => {
            let _ = writeln!(h, "<p>{}</p>", esc(o.base_note.as_deref().unwrap_or_default()));
        }
        (None, _) => h.push_str("<p>Nominal vs calibrated: give the robot file with its nominal model (report --robot R.toml) for the table in the base frame (the tracker-frame model's frame 0 lies on axis 1, so its d₁, θ₁ and axis senses are not the nominal base frame's). The nominal model's error on the data is under the verdict.</p>\n"),
    }
    h.push_str("</section>\n");
    p.html = h;
    Some(p)
}
