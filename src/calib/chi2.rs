//! The χ² distribution's quantile and the regularised incomplete gamma it
//! rests on, for the one-sided bound of a variance component held at its
//! boundary (`variance::boundary_upper`). Written here because none of the
//! project's chosen crates has them (rand_distr samples χ², it gives no
//! quantile; statrs is not among the dependencies for two functions).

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
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    Some(0.5 * (lo + hi))
}

/// The regularised lower incomplete gamma `P(a, x)`, a > 0, x ≥ 0: its
/// series below `a + 1`, Lentz's continued fraction of `1 − P` above
/// (Numerical Recipes §6.2), to 1e-15.
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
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
        (1.0 - front * h).max(0.0)
    }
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
    use super::{chi2_quantile, gamma_p};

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
}
