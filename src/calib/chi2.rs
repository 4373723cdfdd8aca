//! The χ² distribution's quantile and the regularised incomplete gamma it
//! rests on, for the one-sided bound of a variance component held at its
//! boundary (`variance::boundary_upper`); the tail of a tracker point's
//! whitened norm `a χ²₁ + b χ²₂` ([`range_angle_sf`]) and Dawson's integral
//! it rests on, for the outlier tests' cut (`refine::outliers`). Written
//! here because none of the project's chosen crates has them (rand_distr
//! samples χ², it gives no quantile; statrs is not among the dependencies
//! for a few functions).

/// The `p` quantile of χ²(k), k > 0 real (bisection on the regularised
/// lower incomplete gamma [`gamma_p`]; relative 1e-12), None outside 0 < p < 1.
pub fn chi2_quantile(p: f64, k: f64) -> Option<f64> {
    if !(p > 0.0 && p < 1.0 && k > 0.0 && k.is_finite()) {
        return None;
    }
    let cdf = |x: f64| gamma_p(0.5 * k, 0.5 * x);
    let mut hi = k.max(1.0);
    while cdf(hi) < p {
        hi *= 2.0;
    }
    Some(bisect(0.0, hi, 1e-12, |x| cdf(x) < p))
}

/// The edge of a monotone predicate in `[lo, hi]` by bisection: `left(x)`
/// holds left of the edge and not right of it. At most 200 halvings,
/// stopping once `hi − lo ≤ rel·hi` (`rel = 0`: all 200, to the last bit).
/// The one bisection of the quantiles here and of the drift's break test.
pub fn bisect(mut lo: f64, mut hi: f64, rel: f64, left: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if left(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= rel * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The regularised lower incomplete gamma `P(a, x)`, a > 0, x ≥ 0: its
/// series below `a + 1`, Lentz's continued fraction of `1 − P` above
/// (Numerical Recipes §6.2), to 1e-15.
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x < a + 1.0 {
        let front = (-x + a * x.ln() - ln_gamma(a)).exp();
        let (mut term, mut sum) = (1.0 / a, 1.0 / a);
        for n in 1..10_000 {
            term *= x / (a + n as f64);
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum * front).min(1.0)
    } else {
        (1.0 - upper_fraction(a, x)).max(0.0)
    }
}

/// The regularised upper incomplete gamma `Q(a, x) = 1 − P(a, x)`, formed
/// directly where [`gamma_p`] takes its continued fraction (x ≥ a + 1), so
/// a far tail keeps its relative precision (`1 − P` there would keep only
/// the absolute 1e-16).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x < a + 1.0 {
        return 1.0 - gamma_p(a, x);
    }
    upper_fraction(a, x)
}

