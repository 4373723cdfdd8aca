//! `curve` terms (issue #21 item 2, docs/theory.md §8.4): a smooth
//! correction table per joint, `θ_i += s_i(q_i)`, a uniform cubic B-spline
//! in the joint's own physical reading, fitted with the chain.
//!
//! - **Knots.** Over the joint's calibrated range `[lo, hi]` (the readings
//!   of the calibration poses) `m = ⌈(hi − lo)/h⌉` equal spans of width
//!   `(hi − lo)/m` for a requested spacing h, `m + 3` coefficients; when the
//!   range covers a full turn the spline is periodic: `m = round(2π/h)`
//!   spans, `m` coefficients, indices modulo m. On span i with local
//!   `t ∈ [0, 1)` the four coefficients `i..i+3` weigh
//!   `(1−t)³/6, (3t³ − 6t² + 4)/6, (−3t³ + 3t² + 3t + 1)/6, t³/6`.
//! - **Structure.** Each coefficient is its own parameter block
//!   (`params::Family::Curve`, `Euclidean(1)`): a point's residual touches
//!   the four of each curved joint at its reading, so the normal matrix
//!   keeps the spline's band (a coefficient meets only the poses near its knot).
//! - **Penalty.** A second difference of the coefficients per interior knot,
//!   `(c_{k−1} − 2c_k + c_{k+1}) / σ_Δ`, as prior-like residual rows of the
//!   same nlls problem ([`SecondDifference`]): σ_Δ is the prior σ of a
//!   second difference (rad). Spacing and σ_Δ are chosen by generalised
//!   cross-validation (`methods::choose_curves`) unless given.
//! - **Gauge.** The geometry carries a constant shift of a joint's angle
//!   exactly (the axes after it and the targets turn with it), and a `scale`
//!   term carries its linear part: coefficient 0 is held at zero (and, with
//!   `scale` on the joint, the last one too; a non-periodic spline's linear
//!   functions have coefficients linear in the knot index, so two held
//!   coefficients are a complement of them). The table reported
//!   ([`FittedCurve::table`]) is that with its constant (and linear) part
//!   over the knots removed, a gauge-free quantity, its 1σ band from the
//!   coefficients' covariance through the same projection.
//! - **Range.** A curve never extrapolates: [`Curve::basis`] refuses a
//!   reading outside `[lo, hi]` (beyond [`CURVE_RANGE_EPS`]).

mod spec;
pub use spec::{split_curves, CurveSpec};

use crate::nlls::CostFunction;
use nalgebra::DMatrix;
use std::f64::consts::TAU;
use std::sync::Arc;

/// A reading counts as inside a curve's calibrated range within this (rad or
/// mm): the range's ends are readings themselves, and a reading written to a
/// file and read back moves by far less.
pub const CURVE_RANGE_EPS: f64 = 1e-9;

/// The spacings `curve` (auto) tries, degrees, coarse to fine (issue #21: 30° down to 1°).
pub const AUTO_SPACINGS_DEG: [f64; 9] = [30.0, 20.0, 15.0, 10.0, 6.0, 4.0, 3.0, 2.0, 1.0];

/// The prior σ of a second difference `curve` (auto) tries, arcseconds.
pub const AUTO_SIGMA_D2_ARCSEC: [f64; 5] = [0.3, 3.0, 30.0, 300.0, 3000.0];

/// One joint's spline: its calibrated range and knots.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// 0-based joint.
    pub joint: usize,
    /// Calibrated range of the physical reading (rad or mm).
    pub lo: f64,
    pub hi: f64,
    /// Periodic (the range covers a full turn): the knots are `lo + k·h` modulo 2π.
    pub periodic: bool,
    pub spans: usize,
    /// Prior σ of a second difference of the coefficients (rad or mm);
    /// infinite: no penalty.
    pub sigma_d2: f64,
    /// Whether the linear part is held too (a `scale` term on the joint).
    pub hold_linear: bool,
}

impl Curve {
    /// The spline of joint `joint` over readings `lo..=hi` at spacing about `spacing`
    /// (revolute: periodic when the range covers a full turn).
    pub fn new(joint: usize, lo: f64, hi: f64, spacing: f64, revolute: bool, sigma_d2: f64, hold_linear: bool) -> Curve {
        let periodic = revolute && hi - lo >= TAU - CURVE_RANGE_EPS;
        let spans = if periodic { ((TAU / spacing).round() as usize).max(4) } else { (((hi - lo) / spacing).ceil() as usize).max(1) };
        Curve { joint, lo, hi: if periodic { lo + TAU } else { hi }, periodic, spans, sigma_d2, hold_linear: hold_linear && !periodic }
    }

