//! axcal's one plotting module: dependency-free SVG charts for reports and
//! studies (kept hand-written after measuring `plotters`: docs/benchmarks.md
//! "Plotting").
//!
//! - Axes: linear with "nice" steps (1, 2, 2.5, 5 × 10^k) or logarithmic with
//!   a tick at every decade (2 and 5 added when fewer than three decades are
//!   visible, and the data's own grid values labelled when asked). Labels are
//!   exact decimals ("0.005", "2.5×10⁻⁶"), and a label that would overlap
//!   another is dropped: [`axis_ticks`] is what the tests check.
//! - Series: lines (solid or dashed), markers that differ per series, error
//!   bars (e.g. Monte Carlo 95 % intervals), 1σ bands, a small horizontal
//!   offset between series whose markers would coincide.
//! - The legend sits outside the plot area (to the right); a fixed y range
//!   (e.g. set by the kept points) draws what lies beyond it as triangles at
//!   the edge, counted in the legend.
//! - Histograms, a correlation heat map and a polar deviation view.
//!
//! Text is plain SVG text (no fonts embedded, widths estimated at 0.6 em per
//! character), colours from the colour-blind-safe Okabe–Ito palette.

use std::fmt::Write as _;

mod kinds;
mod ticks;

pub use kinds::{heatmap, histogram, polar};
use ticks::*;
pub use ticks::{axis_ticks, linear_ticks, plot_range};

pub const PALETTE: [&str; 8] = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"];

/// Font size of tick labels and legends (px), and the estimated width of one character.
const FONT: f64 = 12.0;
const CHAR_W: f64 = 0.6 * FONT;
/// Minimum gap between two tick labels (px).
const LABEL_GAP: f64 = 6.0;
/// Log axes span at most 10^−300 … 10^300: inside f64's normal range
/// (10^±307), so every tick value and its logarithm are finite (a
/// singular value of 5e-324 padded by 4 % of its decades underflowed to 0).
const LOG_DECADE_LIMIT: f64 = 300.0;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    Line,
    Points,
    LinePoints,
    /// Dashed line (for bounds).
    Dashed,
}

/// Marker shapes, one per series in turn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Marker {
    Circle,
    Square,
    TriangleUp,
    Diamond,
    TriangleDown,
    Cross,
}

const MARKERS: [Marker; 5] = [Marker::Circle, Marker::Square, Marker::TriangleUp, Marker::Diamond, Marker::TriangleDown];

#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    pub color: &'static str,
    pub marker: Marker,
    /// Hollow markers (outline only).
    pub hollow: bool,
    /// Per point (low, high) of an interval drawn as an error bar (empty: none).
    pub err: Vec<Option<(f64, f64)>>,
    /// A shaded band (x, low, high), e.g. ±1σ.
    pub band: Vec<(f64, f64, f64)>,
}

/// One axis: its label (with the unit), scale and optional fixed range.
#[derive(Clone, Debug, Default)]
pub struct Axis {
    pub label: String,
    pub log: bool,
    /// Fixed data range (low, high); points beyond it are drawn at the edge.
    pub range: Option<(f64, f64)>,
    /// Label these values too (log axes: the data's grid values, e.g. σ = 0.005, 0.02, 0.08).
    pub values: Vec<f64>,
}

/// A chart with x/y axes.
#[derive(Clone, Debug)]
pub struct Chart {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub width: f64,
    pub height: f64,
    pub series: Vec<Series>,
    /// Offset series' markers horizontally by a few pixels each, so that
    /// equal values of different series stay visible side by side.
    pub dodge: bool,
    /// Vertical segments (x, low, high, colour) drawn behind the series (e.g. before → after).
    pub bars: Vec<(f64, f64, f64, &'static str)>,
    /// A horizontal reference line (y, label), dashed, e.g. a tolerance.
    pub hline: Option<(f64, String)>,
    /// Draw the legend (right of the plot area).
    pub legend: bool,
}

/// One tick of an axis: where (data units) and its label (None: an unlabelled minor tick).
#[derive(Clone, Debug, PartialEq)]
pub struct Tick {
    pub value: f64,
    pub label: Option<String>,
}

impl Chart {
    pub fn new(title: &str, xlabel: &str, ylabel: &str) -> Chart {
        Chart {
            title: title.into(),
            x: Axis { label: xlabel.into(), ..Default::default() },
            y: Axis { label: ylabel.into(), ..Default::default() },
            width: 640.0,
            height: 400.0,
            series: vec![],
            dodge: false,
            bars: vec![],
            hline: None,
            legend: true,
        }
    }

