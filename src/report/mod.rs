//! `axcal report`: the calibration report an engineer hands over. One
//! self-contained HTML page (SVG inlined, no scripts, no network, a print
//! stylesheet for "print to PDF": [`style`]), and beside it every plot as
//! SVG and every table as CSV.
//!
//! The page is a list of sections ([`SECTIONS`]), one file each, in page
//! order; each gets the same [`Ctx`] (the result, the verification, the
//! options and what several sections share: the flags, the validation
//! points) and returns its [`Part`] (HTML, plots, tables), or None to be
//! left out. Adding a section is a new file here and one line in
//! [`SECTIONS`] (docs/architecture.md, "A report section").
//!
//! The building blocks are in [`table`] (tables, cells, number formats);
//! "poorly determined" is defined in [`flags`].

use crate::formats::report_meta::ReportMeta;
use crate::formats::verify::VerifyFile;
use crate::formats::ResultFile;
use crate::kin::JointKind;

mod accuracy;
mod correlation;
mod decided;
mod drift;
mod flags;
mod identifiability;
mod iso;
mod joint_tables;
mod model;
mod outliers;
mod parameters;
mod plots;
mod provenance;
mod style;
mod table;
mod terms;
mod title;
mod validation;
mod variance;
mod verdict;

pub use flags::{flag_rule, poorly_determined, reach, strongest_pairs, Flag};
pub use iso::IsoLimits;
pub use table::sig;
pub use terms::curve_plot_name;

/// The report's flagging thresholds (reasons at [`crate::tol::FLAG_LENGTH_MM`], [`crate::tol::FLAG_CORRELATION`]).
pub use crate::tol::{FLAG_CORRELATION, FLAG_LENGTH_MM};

use table::{esc, Table};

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
    pub iso: Option<(crate::formats::iso_file::Evaluation, IsoLimits)>,
    /// The title block: customer, robot model and serial, tracker, operator, date, temperature.
    pub meta: ReportMeta,
}

/// What every section is given: the inputs, and what several of them share.
struct Ctx<'a> {
    pub r: &'a ResultFile,
    pub verify: Option<&'a VerifyFile>,
    pub o: &'a ReportOptions,
    /// The result's length unit ("mm", "m", ...) and its size in mm.
    pub u: String,
    pub s: f64,
    /// The flagging limit (the tolerance, else [`FLAG_LENGTH_MM`]), length unit.
    pub limit: f64,
    /// [`poorly_determined`] at `limit`, worst first.
    pub flags: Vec<Flag>,
    /// The result's model (internal units) and its joint kinds.
    pub model: crate::calib::Model,
    pub kinds: Vec<JointKind>,
    /// The validation points: (pose, target, error after, error before).
    pub vpts: Vec<(String, String, f64, Option<f64>)>,
}

impl Ctx<'_> {
    /// Whether the flag named `what` ("axis 7 direction", "DH row 6 a") is raised.
    pub fn flagged(&self, what: &str) -> bool {
        self.flags.iter().any(|f| f.what == what)
    }

    /// A pose's joint values (internal units) from the result file.
    pub fn theta_of(&self, pose: &str) -> Option<Vec<f64>> {
        let v = self.r.joint_values.get(pose)?;
        Some(v.iter().zip(&self.kinds).map(|(x, k)| k.value_from_file(*x, self.s)).collect())
    }

    /// The number of rejected points: listed ones, or the count when the result lists none.
    pub fn n_outliers(&self) -> usize {
        let r = &self.r.residuals;
        let listed = if r.points.is_empty() { r.outlier_points.len() } else { r.points.iter().filter(|p| p.outlier).count() };
        listed.max(r.outliers)
    }
}

/// One section's share of the report: its HTML (a `<section>`, or nothing),
/// its plots (file name, SVG) and its tables (written as CSV; shown only
/// where its HTML includes them).
#[derive(Default)]
struct Part {
    pub html: String,
    pub plots: Vec<(String, String)>,
    pub tables: Vec<Table>,
}

impl Part {
    fn html(html: String) -> Part {
        Part { html, ..Part::default() }
    }

    /// The table `id`'s HTML, empty when this part has none.
    fn table(&self, id: &str) -> String {
        self.tables.iter().find(|t| t.id == id).map(|t| t.html()).unwrap_or_default()
    }

    /// The plot `name` as a figure captioned `caption` (plain text: say
    /// what is drawn against what, with units), empty when this part has none.
    fn figure(&self, name: &str, caption: &str) -> String {
        self.plots.iter().find(|p| p.0 == name).map_or(String::new(), |(n, svg)| figure(n, svg, caption))
    }
}

/// A plot as a figure (numbered when the page is assembled) with its caption and file name.
fn figure(name: &str, svg: &str, caption: &str) -> String {
    format!(
        "<figure id=\"{}\">{}<figcaption>{} <span class=\"file\">({})</span></figcaption></figure>\n",
        esc(name),
        svg.trim_end(),
        esc(caption),
        esc(name)
    )
}

