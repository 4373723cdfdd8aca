//! The chart library's unit tests: the ticks (log axes over denormal data
//! and over decades, a linear axis of one value, exact decimal labels) and
//! the chart's legend and its marks for points beyond a fixed range.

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