    /// Adds a series with the next colour and marker; returns it for further settings.
    pub fn add(&mut self, name: &str, points: Vec<(f64, f64)>, style: Style) -> &mut Series {
        let k = self.series.len();
        let (color, marker) =
            if style == Style::Dashed { ("#000000", Marker::Cross) } else { (PALETTE[k % PALETTE.len()], MARKERS[k % MARKERS.len()]) };
        self.series.push(Series { name: name.into(), points, style, color, marker, hollow: false, err: vec![], band: vec![] });
        self.series.last_mut().expect("just pushed")
    }

    fn ok(&self, (x, y): (f64, f64)) -> bool {
        x.is_finite() && y.is_finite() && (!self.x.log || x > 0.0) && (!self.y.log || y > 0.0)
    }

    /// Data extent of an axis (the fixed range if given), in data units.
    fn extent(&self, ax: usize) -> Option<(f64, f64)> {
        let a = if ax == 0 { &self.x } else { &self.y };
        if let Some(r) = a.range {
            return Some(r);
        }
        let mut vals: Vec<f64> = Vec::new();
        for s in &self.series {
            for (i, &p) in s.points.iter().enumerate() {
                if !self.ok(p) {
                    continue;
                }
                vals.push(if ax == 0 { p.0 } else { p.1 });
                if ax == 1 {
                    if let Some(Some((lo, hi))) = s.err.get(i) {
                        vals.extend([*lo, *hi].into_iter().filter(|v| v.is_finite() && (!self.y.log || *v > 0.0)));
                    }
                }
            }
            for &(x, lo, hi) in &s.band {
                if ax == 0 {
                    vals.push(x);
                } else {
                    vals.extend([lo, hi].into_iter().filter(|v| v.is_finite() && (!self.y.log || *v > 0.0)));
                }
            }
        }
        for &(x, lo, hi, _) in &self.bars {
            if ax == 0 {
                vals.push(x);
            } else {
                vals.extend([lo, hi].into_iter().filter(|v| !self.y.log || *v > 0.0));
            }
        }
        if ax == 1 {
            if let Some((y, _)) = &self.hline {
                vals.push(*y);
            }
        }
        let vals: Vec<f64> = vals.into_iter().filter(|v| v.is_finite() && (!a.log || *v > 0.0)).collect();
        if vals.is_empty() {
            return None;
        }
        Some((vals.iter().copied().fold(f64::INFINITY, f64::min), vals.iter().copied().fold(f64::NEG_INFINITY, f64::max)))
    }

    /// Renders the chart as a standalone SVG document.
    pub fn render(&self) -> String {
        let (w, h) = (self.width, self.height);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" font-size=\"{FONT}\">"
        );
        let _ = writeln!(out, "<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>");
        let _ = writeln!(
            out,
            "<text x=\"{}\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">{}</text>",
            w / 2.0,
            esc(&self.title)
        );
        let (Some(xe), Some(ye)) = (self.extent(0), self.extent(1)) else {
            let _ = writeln!(out, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">no data</text></svg>", w / 2.0, h / 2.0);
            return out;
        };
        let (x0, x1) = plot_range(xe.0, xe.1, self.x.log, self.x.range.is_some(), false);
        let (y0, y1) = plot_range(ye.0, ye.1, self.y.log, self.y.range.is_some(), true);
        let (f, xt, yt) = self.layout((x0, x1), (y0, y1));
        let clip = format!("clip{:x}", crate::io::hash::Fnv::of(format!("{}{}{}", self.title, self.x.label, self.series.len()).as_bytes()));
        self.axes_svg(&mut out, &f, &xt, &yt, &clip);
        let _ = writeln!(out, "<g clip-path=\"url(#{clip})\">");
        self.data_svg(&mut out, &f);
        out.push_str("</g>\n");
        self.legend_svg(&mut out, &f, y0, y1);
        out.push_str("</svg>\n");
        out
    }

