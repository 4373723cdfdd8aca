//! Small, dependency-free SVG charts for reports and studies: line and
//! scatter series on linear or log axes with 1-2-5 ticks, bar histograms,
//! error bars and polar deviation plots. Text is plain (no fonts embedded),
//! colours from a colour-blind-safe palette (Okabe–Ito).

use std::fmt::Write as _;

pub const PALETTE: [&str; 8] = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000"];

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    Line,
    Points,
    LinePoints,
    /// Dashed line (for bounds).
    Dashed,
}

#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    pub color: &'static str,
}

/// A chart with x/y axes.
#[derive(Clone, Debug)]
pub struct Chart {
    pub title: String,
    pub xlabel: String,
    pub ylabel: String,
    pub xlog: bool,
    pub ylog: bool,
    pub width: f64,
    pub height: f64,
    pub series: Vec<Series>,
    /// Optional vertical error bars: (x, low, high, colour).
    pub bars: Vec<(f64, f64, f64, &'static str)>,
}

impl Chart {
    pub fn new(title: &str, xlabel: &str, ylabel: &str) -> Chart {
        Chart {
            title: title.into(),
            xlabel: xlabel.into(),
            ylabel: ylabel.into(),
            xlog: false,
            ylog: false,
            width: 640.0,
            height: 400.0,
            series: vec![],
            bars: vec![],
        }
    }

    pub fn add(&mut self, name: &str, points: Vec<(f64, f64)>, style: Style) -> &mut Self {
        let color = PALETTE[self.series.len() % PALETTE.len()];
        self.series.push(Series { name: name.into(), points, style, color });
        self
    }

    /// Renders the chart as a standalone SVG document.
    pub fn render(&self) -> String {
        let (w, h) = (self.width, self.height);
        let (l, r, t, b) = (70.0, 20.0, 36.0, 52.0);
        let tr = |v: f64, log: bool| if log { v.log10() } else { v };
        let pts: Vec<(f64, f64)> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .chain(self.bars.iter().flat_map(|&(x, lo, hi, _)| [(x, lo), (x, hi)]))
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!self.xlog || *x > 0.0) && (!self.ylog || *y > 0.0))
            .collect();
        let mut out = String::new();
        let _ = writeln!(out, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">");
        let _ = writeln!(out, "<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>");
        let _ = writeln!(
            out,
            "<text x=\"{}\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">{}</text>",
            w / 2.0,
            esc(&self.title)
        );
        if pts.is_empty() {
            let _ = writeln!(out, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">no data</text></svg>", w / 2.0, h / 2.0);
            return out;
        }
        let (mut x0, mut x1, mut y0, mut y1) =
            pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |a, &(x, y)| {
                (a.0.min(tr(x, self.xlog)), a.1.max(tr(x, self.xlog)), a.2.min(tr(y, self.ylog)), a.3.max(tr(y, self.ylog)))
            });
        if x1 - x0 < 1e-12 {
            x0 -= 0.5;
            x1 += 0.5;
        }
        if y1 - y0 < 1e-12 {
            y0 -= 0.5 * y0.abs().max(1e-12);
            y1 += 0.5 * y1.abs().max(1e-12);
        }
        if !self.ylog && y0 > 0.0 && y0 < 0.5 * y1 {
            y0 = 0.0;
        }
        let pad = 0.04;
        let (dx, dy) = (x1 - x0, y1 - y0);
        let (x0, x1, y0, y1) = (x0 - pad * dx, x1 + pad * dx, y0 - pad * dy, y1 + pad * dy);
        let px = |x: f64| l + (tr(x, self.xlog) - x0) / (x1 - x0) * (w - l - r);
        let py = |y: f64| h - b - (tr(y, self.ylog) - y0) / (y1 - y0) * (h - t - b);
        let _ = writeln!(out, "<rect x=\"{l}\" y=\"{t}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#444\"/>", w - l - r, h - t - b);
        for (v, lab) in ticks(x0, x1, self.xlog) {
            let x = l + (v - x0) / (x1 - x0) * (w - l - r);
            let _ = writeln!(out, "<line x1=\"{x:.1}\" y1=\"{}\" x2=\"{x:.1}\" y2=\"{t}\" stroke=\"#ddd\"/><text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{lab}</text>", h - b, h - b + 16.0);
        }
        for (v, lab) in ticks(y0, y1, self.ylog) {
            let y = h - b - (v - y0) / (y1 - y0) * (h - t - b);
            let _ = writeln!(out, "<line x1=\"{l}\" y1=\"{y:.1}\" x2=\"{}\" y2=\"{y:.1}\" stroke=\"#ddd\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{lab}</text>", w - r, l - 6.0, y + 4.0);
        }
        let _ =
            writeln!(out, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>", l + (w - l - r) / 2.0, h - 12.0, esc(&self.xlabel));
        let _ = writeln!(
            out,
            "<text transform=\"translate(16,{}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
            t + (h - t - b) / 2.0,
            esc(&self.ylabel)
        );
        let ok = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && (!self.xlog || x > 0.0) && (!self.ylog || y > 0.0);
        for &(x, lo, hi, c) in &self.bars {
            if ok(&(x, lo)) && ok(&(x, hi)) {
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
        for s in &self.series {
            let p: Vec<(f64, f64)> = s.points.iter().copied().filter(ok).collect();
            if matches!(s.style, Style::Line | Style::LinePoints | Style::Dashed) && p.len() > 1 {
                let d: Vec<String> = p.iter().map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y))).collect();
                let dash = if s.style == Style::Dashed { " stroke-dasharray=\"6,4\"" } else { "" };
                let _ =
                    writeln!(out, "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.8\"{dash}/>", d.join(" "), s.color);
            }
            if matches!(s.style, Style::Points | Style::LinePoints) {
                for &(x, y) in &p {
                    let _ = writeln!(out, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.6\" fill=\"{}\"/>", px(x), py(y), s.color);
                }
            }
        }
        for (i, s) in self.series.iter().enumerate() {
            let y = t + 14.0 + 16.0 * i as f64;
            let _ = writeln!(
                out,
                "<rect x=\"{}\" y=\"{}\" width=\"12\" height=\"3\" fill=\"{}\"/><text x=\"{}\" y=\"{}\">{}</text>",
                l + 10.0,
                y - 4.0,
                s.color,
                l + 28.0,
                y,
                esc(&s.name)
            );
        }
        out.push_str("</svg>\n");
        out
    }
}

