//! `axcal report`: a self-contained HTML page (SVG inlined, no network) and
//! the same plots as SVG files, from a result and optionally a verification.

use super::result::ResultFile;
use super::svg::{histogram, polar, Chart, Style};
use crate::geom::Vec3;
use crate::kin::JointKind;
use std::fmt::Write as _;

/// The report's plots (file name, SVG) and its HTML page.
pub struct Report {
    pub plots: Vec<(String, String)>,
    pub html: String,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn num(v: f64, p: usize) -> String {
    format!("{v:.p$}")
}

/// Builds the report. `verify` is the JSON `axcal verify --out` writes.
pub fn build_report(r: &ResultFile, verify: Option<&serde_json::Value>) -> Report {
    let u = r.length_unit.clone();
    let s = r.unit().to_mm();
    let mut plots: Vec<(String, String)> = Vec::new();
    let model = r.model();
    let kinds: Vec<JointKind> = r.axes.iter().map(|a| a.kind).collect();
    let theta_of = |pose: &str| -> Option<Vec<f64>> {
        let v = r.joint_values.get(pose)?.as_array()?;
        v.iter().zip(&kinds).map(|(x, k)| x.as_f64().map(|x| k.value_from_file(x, s))).collect::<Option<Vec<f64>>>()
    };
    // Per sweep: residual norm per target against the joint value, and a polar view.
    for sw in &r.sweeps {
        let j = sw.joint - 1;
        let mut c = Chart::new(
            &format!("sweep {} (joint {}): residuals", sw.sweep, sw.joint),
            if kinds[j] == JointKind::Revolute { "joint value (deg)" } else { "joint value" },
            &format!("|residual| ({u})"),
        );
        let mut pol: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        for (tname, tref) in &model.targets {
            let mut pts = Vec::new();
            let mut pp = Vec::new();
            for pid in &sw.pose_ids {
                let Some(p) = r.residuals.points.iter().find(|p| &p.pose == pid && &p.target == tname) else { continue };
                let Some(th) = theta_of(pid) else { continue };
                let res = Vec3::from(p.r);
                let xv = if kinds[j] == JointKind::Revolute { th[j].to_degrees() } else { th[j] / s };
                pts.push((xv, res.norm()));
                if kinds[j] == JointKind::Revolute {
                    // radial component of the residual about the sweep's axis
                    let pred = model.chain.predict(&th, tref);
                    let axes = model.chain.axes_at(&th);
                    let rho = pred - axes[j].foot(&pred);
                    if rho.norm() > 1e-9 {
                        pp.push((th[j], res.dot(&rho.normalize()) * s / s));
                    }
                }
            }
            c.add(tname, pts, Style::LinePoints);
            pol.push((tname.clone(), pp));
        }
        plots.push((format!("residuals_sweep_{}.svg", sw.sweep), c.render()));
        if kinds[j] == JointKind::Revolute {
            let series: Vec<(&str, Vec<(f64, f64)>)> = pol.iter().map(|(n, p)| (n.as_str(), p.clone())).collect();
            plots.push((
                format!("polar_sweep_{}.svg", sw.sweep),
                polar(&format!("sweep {} (joint {}): radial residuals", sw.sweep, sw.joint), &series, &u),
            ));
        }
    }
    if r.sweeps.is_empty() && !r.residuals.points.is_empty() {
        let mut c = Chart::new("residuals per pose", "pose (file order)", &format!("|residual| ({u})"));
        let pts = r.residuals.points.iter().enumerate().map(|(i, p)| (i as f64, Vec3::from(p.r).norm())).collect();
        c.add("all targets", pts, Style::Points);
        plots.push(("residuals_poses.svg".into(), c.render()));
    }
    if let Some(v) = verify {
        let pts = v["points"].as_array().cloned().unwrap_or_default();
        let after: Vec<f64> = pts.iter().filter_map(|p| p["after"].as_f64()).collect();
        let before: Vec<f64> = pts.iter().filter_map(|p| p["before"].as_f64()).collect();
        plots.push((
            "verify_histogram_after.svg".into(),
            histogram("verification: errors after calibration", &format!("|error| ({u})"), "after", &after, 40, "#0072B2"),
        ));
        if !before.is_empty() {
            plots.push((
                "verify_histogram_before.svg".into(),
                histogram("verification: errors before (registered nominal)", &format!("|error| ({u})"), "before", &before, 40, "#D55E00"),
            ));
        }
        let mut c = Chart::new("verification: error per held-out point", "point", &format!("|error| ({u})"));
        c.y.log = true;
        c.add("after", after.iter().enumerate().map(|(i, e)| (i as f64, *e)).collect(), Style::Points);
        if !before.is_empty() {
            c.add("before", before.iter().enumerate().map(|(i, e)| (i as f64, *e)).collect(), Style::Points);
            for (i, (a, b)) in after.iter().zip(&before).enumerate() {
                c.bars.push((i as f64, a.min(*b), a.max(*b), "#bbbbbb"));
            }
        }
        plots.push(("verify_points.svg".into(), c.render()));
    }
    if let Some(id) = &r.identifiability {
        let mut c = Chart::new("singular values of the whitened Jacobian", "index", "singular value");
        c.y.log = true;
        c.add("σ_i", id.singular_values.iter().enumerate().map(|(i, v)| ((i + 1) as f64, *v)).collect(), Style::LinePoints);
        plots.push(("singular_values.svg".into(), c.render()));
    }

    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>axcal report</title><style>body{{font-family:sans-serif;margin:2em;max-width:1300px;color:#222}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right;font-variant-numeric:tabular-nums}}th{{background:#f2f2f2}}.plots{{display:flex;flex-wrap:wrap;gap:12px}}.warn{{color:#a40}}</style></head><body>\n"
    );
    let _ = writeln!(
        h,
        "<h1>axcal calibration report</h1><p>method <b>{}</b>, axcal {}, lengths in {u}, angles in degrees.</p>",
        esc(&r.method),
        esc(&r.axcal_version)
    );
    let res = &r.residuals;
    let _ = writeln!(
        h,
        "<h2>Residuals</h2><p>{} points, RMS {} {u}, max {} {u}, {} outliers rejected.</p>",
        res.count,
        num(res.rms, 4),
        num(res.max, 4),
        res.outliers
    );
    if let (Some(sh), Some(unit)) = (r.sigma_hat, &r.sigma_hat_unit) {
        let _ = writeln!(
            h,
            "<p>a-posteriori σ: {} {}</p>",
            num(sh, 4),
            if unit == "noise model" { "× the noise model" } else { unit.as_str() }
        );
    }
    for w in &r.warnings {
        let _ = writeln!(h, "<p class=\"warn\">{}</p>", esc(w));
    }
    let _ = writeln!(h, "<h2>Axes (reference configuration, tracker frame)</h2><table><tr><th>joint</th><th>kind</th><th>point</th><th>direction</th><th>direction σ (µrad)</th><th>point σ ({u})</th></tr>");
    for a in &r.axes {
        let opt = |v: Option<f64>, p| v.map_or("—".to_string(), |v| num(v, p));
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{:.4}, {:.4}, {:.4}</td><td>{:.7}, {:.7}, {:.7}</td><td>{}</td><td>{}</td></tr>",
            a.joint,
            if a.kind == JointKind::Revolute { "R" } else { "P" },
            a.point[0],
            a.point[1],
            a.point[2],
            a.direction[0],
            a.direction[1],
            a.direction[2],
            opt(a.direction_std_urad, 2),
            opt(a.point_std, 5)
        );
    }
    h.push_str("</table>\n");
    let pm = |v: f64, sd: Option<f64>, p: usize| sd.map_or(num(v, p), |sd| format!("{} ± {}", num(v, p), num(sd, p)));
    let _ = writeln!(h, "<h2>Standard DH (Hayati β on near-parallel axes)</h2><table><tr><th>joint</th><th>θ</th><th>d</th><th>a</th><th>α</th><th>β</th></tr>");
    for d in &r.dh {
        let sd = d.std.as_ref();
        let beta = d.beta.map_or(String::new(), |b| pm(b, sd.and_then(|x| x.beta), 5));
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            d.joint,
            pm(d.theta, sd.map(|x| x.theta), 5),
            pm(d.d, sd.map(|x| x.d), 4),
            pm(d.a, sd.map(|x| x.a), 4),
            pm(d.alpha, sd.map(|x| x.alpha), 5),
            beta
        );
    }
    h.push_str("</table>\n");
    let _ = writeln!(h, "<h2>Modified DH (Craig)</h2><table><tr><th>joint</th><th>α<sub>i−1</sub></th><th>a<sub>i−1</sub></th><th>β<sub>i−1</sub></th><th>θ</th><th>d</th></tr>");
    for d in &r.mdh {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{:.5}</td><td>{:.4}</td><td>{}</td><td>{:.5}</td><td>{:.4}</td></tr>",
            d.joint,
            d.alpha,
            d.a,
            d.beta.map_or(String::new(), |b| format!("{b:.5}")),
            d.theta,
            d.d
        );
    }
    h.push_str("</table>\n");
    if let Some(id) = &r.identifiability {
        let o = id.observability;
        let _ = writeln!(h, "<h2>Identifiability</h2><p>{} residuals, {} parameters, condition number {:.3e}; O1 {:.3e}, O2 {:.3e}, O3 {:.3e}, O4 {:.3e}, O5 {:.3e}.</p>", id.residuals, id.parameters, id.condition_number, o[0], o[1], o[2], o[3], o[4]);
        for s in &id.unidentifiable {
            let _ = writeln!(h, "<p class=\"warn\">{}</p>", esc(s));
        }
    }
    if let Some(v) = verify {
        let row = |name: &str, s: &serde_json::Value| {
            format!(
                "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                s["mean"].as_f64().map_or("—".into(), |x| num(x, 4)),
                s["rms"].as_f64().map_or("—".into(), |x| num(x, 4)),
                s["p95"].as_f64().map_or("—".into(), |x| num(x, 4)),
                s["max"].as_f64().map_or("—".into(), |x| num(x, 4))
            )
        };
        let _ = writeln!(
            h,
            "<h2>Verification on held-out poses</h2><table><tr><th></th><th>mean</th><th>RMS</th><th>p95</th><th>max</th></tr>{}{}</table>",
            if v["before"].is_null() { String::new() } else { row("before", &v["before"]) },
            row("after", &v["after"])
        );
    }
    if !res.outlier_points.is_empty() {
        let _ = writeln!(
            h,
            "<h2>Rejected points</h2><p>{}</p>",
            res.outlier_points.iter().map(|o| format!("{} / {}", esc(&o.pose), esc(&o.target))).collect::<Vec<_>>().join(", ")
        );
    }
    h.push_str("<h2>Plots</h2><div class=\"plots\">\n");
    for (name, svg) in &plots {
        let _ = writeln!(h, "<figure id=\"{}\">{}<figcaption>{}</figcaption></figure>", esc(name), svg.trim_end(), esc(name));
    }
    h.push_str("</div></body></html>\n");
    Report { plots, html: h }
}
