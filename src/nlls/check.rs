//! Gradient checkers: every residual block's analytic Jacobian against
//! central differences through the manifold's plus (Ceres' GradientChecker).
//! [`check_gradients`] judges a block's error against the block's largest
//! entry; [`check_columns`] judges each Jacobian column on its own, with
//! Richardson-extrapolated differences and a tolerance per column, so that
//! an error in a column much smaller than its neighbours is not hidden.

use super::problem::Problem;
use super::values::{ParamId, Values};
use super::Manifold;
use crate::tol;

/// The comparison for one (residual block, parameter block) pair.
#[derive(Clone, Debug)]
pub struct GradientCheck {
    pub residual: usize,
    pub param: ParamId,
    /// max |analytic − numeric| over the tangent Jacobian's entries.
    pub max_abs_error: f64,
    /// max_abs_error over the largest Jacobian entry of the whole residual
    /// block (so that a block whose true Jacobian is zero is judged against
    /// the rounding of its neighbours' scale, as central differences see it).
    pub max_rel_error: f64,
}

/// Compares analytic and numeric tangent Jacobians of every residual block
/// (whitened, before the loss) with central differences of step `h`
/// through each block's manifold: dynamic cost functions (ambient Jacobian
/// times the plus-Jacobian) and sized ones (their tangent columns) alike.
///
/// An error is judged against the largest entry of the residual block, so
/// a relative error in a column much smaller than that is hidden up to the
/// ratio of the two; [`check_columns`] judges every column on its own.
pub fn check_gradients(p: &Problem, h: f64) -> Vec<GradientCheck> {
    let mut out = Vec::new();
    for i in 0..p.residual_count() {
        let Some((r, analytic)) = p.tangent_jacobian_at(i, &p.values) else { continue };
        let m = r.len();
        let params = p.residual_params(i);
        let mut per_block = Vec::new();
        for (k, q) in params.iter().enumerate() {
            let blk = &p.params[q.0];
            if blk.constant {
                continue;
            }
            let t = blk.manifold.tangent_size();
            let mut numeric = vec![0.0; m * t];
            for c in 0..t {
                let eval = |sign: f64| -> Vec<f64> {
                    let mut d = vec![0.0; t];
                    d[c] = sign * h;
                    let mut moved = p.values.clone();
                    blk.manifold.plus(&p.values[q.0], &d, &mut moved[q.0]);
                    p.whitened_at(i, &moved).unwrap_or_else(|| vec![f64::NAN; m])
                };
                let (rp, rm) = (eval(1.0), eval(-1.0));
                for row in 0..m {
                    numeric[row * t + c] = (rp[row] - rm[row]) / (2.0 * h);
                }
            }
            let a = &analytic[k];
            let max_abs = a.iter().zip(&numeric).fold(0.0f64, |mx, (x, y)| mx.max((x - y).abs()));
            let scale = a.iter().chain(&numeric).fold(0.0f64, |mx, v| mx.max(v.abs()));
            per_block.push((*q, max_abs, scale));
        }
        let scale = per_block.iter().fold(crate::tol::TINY, |m, b| m.max(b.2));
        for (q, max_abs, _) in per_block {
            out.push(GradientCheck { residual: i, param: q, max_abs_error: max_abs, max_rel_error: max_abs / scale });
        }
    }
    out
}

/// The comparison for one Jacobian column: one tangent coordinate of one
/// parameter block of one residual block ([`check_columns`]).
#[derive(Clone, Debug)]
pub struct ColumnCheck {
    pub residual: usize,
    pub param: ParamId,
    /// The tangent coordinate within the block.
    pub column: usize,
    /// The central-difference step (tangent units).
    pub step: f64,
    /// ‖analytic column‖ (whitened, over the block's rows).
    pub analytic_norm: f64,
    /// ‖numeric column‖ (Richardson-extrapolated central differences).
    pub numeric_norm: f64,
    /// ‖analytic − numeric‖.
    pub error: f64,
    /// One ulp of the residual's size over the step, `ε · size / h`: the
    /// rounding floor's unit.
    pub rounding: f64,
    /// ‖R(h) − R(h/2)‖, the extrapolation's own error estimate.
    pub extrapolation: f64,
    /// What `error` may be: a relative part of `numeric_norm` plus the
    /// rounding floor and a multiple of `extrapolation`.
    pub tolerance: f64,
}

impl ColumnCheck {
    /// The analytic column agrees with the numeric one (false when either is NaN).
    pub fn passed(&self) -> bool {
        self.error <= self.tolerance
    }

    /// `error` over the numeric column's norm.
    pub fn relative_error(&self) -> f64 {
        self.error / self.numeric_norm.max(tol::TINY)
    }
}

