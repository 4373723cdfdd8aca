//! Per-joint `curve` tables and the tracker's drift as candidates of
//! `--terms auto` (issue #21 items 1, 2, 4; docs/theory.md §8.3).
//!
//! Both are scored on the same linearisation as the joint-angle terms
//! ([`super::terms_auto`]): per fold, the model's columns M (the geometry
//! and the terms chosen so far) and the candidate's columns X are fitted on
//! the poses outside the fold, in one Gauss–Newton step from the current
//! fit, and the fold's points predicted. The candidate's columns are
//! sparse, so they are never written out densely:
//!
//! - a **curve** on joint j at knot spacing h has one column per free
//!   B-spline coefficient k, `B_k(q_j) × (joint j's screw column)`; a point
//!   touches four. The normal matrix of the coefficients is banded (width
//!   3), with its second-difference penalty `λ DᵀD` added, λ = σ̂²/σ_Δ²
//!   (σ̂ the current fit's whitened residual σ, σ_Δ the prior σ of a second
//!   difference in rad, so the grid means the same on every dataset). Each
//!   fold's system is solved by eliminating the band onto M (banded
//!   Cholesky, O(coefficients × |M|²)); a periodic spline's first free
//!   coefficients (which wrap around to the last ones) join M. The spacing
//!   (coarse to fine, [`super::curve::AUTO_SPACINGS_DEG`], at least
//!   [`super::curve_fit::MIN_POSES_PER_COEFFICIENT`] poses per coefficient)
//!   and σ_Δ ([`AUTO_CURVE_SIGMA_ARCSEC`]) are chosen per joint by the
//!   lowest CV mean over the whole grid (the CV mean is not monotone in
//!   the spacing: a table of period P is not resolved at all by knots
//!   coarser than about P/4). The constant (coefficient 0) and, with a `scale` term on the joint, the linear part (the last
//!   coefficient) are held: the geometry (and the scale) carry them.
//! - a **drift** of L knot intervals ([`super::drift`]) has six columns per
//!   free basis function (`B_i(t) × [translation, rotation about the centre]`,
//!   the run's first function held); L over [`super::drift::AUTO_INTERVALS`]
//!   with at least [`super::drift::MIN_POSES_PER_INTERVAL`] poses per interval.
//!
//! Once chosen, a curve or drift is refitted with the chain (nonlinear) and
//! held at that fit in later steps' linearisations (its coefficients are not
//! re-estimated per fold there): the later steps' CV means are optimistic
//! for it, the paired gains of later candidates are not. The honest figure
//! is the nested cross-validation's ([`super::terms_nested`]), which
//! repeats the whole selection, curves and drift included, per outer fold.

use super::curve::{Curve, AUTO_SPACINGS_DEG};
use super::curve_fit::MIN_POSES_PER_COEFFICIENT;
use super::drift::{fit_for, DriftOptions, AUTO_INTERVALS, DRIFT_LEVER_MM, MIN_POSES_PER_INTERVAL};
use super::terms_cv::{spd_solve, Folds, Linear};
use super::Dataset;
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::tol;
use nalgebra::{DMatrix, DVector};

/// The prior σ of a second difference of a curve's coefficients `auto`
/// tries, arcseconds (µm for a prismatic joint), half-decades from nearly
/// a straight line per few spans to nearly no penalty.
pub const AUTO_CURVE_SIGMA_ARCSEC: [f64; 9] = [0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0];

/// A candidate's columns at one point: (position, whitened column, raw column).
type Entries = Vec<(usize, Vec3, Vec3)>;

/// A candidate's normal-equation pieces against the model's m columns:
/// `mx` (m × x), `hx` (the first h positions' rows, h × x, dense), `tt`
/// the other t positions' banded block (`tt[r][d]` = A[h+r, h+r−d]), `bx`.
#[derive(Clone)]
struct Pieces {
    mx: DMatrix<f64>,
    hx: DMatrix<f64>,
    tt: Vec<[f64; 4]>,
    bx: DVector<f64>,
}

impl Pieces {
    fn zeros(m: usize, h: usize, t: usize) -> Pieces {
        Pieces { mx: DMatrix::zeros(m, h + t), hx: DMatrix::zeros(h, h + t), tt: vec![[0.0; 4]; t], bx: DVector::zeros(h + t) }
    }