/// Numbers every `<caption>` ("Table N.") and `<figcaption>` ("Figure N.") in page order.
fn number_captions(html: &str) -> String {
    let mut out = String::with_capacity(html.len() + 4096);
    let (mut tables, mut figures) = (0, 0);
    let mut rest = html;
    loop {
        let t = rest.find("<caption>");
        let f = rest.find("<figcaption>");
        let (i, tag, label, n) = match (t, f) {
            (Some(t), Some(f)) if t < f => (t, "<caption>", "Table", &mut tables),
            (Some(t), None) => (t, "<caption>", "Table", &mut tables),
            (_, Some(f)) => (f, "<figcaption>", "Figure", &mut figures),
            (None, None) => break,
        };
        *n += 1;
        out.push_str(&rest[..i + tag.len()]);
        out.push_str(&format!("<span class=\"num\">{label} {n}.</span> "));
        rest = &rest[i + tag.len()..];
    }
    out.push_str(rest);
    out
}

/// `s` as a CSS string literal's content (no quote, backslash, line break
/// or `<` left to end the string or the style element).
fn css_string(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '"' | '\\' | '<' | '>' | '\n' | '\r' => format!("\\{:x} ", c as u32),
            c => c.to_string(),
        })
        .collect()
}

/// The running header of every printed page (customer, robot, date) and
/// the page numbers, as `@page` margin boxes.
fn page_css(o: &ReportOptions) -> String {
    let m = &o.meta;
    let mut parts: Vec<String> = vec!["Calibration report".into()];
    if let Some(c) = &m.customer {
        parts.push(c.clone());
    }
    let robot = match (&m.robot_model, &m.robot_serial, &o.robot_name) {
        (Some(model), Some(sn), _) => Some(format!("{model} s/n {sn}")),
        (Some(model), None, _) => Some(model.clone()),
        (None, Some(sn), Some(n)) => Some(format!("{n} s/n {sn}")),
        (None, Some(sn), None) => Some(format!("robot s/n {sn}")),
        (None, None, n) => n.clone(),
    };
    parts.extend(robot);
    if let Some(d) = &m.date {
        parts.push(format!("measured {d}"));
    }
    format!(
        "@page{{@top-left{{content:\"{}\";font-size:8pt;color:#555}}@bottom-right{{content:\"page \" counter(page) \" of \" counter(pages);font-size:8pt;color:#555}}}}",
        css_string(&parts.join(" · "))
    )
}

/// A section: its id (the `<section id>` it writes) and how it is built.
struct Section {
    pub id: &'static str,
    pub build: fn(&Ctx) -> Option<Part>,
}

/// The page, in order. A new section: a file beside this one with a
/// `section(&Ctx) -> Option<Part>`, its `mod` line above and its line here.
const SECTIONS: &[Section] = &[
    Section { id: "title", build: title::section },
    Section { id: "verdict", build: verdict::section },
    Section { id: "accuracy", build: accuracy::section },
    Section { id: "iso9283", build: iso::section },
    Section { id: "parameters", build: parameters::section },
    Section { id: "decided", build: decided::section },
    Section { id: "terms", build: terms::section },
    Section { id: "joint-tables", build: joint_tables::section },
    Section { id: "drift", build: drift::section },
    Section { id: "variance", build: variance::section },
    Section { id: "validation", build: validation::section },
    Section { id: "plots", build: plots::section },
    Section { id: "outliers", build: outliers::section },
    Section { id: "model", build: model::section },
    Section { id: "flags", build: flags::section },
    Section { id: "identifiability", build: identifiability::section },
    Section { id: "correlation", build: correlation::section },
    Section { id: "provenance", build: provenance::section },
];

/// Builds the report. `verify` is the JSON `axcal verify --out` writes.
pub fn build_report(r: &ResultFile, verify: Option<&VerifyFile>, o: &ReportOptions) -> Report {
    let s = r.unit().to_mm();
    let limit = o.tolerance.unwrap_or(FLAG_LENGTH_MM / s);
    let vpts = verify.map(|v| v.points.iter().map(|p| (p.pose.clone(), p.target.clone(), p.after, p.before)).collect()).unwrap_or_default();
    let cx = Ctx {
        r,
        verify,
        o,
        u: r.length_unit.clone(),
        s,
        limit,
        flags: poorly_determined(r, limit),
        model: r.model(),
        kinds: r.axes.iter().map(|a| a.kind).collect(),
        vpts,
    };
    let parts: Vec<Part> = SECTIONS
        .iter()
        .filter_map(|sec| {
            let p = (sec.build)(&cx)?;
            debug_assert!(p.html.is_empty() || p.html.starts_with(&format!("<section id=\"{}\">", sec.id)), "section {}", sec.id);
            Some(p)
        })
        .collect();
    let title = format!("Calibration report{}", o.robot_name.as_ref().map_or(String::new(), |n| format!(": {n}")));
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{}\n{}</style></head><body>\n<h1>{}</h1>\n",
        esc(&title),
        style::CSS,
        page_css(o),
        esc(&title)
    );
    for p in &parts {
        h.push_str(&p.html);
    }
    h.push_str("</body></html>\n");
    let h = number_captions(&h);
    Report {
        plots: parts.iter().flat_map(|p| p.plots.iter().cloned()).collect(),
        tables: parts.iter().flat_map(|p| &p.tables).map(|t| (format!("{}.csv", t.id), t.csv())).collect(),
        html: h,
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
    fn section_ids_are_unique() {
        let mut ids: Vec<&str> = SECTIONS.iter().map(|s| s.id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), SECTIONS.len());
    }
}
