//! `axcal report`: the calibration report an engineer hands over. One
//! self-contained HTML page (SVG inlined, no scripts, no network, a print
//! stylesheet for "print to PDF"), and beside it every plot as SVG and every
//! table as CSV.
//!
//! Sections: provenance, verdict against a tolerance, poorly determined
//! parameters, axes, DH and MDH with 1σ, targets, parameter correlations,
//! identifiability (O1-O5 named), outliers, validation per point, plots;
//! the joint-angle terms with their correction curves when the result has
//! them ([`terms`]).
//!
//! "Poorly determined" ([`poorly_determined`], also printed by `identify`):
//! a length whose 1σ exceeds the limit L, an angle whose 1σ moves a point at
//! the robot's reach R by more than L (σ·R > L), or two fitted coordinates
//! correlated beyond [`FLAG_CORRELATION`]. L is the report's tolerance when
//! given, else [`FLAG_LENGTH_MM`]; R is the largest distance of a target
//! from axis 1's point.

use crate::formats::verify::VerifyFile;
use crate::formats::ResultFile;
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::plot::{heatmap, histogram, polar, Chart, Marker, Style};
use crate::tol;
use std::fmt::Write as _;

mod iso;
mod terms;
pub use iso::IsoLimits;
pub use terms::curve_plot_name;

/// The report's flagging thresholds (reasons at [`tol::FLAG_LENGTH_MM`], [`tol::FLAG_CORRELATION`]).
pub use crate::tol::{FLAG_CORRELATION, FLAG_LENGTH_MM};

/// The report's plots (file name, SVG), tables (file name, CSV) and its HTML page.
pub struct Report {
    pub plots: Vec<(String, String)>,
    pub tables: Vec<(String, String)>,
    pub html: String,
}

/// What the report says beyond the result and the verification.
#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    /// Pass/fail limit of a validation point's error, in the result's length unit.
    pub tolerance: Option<f64>,
    /// The robot's name (from its file), if given.
    pub robot_name: Option<String>,
    /// Input files: (role, path, SHA-256 hex).
    pub inputs: Vec<(String, String, String)>,
    /// The result file as read (for fields this version does not model, e.g. provenance).
    pub raw: Option<serde_json::Value>,
    /// Date of the report (UTC, ISO 8601).
    pub date: String,
    /// The robot file's nominal DH rows (rad, mm), for the nominal-vs-calibrated table.
    pub nominal: Option<Vec<crate::kin::DhRow>>,
    /// Why the base-frame table is missing although the robot file was given.
    pub base_note: Option<String>,
    /// `iso9283 evaluate`'s JSON and the verdict's limits, for the ISO 9283 section.
    pub iso: Option<(serde_json::Value, IsoLimits)>,
}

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
        let Some(th) = v
            .as_array()
            .and_then(|a| a.iter().zip(&kinds).map(|(x, k)| x.as_f64().map(|x| k.value_from_file(x, s))).collect::<Option<Vec<f64>>>())
        else {
            continue;
        };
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
            p.push((names[i].clone(), names[j].clone(), c[i][j]));
        }
    }
    p.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    p.truncate(n);
    p
}

/// `v` to `n` significant digits, plain (no exponent) between 1e-4 and 1e7.
pub fn sig(v: f64, n: usize) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if !(-4..7).contains(&e) {
        return format!("{:.*e}", n.saturating_sub(1), v);
    }
    let dec = (n as i32 - 1 - e).max(0) as usize;
    format!("{v:.dec$}")
}

use crate::io::xml_escape as esc;

fn fixed(v: f64, p: usize) -> String {
    if v.is_finite() {
        format!("{v:.p$}")
    } else {
        "—".into()
    }
}

/// A table shown in the page and written as CSV.
struct Table {
    id: String,
    caption: String,
    head: Vec<String>,
    rows: Vec<Vec<Cell>>,
}

struct Cell {
    text: String,
    bad: bool,
}

fn c(text: impl Into<String>) -> Cell {
    Cell { text: text.into(), bad: false }
}

fn bad(text: impl Into<String>, is_bad: bool) -> Cell {
    Cell { text: text.into(), bad: is_bad }
}

impl Table {
    fn new(id: &str, caption: &str, head: &[&str]) -> Table {
        Table { id: id.into(), caption: caption.into(), head: head.iter().map(|s| s.to_string()).collect(), rows: vec![] }
    }