    fn minus(&self, o: &Pieces) -> Pieces {
        Pieces {
            mx: &self.mx - &o.mx,
            hx: &self.hx - &o.hx,
            tt: self.tt.iter().zip(&o.tt).map(|(a, b)| std::array::from_fn(|d| a[d] - b[d])).collect(),
            bx: &self.bx - &o.bx,
        }
    }
}

/// A candidate's layout and the (a ≤ b, value) entries of its penalty's normal matrix.
struct Layout {
    h: usize,
    t: usize,
    penalty: Vec<(usize, usize, f64)>,
}

/// The model's columns M at every point, contiguous (point i's column mi
/// at `i · m + mi`), raw and whitened: gathered once per scoring of a
/// joint's grid or the drift's, read by every spacing, σ and fold (the
/// per-point loops were most of `auto`'s time through the Jacobians' strided
/// columns).
struct ModelCols {
    m: usize,
    raw: Vec<[f64; 3]>,
    white: Vec<[f64; 3]>,
}

impl ModelCols {
    fn of(lin: &Linear, cols: &[usize]) -> ModelCols {
        let gather = |j: &DMatrix<f64>, out: &mut Vec<[f64; 3]>| out.extend(cols.iter().map(|&c| [j[(0, c)], j[(1, c)], j[(2, c)]]));
        let (mut raw, mut white) = (Vec::with_capacity(lin.j.len() * cols.len()), Vec::with_capacity(lin.jw.len() * cols.len()));
        for (j, jw) in lin.j.iter().zip(&lin.jw) {
            gather(j, &mut raw);
            gather(jw, &mut white);
        }
        ModelCols { m: cols.len(), raw, white }
    }

    fn raw(&self, i: usize) -> &[[f64; 3]] {
        &self.raw[i * self.m..(i + 1) * self.m]
    }

    fn white(&self, i: usize) -> &[[f64; 3]] {
        &self.white[i * self.m..(i + 1) * self.m]
    }
}

/// The training pieces of every fold (all points minus the fold's own).
fn accumulate(lin: &Linear, f: &Folds, mc: &ModelCols, lay: &Layout, entries: &[Entries]) -> Vec<Pieces> {
    let (m, h, t) = (mc.m, lay.h, lay.t);
    let k = f.a.len();
    let mut own = vec![Pieces::zeros(m, h, t); k];
    for (i, ent) in entries.iter().enumerate() {
        if ent.is_empty() {
            continue;
        }
        let p = &mut own[f.of_point[i]];
        let jw = mc.white(i);
        let ew = Vec3::new(lin.ew[i][0], lin.ew[i][1], lin.ew[i][2]);
        for (xi, v, _) in ent {
            let mut column = p.mx.column_mut(*xi);
            for (mi, c) in jw.iter().enumerate() {
                column[mi] += c[0] * v.x + c[1] * v.y + c[2] * v.z;
            }
            p.bx[*xi] += ew.dot(v);
            for (xl, u, _) in ent {
                if *xi < h {
                    p.hx[(*xi, *xl)] += v.dot(u);
                } else if *xl >= h && xl <= xi {
                    let d = xi - xl;
                    debug_assert!(d <= 3, "a band entry {d} off the diagonal");
                    p.tt[xi - h][d] += v.dot(u);
                }
            }
        }
    }
    let mut total = Pieces::zeros(m, h, t);
    for p in &own {
        total.mx += &p.mx;
        total.hx += &p.hx;
        total.bx += &p.bx;
        for (a, b) in total.tt.iter_mut().zip(&p.tt) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }
    own.iter().map(|p| total.minus(p)).collect()
}

/// Banded Cholesky (lower band width 3): `l[r][d]` = L[r, r−d]; None when not positive definite.
fn band_cholesky(a: &[[f64; 4]]) -> Option<Vec<[f64; 4]>> {
    let t = a.len();
    let mut l = vec![[0.0f64; 4]; t];
    for r in 0..t {
        for d in (1..=3.min(r)).rev() {
            let j = r - d;
            // L[r, j] = (A[r, j] − Σ_{k < j} L[r, k] L[j, k]) / L[j, j], k within both bands
            let mut s = a[r][d];
            for k in r.saturating_sub(3)..j {
                s -= l[r][r - k] * l[j][j - k];
            }
            l[r][d] = s / l[j][0];
        }
        let mut s = a[r][0];
        for d in 1..=3.min(r) {
            s -= l[r][d] * l[r][d];
        }
        if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        l[r][0] = s.sqrt();
    }
    Some(l)
}