/// Settings of [`check_columns`]; the defaults are `tol`'s named constants.
#[derive(Clone, Copy, Debug)]
pub struct ColumnOptions {
    /// Step relative to each tangent coordinate's magnitude (at least
    /// `magnitude_floor`): [`tol::FD_COLUMN_STEP`].
    pub relative_step: f64,
    /// [`tol::FD_MAGNITUDE_FLOOR`].
    pub magnitude_floor: f64,
    /// Error allowed relative to the numeric column's norm: [`tol::FD_COLUMN_REL`].
    pub relative_tolerance: f64,
    /// [`tol::FD_ROUNDING_ULPS`].
    pub rounding_ulps: f64,
    /// [`tol::FD_EXTRAPOLATION_SAFETY`].
    pub extrapolation_safety: f64,
}

impl Default for ColumnOptions {
    fn default() -> Self {
        ColumnOptions {
            relative_step: tol::FD_COLUMN_STEP,
            magnitude_floor: tol::FD_MAGNITUDE_FLOOR,
            relative_tolerance: tol::FD_COLUMN_REL,
            rounding_ulps: tol::FD_ROUNDING_ULPS,
            extrapolation_safety: tol::FD_EXTRAPOLATION_SAFETY,
        }
    }
}

/// Each tangent coordinate's magnitude at `x`, at least `floor`: a
/// Euclidean coordinate's absolute value; an angle (a direction's, a line's
/// direction, a rotation's) 1 rad; a line's point across its direction the
/// point's distance from the origin (the size of what the step moves).
fn tangent_magnitudes(m: Manifold, x: &[f64], floor: f64) -> Vec<f64> {
    let v = match m {
        Manifold::Euclidean(_) => x.iter().map(|v| v.abs()).collect(),
        Manifold::UnitVector3 => vec![1.0; 2],
        Manifold::Rotation => vec![1.0; 3],
        Manifold::Line => {
            let p = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
            vec![1.0, 1.0, p, p]
        }
    };
    v.into_iter().map(|v: f64| v.max(floor)).collect()
}

fn norm(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

/// Checks every Jacobian column of every residual block (whitened, before
/// the loss; dynamic and sized cost functions alike) on its own.
///
/// For tangent coordinate c of a block with magnitude s (see
/// [`ColumnOptions::relative_step`]) and step h = `relative_step` · s, with
/// `D(h)` the central difference through the block's manifold, the numeric
/// column is the Richardson extrapolation `R(h) = (4 D(h/2) − D(h)) / 3`
/// (truncation O(h⁴)). It passes when
///
/// ```text
/// ‖a − R(h)‖ ≤ relative_tolerance · ‖R(h)‖ + rounding_ulps · ε · size / h
///              + extrapolation_safety · ‖R(h) − R(h/2)‖
/// ```
///
/// where `size = ‖r‖ + Σ ‖a_k‖ s_k` over the residual block's columns is
/// the scale of the terms it adds up (what its evaluation rounds at) and
/// `R(h/2)` is the extrapolation from `D(h/2)` and `D(h/4)` (their
/// difference estimates R(h)'s own error, from truncation and rounding).
/// Blocks held constant are skipped, as are residual blocks whose Jacobian
/// cannot be evaluated; a residual that cannot be evaluated at a step gives
/// NaN and fails.
///
/// ```
/// use axcal::nlls::{check_columns, check_gradients, ColumnOptions, CostFunction, Loss, Manifold, Problem, Whitening};
/// // r = 1e4 x + y: a 1e-5 error in the small column hides from the
/// // block-relative check (1e-9 of the block's largest entry, inside the
/// // 1e-6 the tests allow) but not from the per-column one.
/// struct Skewed;
/// impl CostFunction for Skewed {
///     fn num_residuals(&self) -> usize { 1 }
///     fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
///         r[0] = 1e4 * p[0][0] + p[0][1];
///         if let Some(j) = j { j[0][0] = 1e4; j[0][1] = 1.0 + 1e-5; }
///         true
///     }
/// }
/// let mut p = Problem::new();
/// let x = p.add_parameter_block(&[0.3, 2.0], Manifold::Euclidean(2));
/// p.add_residual_block(Box::new(Skewed), &[x], Loss::Trivial, Whitening::None);
/// assert!(check_gradients(&p, 1e-6)[0].max_rel_error < 1e-6);
/// let cols = check_columns(&p, &ColumnOptions::default());
/// assert!(cols[0].passed() && !cols[1].passed());
/// ```
pub fn check_columns(p: &Problem, o: &ColumnOptions) -> Vec<ColumnCheck> {
    let mut out = Vec::new();
    // one working copy: each step moves one block and puts it back
    let mut x: Values = p.values.clone();
    for i in 0..p.residual_count() {
        let Some((r, analytic)) = p.tangent_jacobian_at(i, &p.values) else { continue };
        let m = r.len();
        let params = p.residual_params(i);
        let scales: Vec<Vec<f64>> =
            params.iter().map(|q| tangent_magnitudes(p.params[q.0].manifold, &p.values[q.0], o.magnitude_floor)).collect();
        let mut size = norm(r.iter().copied());
        for (a, s) in analytic.iter().zip(&scales) {
            let t = s.len();
            for (c, sc) in s.iter().enumerate() {
                size += norm((0..m).map(|row| a[row * t + c])) * sc;
            }
        }
        for (k, q) in params.iter().enumerate() {
            let blk = &p.params[q.0];
            if blk.constant {
                continue;
            }
            let t = blk.manifold.tangent_size();
            let base = &p.values[q.0];
            for c in 0..t {
                let h = o.relative_step * scales[k][c];
                let mut at = |step: f64| -> Vec<f64> {
                    let mut d = vec![0.0; t];
                    d[c] = step;
                    blk.manifold.plus(base, &d, &mut x[q.0]);
                    let r = p.whitened_at(i, &x).unwrap_or_else(|| vec![f64::NAN; m]);
                    x[q.0].copy_from_slice(base);
                    r
                };
                let mut central = |step: f64| -> Vec<f64> {
                    let (rp, rm) = (at(step), at(-step));
                    rp.iter().zip(&rm).map(|(a, b)| (a - b) / (2.0 * step)).collect()
                };
                let (d1, d2, d4) = (central(h), central(h / 2.0), central(h / 4.0));
                let rich = |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| (4.0 * y - x) / 3.0).collect() };
                let (r1, r2) = (rich(&d1, &d2), rich(&d2, &d4));
                let a: Vec<f64> = (0..m).map(|row| analytic[k][row * t + c]).collect();
                let numeric_norm = norm(r1.iter().copied());
                let error = norm(a.iter().zip(&r1).map(|(x, y)| x - y));
                let extrapolation = norm(r1.iter().zip(&r2).map(|(x, y)| x - y));
                let rounding = f64::EPSILON * size / h;
                let tolerance = o.relative_tolerance * numeric_norm + o.rounding_ulps * rounding + o.extrapolation_safety * extrapolation;
                out.push(ColumnCheck {
                    residual: i,
                    param: *q,
                    column: c,
                    step: h,
                    analytic_norm: norm(a.iter().copied()),
                    numeric_norm,
                    error,
                    rounding,
                    extrapolation,
                    tolerance,
                });
            }
        }
    }
    out
}

