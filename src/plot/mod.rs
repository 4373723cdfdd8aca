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
        let tr = |v: f64, log: bool| if log { v.log10() } else { v };
        let (tx0, tx1, ty0, ty1) = (tr(x0, self.x.log), tr(x1, self.x.log), tr(y0, self.y.log), tr(y1, self.y.log));
        let px = |x: f64| l + (tr(x, self.x.log) - tx0) / (tx1 - tx0) * pw;
        let py = |y: f64| t + ph - (tr(y, self.y.log) - ty0) / (ty1 - ty0) * ph;
        let clip = format!("clip{:x}", fnv(&format!("{}{}{}", self.title, self.x.label, self.series.len())));
        let _ = writeln!(out, "<defs><clipPath id=\"{clip}\"><rect x=\"{l}\" y=\"{t}\" width=\"{pw}\" height=\"{ph}\"/></clipPath></defs>");
        for k in &xt {
            let x = px(k.value);
            let (c, len) = if k.label.is_some() { ("#ddd", 5.0) } else { ("#f0f0f0", 3.0) };
            let _ = writeln!(out, "<line x1=\"{x:.1}\" y1=\"{t}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"{c}\"/><line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#444\"/>", t + ph, t + ph, t + ph + len);
            if let Some(lab) = &k.label {
                let _ = writeln!(out, "<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>", t + ph + 18.0, esc(lab));
            }
        }
        for k in &yt {
            let y = py(k.value);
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
        let _ = writeln!(out, "<g clip-path=\"url(#{clip})\">");
        if let Some((yv, _)) = &self.hline {
            if !self.y.log || *yv > 0.0 {
                let _ = writeln!(out, "<line x1=\"{l}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#C00000\" stroke-width=\"1.5\" stroke-dasharray=\"8,4\"/>", py(*yv), l + pw, py(*yv));
            }
        }
        for &(x, lo, hi, c) in &self.bars {
            if self.ok((x, lo)) && self.ok((x, hi)) {
                let _ = writeln!(
                    out,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{c}\" stroke-width=\"1.5\"/>",
                    px(x),
                    py(lo),
                    px(x),
                    py(hi)
                );
            }
        }
        let n_dodge = self.series.iter().filter(|s| s.style != Style::Line && s.style != Style::Dashed).count();
        let mut k_dodge = 0;
        // Bounds and bands first, so that markers stay on top.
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
                let _ = writeln!(
                    out,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{wd}\"{dash}/>",
                    d.join(" "),
                    s.color
                );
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
        out.push_str("</g>\n");
        let lx = l + pw + 12.0;
        let mut ly = t + 10.0;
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
            legend(&mut out, &self.legend_name(s, y0, y1), s.color, Some(s.style), m);
        }
        if self.legend && self.series.iter().any(|s| !s.err.is_empty()) {
            legend(&mut out, "bars: 95 % interval", "#444", None, None);
        }
        if let Some((_, lab)) = self.hline.as_ref().filter(|_| self.legend) {
            let _ = writeln!(out, "<line x1=\"{lx}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"#C00000\" stroke-width=\"1.5\" stroke-dasharray=\"8,4\"/><text x=\"{}\" y=\"{}\">{}</text>", lx + 24.0, lx + 30.0, ly + 4.0, esc(lab));
        }
        out.push_str("</svg>\n");
        out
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

fn fnv(s: &str) -> u64 {
    crate::io::hash::Fnv::of(s.as_bytes())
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

/// Estimated width (px) of a label.
fn text_w(s: &str) -> f64 {
    s.chars().count() as f64 * CHAR_W
}

/// The plotted range for data in [lo, hi]: padded by 4 % (log: of the
/// decades), from 0 for non-negative linear y data that start below half
/// their maximum, widened around a single value. A fixed range is kept.
pub fn plot_range(lo: f64, hi: f64, log: bool, fixed: bool, from_zero: bool) -> (f64, f64) {
    if log {
        let (a, b) = (lo.log10().max(-LOG_DECADE_LIMIT), hi.log10().min(LOG_DECADE_LIMIT));
        if fixed && b > a {
            return (10f64.powf(a), 10f64.powf(b));
        }
        let (a, b) = if b - a < 1e-9 { (a - 0.3, b + 0.3) } else { (a, b) };
        let p = 0.04 * (b - a);
        return (10f64.powf((a - p).max(-LOG_DECADE_LIMIT)), 10f64.powf((b + p).min(LOG_DECADE_LIMIT)));
    }
    if fixed && hi > lo {
        return (lo, hi);
    }
    let (mut a, mut b) = (lo, hi);
    if b - a <= 1e-12 * a.abs().max(b.abs()) || b - a == 0.0 {
        let d = if a == 0.0 { 1.0 } else { 0.1 * a.abs() };
        return (a - d, b + d);
    }
    if from_zero && a > 0.0 && a < 0.5 * b {
        a = 0.0;
    }
    let p = 0.04 * (b - a);
    if a != 0.0 || !from_zero {
        a -= p;
    }
    b += p;
    (a, b)
}

/// Ticks for an axis over [lo, hi] (data units) drawn over `pixels`:
/// every tick lies inside the range, and no two labels overlap (labels are
/// `CHAR_W` per character wide on a horizontal axis, one line high on a
/// vertical one). `values` are labelled too where they fit (log axes).
pub fn axis_ticks(lo: f64, hi: f64, log: bool, pixels: f64, horizontal: bool, values: &[f64]) -> Vec<Tick> {
    let extent = |l: &str| if horizontal { text_w(l) } else { FONT };
    if !log {
        // The densest nice step whose labels do not overlap.
        for n in (2..=12).rev() {
            let ticks = linear_ticks(lo, hi, n);
            let pos = |v: f64| (v - lo) / (hi - lo) * pixels;
            let fits = ticks.windows(2).all(|w| {
                pos(w[1].value) - pos(w[0].value)
                    >= 0.5 * (extent(w[0].label.as_deref().unwrap_or("")) + extent(w[1].label.as_deref().unwrap_or(""))) + LABEL_GAP
            });
            if fits || n == 2 {
                return ticks;
            }
        }
        unreachable!("the loop returns at n = 2")
    }
    // (a range reaching past 10^±LOG_DECADE_LIMIT is cut there: log10(0) = −∞
    // would make the decade loop below run over every i32)
    let (lo, hi) = (lo.max(10f64.powf(-LOG_DECADE_LIMIT)), hi.min(10f64.powf(LOG_DECADE_LIMIT)));
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return linear_ticks(lo, hi, 2);
    }
    let (a, b) = (lo.log10(), hi.log10());
    let pos = |v: f64| (v.log10() - a) / (b - a) * pixels;
    // (value, priority: 0 data value, 1 decade, 2 the 2s and 5s, 3 minor)
    let mut cand: Vec<(f64, u8)> = Vec::new();
    let (e0, e1) = (a.floor() as i32, b.ceil() as i32);
    let decades_inside = (e0..=e1).filter(|&e| (e as f64) >= a - 1e-12 && (e as f64) <= b + 1e-12).count();
    for e in e0..=e1 {
        for m in 1..10 {
            let v = m as f64 * 10f64.powi(e);
            if v < lo * (1.0 - 1e-12) || v > hi * (1.0 + 1e-12) {
                continue;
            }
            let prio = match m {
                1 => 1,
                2 | 5 if decades_inside < 3 && values.is_empty() => 2,
                _ => 3,
            };
            cand.push((v, prio));
        }
    }
    for &v in values {
        if v.is_finite() && v >= lo && v <= hi {
            cand.retain(|c| (c.0 / v - 1.0).abs() > 1e-9);
            cand.push((v, 0));
        }
    }
    let mut labelled: Vec<(f64, f64)> = Vec::new(); // (position, half width)
    let mut out: Vec<Tick> = Vec::new();
    let mut by_prio = cand.clone();
    by_prio.sort_by(|x, y| x.1.cmp(&y.1).then(x.0.total_cmp(&y.0)));
    for (v, prio) in by_prio {
        let label = (prio < 3).then(|| log_label(v));
        let label = label.filter(|lab| {
            let (p, hw) = (pos(v), 0.5 * extent(lab));
            let free = labelled.iter().all(|&(q, hq)| (p - q).abs() >= hw + hq + LABEL_GAP);
            if free {
                labelled.push((p, hw));
            }
            free
        });
        out.push(Tick { value: v, label });
    }
    out.sort_by(|x, y| x.value.total_cmp(&y.value));
    if out.iter().filter(|t| t.label.is_some()).count() < 2 {
        // Less than a decade without 1-2-5 values inside: linear ticks, placed on the log scale.
        let lin = linear_ticks(lo, hi, 4);
        let keep: Vec<Tick> =
            out.into_iter().filter(|t| t.label.is_some() && !lin.iter().any(|l| (l.value / t.value - 1.0).abs() < 1e-9)).collect();
        let mut all: Vec<Tick> = lin;
        for k in keep {
            let p = pos(k.value);
            let hw = 0.5 * extent(k.label.as_deref().unwrap_or(""));
            if all.iter().all(|t| (pos(t.value) - p).abs() >= hw + 0.5 * extent(t.label.as_deref().unwrap_or("")) + LABEL_GAP) {
                all.push(k);
            }
        }
        all.sort_by(|x, y| x.value.total_cmp(&y.value));
        return all;
    }
    out
}

/// Labelled ticks at a nice step (1, 2, 2.5, 5 × 10^k) giving at most `n` inside [lo, hi].
pub fn linear_ticks(lo: f64, hi: f64, n: usize) -> Vec<Tick> {
    let span = hi - lo;
    if span.is_nan() || span <= 0.0 || !span.is_finite() {
        return vec![Tick { value: lo, label: Some(decimal_label(lo)) }];
    }
    // the smallest step m × 10^e (m ∈ {1, 2, 2.5, 5}) giving at most n ticks
    let raw = span / (n.max(2) - 1) as f64;
    let mut e = raw.log10().floor() as i32 - 1;
    let count = |m: u32, e: i32| {
        let step = m as f64 / 10.0 * 10f64.powi(e);
        ((hi / step + 1e-9).floor() - (lo / step - 1e-9).ceil()) as i64 + 1
    };
    let (m, e) = loop {
        if let Some(m) = [10u32, 20, 25, 50].into_iter().find(|&m| count(m, e) <= n as i64) {
            break (m, e);
        }
        e += 1;
    };
    let step = m as f64 / 10.0 * 10f64.powi(e);
    let (k0, k1) = ((lo / step - 1e-9).ceil() as i64, (hi / step + 1e-9).floor() as i64);
    (k0..=k1)
        .map(|k| {
            // value = k·m·10^(e−1) exactly as a decimal
            let (n, ex) = (k * m as i64, e - 1);
            Tick { value: k as f64 * step, label: Some(exact_label(n, ex, step, lo.abs().max(hi.abs()))) }
        })
        .filter(|t| t.value >= lo - 1e-9 * span && t.value <= hi + 1e-9 * span)
        .collect()
}

/// `n × 10^e` as text: plain decimals for 10⁻³ ≤ |v| < 10⁵ (or steps in that
/// range), otherwise "m×10ᵏ".
fn exact_label(n: i64, e: i32, step: f64, scale: f64) -> String {
    if n == 0 {
        return "0".into();
    }
    if scale >= 1e5 || step < 1e-4 {
        return sci(n, e);
    }
    decimal(n, e)
}

fn decimal(n: i64, e: i32) -> String {
    let neg = n < 0;
    let mut digits = n.unsigned_abs().to_string();
    let mut e = e;
    while e < 0 && digits.ends_with('0') && digits.len() > 1 {
        digits.pop();
        e += 1;
    }
    let s = if e >= 0 {
        format!("{digits}{}", "0".repeat(e as usize))
    } else {
        let k = (-e) as usize;
        if digits.len() <= k {
            format!("0.{}{digits}", "0".repeat(k - digits.len()))
        } else {
            let (a, b) = digits.split_at(digits.len() - k);
            format!("{a}.{b}")
        }
    };
    if neg {
        format!("−{s}")
    } else {
        s
    }
}

fn sci(n: i64, e: i32) -> String {
    let neg = n < 0;
    let mut digits = n.unsigned_abs().to_string();
    let mut e = e;
    while digits.ends_with('0') && digits.len() > 1 {
        digits.pop();
        e += 1;
    }
    let exp = e + digits.len() as i32 - 1;
    let mant = if digits.len() > 1 { format!("{}.{}", &digits[..1], &digits[1..]) } else { digits };
    let sup: String = exp
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d.to_digit(10).unwrap_or(0) as usize],
        })
        .collect();
    let s = if mant == "1" { format!("10{sup}") } else { format!("{mant}×10{sup}") };
    if neg {
        format!("−{s}")
    } else {
        s
    }
}