/// Solves `L Lᵀ x = b` in place.
fn band_solve(l: &[[f64; 4]], b: &mut [f64]) {
    let t = l.len();
    for r in 0..t {
        let mut s = b[r];
        for d in 1..=3.min(r) {
            s -= l[r][d] * b[r - d];
        }
        b[r] = s / l[r][0];
    }
    for r in (0..t).rev() {
        let mut s = b[r];
        for d in 1..=3 {
            if r + d < t {
                s -= l[r + d][d] * b[r + d];
            }
        }
        b[r] = s / l[r][0];
    }
}

/// [`band_solve`] of `w` right-hand sides at once, `b` row-major (t × w:
/// `b[r·w + c]` is row r of right-hand side c): each one's arithmetic is
/// exactly [`band_solve`]'s, in the same order, the loop over the
/// right-hand sides innermost (contiguous; it was most of `auto`'s time on
/// small data as one allocation and solve per column).
fn band_solve_rows(l: &[[f64; 4]], b: &mut [f64], w: usize) {
    let t = l.len();
    let mut s = vec![0.0; w];
    for r in 0..t {
        s.copy_from_slice(&b[r * w..(r + 1) * w]);
        for d in 1..=3.min(r) {
            let (lv, prev) = (l[r][d], &b[(r - d) * w..(r - d + 1) * w]);
            s.iter_mut().zip(prev).for_each(|(sv, pv)| *sv -= lv * pv);
        }
        let piv = l[r][0];
        b[r * w..(r + 1) * w].iter_mut().zip(&s).for_each(|(bv, sv)| *bv = sv / piv);
    }
    for r in (0..t).rev() {
        s.copy_from_slice(&b[r * w..(r + 1) * w]);
        for d in 1..=3 {
            if r + d < t {
                let (lv, next) = (l[r + d][d], &b[(r + d) * w..(r + d + 1) * w]);
                s.iter_mut().zip(next).for_each(|(sv, nv)| *sv -= lv * nv);
            }
        }
        let piv = l[r][0];
        b[r * w..(r + 1) * w].iter_mut().zip(&s).for_each(|(bv, sv)| *bv = sv / piv);
    }
}

/// One fold's step (δ_M, δ_X) of the model M plus the candidate at penalty weight `lam`.
fn solve(a_mm: &DMatrix<f64>, b_m: &DVector<f64>, p: &Pieces, lay: &Layout, lam: f64) -> Option<(DVector<f64>, DVector<f64>)> {
    let (m, h, t) = (a_mm.nrows(), lay.h, lay.t);
    let d = m + h;
    let mut add = DMatrix::zeros(d, d);
    add.view_mut((0, 0), (m, m)).copy_from(a_mm);
    add.view_mut((0, m), (m, h)).copy_from(&p.mx.columns(0, h));
    add.view_mut((m, 0), (h, m)).copy_from(&p.mx.columns(0, h).transpose());
    add.view_mut((m, m), (h, h)).copy_from(&p.hx.columns(0, h));
    let mut adt = DMatrix::zeros(d, t);
    adt.view_mut((0, 0), (m, t)).copy_from(&p.mx.columns(h, t));
    adt.view_mut((m, 0), (h, t)).copy_from(&p.hx.columns(h, t));
    let mut band = p.tt.clone();
    for &(a, b, v) in &lay.penalty {
        let w = lam * v;
        match (a < h, b < h) {
            (true, true) => {
                add[(m + a, m + b)] += w;
                if a != b {
                    add[(m + b, m + a)] += w;
                }
            }
            (true, false) => adt[(m + a, b - h)] += w,
            (false, true) => adt[(m + b, a - h)] += w,
            (false, false) => {
                let (hi, lo) = (a.max(b), a.min(b));
                band[hi - h][hi - lo] += w;
            }
        }
    }
    let mut rd = DVector::from_iterator(d, b_m.iter().chain(p.bx.iter().take(h)).map(|v| -v));
    let mut rt: Vec<f64> = (0..t).map(|i| -p.bx[h + i]).collect();
    let (s, l) = if t > 0 {
        let scale = band.iter().map(|r| r[0]).fold(0.0f64, f64::max).max(tol::TINY);
        for r in band.iter_mut() {
            r[0] += tol::TERMS_RIDGE_REL * scale;
        }
        let l = band_cholesky(&band)?;
        // Z = B⁻¹ A_TD, every dense-side column at once: A_TD's rows are
        // the right-hand sides, its column-major storage Z's rows
        let mut zr = adt.as_slice().to_vec();
        band_solve_rows(&l, &mut zr, d);
        let z = DMatrix::from_row_slice(t, d, &zr);
        let s = &add - &adt * &z;
        let mut bt = rt.clone();
        band_solve(&l, &mut bt);
        rd -= &adt * DVector::from_vec(bt);
        (s, Some(l))
    } else {
        (add, None)
    };
    let dd = spd_solve(s, &rd)?;
    let mut dx = DVector::zeros(h + t);
    dx.rows_mut(0, h).copy_from(&dd.rows(m, h));
    if let Some(l) = l {
        let back = adt.transpose() * &dd;
        rt.iter_mut().zip(back.iter()).for_each(|(a, b)| *a -= b);
        band_solve(&l, &mut rt);
        dx.rows_mut(h, t).copy_from_slice(&rt);
    }
    Some((dd.rows(0, m).into_owned(), dx))
}