/// Test-only adaptors that inject a known error into one Jacobian column of
/// a sized cost function, to show that [`check_columns`] catches it.
#[cfg(test)]
pub(crate) mod inject {
    use crate::nlls::{Blocks, Problem, SizedCostFunction};
    use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
    use std::sync::Arc;

    /// Which column to perturb (`usize::MAX`: none) and by what relative error.
    #[derive(Default)]
    pub struct Control {
        column: AtomicUsize,
        error: AtomicU64,
    }

    impl Control {
        pub fn new() -> Arc<Control> {
            Arc::new(Control { column: AtomicUsize::new(usize::MAX), error: AtomicU64::new(0) })
        }

        /// From now on every wrapped cost function's column `column` (its
        /// index among the residual block's tangent columns) is `(1 + error)` times the right one.
        pub fn set(&self, column: usize, error: f64) {
            self.column.store(column, Ordering::SeqCst);
            self.error.store(error.to_bits(), Ordering::SeqCst);
        }

        pub fn clear(&self) {
            self.column.store(usize::MAX, Ordering::SeqCst);
        }
    }

    /// A cost function whose Jacobian column `Control` names is scaled by
    /// `1 + error`; residuals untouched.
    pub struct Perturbed<T> {
        pub inner: T,
        pub control: Arc<Control>,
    }

    impl<const M: usize, T: SizedCostFunction<M>> SizedCostFunction<M> for Perturbed<T> {
        type Scratch = T::Scratch;
        fn evaluate(&self, x: &Blocks<'_>, sc: &mut T::Scratch, r: &mut [f64; M], jac: Option<&mut [[f64; M]]>) -> bool {
            match jac {
                None => self.inner.evaluate(x, sc, r, None),
                Some(j) => {
                    let ok = self.inner.evaluate(x, sc, r, Some(&mut *j));
                    let k = self.control.column.load(Ordering::SeqCst);
                    if let Some(col) = j.get_mut(k) {
                        let f = 1.0 + f64::from_bits(self.control.error.load(Ordering::SeqCst));
                        col.iter_mut().for_each(|v| *v *= f);
                    }
                    ok
                }
            }
        }
    }

