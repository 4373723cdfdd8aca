//! The report's "Accuracy" section: the held-out points' error before
//! (the nominal model, registered on the calibration data) and after
//! calibration — mean, RMS, p95 and max of the 3-D error, then per axis x,
//! y, z of the error vector (mean, RMS, largest magnitude) — and, with
//! `report --iso`, the ISO 9283 figures of each model (the largest AP and
//! RP over the poses, the largest AD). Read from the verification and the
//! ISO evaluation, nothing recomputed but the per-axis statistics.

use super::table::{c, esc, sig, Table};
use super::{Ctx, Part};
use std::fmt::Write as _;

/// (mean, RMS, largest |x|) of `v`; None when empty.
fn axis_stats(v: &[f64]) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let rms = (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    let max = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    Some((mean, rms, max))
}

/// The ISO 9283 figures of each model: the largest AP and RP over the poses, the largest AD.
fn iso_summary(iso: &crate::formats::iso_file::Evaluation, u: &str) -> Option<Table> {
    let mut t = Table::new(
        "iso9283-summary",
        &format!("ISO 9283 figures per model: the largest over the test poses ({u}; k = 2 expanded uncertainty U beside each)"),
        &["model", &format!("AP max ± U ({u})"), &format!("RP max ± U ({u})"), &format!("AD max ± U ({u})")],
    );
    // (value, U) pairs: the largest value with its U
    let worst = |items: Vec<(f64, f64)>| -> String {
        let best = items.into_iter().max_by(|a, b| a.0.total_cmp(&b.0));
        best.map_or("—".into(), |(v, uu)| format!("{} ± {}", sig(v, 4), sig(uu, 2)))
    };
    for m in &iso.models {
        t.rows.push(vec![
            c(&m.model),
            c(worst(m.poses.iter().map(|p| (p.ap.value, p.ap.expanded)).collect())),
            c(worst(m.poses.iter().map(|p| (p.rp.value, p.rp.expanded)).collect())),
            c(worst(m.distances.iter().map(|d| (d.ad.value, d.ad.expanded)).collect())),
        ]);
    }
    Some(t)
}

pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let u = &cx.u;
    let mut p = Part::default();
    let mut h = String::from("<section id=\"accuracy\"><h2>Accuracy before and after calibration</h2>\n");
    match cx.verify {
        None => h.push_str(
            "<p>No held-out points were measured (axcal verify --out verify.json, then report --verify verify.json): the accuracy is known on the calibration data only (the verdict's figures).</p>\n",
        ),
        Some(v) => {
            h.push_str("<p>Error of each held-out point: the distance between the measured and the predicted position. Before: the nominal model, registered on the calibration data. After: the calibrated model.</p>\n");
            let mut t = Table::new(
                "validation-summary",
                &format!("Held-out point error before and after calibration ({u})"),
                &["", "points", &format!("mean ({u})"), &format!("RMS ({u})"), &format!("p95 ({u})"), &format!("max ({u})")],
            );
            for (name, st) in [("before (registered nominal)", v.before.as_ref()), ("after calibration", Some(&v.after))] {
                let Some(st) = st else { continue };
                t.rows.push(vec![
                    c(name),
                    c(st.count.to_string()),
                    c(sig(st.mean, 4)),
                    c(sig(st.rms, 4)),
                    c(sig(st.p95, 4)),
                    c(sig(st.max, 4)),
                ]);
            }
            if let Some(b) = &v.before {
                if v.after.rms > 0.0 {
                    let _ = writeln!(h, "<p>The RMS error is {} times smaller after calibration.</p>", sig(b.rms / v.after.rms, 3));
                }
            }
            h.push_str(&t.html());
            p.tables.push(t);
            // per axis, from the error vectors (files written before they were recorded have none)
            let comp = |k: usize, before: bool| -> Vec<f64> {
                v.points.iter().filter_map(|q| if before { q.before_xyz } else { q.after_xyz }.map(|e| e[k])).collect()
            };
            if v.points.iter().any(|q| q.after_xyz.is_some()) {
                let mut t = Table::new(
                    "accuracy-axes",
                    &format!("Held-out point error per axis of the measurement (tracker) frame, measured − predicted ({u})"),
                    &[
                        "axis",
                        &format!("before mean ({u})"),
                        &format!("before RMS ({u})"),
                        &format!("before max |e| ({u})"),
                        &format!("after mean ({u})"),
                        &format!("after RMS ({u})"),
                        &format!("after max |e| ({u})"),
                    ],
                );
                for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                    let mut row = vec![c(*axis)];
                    for before in [true, false] {
                        match axis_stats(&comp(k, before)) {
                            Some((m, r, x)) => row.extend([c(sig(m, 3)), c(sig(r, 4)), c(sig(x, 4))]),
                            None => row.extend([c("—"), c("—"), c("—")]),
                        }
                    }
                    t.rows.push(row);
                }
                h.push_str(&t.html());
                p.tables.push(t);
            } else {
                h.push_str("<p>Per-axis errors: not in this verification file (written before axcal recorded error vectors; run axcal verify again).</p>\n");
            }
        }
    }
    if let Some((iso, _)) = &cx.o.iso {
        if let Some(t) = iso_summary(iso, u) {
            let _ = writeln!(
                h,
                "<p>ISO 9283 pose accuracy AP, repeatability RP and distance accuracy AD ({}), detailed in the section \"ISO 9283 acceptance\".</p>",
                esc(&iso.measurements)
            );
            h.push_str(&t.html());
            p.tables.push(t);
        }
    }
    h.push_str("</section>\n");
    p.html = h;
    Some(p)
}