/// A label for a value on a log axis: its shortest decimal of ≤ 3 significant digits.
fn log_label(v: f64) -> String {
    let e = v.abs().log10().floor() as i32;
    // three significant digits, trailing zeros dropped
    let n = (v / 10f64.powi(e - 2)).round() as i64;
    let (n, ex) = (n, e - 2);
    if (1e-3..1e5).contains(&v.abs()) {
        decimal(n, ex)
    } else {
        sci(n, ex)
    }
}

fn decimal_label(v: f64) -> String {
    match v {
        0.0 => "0".into(),
        v if v < 0.0 => format!("−{}", log_label(-v)),
        v => log_label(v),
    }
}

/// A histogram of one sample, bins of a nice width (about √n of them, at
/// most `max_bins`) from 0 (or the minimum, if negative), as an SVG.
pub fn histogram(title: &str, xlabel: &str, name: &str, v: &[f64], max_bins: usize, color: &'static str) -> String {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let mut c = Chart::new(title, xlabel, "count (points)");
    c.legend = false;
    c.width = 460.0;
    c.height = 320.0;
    if v.is_empty() {
        return c.render();
    }
    let lo = 0.0f64.min(v.iter().copied().fold(f64::INFINITY, f64::min));
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let bins = ((v.len() as f64).sqrt().ceil() as usize).clamp(5, max_bins.max(5));
    let width = linear_ticks(0.0, ((hi - lo) / bins as f64).max(1e-12) * 1.0001 * bins as f64, bins + 1)
        .windows(2)
        .map(|w| w[1].value - w[0].value)
        .next()
        .unwrap_or(((hi - lo) / bins as f64).max(1e-12));
    let start = (lo / width).floor() * width;
    let nb = (((hi - start) / width).floor() as usize + 1).max(1);
    let mut counts = vec![0usize; nb];
    for &x in &v {
        counts[(((x - start) / width) as usize).min(nb - 1)] += 1;
    }
    let mut pts = vec![(start, 0.0)];
    for (i, &n) in counts.iter().enumerate() {
        pts.push((start + i as f64 * width, n as f64));
        pts.push((start + (i + 1) as f64 * width, n as f64));
    }
    pts.push((start + nb as f64 * width, 0.0));
    c.x.label = format!("{xlabel}; {name}: n = {}, bins {} wide", v.len(), log_label(width));
    let s = c.add(name, pts, Style::Line);
    s.color = color;
    s.band = (0..nb)
        .flat_map(|i| [(start + i as f64 * width, 0.0, counts[i] as f64), (start + (i + 1) as f64 * width, 0.0, counts[i] as f64)])
        .collect();
    c.render()
}

