//! Axes: ranges (linear or logarithmic), tick positions and exact decimal
//! labels, a label dropped when it would overlap another.

use super::*;

/// Estimated width (px) of a label.
pub(super) fn text_w(s: &str) -> f64 {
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
pub(super) fn exact_label(n: i64, e: i32, step: f64, scale: f64) -> String {
    if n == 0 {
        return "0".into();
    }
    if scale >= 1e5 || step < 1e-4 {
        return sci(n, e);
    }
    decimal(n, e)
}

pub(super) fn decimal(n: i64, e: i32) -> String {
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

pub(super) fn sci(n: i64, e: i32) -> String {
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
pub(super) fn log_label(v: f64) -> String {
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

pub(super) fn decimal_label(v: f64) -> String {
    match v {
        0.0 => "0".into(),
        v if v < 0.0 => format!("−{}", log_label(-v)),
        v => log_label(v),
    }
}