/// A histogram of several samples over shared bins, as an SVG.
pub fn histogram(title: &str, xlabel: &str, samples: &[(&str, &[f64])], bins: usize) -> String {
    let all: Vec<f64> = samples.iter().flat_map(|s| s.1.iter().copied()).filter(|v| v.is_finite()).collect();
    let mut c = Chart::new(title, xlabel, "count");
    if all.is_empty() {
        return c.render();
    }
    let (lo, hi) = (0.0f64.min(all.iter().copied().fold(f64::INFINITY, f64::min)), all.iter().copied().fold(0.0f64, f64::max));
    let width = ((hi - lo) / bins as f64).max(1e-12);
    for (name, v) in samples {
        let mut counts = vec![0usize; bins];
        for &x in v.iter() {
            counts[(((x - lo) / width) as usize).min(bins - 1)] += 1;
        }
        // step outline of the histogram
        let mut pts = vec![(lo, 0.0)];
        for (i, &n) in counts.iter().enumerate() {
            pts.push((lo + i as f64 * width, n as f64));
            pts.push((lo + (i + 1) as f64 * width, n as f64));
        }
        pts.push((lo + bins as f64 * width, 0.0));
        c.add(name, pts, Style::Line);
    }
    c.render()
}

/// A polar view of a sweep: each point at its joint angle, at radius
/// `1 + gain·deviation/scale`, so that the circle fit's residuals show.
pub fn polar(title: &str, series: &[(&str, Vec<(f64, f64)>)], unit: &str) -> String {
    let (w, h) = (420.0, 440.0);
    let (cx, cy, r0) = (w / 2.0, 230.0, 150.0);
    let max_dev = series.iter().flat_map(|s| s.1.iter().map(|p| p.1.abs())).fold(0.0f64, f64::max).max(1e-12);
    let gain = 0.3 * r0 / max_dev;
    let mut out = String::new();
    let _ = writeln!(out, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\"><rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>");
    let _ = writeln!(out, "<text x=\"{cx}\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">{}</text>", esc(title));
    let _ = writeln!(out, "<circle cx=\"{cx}\" cy=\"{cy}\" r=\"{r0}\" fill=\"none\" stroke=\"#888\" stroke-dasharray=\"4,3\"/>");
    for k in [-1.0, 1.0] {
        let _ = writeln!(out, "<circle cx=\"{cx}\" cy=\"{cy}\" r=\"{:.1}\" fill=\"none\" stroke=\"#ddd\"/>", r0 + k * gain * max_dev);
    }
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        for &(ang, dev) in pts {
            let rr = r0 + gain * dev;
            let _ = writeln!(out, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.4\" fill=\"{c}\"/>", cx + rr * ang.cos(), cy - rr * ang.sin());
        }
        let _ = writeln!(
            out,
            "<rect x=\"12\" y=\"{}\" width=\"12\" height=\"3\" fill=\"{c}\"/><text x=\"30\" y=\"{}\">{}</text>",
            40.0 + 16.0 * i as f64,
            44.0 + 16.0 * i as f64,
            esc(name)
        );
    }
    let _ = writeln!(
        out,
        "<text x=\"{cx}\" y=\"{}\" text-anchor=\"middle\">angle: joint value; dashed: fitted circle; rings: ±{:.4} {unit}</text></svg>",
        h - 12.0,
        max_dev
    );
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Tick positions (in transformed units) and labels, 1-2-5 steps.
fn ticks(lo: f64, hi: f64, log: bool) -> Vec<(f64, String)> {
    if log {
        let (a, b) = (lo.floor() as i32, hi.ceil() as i32);
        return (a..=b).map(|e| e as f64).filter(|e| *e >= lo && *e <= hi).map(|e| (e, format!("1e{}", e as i32))).collect();
    }
    let span = hi - lo;
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + 1e-9 * span {
        if v.abs() < 1e-9 * step {
            v = 0.0; // no "-0"
        }
        let lab = if step >= 1.0 { format!("{v:.0}") } else { format!("{:.*}", (-step.log10().floor()) as usize, v) };
        out.push((v, lab));
        v += step;
    }
    out
}