/// A correlation matrix as a heat map (blue −1, white 0, red +1), with the
/// coordinates' names; cells with |ρ| above `flag` outlined.
pub fn heatmap(title: &str, names: &[String], m: &[Vec<f64>], flag: f64) -> String {
    let n = names.len();
    let cell = (560.0 / n.max(1) as f64).clamp(6.0, 22.0);
    let lw = names.iter().map(|s| s.chars().count()).max().unwrap_or(0) as f64 * 0.6 * 10.0 + 8.0;
    let (x0, y0) = (lw + 10.0, 40.0 + lw);
    let (w, h) = (x0 + cell * n as f64 + 120.0, y0 + cell * n as f64 + 20.0);
    let mut out = String::new();
    let _ = writeln!(out, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" font-size=\"10\"><rect width=\"{w:.0}\" height=\"{h:.0}\" fill=\"white\"/>");
    let _ = writeln!(
        out,
        "<text x=\"{:.0}\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">{}</text>",
        w / 2.0,
        esc(title)
    );
    for (i, nm) in names.iter().enumerate() {
        let c = y0 + (i as f64 + 0.5) * cell + 3.5;
        let _ = writeln!(out, "<text x=\"{:.1}\" y=\"{c:.1}\" text-anchor=\"end\">{}</text>", x0 - 4.0, esc(nm));
        let cx = x0 + (i as f64 + 0.5) * cell + 3.5;
        let _ = writeln!(out, "<text transform=\"translate({cx:.1},{:.1}) rotate(-90)\">{}</text>", y0 - 4.0, esc(nm));
    }
    // (a matrix larger than its names draws the named part only)
    for (i, row) in m.iter().enumerate().take(n) {
        for (j, &r) in row.iter().enumerate().take(n) {
            let (x, y) = (x0 + j as f64 * cell, y0 + i as f64 * cell);
            let stroke = if i != j && r.abs() > flag { " stroke=\"#000\" stroke-width=\"1.5\"" } else { "" };
            let _ = writeln!(out, "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{cell:.1}\" height=\"{cell:.1}\" fill=\"{}\"{stroke}><title>{} / {}: {r:.3}</title></rect>", diverging(r), esc(&names[i]), esc(&names[j]));
        }
    }
    // colour scale
    let sx = x0 + cell * n as f64 + 30.0;
    for k in 0..=20 {
        let r = 1.0 - k as f64 / 10.0;
        let _ = writeln!(out, "<rect x=\"{sx:.1}\" y=\"{:.1}\" width=\"16\" height=\"8\" fill=\"{}\"/>", y0 + k as f64 * 8.0, diverging(r));
    }
    for (k, lab) in [(0, "+1"), (10, "0"), (20, "−1")] {
        let _ = writeln!(out, "<text x=\"{:.1}\" y=\"{:.1}\">{lab}</text>", sx + 20.0, y0 + k as f64 * 8.0 + 8.0);
    }
    let _ = writeln!(out, "<text x=\"{sx:.1}\" y=\"{:.1}\">ρ (outlined: |ρ| &gt; {flag})</text>", y0 + 21.0 * 8.0 + 14.0);
    out.push_str("</svg>\n");
    out
}