/// Lentz's continued fraction of `Q(a, x)`, x ≥ a + 1 (Numerical Recipes §6.2).
fn upper_fraction(a: f64, x: f64) -> f64 {
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    let tiny = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < tiny {
            d = tiny;
        }
        c = b + an / c;
        if c.abs() < tiny {
            c = tiny;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    front * h
}

/// Dawson's integral `F(y) = e^{−y²} ∫₀^y e^{t²} dt`, y ≥ 0: its Taylor
/// series below 0.2, Rybicki's sum to 50 (Numerical Recipes §6.10), with
/// the sampling step h = 0.25 for a relative error of order `e^{−(π/2h)²}`
/// ≈ 1e-17 (Numerical Recipes' h = 0.4 gives 2e-7) and the terms to
/// `e^{−((2n−1)h)²}` < 1e-17; beyond 50 its asymptotic series
/// `Σ (2n−1)!! / (2y²)ⁿ / 2y`, whose fifth term is 3e-16 there (Rybicki's
/// offset from the nearest sample would lose its digits at large y).
pub fn dawson(y: f64) -> f64 {
    if y > 50.0 {
        let (mut term, mut sum) = (1.0, 1.0);
        for n in 1..6 {
            term *= (2 * n - 1) as f64 / (2.0 * y * y);
            sum += term;
        }
        return sum / (2.0 * y);
    }
    if y < 0.2 {
        // Σ (−2y²)ⁿ y / (2n+1)!!: the 12th term is below 1e-17 of the first
        let (mut term, mut sum) = (y, y);
        for n in 1..12 {
            term *= -2.0 * y * y / (2 * n + 1) as f64;
            sum += term;
        }
        return sum;
    }
    const H: f64 = 0.25;
    const TERMS: usize = 13;
    let n0 = 2.0 * (0.5 * y / H + 0.5).floor();
    let xp = y - n0 * H;
    let mut e1 = (2.0 * xp * H).exp();
    let e2 = e1 * e1;
    let (mut d1, mut d2) = (n0 + 1.0, n0 - 1.0);
    let mut sum = 0.0;
    for i in 1..=TERMS {
        let c = (-((2 * i - 1) as f64 * H).powi(2)).exp();
        sum += c * (e1 / d1 + 1.0 / (d2 * e1));
        d1 += 2.0;
        d2 -= 2.0;
        e1 *= e2;
    }
    (-xp * xp).exp() * sum / std::f64::consts::PI.sqrt()
}

/// `P(a Z₁² + b (Z₂² + Z₃²) > x)`, Zᵢ independent standard normal, a, b >
/// 0: the tail of a tracker point's squared whitened norm when its range
/// coordinate has variance a and its two across-beam coordinates b. With
/// c = √(x/a), κ = a/b: conditioning on Z₁ (the χ²₂ tail is `e^{−y/2}`),
/// `erfc(c/√2) + e^{−x/2b} ∫_{−c}^{c} φ(z) e^{κz²/2} dz`, the integral
/// `erf(c √((1−κ)/2)) / √(1−κ)` for κ < 1 and, with β = (κ−1)/2,
/// `√(2/π) e^{x/2b − x/2a} F(c√β) / √β` for κ > 1 (F Dawson's integral).
pub fn range_angle_sf(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let c2 = x / a;
    // erfc(c/√2) = Q(½, c²/2), erf = P(½, ·)
    let head = gamma_q(0.5, 0.5 * c2);
    let k = a / b;
    let rest = if k < 1.0 {
        (-0.5 * x / b).exp() * gamma_p(0.5, 0.5 * c2 * (1.0 - k)) / (1.0 - k).sqrt()
    } else if k == 1.0 {
        (-0.5 * x / b).exp() * (2.0 * c2 / std::f64::consts::PI).sqrt()
    } else {
        let beta = 0.5 * (k - 1.0);
        (2.0 / std::f64::consts::PI).sqrt() * (-0.5 * x / a).exp() * dawson((beta * c2).sqrt()) / beta.sqrt()
    };
    (head + rest).min(1.0)
}

/// The x with [`range_angle_sf`]`(x, a, b) = p`, 0 < p < 1 (bisection,
/// relative 1e-12; the tail falls monotonically in x).
pub fn range_angle_quantile_upper(p: f64, a: f64, b: f64) -> Option<f64> {
    if !(p > 0.0 && p < 1.0 && a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()) {
        return None;
    }
    let mut hi = a.max(b);
    while range_angle_sf(hi, a, b) > p {
        hi *= 2.0;
    }
    Some(bisect(0.0, hi, 1e-12, |x| range_angle_sf(x, a, b) > p))
}

/// `ln Γ(x)`, x > 0 (Lanczos, g = 7, 9 terms: relative 1e-15).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    use super::{chi2_quantile, dawson, gamma_p, gamma_q, range_angle_quantile_upper, range_angle_sf};

    /// χ² quantiles against tabulated values (Abramowitz & Stegun 26.8 /
    /// R's qchisq, 7 digits) and `P(a, x)` at a closed form (a = 1: `1 − e⁻ˣ`).
    #[test]
    fn chi2_quantiles_match_the_tables() {
        for (p, k, want) in [
            (0.05, 1.0, 0.003_932_140),
            (0.05, 3.0, 0.351_846_3),
            (0.05, 10.0, 3.940_299),
            (0.05, 40.0, 26.509_30),
            (0.95, 2.0, 5.991_465),
            (0.05, 0.5, 8.437_151e-6), // (x/2)^¼ ≈ 0.05 Γ(1.25) to first order: 8.4372e-6
        ] {
            let got = chi2_quantile(p, k).unwrap();
            assert!((got - want).abs() <= 1e-6 * want.max(1e-3) + 1e-9, "χ²_{p}({k}) = {got}, table {want}");
        }
        for x in [0.1, 1.0, 2.5, 10.0] {
            assert!((gamma_p(1.0, x) - (1.0 - (-x).exp())).abs() < 1e-14, "P(1, {x})");
        }
        assert!(chi2_quantile(0.0, 3.0).is_none() && chi2_quantile(0.5, 0.0).is_none());
    }

    /// Dawson's integral against values of an independent quadrature (its
    /// definite integral by Simpson's rule, 200,000 panels, 1e-14), on both
    /// sides of the series' switch, and its tail `1/(2y)`.
    #[test]
    fn dawson_matches_the_table() {
        for (y, want) in [
            (0.1, 0.099_335_992_4),
            (0.5, 0.424_436_383_5),
            (0.924_138_873_9, 0.541_044_224_6), // its maximum
            (1.0, 0.538_079_506_9),
            (2.0, 0.301_340_388_9),
            (3.0, 0.178_271_030_6),
            (10.0, 0.050_253_847_19),
        ] {
            assert!((dawson(y) - want).abs() <= 1e-10, "F({y}) = {}, table {want}", dawson(y));
        }
        assert!((dawson(0.199_999) - dawson(0.2)).abs() < 1e-6, "continuous at the switch");
        // either side of the asymptotic series' switch (the quadrature in s = y − t, 2e6 panels)
        assert!((dawson(49.999_999) / 0.010_002_001_401_305 - 1.0).abs() < 1e-11, "Rybicki at 50");
        assert!((dawson(50.000_001) / 0.010_002_001_001_064 - 1.0).abs() < 1e-11, "the asymptotic series at 50");
        for y in [3000.0, 1e6, 1e150] {
            assert!((dawson(y) * 2.0 * y - 1.0).abs() < 1e-7, "F({y}) ≈ 1/(2y)");
        }
        assert!((gamma_q(1.5, 12.5) - 1.544_049_829e-5).abs() < 1e-14, "χ²₃ beyond 25 (R: pchisq(25, 3, lower = FALSE))");
    }

    /// The tail of `a χ²₁ + b χ²₂` against χ²₃'s (a = b), χ²₁'s (b → 0) and
    /// an independent quadrature (Simpson over the range coordinate of the
    /// χ²₂ tail, 400,000 panels) on either side of κ = 1; its quantile
    /// inverts it.
    #[test]
    fn range_angle_tail_matches_references() {
        let simpson = |x: f64, a: f64, b: f64| {
            let zmax = (x / a).sqrt();
            let n = 400_000;
            let h = 2.0 * zmax / n as f64;
            let phi = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
            let mut s = 0.0;
            for i in 0..=n {
                let z = -zmax + i as f64 * h;
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                s += w * phi(z) * (-(x - a * z * z) / (2.0 * b)).exp();
            }
            gamma_q(0.5, 0.5 * x / a) + s * h / 3.0
        };
        for (x, a, b) in [
            (18.7, 1.0, 0.01),
            (19.0, 1.0, 0.3),
            (20.0, 1.0, 0.5),
            (25.0, 1.0, 0.999),
            (25.0, 1.0, 1.001),
            (45.0, 1.0, 2.0),
            (220.0, 1.0, 10.0),
            (10.0, 0.01, 1.0),
        ] {
            let (got, want) = (range_angle_sf(x, a, b), simpson(x, a, b));
            assert!((got / want - 1.0).abs() < 1e-9, "P({a} χ²₁ + {b} χ²₂ > {x}) = {got}, quadrature {want}");
        }
        for x in [0.5, 3.0, 25.0, 60.0] {
            let chi3 = gamma_q(1.5, 0.5 * x / 2.0);
            assert!((range_angle_sf(x, 2.0, 2.0) / chi3 - 1.0).abs() < 1e-12, "a = b: 2 χ²₃ beyond {x}");
            let chi1 = gamma_q(0.5, 0.5 * x);
            assert!((range_angle_sf(x, 1.0, 1e-12) / chi1 - 1.0).abs() < 1e-9, "b → 0: χ²₁ beyond {x}");
        }
        let p = gamma_q(1.5, 12.5);
        assert!((range_angle_quantile_upper(p, 1.0, 1.0).unwrap() - 25.0).abs() < 1e-9, "a = b: χ²₃'s quantile");
        for (a, b) in [(1.0, 0.05), (1.0, 0.3), (0.2, 1.0)] {
            let q = range_angle_quantile_upper(p, a, b).unwrap();
            assert!((range_angle_sf(q, a, b) / p - 1.0).abs() < 1e-9, "({a}, {b}): {q}");
        }
        assert!(range_angle_quantile_upper(0.0, 1.0, 1.0).is_none() && range_angle_quantile_upper(0.5, 1.0, 0.0).is_none());
    }
}