    /// Knot spacing.
    pub fn h(&self) -> f64 {
        (self.hi - self.lo) / self.spans as f64
    }

    /// Number of coefficients.
    pub fn count(&self) -> usize {
        if self.periodic {
            self.spans
        } else {
            self.spans + 3
        }
    }

    /// The coefficients held at zero (the gauge: module doc).
    pub fn held(&self, k: usize) -> bool {
        k == 0 || (self.hold_linear && k + 1 == self.count())
    }

    /// Whether reading `q` is inside the calibrated range.
    pub fn contains(&self, q: f64) -> bool {
        self.periodic || (q >= self.lo - CURVE_RANGE_EPS && q <= self.hi + CURVE_RANGE_EPS)
    }

    /// The four nonzero basis functions at reading `q`: (coefficient index,
    /// value) each; None outside the calibrated range.
    pub fn basis(&self, q: f64) -> Option<[(usize, f64); 4]> {
        if !self.contains(q) {
            return None;
        }
        let h = self.h();
        let u = if self.periodic { (q - self.lo).rem_euclid(TAU) / h } else { ((q - self.lo) / h).clamp(0.0, self.spans as f64) };
        let i = (u.floor() as usize).min(self.spans - 1);
        let t = u - i as f64;
        let (t2, t3) = (t * t, t * t * t);
        let w = [(1.0 - t).powi(3) / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0, (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0];
        let n = self.count();
        Some(std::array::from_fn(|k| ((i + k) % n, w[k])))
    }

    /// `s(q)` for coefficients `c`; None outside the range.
    pub fn eval(&self, c: &[f64], q: f64) -> Option<f64> {
        self.basis(q).map(|b| b.iter().map(|(k, w)| c[*k] * w).sum())
    }

    /// The knots (readings) the table is given at: `lo + k h`, k = 0..=spans
    /// (periodic: 0..spans).
    pub fn knots(&self) -> Vec<f64> {
        let n = if self.periodic { self.spans } else { self.spans + 1 };
        (0..n).map(|k| self.lo + k as f64 * self.h()).collect()
    }

    /// The second-difference rows: per row the three (coefficient, weight).
    pub fn penalty_rows(&self) -> Vec<[(usize, f64); 3]> {
        let n = self.count();
        let rows: Vec<usize> = if self.periodic { (0..n).collect() } else { (1..n - 1).collect() };
        rows.into_iter().map(|k| [((k + n - 1) % n, 1.0), (k, -2.0), ((k + 1) % n, 1.0)]).collect()
    }
}

/// The per-pose data of a curve fit: the curves, each one's first global
/// coefficient index, each pose's base joint values, and its touched
/// coefficients (global index, joint, basis value; held ones left out, sorted).
#[derive(Debug)]
pub struct CurveFit {
    pub curves: Vec<Curve>,
    pub offset: Vec<usize>,
    pub base: Vec<Vec<f64>>,
    pub rows: Vec<Arc<[(usize, usize, f64)]>>,
}

impl CurveFit {
    /// From the curves, each pose's readings (`q`, None: no readings) and base values.
    pub fn new(curves: Vec<Curve>, q: &[Option<&Vec<f64>>], base: &[Vec<f64>]) -> CurveFit {
        let mut offset = Vec::with_capacity(curves.len());
        let mut at = 0;
        for c in &curves {
            offset.push(at);
            at += c.count();
        }
        let rows = q
            .iter()
            .map(|q| {
                let mut r = Vec::new();
                if let Some(q) = q {
                    for (c, off) in curves.iter().zip(&offset) {
                        if let Some(b) = c.basis(q[c.joint]) {
                            r.extend(b.iter().filter(|(k, _)| !c.held(*k)).map(|(k, w)| (off + k, c.joint, *w)));
                        }
                    }
                }
                r.sort_by_key(|x| x.0);
                r.into()
            })
            .collect();
        CurveFit { curves, offset, base: base.to_vec(), rows }
    }

    /// Total coefficient count (held ones included).
    pub fn count(&self) -> usize {
        self.curves.iter().map(Curve::count).sum()
    }

    /// Whether global coefficient `i` is held (the gauge).
    pub fn held(&self, i: usize) -> bool {
        let (c, k) = self.locate(i);
        self.curves[c].held(k)
    }