    /// Wraps every cost function of type `T` in `p`; returns the control
    /// and how many were wrapped.
    pub fn wrap<const M: usize, T: SizedCostFunction<M>>(p: &mut Problem) -> (Arc<Control>, usize) {
        let control = Control::new();
        let c = control.clone();
        let n = p.wrap_sized::<M, T, Perturbed<T>>(move |inner| Perturbed { inner, control: c.clone() });
        (control, n)
    }

    /// What [`injected`] found for one relative column error.
    #[derive(Clone, Copy, Debug, Default)]
    pub struct Caught {
        pub error: f64,
        /// Columns perturbed (non-zero ones of free blocks, over every residual block and column index).
        pub perturbed: usize,
        /// Of them, failed by the checker.
        pub caught: usize,
        /// Unperturbed columns failed by the checker (false failures).
        pub false_failures: usize,
    }

    /// The unperturbed check's worst ratios on right columns.
    #[derive(Clone, Copy, Debug, Default)]
    pub struct Clean {
        /// max error / ‖numeric‖ over the columns above the rounding floor
        pub relative: f64,
        /// max error / (ε · size / h)
        pub ulps: f64,
        /// max error / tolerance
        pub of_tolerance: f64,
        pub failures: usize,
    }

    /// Wraps every `T` of `p`, checks it unperturbed, then for each error in
    /// `errors` and each column index perturbs that column of every residual
    /// block at once and counts what [`super::check_columns`] fails.
    pub fn injected<const M: usize, T: SizedCostFunction<M>>(p: &mut Problem, errors: &[f64]) -> (Clean, Vec<Caught>) {
        use super::{check_columns, ColumnOptions};
        let (control, n) = wrap::<M, T>(p);
        assert!(n > 0, "no cost function of this type");
        let o = ColumnOptions::default();
        let p = &*p;
        // each check's column index among its residual block's tangent columns
        let index = |c: &super::ColumnCheck| -> usize {
            let params = p.residual_params(c.residual);
            let k = params.iter().position(|q| *q == c.param).expect("a block of the residual");
            params[..k].iter().map(|q| p.params[q.0].manifold.tangent_size()).sum::<usize>() + c.column
        };
        let clean = check_columns(p, &o);
        let mut cl = Clean::default();
        for c in &clean {
            if c.numeric_norm > o.rounding_ulps * c.rounding {
                cl.relative = cl.relative.max(c.relative_error());
            }
            cl.ulps = cl.ulps.max(c.error / c.rounding);
            cl.of_tolerance = cl.of_tolerance.max(c.error / c.tolerance);
            cl.failures += usize::from(!c.passed());
        }
        let columns = clean.iter().map(|c| index(c) + 1).max().unwrap_or(0);
        let mut out = Vec::new();
        for &e in errors {
            let mut got = Caught { error: e, ..Default::default() };
            for g in 0..columns {
                control.set(g, e);
                let checks = check_columns(p, &o);
                assert_eq!(checks.len(), clean.len());
                for (c, c0) in checks.iter().zip(&clean) {
                    if index(c) == g && c0.analytic_norm > 0.0 {
                        got.perturbed += 1;
                        got.caught += usize::from(!c.passed());
                    } else {
                        got.false_failures += usize::from(!c.passed());
                    }
                }
            }
            control.clear();
            out.push(got);
        }
        (cl, out)
    }

    /// The relative column errors the injection tests try, largest first:
    /// the checks must catch the first (issue #10) in every column; the rest
    /// measure how far below it they still do.
    pub const ERRORS: [f64; 7] = [1e-5, 3e-6, 1e-6, 5e-7, 3e-7, 2e-7, 1.5e-7];

    /// [`injected`] at [`ERRORS`] with the tests' assertions: no right column
    /// fails (unperturbed, or beside a perturbed one) and every perturbed
    /// column is caught at the first error. Returns the smallest error at
    /// which every perturbed column is still caught.
    pub fn assert_caught<const M: usize, T: SizedCostFunction<M>>(label: &str, p: &mut Problem) -> f64 {
        let (clean, caught) = injected::<M, T>(p, &ERRORS);
        println!("{label}: {clean:?}");
        assert_eq!(clean.failures, 0, "{label}: right columns fail: {clean:?}");
        for c in &caught {
            println!("  {c:?}");
            assert_eq!(c.false_failures, 0, "{label}: {c:?}");
        }
        assert!(caught[0].perturbed > 0 && caught[0].caught == caught[0].perturbed, "{label}: {:?}", caught[0]);
        caught.iter().take_while(|c| c.caught == c.perturbed).last().expect("the first is caught").error
    }
}