fn diverging(r: f64) -> String {
    let r = r.clamp(-1.0, 1.0);
    let (a, b) = if r >= 0.0 { ((178.0, 24.0, 43.0), r) } else { ((33.0, 102.0, 172.0), -r) };
    let mix = |c: f64| (255.0 + (c - 255.0) * b).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(a.0), mix(a.1), mix(a.2))
}

/// A polar view of a sweep: each point at its joint angle, at radius
/// `1 + gain·deviation/scale`, so that the circle fit's residuals show.
pub fn polar(title: &str, series: &[(&str, Vec<(f64, f64)>)], unit: &str) -> String {
    let (w, h) = (560.0, 440.0);
    let (cx, cy, r0) = (200.0, 230.0, 150.0);
    let max_dev = series.iter().flat_map(|s| s.1.iter().map(|p| p.1.abs())).fold(0.0f64, f64::max).max(1e-12);
    let gain = 0.3 * r0 / max_dev;
    let mut out = String::new();
    let _ = writeln!(out, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\" font-size=\"12\"><rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>");
    let _ = writeln!(
        out,
        "<text x=\"{}\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">{}</text>",
        w / 2.0,
        esc(title)
    );
    let _ = writeln!(out, "<circle cx=\"{cx}\" cy=\"{cy}\" r=\"{r0}\" fill=\"none\" stroke=\"#888\" stroke-dasharray=\"4,3\"/>");
    for k in [-1.0, 1.0] {
        let _ = writeln!(out, "<circle cx=\"{cx}\" cy=\"{cy}\" r=\"{:.1}\" fill=\"none\" stroke=\"#ddd\"/>", r0 + k * gain * max_dev);
    }
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        for &(ang, dev) in pts {
            let rr = r0 + gain * dev;
            out.push_str(&marker_svg(MARKERS[i % MARKERS.len()], cx + rr * ang.cos(), cy - rr * ang.sin(), c, false, 2.6));
        }
        out.push_str(&marker_svg(MARKERS[i % MARKERS.len()], 400.0, 60.0 + 18.0 * i as f64, c, false, 3.2));
        let _ = writeln!(out, "<text x=\"412\" y=\"{}\">target {}</text>", 64.0 + 18.0 * i as f64, esc(name));
    }
    let _ = writeln!(out, "<text x=\"400\" y=\"{}\">dashed: fitted circle</text>", 64.0 + 18.0 * series.len() as f64);
    let _ =
        writeln!(out, "<text x=\"400\" y=\"{}\">rings: ±{} {}</text>", 82.0 + 18.0 * series.len() as f64, log_label(max_dev), esc(unit));
    let _ = writeln!(
        out,
        "<text x=\"{cx}\" y=\"{}\" text-anchor=\"middle\">angle: joint value; radius: radial residual (magnified)</text></svg>",
        h - 12.0
    );
    out
}