    fn html(&self) -> String {
        let mut h = format!(
            "<table id=\"t-{}\"><caption>{} <a class=\"csv\" href=\"{}.csv\">CSV</a></caption><thead><tr>",
            self.id, self.caption, self.id
        );
        for x in &self.head {
            let _ = write!(h, "<th>{x}</th>");
        }
        h.push_str("</tr></thead><tbody>\n");
        for r in &self.rows {
            h.push_str("<tr>");
            for x in r {
                let num = x.text.replace('−', "-").parse::<f64>().is_ok() || x.text == "—";
                let class = match (x.bad, num) {
                    (true, true) => " class=\"bad\"",
                    (true, false) => " class=\"bad t\"",
                    (false, true) => "",
                    (false, false) => " class=\"t\"",
                };
                let _ = write!(h, "<td{class}>{}</td>", esc(&x.text));
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</tbody></table>\n");
        h
    }

    fn csv(&self) -> String {
        let q = |s: &str| {
            let s = strip_tags(s).replace('−', "-");
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s
            }
        };
        let mut out = self.head.iter().map(|h| q(h)).collect::<Vec<_>>().join(",");
        out.push('\n');
        for r in &self.rows {
            out.push_str(&r.iter().map(|x| q(if x.text == "—" { "" } else { &x.text })).collect::<Vec<_>>().join(","));
            out.push('\n');
        }
        out
    }
}

fn strip_tags(s: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for ch in s.chars() {
        match ch {
            '<' => inside = true,
            '>' => inside = false,
            c if !inside => out.push(c),
            _ => {}
        }
    }
    out
}

const CSS: &str = "body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;margin:2em auto;max-width:1250px;padding:0 1em;color:#222;line-height:1.4}\
h1{margin-bottom:.2em}h2{border-bottom:2px solid #0072B2;padding-bottom:2px;margin-top:1.6em}\
table{border-collapse:collapse;margin:.6em 0 1.2em}caption{text-align:left;font-weight:bold;padding:4px 0}\
td,th{border:1px solid #ccc;padding:2px 7px;text-align:right;font-variant-numeric:tabular-nums;font-size:13px}\
th{background:#f2f2f2}td:first-child,td.t{text-align:left}.bad{color:#C00000;font-weight:bold}\
.verdict{font-size:1.3em;padding:.5em 1em;border-radius:4px;display:inline-block;margin:.3em 0}\
.pass{background:#e3f4e8;border:2px solid #009E73}.fail{background:#fbe4e4;border:2px solid #C00000}.none{background:#f2f2f2;border:2px solid #888}\
.plots{display:flex;flex-wrap:wrap;gap:12px}figure{margin:0}figcaption{font-size:12px;color:#555}\
.warn{color:#a40}.flag{color:#C00000}a.csv{font-weight:normal;font-size:11px;margin-left:.5em}dl{display:grid;grid-template-columns:max-content auto;gap:2px 14px}dt{font-weight:bold}dd{margin:0}\
@page{size:A4;margin:14mm}\
@media print{body{margin:0;max-width:none;font-size:10pt}a.csv{display:none}h2{break-after:avoid}table,figure,.verdict{break-inside:avoid}\
td,th{font-size:8.5pt;padding:1px 4px}svg{max-width:100%;height:auto}.plots{display:block}figure{margin-bottom:6mm}}";

/// Builds the report. `verify` is the JSON `axcal verify --out` writes.
pub fn build_report(r: &ResultFile, verify: Option<&VerifyFile>, o: &ReportOptions) -> Report {
    let u = r.length_unit.clone();
    let s = r.unit().to_mm();
    let limit = o.tolerance.unwrap_or(FLAG_LENGTH_MM / s);
    let flags = poorly_determined(r, limit);
    let flagged = |what: &str| flags.iter().any(|f| f.what == what);
    let mut plots: Vec<(String, String)> = Vec::new();
    let mut tables: Vec<Table> = Vec::new();
    let model = r.model();
    let kinds: Vec<JointKind> = r.axes.iter().map(|a| a.kind).collect();
    let theta_of = |pose: &str| -> Option<Vec<f64>> {
        let v = r.joint_values.get(pose)?.as_array()?;
        v.iter().zip(&kinds).map(|(x, k)| x.as_f64().map(|x| k.value_from_file(x, s))).collect::<Option<Vec<f64>>>()
    };
    // σ of one coordinate of a kept point, from the kept residuals (3-D RMS / √3)
    let sigma_pt = r.residuals.rms / 3f64.sqrt();

    // ---- plots: residuals per sweep, kept and rejected apart, y range set by the kept points
    for sw in &r.sweeps {
        let j = sw.joint - 1;
        let rev = kinds.get(j) == Some(&JointKind::Revolute);
        let mut c = Chart::new(
            &format!("sweep {} (joint {}): residual per point", sw.sweep, sw.joint),
            &if rev { "joint value (deg)".to_string() } else { format!("joint value ({u})") },
            &format!("|residual| ({u})"),
        );
        let mut pol: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        let mut rejected = Vec::new();
        let mut kept_max = 0.0f64;
        for (tname, tref) in &model.targets {
            let mut pts = Vec::new();
            let mut pp = Vec::new();
            for pid in &sw.pose_ids {
                let Some(p) = r.residuals.points.iter().find(|p| &p.pose == pid && &p.target == tname) else { continue };
                let Some(th) = theta_of(pid) else { continue };
                let res = Vec3::from(p.r);
                let xv = if rev { th[j].to_degrees() } else { th[j] / s };
                if p.outlier {
                    rejected.push((xv, res.norm()));
                    continue;
                }
                kept_max = kept_max.max(res.norm());
                pts.push((xv, res.norm()));
                if rev {
                    let pred = model.chain.predict(&th, tref);
                    let axes = model.chain.axes_at(&th);
                    let rho = pred - axes[j].foot(&pred);
                    if rho.norm() > tol::ON_AXIS_MM {
                        pp.push((th[j], res.dot(&rho.normalize())));
                    }
                }
            }
            c.add(&format!("target {tname}"), pts, Style::Points);
            pol.push((tname.clone(), pp));
        }
        if !rejected.is_empty() {
            let sr = c.add("rejected (outlier)", rejected, Style::Points);
            sr.marker = Marker::Cross;
            sr.color = "#C00000";
            c.y.range = Some((0.0, 1.15 * kept_max.max(1e-12)));
        }
        plots.push((format!("residuals_sweep_{}.svg", sw.sweep), c.render()));
        if rev {
            let series: Vec<(&str, Vec<(f64, f64)>)> = pol.iter().map(|(n, p)| (n.as_str(), p.clone())).collect();
            plots.push((
                format!("polar_sweep_{}.svg", sw.sweep),
                polar(&format!("sweep {} (joint {}): radial residuals", sw.sweep, sw.joint), &series, &u),
            ));
        }
    }
    if r.sweeps.is_empty() && !r.residuals.points.is_empty() {
        let mut c = Chart::new("residual per point (free poses)", "point (file order)", &format!("|residual| ({u})"));
        let (mut kept, mut rej) = (Vec::new(), Vec::new());
        for (i, p) in r.residuals.points.iter().enumerate() {
            let v = (i as f64, Vec3::from(p.r).norm());
            if p.outlier {
                rej.push(v)
            } else {
                kept.push(v)
            }
        }
        let kept_max = kept.iter().map(|p| p.1).fold(0.0f64, f64::max);
        c.add("kept", kept, Style::Points);
        if !rej.is_empty() {
            let sr = c.add("rejected (outlier)", rej, Style::Points);
            sr.marker = Marker::Cross;
            sr.color = "#C00000";
            c.y.range = Some((0.0, 1.15 * kept_max.max(1e-12)));
        }
        plots.push(("residuals_poses.svg".into(), c.render()));
    }
    let vpts: Vec<(String, String, f64, Option<f64>)> =
        verify.map(|v| v.points.iter().map(|p| (p.pose.clone(), p.target.clone(), p.after, p.before)).collect()).unwrap_or_default();
    if verify.is_some() {
        let after: Vec<f64> = vpts.iter().map(|p| p.2).collect();
        let before: Vec<f64> = vpts.iter().filter_map(|p| p.3).collect();
        plots.push((
            "verify_histogram_after.svg".into(),
            histogram("validation: errors after calibration", &format!("|error| ({u})"), "after", &after, 40, "#0072B2"),
        ));
        if !before.is_empty() {
            plots.push((
                "verify_histogram_before.svg".into(),
                histogram("validation: errors before (registered nominal)", &format!("|error| ({u})"), "before", &before, 40, "#D55E00"),
            ));
        }
        let mut c = Chart::new("validation: error per held-out point", "point (file order)", &format!("|error| ({u}, log scale)"));
        c.y.log = true;
        c.width = 720.0;
        if !before.is_empty() {
            c.add("before", vpts.iter().enumerate().filter_map(|(i, p)| p.3.map(|b| (i as f64, b))).collect(), Style::Points);
            for (i, p) in vpts.iter().enumerate() {
                if let Some(b) = p.3 {
                    c.bars.push((i as f64, p.2.min(b), p.2.max(b), "#cccccc"));
                }
            }
        }
        c.add("after", after.iter().enumerate().map(|(i, e)| (i as f64, *e)).collect(), Style::Points);
        if let Some(t) = o.tolerance {
            c.hline = Some((t, format!("tolerance {} {u}", sig(t, 3))));
        }
        plots.push(("verify_points.svg".into(), c.render()));
    }
    if let Some(id) = &r.identifiability {
        let mut c = Chart::new(
            "singular values of the whitened Jacobian",
            "index (1 = largest)",
            "singular value (whitened residual per parameter unit)",
        );
        c.y.log = true;
        c.add("σᵢ", id.singular_values.iter().enumerate().map(|(i, v)| ((i + 1) as f64, *v)).collect(), Style::LinePoints);
        plots.push(("singular_values.svg".into(), c.render()));
        if !id.correlation.is_empty() {
            plots.push((
                "correlation.svg".into(),
                heatmap("correlation of the fitted coordinates", &id.parameter_names, &id.correlation, FLAG_CORRELATION),
            ));
        }
    }

    // ---- tables
    let mut t = Table::new(
        "axes",
        &format!("Joint axes at the reference configuration (tracker frame, {u})"),
        &[
            "joint",
            "kind",
            "point x",
            "point y",
            "point z",
            "direction x",
            "direction y",
            "direction z",
            "direction 1σ (µrad)",
            "direction 1σ (deg)",
            &format!("point 1σ ({u})"),
            "poorly determined",
        ],
    );
    for a in &r.axes {
        let (fd, fp) = (flagged(&format!("axis {} direction", a.joint)), flagged(&format!("axis {} position", a.joint)));
        t.rows.push(vec![
            c(a.joint.to_string()),
            c(if a.kind == JointKind::Revolute { "R" } else { "P" }),
            c(fixed(a.point[0], 4)),
            c(fixed(a.point[1], 4)),
            c(fixed(a.point[2], 4)),
            c(fixed(a.direction[0], 7)),
            c(fixed(a.direction[1], 7)),
            c(fixed(a.direction[2], 7)),
            bad(a.direction_std_urad.map_or("—".into(), |v| sig(v, 4)), fd),
            bad(a.direction_std_urad.map_or("—".into(), |v| sig((v * 1e-6).to_degrees(), 3)), fd),
            bad(a.point_std.map_or("—".into(), |v| sig(v, 3)), fp),
            bad([(fd, "direction"), (fp, "position")].iter().filter(|x| x.0).map(|x| x.1).collect::<Vec<_>>().join(", "), fd || fp),
        ]);
    }
    tables.push(t);
    let mut t = Table::new(
        "dh",
        &format!("Standard DH (frame 0 on axis 1, tracker-frame axes; deg, {u}; Hayati β on near-parallel axes)"),
        &["joint", "θ", "θ 1σ", "d", "d 1σ", "a", "a 1σ", "α", "α 1σ", "β", "β 1σ", "poorly determined"],
    );
    for d in &r.dh {
        let sd = d.std.as_ref();
        let f = |k: &str| flagged(&format!("DH row {} {k}", d.joint));
        let sdc = |v: Option<f64>, k: &str| bad(v.map_or("—".into(), |v| sig(v, 3)), f(k));
        let list: Vec<&str> = ["θ", "d", "a", "α", "β"].into_iter().filter(|k| f(k)).collect();
        t.rows.push(vec![
            c(d.joint.to_string()),
            c(fixed(d.theta, 5)),
            sdc(sd.map(|x| x.theta), "θ"),
            c(fixed(d.d, 4)),
            sdc(sd.map(|x| x.d), "d"),
            c(fixed(d.a, 4)),
            sdc(sd.map(|x| x.a), "a"),
            c(fixed(d.alpha, 5)),
            sdc(sd.map(|x| x.alpha), "α"),
            c(d.beta.map_or(String::new(), |b| fixed(b, 5))),
            if d.beta.is_some() { sdc(sd.and_then(|x| x.beta), "β") } else { c("") },
            bad(list.join(", "), !list.is_empty()),
        ]);
    }
    tables.push(t);
    let mut t = Table::new(
        "mdh",
        &format!("Modified DH (Craig; deg, {u}), 1σ re-indexed from the DH rows"),
        &["joint", "α(i−1)", "α 1σ", "a(i−1)", "a 1σ", "β(i−1)", "β 1σ", "θ", "θ 1σ", "d", "d 1σ"],
    );
    for d in &r.mdh {
        let sd = d.std.as_ref();
        let sc = |v: Option<f64>| c(v.map_or("—".into(), |v| sig(v, 3)));
        t.rows.push(vec![
            c(d.joint.to_string()),
            c(fixed(d.alpha, 5)),
            sc(sd.map(|x| x.alpha)),
            c(fixed(d.a, 4)),
            sc(sd.map(|x| x.a)),
            c(d.beta.map_or(String::new(), |b| fixed(b, 5))),
            if d.beta.is_some() { sc(sd.and_then(|x| x.beta)) } else { c("") },
            c(fixed(d.theta, 5)),
            sc(sd.map(|x| x.theta)),
            c(fixed(d.d, 4)),
            sc(sd.map(|x| x.d)),
        ]);
    }
    tables.push(t);
    let mut t = Table::new(
        "targets",
        &format!("Targets at the reference configuration (tracker frame, {u})"),
        &["target", "x", "y", "z", &format!("1σ ({u})")],
    );
    for (name, p) in r.target_list() {
        let sd = r.target_std.get(&name).and_then(|v| v.as_f64());
        let f = flagged(&format!("target {name}"));
        t.rows.push(vec![
            c(name.clone()),
            c(fixed(p.x / s, 4)),
            c(fixed(p.y / s, 4)),
            c(fixed(p.z / s, 4)),
            bad(sd.map_or("—".into(), |v| sig(v, 3)), f),
        ]);
    }
    tables.push(t);
    if !r.sweeps.is_empty() {
        let mut t = Table::new(
            "sweeps",
            &format!("Sweeps (range in deg for R, {u} for P)"),
            &["sweep", "joint", "poses", "range", &format!("residual RMS ({u})")],
        );
        for w in &r.sweeps {
            t.rows.push(vec![c(w.sweep.clone()), c(w.joint.to_string()), c(w.poses.to_string()), c(fixed(w.range, 2)), c(sig(w.rms, 4))]);
        }
        tables.push(t);
    }
    let mut t = Table::new(
        "outliers",
        &format!("Rejected points (size: |residual| in {u} and in σ = kept-residual RMS / √3 = {} {u})", sig(sigma_pt, 3)),
        &["pose", "target", &format!("|residual| ({u})"), "size (σ)"],
    );
    for p in r.residuals.points.iter().filter(|p| p.outlier) {
        let n = Vec3::from(p.r).norm();
        t.rows.push(vec![
            c(p.pose.clone()),
            c(p.target.clone()),
            c(sig(n, 4)),
            c(if sigma_pt > 0.0 { sig(n / sigma_pt, 3) } else { "—".into() }),
        ]);
    }
    if r.residuals.points.is_empty() {
        for op in &r.residuals.outlier_points {
            t.rows.push(vec![c(op.pose.clone()), c(op.target.clone()), c("—"), c("—")]);
        }
    }
    let n_outliers = t.rows.len().max(r.residuals.outliers);
    tables.push(t);
    if let Some(id) = &r.identifiability {
        let mut t = Table::new(
            "observability",
            "Observability indices (Sun &amp; Hollerbach 2008) of the whitened Jacobian, singular values σ₁ ≥ … ≥ σ_L, m residuals",
            &["index", "value", "what it measures"],
        );
        let o = id.observability;
        for (k, v, what) in [
            ("O1", o[0], "(σ₁σ₂…σ_L)^(1/L) / √m, Borm & Menq: the overall information per measurement (larger is better)"),
            (
                "O2",
                o[1],
                "σ_L/σ₁, the inverse condition number (Driels & Pathre): how evenly the parameters are determined (1 = all equally)",
            ),
            ("O3", o[2], "σ_L, the minimum singular value (Nahvi): sensitivity of the worst-determined direction"),
            ("O4", o[3], "σ_L²/σ₁, the noise amplification index (Nahvi & Hollerbach): weighs both"),
            ("O5", o[4], "1/(1/σ₁ + … + 1/σ_L) (Sun &amp; Hollerbach): dominated by the weakest directions"),
        ] {
            t.rows.push(vec![c(k), c(sig(v, 4)), c(what)]);
        }
        tables.push(t);
        let mut t = Table::new("correlations", "Strongest correlations between fitted coordinates", &["coordinate", "with", "ρ"]);
        for (a, b, rho) in strongest_pairs(r, 8) {
            t.rows.push(vec![c(a), c(b), bad(format!("{rho:.3}"), rho.abs() > FLAG_CORRELATION)]);
        }
        tables.push(t);
    }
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
                let f = flagged(&format!("DH row {} {key}", row.joint));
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
    let tol = o.tolerance;
    let mut t = Table::new(
        "validation",
        &format!("Validation: error of each held-out point ({u})"),
        &["pose", "target", &format!("before ({u})"), &format!("after ({u})"), "within tolerance"],
    );
    for (pose, target, after, before) in &vpts {
        let verdict = tol.map_or(String::new(), |t| if *after <= t { "pass".into() } else { "FAIL".into() });
        let fail = tol.is_some_and(|t| *after > t);
        t.rows.push(vec![
            c(pose.clone()),
            c(target.clone()),
            c(before.map_or("—".into(), |b| sig(b, 4))),
            bad(sig(*after, 4), fail),
            bad(verdict, fail),
        ]);
    }
    if let Some(v) = verify {
        tables.push(t);
        let mut t = Table::new("validation-summary", &format!("Validation summary ({u})"), &["", "points", "mean", "RMS", "p95", "max"]);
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
        tables.push(t);
    }

    let terms = terms::section(r);
    if let Some(ts) = &terms {
        plots.extend(ts.plots.iter().cloned());
    }
    let iso = o.iso.as_ref().and_then(|(v, l)| iso::section(v, l));
    if let Some(is) = &iso {
        plots.extend(is.plots.iter().cloned());
    }
    // ---- page
    let title = format!("Calibration report{}", o.robot_name.as_ref().map_or(String::new(), |n| format!(": {n}")));
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{CSS}</style></head><body>\n",
        esc(&title)
    );
    let _ = writeln!(h, "<h1>{}</h1>", esc(&title));
    // provenance
    let _ = writeln!(h, "<section id=\"provenance\"><h2>Provenance</h2><dl>");
    let mut dl = |k: &str, v: String| {
        let _ = writeln!(h, "<dt>{}</dt><dd>{v}</dd>", esc(k));
    };
    dl("robot", esc(o.robot_name.as_deref().unwrap_or("not given (report --robot R.toml)")));
    dl("report date (UTC)", esc(&o.date));
    dl("estimator", esc(&r.method));
    dl("identified by", format!("axcal {}", esc(if r.axcal_version.is_empty() { "(version not recorded)" } else { &r.axcal_version })));
    dl("report by", format!("axcal {}", env!("CARGO_PKG_VERSION")));
    dl("units", format!("lengths in {}, angles in degrees unless stated", esc(&u)));
    for (role, path, hash) in &o.inputs {
        dl(role, format!("{} <br><small>SHA-256 {}</small>", esc(path), esc(hash)));
    }
    dl("tolerance", tol.map_or("not given (report --tolerance MM)".into(), |t| format!("{} {}", sig(t, 4), esc(&u))));
    match o.raw.as_ref().and_then(|v| v.get("provenance")) {
        Some(p) => dl("identify's provenance", provenance_html(p)),
        None => {
            dl("identify's provenance", "not recorded in this result (input files, their hashes and identify's options are unknown)".into())
        }
    }
    h.push_str("</dl></section>\n");
    // verdict
    h.push_str("<section id=\"summary\"><h2>Summary</h2>\n");
    match (tol, verify.is_some()) {
        (Some(t), true) if !vpts.is_empty() => {
            let n_fail = vpts.iter().filter(|p| p.2 > t).count();
            let max = vpts.iter().map(|p| p.2).fold(0.0f64, f64::max);
            let _ = writeln!(
                h,
                "<p class=\"verdict {}\"><b>{}</b>: {} of {} held-out points within {} {u} (largest error {} {u})</p>",
                if n_fail == 0 { "pass" } else { "fail" },
                if n_fail == 0 { "PASS" } else { "FAIL" },
                vpts.len() - n_fail,
                vpts.len(),
                sig(t, 4),
                sig(max, 4)
            );
        }
        (Some(_), _) => {
            let _ = writeln!(h, "<p class=\"verdict none\"><b>NO VERDICT</b>: no validation points (report --verify verify.json from axcal verify --out)</p>");
        }
        (None, _) => {
            let _ = writeln!(h, "<p class=\"verdict none\"><b>NO VERDICT</b>: no tolerance given (report --tolerance MM)</p>");
        }
    }
    let res = &r.residuals;
    h.push_str("<ul>");
    let _ = writeln!(
        h,
        "<li>calibration residuals: {} points kept, RMS {} {u}, max {} {u}; {} rejected as outliers</li>",
        res.count,
        sig(res.rms, 4),
        sig(res.max, 4),
        n_outliers
    );
    if let Some(n) = r.nominal_rms {
        let _ = writeln!(h, "<li>the nominal model, registered on the same data: RMS {} {u}</li>", sig(n, 4));
    }
    if let (Some(sh), Some(unit)) = (r.sigma_hat, &r.sigma_hat_unit) {
        let _ = writeln!(
            h,
            "<li>a-posteriori σ̂: {} (uncertainties below are scaled by it)</li>",
            if unit == "noise model" {
                format!("{} × the noise model", sig(sh, 4))
            } else {
                format!("{} {} per coordinate", sig(sh, 4), esc(unit))
            }
        );
    }
    if let Some(v) = verify {
        let _ = writeln!(
            h,
            "<li>validation RMS: {}after calibration {} {u}</li>",
            v.before.as_ref().map_or(String::new(), |b| format!("before {} {u}, ", sig(b.rms, 4))),
            sig(v.after.rms, 4)
        );
    }
    let _ = writeln!(
        h,
        "<li class=\"{}\">{} poorly determined parameter{} (below)</li>",
        if flags.is_empty() { "" } else { "flag" },
        flags.len(),
        if flags.len() == 1 { "" } else { "s" }
    );
    h.push_str("</ul>\n");
    for w in &r.warnings {
        let _ = writeln!(h, "<p class=\"warn\">{}</p>", esc(w));
    }
    h.push_str("</section>\n");
    // flags
    let _ = writeln!(h, "<section id=\"flags\"><h2>Poorly determined parameters</h2><p>Rule: {}.</p>", esc(&flag_rule(r, limit)));
    if flags.is_empty() {
        h.push_str("<p>None: every fitted parameter is determined within these limits.</p>\n");
    } else {
        h.push_str("<ul>\n");
        for f in &flags {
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
    let table = |id: &str| tables.iter().find(|t| t.id == id).map(|t| t.html()).unwrap_or_default();
    let figure = |name: &str| {
        plots.iter().find(|p| p.0 == name).map_or(String::new(), |(n, svg)| {
            format!("<figure id=\"{}\">{}<figcaption>{}</figcaption></figure>\n", esc(n), svg.trim_end(), esc(n))
        })
    };
    let _ = writeln!(h, "<section id=\"parameters\"><h2>Calibrated parameters</h2>");
    match (&r.base_frame, &o.nominal) {
        (Some(bf), Some(_)) => {
            let _ = writeln!(h, "<p>{}</p>", esc(&bf.note));
            h.push_str(&table("nominal"));
        }
        (Some(_), None) => h.push_str("<p>Nominal vs calibrated: give the robot file (report --robot R.toml) for the nominal rows.</p>\n"),
        (None, Some(_)) if o.base_note.is_some() => {
            let _ = writeln!(h, "<p>{}</p>", esc(o.base_note.as_deref().unwrap_or_default()));
        }
        (None, _) => h.push_str("<p>Nominal vs calibrated: give the robot file with its nominal model (report --robot R.toml) for the table in the base frame (frame 0 below lies on axis 1 in the tracker frame, so its d₁, θ₁ and axis senses are not the nominal base frame's). The nominal model's error on the data is in the summary.</p>\n"),
    }
    h.push_str(&table("axes"));
    h.push_str(&table("dh"));
    h.push_str(&table("mdh"));
    h.push_str(&table("targets"));
    h.push_str(&table("sweeps"));
    h.push_str("</section>\n");
    if let Some(ts) = &terms {
        h.push_str(&ts.html);
    }
    if let Some(is) = &iso {
        h.push_str(&is.html);
    }
    if let Some(id) = &r.identifiability {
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
        h.push_str(&table("correlations"));
        h.push_str(&figure("correlation.svg"));
        h.push_str("</section>\n");
        let _ = writeln!(
            h,
            "<section id=\"identifiability\"><h2>Identifiability</h2><p>{} residuals, {} parameters (per-pose joint values profiled out), condition number {}.</p>",
            id.residuals,
            id.parameters,
            sig(id.condition_number, 4)
        );
        h.push_str(&table("observability"));
        if id.unidentifiable.is_empty() {
            h.push_str("<p>The whitened Jacobian has full rank: no combination of parameters is left undetermined.</p>\n");
        }
        h.push_str(&figure("singular_values.svg"));
        h.push_str("</section>\n");
    }
    let _ = writeln!(h, "<section id=\"outliers\"><h2>Outliers</h2>");
    if n_outliers == 0 {
        h.push_str("<p>No point was rejected.</p>\n");
    }
    h.push_str(&table("outliers"));
    h.push_str("</section>\n");
    let _ = writeln!(h, "<section id=\"validation\"><h2>Validation on held-out poses</h2>");
    if verify.is_none() {
        h.push_str("<p>No verification given (axcal verify --out verify.json, then report --verify verify.json).</p>\n");
    } else {
        h.push_str("<p>Before: the nominal model registered on the calibration data. After: the calibrated model.</p>\n");
        h.push_str(&table("validation-summary"));
        h.push_str(&figure("verify_points.svg"));
        h.push_str("<div class=\"plots\">");
        h.push_str(&figure("verify_histogram_before.svg"));
        h.push_str(&figure("verify_histogram_after.svg"));
        h.push_str("</div>");
        h.push_str(&table("validation"));
    }
    h.push_str("</section>\n<section id=\"plots\"><h2>Residual plots</h2><div class=\"plots\">\n");
    for (name, _) in plots.iter().filter(|p| p.0.starts_with("residuals_") || p.0.starts_with("polar_")) {
        h.push_str(&figure(name));
    }
    h.push_str("</div></section>\n</body></html>\n");
    let tables = tables
        .iter()
        .chain(terms.iter().flat_map(|t| &t.tables))
        .chain(iso.iter().flat_map(|t| &t.tables))
        .map(|t| (format!("{}.csv", t.id), t.csv()))
        .collect();
    Report { plots, tables, html: h }
}

/// identify's provenance object (whatever it holds) as a definition list.
fn provenance_html(p: &serde_json::Value) -> String {
    match p {
        serde_json::Value::Object(m) => {
            let mut out = String::from("<dl>");
            for (k, v) in m {
                let _ = write!(out, "<dt>{}</dt><dd>{}</dd>", esc(k), provenance_html(v));
            }
            out.push_str("</dl>");
            out
        }
        serde_json::Value::Array(a) => a.iter().map(provenance_html).collect::<Vec<_>>().join("<br>"),
        serde_json::Value::String(s) => esc(s),
        v => esc(&v.to_string()),
    }
}

/// SHA-256 of the report's input files: the one implementation in [`crate::io::hash`].
pub use crate::io::hash::sha256_hex;

/// The current UTC time as "YYYY-MM-DD HH:MM:SS UTC" (civil from days, Hinnant).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86400), secs.rem_euclid(86400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC", rem / 3600, rem % 3600 / 60, rem % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(22.98398, 4), "22.98");
        assert_eq!(sig(0.0123456, 3), "0.0123");
        assert_eq!(sig(129610.46, 4), "129610");
        assert_eq!(sig(1.5e-9, 3), "1.50e-9");
    }
}
