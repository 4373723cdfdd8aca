//! Robust losses ρ(s) of the squared whitened residual norm s, with ρ′ and
//! ρ″ (Ceres' conventions: ρ(0) = 0, ρ′(0) = 1). The scale `a` is in units
//! of σ once residuals are whitened: inliers have s ≲ 9.

/// A loss on `s = ‖r_w‖²`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Loss {
    /// ρ = s.
    #[default]
    Trivial,
    /// ρ = s for s ≤ a², else 2a√s − a².
    Huber(f64),
    /// ρ = a² ln(1 + s/a²).
    Cauchy(f64),
    /// ρ = 2a²(√(1 + s/a²) − 1).
    SoftL1(f64),
    /// ρ = a²/3 (1 − (1 − s/a²)³) for s ≤ a², else a²/3 (redescending).
    Tukey(f64),
}

impl Loss {
    /// One loss of each kind (scales in σ), for the axiom suites: a new
    /// loss is tested by adding it here.
    pub const ALL: [Loss; 5] = [Loss::Trivial, Loss::Huber(1.5), Loss::Cauchy(2.0), Loss::SoftL1(0.7), Loss::Tukey(3.0)];

    /// `[ρ(s), ρ′(s), ρ″(s)]`.
    ///
    /// ```
    /// use axcal::nlls::Loss;
    /// let [r, d1, _] = Loss::Huber(1.0).evaluate(4.0);
    /// assert_eq!((r, d1), (3.0, 0.5));
    /// ```
    pub fn evaluate(&self, s: f64) -> [f64; 3] {
        match *self {
            Loss::Trivial => [s, 1.0, 0.0],
            Loss::Huber(a) => {
                let b = a * a;
                if s <= b {
                    [s, 1.0, 0.0]
                } else {
                    let r = s.sqrt();
                    [2.0 * a * r - b, a / r, -0.5 * a / (s * r)]
                }
            }
            Loss::Cauchy(a) => {
                let b = a * a;
                let sum = 1.0 + s / b;
                let inv = 1.0 / sum;
                [b * sum.ln(), inv, -inv * inv / b]
            }
            Loss::SoftL1(a) => {
                let b = a * a;
                let sum = 1.0 + s / b;
                let t = sum.sqrt();
                [2.0 * b * (t - 1.0), 1.0 / t, -0.5 / (b * sum * t)]
            }
            Loss::Tukey(a) => {
                let b = a * a;
                if s <= b {
                    let v = 1.0 - s / b;
                    [b / 3.0 * (1.0 - v * v * v), v * v, -2.0 * v / b]
                } else {
                    [b / 3.0, 0.0, 0.0]
                }
            }
        }
    }
}