use crate::io::xml_escape as esc;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every tick inside the range, at least two labelled, labels distinct
    /// and not overlapping at their computed positions.
    fn check(lo: f64, hi: f64, log: bool, pixels: f64, horizontal: bool, values: &[f64]) -> Vec<Tick> {
        let (a, b) = plot_range(lo, hi, log, false, false);
        let t = axis_ticks(a, b, log, pixels, horizontal, values);
        let lab: Vec<(f64, &str)> = t.iter().filter_map(|k| k.label.as_deref().map(|l| (k.value, l))).collect();
        assert!(lab.len() >= 2, "[{lo}, {hi}] log {log}: {t:?}");
        for k in &t {
            assert!(
                k.value >= a * (1.0 - 1e-12) - 1e-300 && k.value <= b * (1.0 + 1e-12) + 1e-300 || (!log && k.value >= a && k.value <= b),
                "tick {} outside [{a}, {b}]",
                k.value
            );
        }
        let pos = |v: f64| if log { (v.log10() - a.log10()) / (b.log10() - a.log10()) * pixels } else { (v - a) / (b - a) * pixels };
        for w in lab.windows(2) {
            assert!(w[0].0 < w[1].0);
            assert_ne!(w[0].1, w[1].1, "duplicate label in {lab:?}");
            let need = if horizontal { 0.5 * (text_w(w[0].1) + text_w(w[1].1)) } else { FONT };
            assert!(pos(w[1].0) - pos(w[0].0) >= need, "labels overlap: {lab:?}");
        }
        // labels read back as their values
        for (v, l) in &lab {
            let s = l.replace('−', "-");
            if let Ok(x) = s.parse::<f64>() {
                assert!((x - v).abs() <= 1e-9 * v.abs().max(1e-300) || (x - v).abs() < 1e-12, "label {l} for {v}");
            }
        }
        t
    }

    fn labels(t: &[Tick]) -> Vec<String> {
        t.iter().filter_map(|k| k.label.clone()).collect()
    }

    #[test]
    fn log_axis_of_denormal_data_is_bounded() {
        // 5e-324 (the smallest f64) to 10: the padded range underflowed to 0
        // and the decade loop ran over 2^31 decades (a hang in `report`).
        let (lo, hi) = plot_range(5e-324, 10.0, true, false, false);
        assert!(lo > 0.0 && lo.is_normal() && hi > 10.0 && hi.is_finite(), "{lo:e} {hi:e}");
        let t = axis_ticks(lo, hi, true, 300.0, false, &[5e-324, 10.0]);
        assert!(!t.is_empty() && t.len() < 3000, "{} ticks", t.len());
        assert!(t.iter().all(|k| k.value.is_finite() && k.value >= lo * (1.0 - 1e-9) && k.value <= hi * (1.0 + 1e-9)));
        // a caller's range reaching 0 or ∞ is cut, not looped over
        let t = axis_ticks(0.0, f64::INFINITY, true, 300.0, true, &[]);
        assert!(t.iter().all(|k| k.value.is_finite()));
        let c = {
            let mut c = Chart::new("s", "i", "σ");
            c.y.log = true;
            c.add("σᵢ", vec![(1.0, 5e-324), (2.0, 1.0)], Style::LinePoints);
            c.render()
        };
        assert!(!c.contains("NaN") && !c.contains("inf"));
    }

    #[test]
    fn log_axis_over_decades_labels_each_decade_and_the_data_values() {
        let t = check(0.005, 0.08, true, 480.0, true, &[0.005, 0.02, 0.08]);
        let l = labels(&t);
        for want in ["0.005", "0.01", "0.02", "0.08"] {
            assert!(l.contains(&want.to_string()), "{want} missing from {l:?}");
        }
        let t = check(1e-7, 1e3, true, 480.0, true, &[]);
        let l = labels(&t);
        assert!(l.len() >= 5, "{l:?}");
        assert!(l.contains(&"10⁻⁴".to_string()) || l.contains(&"10⁻⁵".to_string()), "{l:?}");
        // vertical axis over 30..10000: decades 100 and 1000 labelled with 2s and 5s
        let t = check(30.0, 10000.0, true, 300.0, false, &[]);
        let l = labels(&t);
        assert!(l.contains(&"100".to_string()) && l.contains(&"1000".to_string()), "{l:?}");
        // less than a decade, no 1-2-5 inside: linear steps on the log scale
        let t = check(1.1, 1.9, true, 480.0, true, &[]);
        assert!(labels(&t).len() >= 2);
    }

    #[test]
    fn linear_axis_single_value_all_equal_negative() {
        // a single value / all equal: widened around it, ticks on both sides
        let t = check(5.0, 5.0, false, 480.0, true, &[]);
        assert!(t.iter().any(|k| k.value < 5.0) && t.iter().any(|k| k.value > 5.0));
        let t = check(0.0, 0.0, false, 300.0, false, &[]);
        assert!(labels(&t).contains(&"0".to_string()));
        check(0.0123, 0.0123, false, 480.0, true, &[]);
        check(-3.2, -0.2, false, 480.0, true, &[]);
        let t = check(-5.0, 12.0, false, 300.0, false, &[]);
        assert!(labels(&t).contains(&"0".to_string()) && labels(&t).iter().any(|l| l.starts_with('−')));
        check(-0.0004, 0.0003, false, 480.0, true, &[]);
        check(1e6, 1e6 + 3.0, false, 480.0, true, &[]);
        check(2e7, 9e7, false, 480.0, true, &[]);
        check(1e-9, 3e-9, false, 480.0, true, &[]);
        // narrow axis: fewer labels rather than overlapping ones
        check(0.0, 123456.0, false, 120.0, true, &[]);
        // a log axis with a single value
        check(0.02, 0.02, true, 480.0, true, &[0.02]);
    }

    #[test]
    fn labels_are_exact_decimals() {
        let l = labels(&linear_ticks(0.0, 0.3, 4));
        assert_eq!(l, ["0", "0.1", "0.2", "0.3"]);
        let l = labels(&linear_ticks(-1.0, 1.5, 6));
        assert_eq!(l, ["−1", "−0.5", "0", "0.5", "1", "1.5"]);
        let l = labels(&linear_ticks(0.0, 1e-6, 3));
        assert_eq!(l, ["0", "5×10⁻⁷", "10⁻⁶"]);
        assert_eq!(log_label(0.005), "0.005");
        assert_eq!(log_label(2.5e-6), "2.5×10⁻⁶");
        assert_eq!(log_label(1000.0), "1000");
    }

    #[test]
    fn chart_keeps_the_legend_outside_and_marks_points_beyond_a_fixed_range() {
        let mut c = Chart::new("t", "x (mm)", "y (mm)");
        c.add("kept", vec![(0.0, 0.01), (1.0, 0.02)], Style::Points);
        c.add("rejected", vec![(2.0, 2.0)], Style::Points);
        c.y.range = Some((0.0, 0.03));
        let svg = c.render();
        assert!(svg.contains("rejected (1 off scale"), "{svg}");
        assert!(svg.contains("clip-path"));
    }
}