    /// The plot area (the legend's width on the right, the y labels' on the
    /// left) and the ticks of both axes over the plotted ranges.
    fn layout(&self, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> (Frame, Vec<Tick>, Vec<Tick>) {
        let (w, h) = (self.width, self.height);
        // Legend outside the data, right of the plot area.
        let mut names: Vec<String> = self.series.iter().map(|s| self.legend_name(s, y0, y1)).collect();
        if self.series.iter().any(|s| !s.err.is_empty()) {
            names.push("bars: 95 % interval".into());
        }
        names.extend(self.hline.iter().map(|h| h.1.clone()));
        let legend_w = if self.legend { names.iter().map(|s| text_w(s)).fold(0.0f64, f64::max) + 34.0 } else { 0.0 };
        let (t, b) = (36.0, 52.0);
        let r = legend_w.min(w * 0.45) + 12.0;
        let ph = h - t - b;
        let yt = axis_ticks(y0, y1, self.y.log, ph, false, &self.y.values);
        let ylab_w = yt.iter().filter_map(|k| k.label.as_ref()).map(|l| text_w(l)).fold(0.0f64, f64::max);
        let l = ylab_w + 36.0;
        let pw = w - l - r;
        let xt = axis_ticks(x0, x1, self.x.log, pw, true, &self.x.values);
        let (xlog, ylog) = (self.x.log, self.y.log);
        let x = (tr(x0, xlog), tr(x1, xlog), xlog);
        let y = (tr(y0, ylog), tr(y1, ylog), ylog);
        (Frame { l, t, pw, ph, x, y }, xt, yt)
    }

    /// Grid lines, ticks and their labels, the frame and the axis labels
    /// (and the clip path of the data).
    fn axes_svg(&self, out: &mut String, f: &Frame, xt: &[Tick], yt: &[Tick], clip: &str) {
        let (l, t, pw, ph, h) = (f.l, f.t, f.pw, f.ph, self.height);
        let _ = writeln!(out, "<defs><clipPath id=\"{clip}\"><rect x=\"{l}\" y=\"{t}\" width=\"{pw}\" height=\"{ph}\"/></clipPath></defs>");
        for k in xt {
            let x = f.px(k.value);
            let (c, len) = if k.label.is_some() { ("#ddd", 5.0) } else { ("#f0f0f0", 3.0) };
            let _ = writeln!(out, "<line x1=\"{x:.1}\" y1=\"{t}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"{c}\"/><line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#444\"/>", t + ph, t + ph, t + ph + len);
            if let Some(lab) = &k.label {
                let _ = writeln!(out, "<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>", t + ph + 18.0, esc(lab));
            }
        }
        for k in yt {
            let y = f.py(k.value);
            let (c, len) = if k.label.is_some() { ("#ddd", 5.0) } else { ("#f0f0f0", 3.0) };
            let _ = writeln!(out, "<line x1=\"{l}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{c}\"/><line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{l}\" y2=\"{y:.1}\" stroke=\"#444\"/>", l + pw, l - len);
            if let Some(lab) = &k.label {
                let _ = writeln!(out, "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>", l - 8.0, y + 4.0, esc(lab));
            }
        }
        let _ = writeln!(out, "<rect x=\"{l}\" y=\"{t}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#444\"/>");
        let _ = writeln!(out, "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>", l + pw / 2.0, h - 12.0, esc(&self.x.label));
        let _ = writeln!(
            out,
            "<text transform=\"translate(14,{:.1}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
            t + ph / 2.0,
            esc(&self.y.label)
        );
    }

    /// Inside the clip: the horizontal line, the bars, then every series
    /// (bounds and bands first, so that markers stay on top).
    fn data_svg(&self, out: &mut String, f: &Frame) {
        let (l, pw) = (f.l, f.pw);
        if let Some((yv, _)) = &self.hline {
            if !self.y.log || *yv > 0.0 {
                let _ = writeln!(out, "<line x1=\"{l}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#C00000\" stroke-width=\"1.5\" stroke-dasharray=\"8,4\"/>", f.py(*yv), l + pw, f.py(*yv));
            }
        }
        for &(x, lo, hi, c) in &self.bars {
            if self.ok((x, lo)) && self.ok((x, hi)) {
                let _ = writeln!(
                    out,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{c}\" stroke-width=\"1.5\"/>",
                    f.px(x),
                    f.py(lo),
                    f.px(x),
                    f.py(hi)
                );
            }
        }
        let n_dodge = self.series.iter().filter(|s| s.style != Style::Line && s.style != Style::Dashed).count();
        let mut k_dodge = 0;
        let mut order: Vec<usize> = (0..self.series.len()).collect();
        order.sort_by_key(|&i| matches!(self.series[i].style, Style::Line | Style::Dashed).then_some(0).unwrap_or(1));
        for &i in &order {
            let s = &self.series[i];
            let off = if self.dodge && !matches!(s.style, Style::Line | Style::Dashed) {
                k_dodge += 1;
                (k_dodge as f64 - 1.0 - (n_dodge as f64 - 1.0) / 2.0) * 5.0
            } else {
                0.0
            };
            self.series_svg(out, f, s, off);
        }
    }

    /// One series: its band, its line, its error bars and its markers
    /// (shifted right by `off` px; beyond a fixed y range as edge triangles).
    fn series_svg(&self, out: &mut String, f: &Frame, s: &Series, off: f64) {
        let (t, ph) = (f.t, f.ph);
        let (px, py) = (|x: f64| f.px(x), |y: f64| f.py(y));
        if !s.band.is_empty() {
            let mut d: Vec<String> =
                s.band.iter().filter(|b| self.ok((b.0, b.2))).map(|b| format!("{:.1},{:.1}", px(b.0), py(b.2))).collect();
            d.extend(s.band.iter().rev().filter(|b| self.ok((b.0, b.1))).map(|b| format!("{:.1},{:.1}", px(b.0), py(b.1))));
            let _ = writeln!(out, "<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"0.2\" stroke=\"none\"/>", d.join(" "), s.color);
        }
        let p: Vec<(usize, (f64, f64))> = s.points.iter().copied().enumerate().filter(|(_, p)| self.ok(*p)).collect();
        if matches!(s.style, Style::Line | Style::LinePoints | Style::Dashed) && p.len() > 1 {
            let d: Vec<String> = p.iter().map(|&(_, (x, y))| format!("{:.1},{:.1}", px(x) + off, py(y))).collect();
            let (dash, wd) = if s.style == Style::Dashed { (" stroke-dasharray=\"7,4\"", 1.6) } else { ("", 1.8) };
            let _ =
                writeln!(out, "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{wd}\"{dash}/>", d.join(" "), s.color);
        }
        for &(j, (x, _)) in &p {
            if let Some(Some((lo, hi))) = s.err.get(j) {
                if self.ok((x, *lo)) && self.ok((x, *hi)) {
                    let (xx, a, b) = (px(x) + off, py(*lo), py(*hi));
                    let _ = writeln!(out, "<path d=\"M{xx:.1},{a:.1}V{b:.1}M{:.1},{a:.1}h7M{:.1},{b:.1}h7\" stroke=\"{}\" stroke-width=\"1.3\" fill=\"none\"/>", xx - 3.5, xx - 3.5, s.color);
                }
            }
        }
        if matches!(s.style, Style::Points | Style::LinePoints) {
            for &(_, (x, y)) in &p {
                let yy = py(y);
                if yy < t - 0.5 {
                    out.push_str(&marker_svg(Marker::TriangleUp, px(x) + off, t + 5.0, s.color, s.hollow, 4.5));
                } else if yy > t + ph + 0.5 {
                    out.push_str(&marker_svg(Marker::TriangleDown, px(x) + off, t + ph - 5.0, s.color, s.hollow, 4.5));
                } else {
                    out.push_str(&marker_svg(s.marker, px(x) + off, yy, s.color, s.hollow, 3.2));
                }
            }
        } else if s.style == Style::Dashed {
            for &(_, (x, y)) in &p {
                out.push_str(&marker_svg(Marker::Cross, px(x), py(y), s.color, false, 3.5));
            }
        }
    }

    /// The legend right of the plot area: one entry per series, the bars'
    /// meaning, the horizontal line's label.
    fn legend_svg(&self, out: &mut String, f: &Frame, y0: f64, y1: f64) {
        let lx = f.l + f.pw + 12.0;
        let mut ly = f.t + 10.0;
        let mut legend = |out: &mut String, name: &str, color: &str, style: Option<Style>, marker: Option<(Marker, bool)>| {
            match style {
                Some(Style::Dashed) => {
                    let _ = writeln!(out, "<line x1=\"{lx}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"{color}\" stroke-width=\"1.6\" stroke-dasharray=\"7,4\"/>", lx + 24.0);
                }
                Some(Style::Line) | Some(Style::LinePoints) => {
                    let _ = writeln!(
                        out,
                        "<line x1=\"{lx}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"{color}\" stroke-width=\"1.8\"/>",
                        lx + 24.0
                    );
                }
                _ => {}
            }
            if let Some((m, hollow)) = marker {
                out.push_str(&marker_svg(m, lx + 12.0, ly, color, hollow, 3.2));
            }
            let _ = writeln!(out, "<text x=\"{}\" y=\"{}\">{}</text>", lx + 30.0, ly + 4.0, esc(name));
            ly += 18.0;
        };
        for s in self.series.iter().filter(|_| self.legend) {
            let m = match s.style {
                Style::Points | Style::LinePoints => Some((s.marker, s.hollow)),
                Style::Dashed => Some((Marker::Cross, false)),
                Style::Line => None,
            };
            legend(out, &self.legend_name(s, y0, y1), s.color, Some(s.style), m);
        }
        if self.legend && self.series.iter().any(|s| !s.err.is_empty()) {
            legend(out, "bars: 95 % interval", "#444", None, None);
        }
        if let Some((_, lab)) = self.hline.as_ref().filter(|_| self.legend) {
            let _ = writeln!(out, "<line x1=\"{lx}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"#C00000\" stroke-width=\"1.5\" stroke-dasharray=\"8,4\"/><text x=\"{}\" y=\"{}\">{}</text>", lx + 24.0, lx + 30.0, ly + 4.0, esc(lab));
        }
    }

    /// A series' legend entry, with the number of its points beyond a fixed y range.
    fn legend_name(&self, s: &Series, y0: f64, y1: f64) -> String {
        if self.y.range.is_none() {
            return s.name.clone();
        }
        let beyond = s.points.iter().filter(|p| self.ok(**p) && (p.1 > y1 || p.1 < y0)).count();
        if beyond == 0 {
            s.name.clone()
        } else {
            format!("{} ({beyond} off scale ▲▼)", s.name)
        }
    }
}

/// The plot area (left, top, width, height in px) and each axis's plotted
/// range as (start, end, log), the ends already in log10 on a log axis.
struct Frame {
    l: f64,
    t: f64,
    pw: f64,
    ph: f64,
    x: (f64, f64, bool),
    y: (f64, f64, bool),
}

impl Frame {
    /// The pixel column of data value `x`.
    fn px(&self, x: f64) -> f64 {
        let (tx0, tx1, log) = self.x;
        self.l + (tr(x, log) - tx0) / (tx1 - tx0) * self.pw
    }

    /// The pixel row of data value `y` (up is smaller).
    fn py(&self, y: f64) -> f64 {
        let (ty0, ty1, log) = self.y;
        self.t + self.ph - (tr(y, log) - ty0) / (ty1 - ty0) * self.ph
    }
}

/// A value on its axis's scale: log10 on a log axis.
fn tr(v: f64, log: bool) -> f64 {
    if log {
        v.log10()
    } else {
        v
    }
}

fn marker_svg(m: Marker, x: f64, y: f64, c: &str, hollow: bool, r: f64) -> String {
    let fill = if hollow { format!("fill=\"white\" stroke=\"{c}\" stroke-width=\"1.3\"") } else { format!("fill=\"{c}\"") };
    match m {
        Marker::Circle => format!("<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r:.1}\" {fill}/>\n"),
        Marker::Square => {
            format!("<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" {fill}/>\n", x - r * 0.9, y - r * 0.9, 1.8 * r, 1.8 * r)
        }
        Marker::TriangleUp => format!(
            "<path d=\"M{x:.1},{:.1}L{:.1},{:.1}L{:.1},{:.1}Z\" {fill}/>\n",
            y - 1.2 * r,
            x + 1.1 * r,
            y + 0.8 * r,
            x - 1.1 * r,
            y + 0.8 * r
        ),
        Marker::TriangleDown => format!(
            "<path d=\"M{x:.1},{:.1}L{:.1},{:.1}L{:.1},{:.1}Z\" {fill}/>\n",
            y + 1.2 * r,
            x + 1.1 * r,
            y - 0.8 * r,
            x - 1.1 * r,
            y - 0.8 * r
        ),
        Marker::Diamond => format!(
            "<path d=\"M{x:.1},{:.1}L{:.1},{y:.1}L{x:.1},{:.1}L{:.1},{y:.1}Z\" {fill}/>\n",
            y - 1.3 * r,
            x + 1.3 * r,
            y + 1.3 * r,
            x - 1.3 * r
        ),
        Marker::Cross => format!(
            "<path d=\"M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}\" stroke=\"{c}\" stroke-width=\"1.6\"/>\n",
            x - r,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            x + r,
            y - r
        ),
    }
}

use crate::io::xml_escape as esc;

#[cfg(test)]
mod tests;