/// Every point's held-out error (mm) of the model plus the candidate at `lam`.
#[allow(clippy::too_many_arguments)]
fn cv_errors(
    lin: &Linear,
    f: &Folds,
    cols: &[usize],
    mc: &ModelCols,
    lay: &Layout,
    pieces: &[Pieces],
    entries: &[Entries],
    lam: f64,
) -> Option<Vec<f64>> {
    let k = f.a.len();
    let mut steps = Vec::with_capacity(k);
    for (fi, p) in pieces.iter().enumerate() {
        let a = DMatrix::from_fn(cols.len(), cols.len(), |r, c| f.a[fi][(cols[r], cols[c])]);
        let b = DVector::from_iterator(cols.len(), cols.iter().map(|&c| f.b[fi][c]));
        steps.push(solve(&a, &b, p, lay, lam)?);
    }
    Some(
        (0..lin.e.len())
            .map(|i| {
                let (dm, dx) = &steps[f.of_point[i]];
                let mut r = Vec3::new(lin.e[i][0], lin.e[i][1], lin.e[i][2]);
                for (c, d) in mc.raw(i).iter().zip(dm.iter()) {
                    r += Vec3::new(c[0], c[1], c[2]) * *d;
                }
                for (xi, _, raw) in &entries[i] {
                    r += raw * dx[*xi];
                }
                r.norm()
            })
            .collect(),
    )
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The best configuration of one joint's curve (or of the drift), with its
/// held-out errors per point.
#[derive(Clone, Debug)]
pub struct ExtraScore {
    /// Knot spacing (rad or mm) and the penalty σ of the fit's rows (the
    /// curve's `sigma_d2`: σ_Δ / σ̂), and σ_Δ itself (rad or mm).
    pub spacing: f64,
    pub sigma_fit: f64,
    pub sigma_d2: f64,
    /// Drift: knot intervals.
    pub intervals: usize,
    pub coefficients: usize,
    pub errors: Vec<f64>,
    pub cv: f64,
}

/// Joint `j`'s curve candidates (module doc): the configuration with the
/// lowest CV mean, None when no spacing fits the data. `hold_linear`: a
/// `scale` term is on the joint; `sigma_hat`: the current fit's whitened
/// residual σ; `poses`: the calibration poses with readings.
#[allow(clippy::too_many_arguments)]
pub(super) fn best_curve(
    lin: &Linear,
    f: &Folds,
    cols: &[usize],
    ds: &Dataset,
    kind: JointKind,
    j: usize,
    hold_linear: bool,
    sigma_hat: f64,
    poses: usize,
) -> Option<ExtraScore> {
    let (lo, hi) = lin.ranges[j];
    if hi.is_nan() || lo.is_nan() || hi - lo <= super::curve::CURVE_RANGE_EPS {
        return None;
    }
    let revolute = kind == JointKind::Revolute;
    let (h_unit, s_unit) = if revolute { (1f64.to_radians(), 1f64.to_radians() / 3600.0) } else { (1.0, 1e-3) };
    let mut best: Option<ExtraScore> = None;
    let mc = ModelCols::of(lin, cols);
    for &hd in &AUTO_SPACINGS_DEG {
        let curve = Curve::new(j, lo, hi, hd * h_unit, revolute, 1.0, hold_linear);
        let n = curve.count();
        if n as f64 * MIN_POSES_PER_COEFFICIENT > poses as f64 {
            break;
        }
        // positions: a periodic spline's first free coefficients (they wrap to the last) first, dense
        let head = |k: usize| curve.periodic && k < 3;
        let mut pos = vec![None; n];
        let mut at = 0;
        for k in (0..n).filter(|&k| !curve.held(k) && head(k)) {
            pos[k] = Some(at);
            at += 1;
        }
        let h = at;
        for k in (0..n).filter(|&k| !curve.held(k) && !head(k)) {
            pos[k] = Some(at);
            at += 1;
        }
        let t = at - h;
        // the penalty's normal matrix DᵀD over the free positions
        let mut pen: std::collections::BTreeMap<(usize, usize), f64> = Default::default();
        for row in curve.penalty_rows() {
            for &(ka, wa) in &row {
                for &(kb, wb) in &row {
                    if let (Some(a), Some(b)) = (pos[ka], pos[kb]) {
                        if a <= b {
                            *pen.entry((a, b)).or_default() += wa * wb;
                        }
                    }
                }
            }
        }
        let lay = Layout { h, t, penalty: pen.into_iter().map(|((a, b), v)| (a, b, v)).collect() };
        let entries: Vec<Entries> = (0..lin.e.len())
            .map(|i| {
                let Some(q) = &ds.poses[lin.pose[i]].q else { return vec![] };
                let Some(basis) = curve.basis(q[j]) else { return vec![] };
                let raw = lin.screws[i][j];
                let white = lin.wm[i] * raw;
                basis.iter().filter_map(|(k, w)| pos[*k].map(|p| (p, white * *w, raw * *w))).collect()
            })
            .collect();
        let pieces = accumulate(lin, f, &mc, &lay, &entries);
        let mut best_here: Option<ExtraScore> = None;
        for &sa in &AUTO_CURVE_SIGMA_ARCSEC {
            let sigma_d2 = sa * s_unit;
            let sigma_fit = sigma_d2 / sigma_hat.max(tol::TINY);
            let Some(errors) = cv_errors(lin, f, cols, &mc, &lay, &pieces, &entries, 1.0 / (sigma_fit * sigma_fit)) else { continue };
            let cv = mean(&errors);
            if best_here.as_ref().is_none_or(|b| cv < b.cv) {
                best_here = Some(ExtraScore { spacing: curve.h(), sigma_fit, sigma_d2, intervals: 0, coefficients: h + t, errors, cv });
            }
        }
        let Some(here) = best_here else { continue };
        if best.as_ref().is_none_or(|b| here.cv < b.cv) {
            best = Some(here);
        }
    }
    best
}

/// The drift candidates (module doc): each admissible interval count with
/// its held-out errors per point.
pub(super) fn drift_scores(lin: &Linear, f: &Folds, cols: &[usize], ds: &Dataset, opts: &DriftOptions) -> Vec<ExtraScore> {
    let one = fit_for(ds, opts, 1);
    let per_segment = ds.poses.len() / one.basis.segments.len().max(1);
    let mut out = Vec::new();
    let mc = ModelCols::of(lin, cols);
    for &l in AUTO_INTERVALS.iter().filter(|&&l| per_segment >= l * MIN_POSES_PER_INTERVAL) {
        let fit = fit_for(ds, opts, l);
        let count = fit.basis.count();
        let x = 6 * count.saturating_sub(1);
        if x == 0 {
            continue;
        }
        let lay = Layout { h: x, t: 0, penalty: vec![] };
        let centre = fit.basis.centre;
        let entries: Vec<Entries> = (0..lin.e.len())
            .map(|i| {
                let (first, w) = fit.basis.at(fit.times[lin.pose[i]]);
                let v = lin.y[i] - centre;
                let mut e = Vec::with_capacity(24);
                for (r, wr) in w.iter().enumerate() {
                    let fi = first + r;
                    if fi == 0 || *wr == 0.0 || fi >= count {
                        continue;
                    }
                    for c in 0..3 {
                        let unit = Vec3::from_fn(|k, _| if k == c { 1.0 } else { 0.0 });
                        for (off, raw) in [(0, unit * *wr), (3, unit.cross(&v) * (*wr / DRIFT_LEVER_MM))] {
                            e.push(((fi - 1) * 6 + off + c, lin.wm[i] * raw, raw));
                        }
                    }
                }
                e
            })
            .collect();
        let pieces = accumulate(lin, f, &mc, &lay, &entries);
        if let Some(errors) = cv_errors(lin, f, cols, &mc, &lay, &pieces, &entries, 0.0) {
            let cv = mean(&errors);
            out.push(ExtraScore { spacing: 0.0, sigma_fit: 0.0, sigma_d2: 0.0, intervals: l, coefficients: x, errors, cv });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The banded Cholesky and solve against a dense solve of the same
    /// banded SPD matrix (random band, diagonally dominant).
    #[test]
    fn band_solve_matches_dense() {
        let t = 23;
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut a = vec![[0.0; 4]; t];
        let mut dense = DMatrix::zeros(t, t);
        for r in 0..t {
            for d in 1..=3.min(r) {
                let v = rnd();
                a[r][d] = v;
                dense[(r, r - d)] = v;
                dense[(r - d, r)] = v;
            }
            a[r][0] = 4.0 + rnd();
            dense[(r, r)] = a[r][0];
        }
        let b: Vec<f64> = (0..t).map(|_| rnd()).collect();
        let want = dense.clone().cholesky().unwrap().solve(&DVector::from_column_slice(&b));
        let l = band_cholesky(&a).unwrap();
        let mut x = b.clone();
        band_solve(&l, &mut x);
        for (r, (a, w)) in x.iter().zip(want.iter()).enumerate() {
            assert!((a - w).abs() < 1e-13, "row {r}: {a} vs {w}");
        }
        // several right-hand sides at once: each bit for bit the single solve
        let w = 5;
        let rhs: Vec<Vec<f64>> = (0..w).map(|_| (0..t).map(|_| rnd()).collect()).collect();
        let mut rows: Vec<f64> = (0..t).flat_map(|r| rhs.iter().map(move |c| c[r])).collect();
        band_solve_rows(&l, &mut rows, w);
        for (c, one) in rhs.iter().enumerate() {
            let mut x = one.clone();
            band_solve(&l, &mut x);
            for r in 0..t {
                assert_eq!(rows[r * w + c].to_bits(), x[r].to_bits(), "rhs {c} row {r}");
            }
        }
        // not positive definite: refused
        let mut bad = a.clone();
        bad[5][0] = -1.0;
        assert!(band_cholesky(&bad).is_none());
    }

    /// The elimination of the band onto the dense side gives the dense
    /// solution of the whole bordered system (with a penalty on both sides).
    #[test]
    fn bordered_solve_matches_dense() {
        let (m, h, t) = (4, 2, 9);
        let x = h + t;
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // a random design: rows touch all of M and H and a band window of T
        let rows = 200;
        let n = m + x;
        let mut jm = DMatrix::zeros(rows, n);
        for r in 0..rows {
            for c in 0..m + h {
                jm[(r, c)] = rnd();
            }
            let s = (r * 7) % (t - 3);
            for c in s..s + 4 {
                jm[(r, m + h + c)] = rnd();
            }
        }
        let e = DVector::from_fn(rows, |_, _| rnd());
        let a = jm.transpose() * &jm;
        let b = jm.transpose() * &e;
        let pen = vec![(0, 0, 1.0), (0, 3, -2.0), (4, 4, 6.0), (4, 5, -4.0), (5, 6, 1.0)];
        let lam = 0.7;
        let mut full = a.clone();
        for &(p, q, v) in &pen {
            full[(m + p, m + q)] += lam * v;
            if p != q {
                full[(m + q, m + p)] += lam * v;
            }
        }
        let want = full.cholesky().unwrap().solve(&(-&b));
        let mut pc = Pieces::zeros(m, h, t);
        pc.mx.copy_from(&a.view((0, m), (m, x)));
        pc.hx.copy_from(&a.view((m, m), (h, x)));
        for r in 0..t {
            for d in 0..=3.min(r) {
                pc.tt[r][d] = a[(m + h + r, m + h + r - d)];
            }
        }
        pc.bx.copy_from(&b.rows(m, x));
        let lay = Layout { h, t, penalty: pen };
        let (dm, dx) = solve(&a.view((0, 0), (m, m)).into_owned(), &b.rows(0, m).into_owned(), &pc, &lay, lam).unwrap();
        for (i, (a, w)) in dm.iter().chain(dx.iter()).zip(want.iter()).enumerate() {
            assert!((a - w).abs() < 1e-9 * want.amax(), "unknown {i}: {a} vs {w}");
        }
    }
}