    /// (curve, index within it) of global coefficient `i`.
    pub fn locate(&self, i: usize) -> (usize, usize) {
        let c = self.offset.partition_point(|&o| o <= i) - 1;
        (c, i - self.offset[c])
    }

    /// Adds pose `p`'s curve corrections at coefficients `c` (global) to `th`.
    pub fn add_to(&self, p: usize, c: &[f64], th: &mut [f64]) {
        for (i, j, w) in self.rows[p].iter() {
            th[*j] += c[*i] * w;
        }
    }
}

/// One prior-like row `Σ_k w_k x_k / σ` over parameter blocks of size 1 (a
/// second difference of a curve's coefficients; held ones are absent).
#[derive(Clone, Debug)]
pub struct SecondDifference {
    /// Weight of each present block, already divided by σ.
    pub w: Vec<f64>,
}

impl CostFunction for SecondDifference {
    fn num_residuals(&self) -> usize {
        1
    }

    fn evaluate(&self, params: &[&[f64]], residuals: &mut [f64], jacobians: Option<&mut [Vec<f64>]>) -> bool {
        residuals[0] = self.w.iter().zip(params).map(|(w, x)| w * x[0]).sum();
        if let Some(j) = jacobians {
            for (jk, w) in j.iter_mut().zip(&self.w) {
                jk[0] = *w;
            }
        }
        true
    }
}

/// One joint's fitted table as the result carries it.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedCurve {
    pub curve: Curve,
    /// The coefficients in the fit's gauge (rad or mm; held ones zero):
    /// what prediction adds to the joint value with the result's geometry.
    pub coefficients: Vec<f64>,
    /// Their covariance (rad², the fit's gauge; held rows zero), when computed.
    pub covariance: Option<DMatrix<f64>>,
}

/// The fitted curves of a calibration and how their knots and penalty were chosen.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FittedCurves {
    pub tables: Vec<FittedCurve>,
    /// The GCV grid where it was searched (spacing, σ_Δ, GCV score,
    /// effective parameters of the curves); empty when both were given.
    pub choice: Vec<GcvRow>,
    /// The free coefficients' covariance with each other and with the
    /// result's other fitted coordinates (what verify's Σ_p needs), when computed.
    pub covariance: Option<CurveCovariance>,
}

/// The tables' free coefficients' joint covariance, in correlation form so
/// that it is independent of how the fit scales its coordinates: row `i`
/// holds the correlation of coefficient `names[i]` with each of the
/// result's `identifiability.parameter_names` (the coordinates before the
/// tables, `leading` of them), then with every coefficient of `names`.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveCovariance {
    /// The coefficients (`Coord::Curve`), tables in order, held ones left out.
    pub names: Vec<crate::calib::params::Coord>,
    /// 1σ of each (rad or mm).
    pub std: Vec<f64>,
    /// How many coordinates each row's first part covers.
    pub leading: usize,
    /// `names.len()` rows of `leading + names.len()` correlations.
    pub correlation: Vec<Vec<f64>>,
}

impl CurveCovariance {
    /// The free coefficients of `tables`, in order: (table, coefficient, its coordinate).
    pub fn names_of(tables: &[FittedCurve]) -> Vec<(usize, usize, crate::calib::params::Coord)> {
        let mut out = Vec::new();
        for (t, c) in tables.iter().enumerate() {
            for k in (0..c.curve.count()).filter(|k| !c.curve.held(*k)) {
                out.push((t, k, crate::calib::params::Coord::Curve { joint: c.curve.joint, k }));
            }
        }
        out
    }
}

/// One candidate of the GCV search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GcvRow {
    /// Knot spacing asked (rad or mm) and prior σ of a second difference.
    pub spacing: f64,
    pub sigma_d2: f64,
    /// `n · RSS / (n − edf)²` over the whitened data rows.
    pub gcv: f64,
    /// Effective number of parameters of the whole fit, `p − tr((JᵀJ + P)⁻¹ P)`.
    pub edf: f64,
    pub chosen: bool,
}

impl FittedCurves {
    /// The curve of joint `j` (0-based).
    pub fn of(&self, j: usize) -> Option<&FittedCurve> {
        self.tables.iter().find(|c| c.curve.joint == j)
    }

    /// Every joint's correction at readings `q` added to `theta`; the error
    /// names the first reading outside its curve's range.
    pub fn apply(&self, q: &[f64], theta: &mut [f64], revolute: impl Fn(usize) -> bool) -> Result<(), String> {
        if let Some(m) = out_of_range(&self.tables, q, revolute) {
            return Err(m);
        }
        for c in &self.tables {
            theta[c.curve.joint] += c.correction(q[c.curve.joint]).unwrap_or(0.0);
        }
        Ok(())
    }
}

impl FittedCurves {
    /// Every joint's correction at readings `q` added to `theta`, a reading
    /// outside its table's range taking the table's value at the nearer end
    /// (the continuation [`super::Model::thetas`] gives the inverse
    /// kinematics; never a calibrated prediction).
    pub fn apply_continued(&self, q: &[f64], theta: &mut [f64]) {
        for c in &self.tables {
            let v = q[c.curve.joint];
            let v = if c.curve.contains(v) { v } else { v.clamp(c.curve.lo, c.curve.hi) };
            theta[c.curve.joint] += c.correction(v).unwrap_or(0.0);
        }
    }
}

/// One row of a joint's table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableRow {
    /// The reading (rad or mm).
    pub q: f64,
    /// The correction the fit adds at q, in its gauge (rad or mm).
    pub correction: f64,
    /// The table with its constant (and, with `scale`, linear) part over the
    /// knots removed: the gauge-free shape.
    pub shape: f64,
    /// 1σ of `shape` (None without covariance).
    pub sigma: Option<f64>,
}

impl FittedCurve {
    /// `s(q)` in the fit's gauge; None outside the calibrated range.
    pub fn correction(&self, q: f64) -> Option<f64> {
        self.curve.eval(&self.coefficients, q)
    }

    /// The table at readings `qs` (inside the range): its shape is `(I − H) B c`
    /// with B the basis at `qs` and H the least-squares projection onto the
    /// constants (and lines, with `scale`) over the knots, the band
    /// `diag((I − H) B Σ Bᵀ (I − H)ᵀ)`; `qs` that are the knots make H exactly that.
    pub fn table_at(&self, qs: &[f64]) -> Vec<TableRow> {
        let knots = self.curve.knots();
        let n = self.curve.count();
        let basis = |q: f64| -> nalgebra::DVector<f64> {
            let mut v = nalgebra::DVector::zeros(n);
            if let Some(b) = self.curve.basis(q) {
                b.iter().for_each(|(k, w)| v[*k] += w);
            }
            v
        };
        // the projection's design over the knots: 1 (and q − mean)
        let mean = knots.iter().sum::<f64>() / knots.len() as f64;
        let lin = self.curve.hold_linear;
        let cols = if lin { 2 } else { 1 };
        let g = DMatrix::from_fn(knots.len(), cols, |r, c| if c == 0 { 1.0 } else { knots[r] - mean });
        let bk = DMatrix::from_fn(knots.len(), n, |r, c| basis(knots[r])[c]);
        // coefficients of the removed part per unit of c: (GᵀG)⁻¹ Gᵀ B_knots
        let gtg = (g.transpose() * &g).try_inverse().unwrap_or_else(|| DMatrix::zeros(cols, cols));
        let fitmap = gtg * g.transpose() * bk;
        qs.iter()
            .map(|&q| {
                let b = basis(q);
                let gq = nalgebra::DVector::from_fn(cols, |c, _| if c == 0 { 1.0 } else { q - mean });
                // the shape's row: b − gᵀ (GᵀG)⁻¹ Gᵀ B_knots
                let row = &b - fitmap.transpose() * gq;
                let c = nalgebra::DVector::from_column_slice(&self.coefficients);
                let sigma = self.covariance.as_ref().map(|s| (row.transpose() * s * &row)[(0, 0)].max(0.0).sqrt());
                TableRow { q, correction: b.dot(&c), shape: row.dot(&c), sigma }
            })
            .collect()
    }

    /// The table at the knots.
    pub fn table(&self) -> Vec<TableRow> {
        self.table_at(&self.curve.knots())
    }
}

/// Where a reading leaves a curve's calibrated range: the message names the
/// joint, the reading and the range (degrees or mm).
pub fn out_of_range(curves: &[FittedCurve], q: &[f64], revolute: impl Fn(usize) -> bool) -> Option<String> {
    curves.iter().find(|c| !c.curve.contains(q[c.curve.joint])).map(|c| {
        let j = c.curve.joint;
        let (f, u) = if revolute(j) { (1f64.to_degrees(), "deg") } else { (1.0, "mm") };
        format!(
            "joint {} reading {:.4} {u} is outside its curve's calibrated range {:.4}..{:.4} {u}: the table is not extrapolated",
            j + 1,
            q[j] * f,
            c.curve.lo * f,
            c.curve.hi * f
        )
    })
}

#[cfg(test)]
mod tests;
