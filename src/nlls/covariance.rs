//! Covariance of the free, non-eliminated parameters at the solution, and
//! the singular values of the whitened Jacobian with the eliminated
//! (nuisance) parameters profiled out (docs/theory.md §7.4).
//!
//! `Cov(x_G) = σ² S⁺`, `S = A − Σ_e B_e C_e⁻¹ B_eᵀ` (the Schur complement of
//! the undamped Gauss–Newton matrix, i.e. the inverse of the marginal
//! covariance), in the manifolds' tangent spaces; σ² is given (whitened
//! residuals: 1) or estimated as `2·cost/(m − n)`. The profiled Jacobian is
//! `J_red = (I − J_E (J_EᵀJ_E)⁻¹ J_Eᵀ) J_G`, assembled block by block.

use super::layout::{global_blocks, Layout, Slot};
use super::problem::Problem;
use super::schur::{cinv_matrix, eliminate, Damping};
use super::solver::Solved;
use super::values::{ParamId, Values};
use crate::error::{Error, Result};
use crate::linalg;
use crate::tol;
use nalgebra::{DMatrix, DVector};
use units::{inverse_units, mapped, orthonormal, own_certain, same_null, scaled, scaled_full_rank, units_null, NullAndNormals};

mod units;

/// Options of [`covariance`].
#[derive(Clone, Debug)]
pub struct CovarianceOptions {
    /// Variance of a whitened residual; None: estimate from the residuals.
    pub sigma2: Option<f64>,
    /// Eigenvalues of S below `rel_tol · max` count as unidentified.
    pub rel_tol: f64,
    /// Also compute the singular values of the profiled Jacobian.
    pub singular_values: bool,
    /// Only the null space (and `blocks`): `matrix` is left 0 × 0 (a
    /// gauge's search: no inverse of S, and for a large S no eigenvectors
    /// unless it has a null space).
    pub null_space_only: bool,
    /// The rank decision's units: `units[id.0][k]` is what one unit of
    /// block `id`'s tangent coordinate `k` amounts to in units common to
    /// every coordinate (calib: an angle its lever over 1 m, a length 1;
    /// docs/theory.md §5.4a). The null space
    /// is decided on `D S D`, `D = diag(1/unit)` ([`units::units_null`]), which
    /// a change of a coordinate's unit (its column and its entry here by
    /// the same factor) leaves as it is. Missing entries are 1; no units:
    /// decided on `S` itself.
    pub units: Vec<Vec<f64>>,
}

impl Default for CovarianceOptions {
    fn default() -> Self {
        CovarianceOptions { sigma2: None, rel_tol: 1e-12, singular_values: true, null_space_only: false, units: Vec::new() }
    }
}

/// The covariance of the global parameters.
#[derive(Clone, Debug)]
pub struct Covariance {
    /// (block, offset, tangent size) of each global block in `matrix`.
    pub blocks: Vec<(ParamId, usize, usize)>,
    pub matrix: DMatrix<f64>,
    pub sigma2: f64,
    pub num_residuals: usize,
    pub num_parameters: usize,
    /// Singular values of the profiled whitened Jacobian, descending.
    pub singular_values: Vec<f64>,
    /// Unit tangent directions (over `matrix`'s coordinates) the data do not determine.
    pub null_space: Vec<DVector<f64>>,
    /// What a gauge holds to fix `null_space`: orthonormal directions the
    /// fit is kept orthogonal to (`Problem::set_held_directions`). Without
    /// units, or where the units do not change the decision, `null_space`
    /// itself; else, for a null space `D U` (`U` that of `D S D`), `D⁻¹ U`:
    /// `x ⊥ D⁻¹U ⇔ D⁻¹x ⊥ U`, held orthogonal to the null space in the
    /// decision's units, so the held fit and its covariance are the same at
    /// every unit of length (orthogonality in mm and rad is not).
    pub gauge_normals: Vec<DVector<f64>>,
}

impl Covariance {
    /// No covariance (for fits that only seed another).
    pub fn empty() -> Covariance {
        Covariance {
            blocks: vec![],
            matrix: DMatrix::zeros(0, 0),
            sigma2: 1.0,
            num_residuals: 0,
            num_parameters: 0,
            singular_values: vec![],
            null_space: vec![],
            gauge_normals: vec![],
        }
    }

    /// The tangent-space covariance between two global blocks.
    pub fn block(&self, a: ParamId, b: ParamId) -> Option<DMatrix<f64>> {
        let fa = self.blocks.iter().find(|x| x.0 == a)?;
        let fb = self.blocks.iter().find(|x| x.0 == b)?;
        Some(self.matrix.view((fa.1, fb.1), (fa.2, fb.2)).into_owned())
    }

    /// Offset and size of a block in `matrix`.
    pub fn offset(&self, a: ParamId) -> Option<(usize, usize)> {
        self.blocks.iter().find(|x| x.0 == a).map(|x| (x.1, x.2))
    }

    /// Largest over smallest singular value (∞ when rank deficient).
    pub fn condition_number(&self) -> f64 {
        match (self.singular_values.first(), self.singular_values.last()) {
            (Some(&a), Some(&b)) if b > 0.0 => a / b,
            (Some(_), Some(_)) => f64::INFINITY,
            _ => f64::NAN,
        }
    }
}

/// Covariance of the global blocks at the problem's current values.
pub fn covariance(p: &Problem, opts: &CovarianceOptions) -> Result<Covariance> {
    covariance_with(p, None, opts)
}

/// [`covariance`], taking the layout and final linearisation of a Schur
/// solve of the same problem ([`super::solve_keeping`]) when there is one:
/// the same result without forming the normal equations again. `solved`
/// must come from a solve of this problem left as that solve left it
/// (structure, constant and eliminated blocks, losses); values changed
/// since are detected (bit for bit) and the solve's linearisation is then
/// not used.
pub fn covariance_with(p: &Problem, solved: Option<&Solved>, opts: &CovarianceOptions) -> Result<Covariance> {
    let x = &p.values;
    // A solve's layout and last linearisation serve when it was a Schur solve
    // ending at these values.
    let solved = solved
        .filter(|s| s.layout.is_schur() && s.values.len() == x.flat().len())
        .filter(|s| s.values.iter().zip(x.flat()).all(|(a, b)| a.to_bits() == b.to_bits()));
    let (own_layout, own_normal);
    let layout = match solved {
        Some(s) => &s.layout,
        None => {
            own_layout = p.layout(true)?;
            &own_layout
        }
    };
    let (cost, n) = match solved.and_then(|s| s.last.as_ref()) {
        Some((cost, n)) => (*cost, n),
        None => {
            own_normal = p
                .normal(layout, x)
                .ok_or_else(|| Error::Degenerate("covariance: a residual cannot be evaluated at the solution".into()))?;
            (own_normal.0, &own_normal.1)
        }
    };
    let ng = layout.n_global;
    let red = eliminate(n, layout, Damping::Marginal).expect("the marginal elimination does not fail");
    let cinv: Vec<DMatrix<f64>> = (0..layout.elim.len()).map(|e| cinv_matrix(&red, n, layout, e)).collect();
    let s = red.s;
    let m: usize = p.scalar_residual_count();
    let nparams = layout.n_free();
    let sigma2 = opts.sigma2.unwrap_or(if m > nparams { 2.0 * cost / (m - nparams) as f64 } else { 1.0 });
    // Held coordinates (Normal::hold) are not parameters: the decomposition
    // is of the free coordinates' S, their rows of the covariance zero.
    let free = layout.free_globals();
    if !layout.held_dirs.is_empty() {
        let (matrix, (null_space, gauge_normals), singular_values) = on_complement(&s, p, layout, x, &cinv, &free, opts);
        return Ok(Covariance {
            blocks: global_blocks(layout),
            matrix: matrix * sigma2,
            sigma2,
            num_residuals: m,
            num_parameters: nparams,
            singular_values,
            null_space,
            gauge_normals,
        });
    }
    let s_free = if layout.held.is_empty() { s } else { DMatrix::from_fn(free.len(), free.len(), |a, b| s[(free[a], free[b])]) };
    // Of full rank, the inverse by the Jacobi-scaled Cholesky: ε times the
    // scaled condition number, not ε·κ(S) (a 6-axis chain fit's tilt
    // variance: 1.7e-9 relative off the dense QR reference by the
    // eigen-decomposition, within 1e-10 so; calib::fix_tests). The
    // eigen-decomposition still gives the null space and singular values.
    // A gauge's search needs the null space alone: a large S is decomposed
    // with its eigenvectors only when its eigenvalues show one.
    // The rank decision in the problem's units ([`units::units_null`]).
    let d = inverse_units(layout, &opts.units).map(|d| if layout.held.is_empty() { d } else { free.iter().map(|&f| d[f]).collect() });
    let rel = opts.rel_tol;
    if opts.null_space_only && layout.held.is_empty() {
        // (the scaled matrix's eigenvalues, where S's show full rank and
        // the bound does not decide: kept for `units_null`, not computed twice)
        let mut scaled_vals = None;
        let full_rank = |v: &DVector<f64>, scaled_vals: &mut Option<DVector<f64>>| {
            null_count(v, rel) == 0
                && d.as_ref().is_none_or(|d| {
                    scaled_full_rank(&s_free, v, d, rel) || {
                        *scaled_vals = linalg::sym_eigenvalues_large(&scaled(&s_free, d));
                        scaled_vals.as_ref().is_some_and(|w| null_count(w, rel) == 0)
                    }
                })
        };
        let (null_space, gauge_normals) = match linalg::sym_eigenvalues_large(&s_free) {
            Some(v) if full_rank(&v, &mut scaled_vals) => (Vec::new(), Vec::new()),
            _ => {
                let (vals, vecs) = linalg::sym_eigen(&s_free);
                let own = linalg::null_from_eigen(&vals, &vecs, rel);
                match &d {
                    Some(d) => units_null(&s_free, own, &vals, d, rel, scaled_vals).0,
                    None => (own.clone(), own),
                }
            }
        };
        return Ok(Covariance {
            blocks: global_blocks(layout),
            matrix: DMatrix::zeros(0, 0),
            sigma2,
            num_residuals: m,
            num_parameters: nparams,
            singular_values: Vec::new(),
            null_space,
            gauge_normals,
        });
    }
    let (vals, vecs) = linalg::sym_eigen(&s_free);
    let own = linalg::null_from_eigen(&vals, &vecs, rel);
    let ((null_space, gauge_normals), own) = match &d {
        Some(d) => units_null(&s_free, own, &vals, d, rel, None),
        None => ((own.clone(), own), true),
    };
    // (the pseudo-inverse, an n³ product, only where the Cholesky cannot
    // serve; the eigenvalues of the full decomposition, not faer's
    // eigenvalues-only path, give the singular values: on a 680-parameter
    // table fit that path's smallest differ by 3e-6 relative, both within
    // ε·κ(S) of the truth)
    let scaled = if null_space.is_empty() { linalg::spd_inverse_scaled(&s_free) } else { None };
    let pinv = match (scaled, own) {
        (Some(inv), _) => inv,
        (None, true) => linalg::pinv_from_eigen(&vals, &vecs, rel).0,
        // a null space the units decide and S's own threshold does not
        (None, false) => inverse_on_complement(&s_free, &gauge_normals, d.as_deref().unwrap_or(&[]), rel),
    };
    let singular_values = if opts.singular_values { singular_values_of_j(&vals, p, layout, x, &cinv, &free) } else { Vec::new() };
    let (pinv, null_space, gauge_normals) = if layout.held.is_empty() {
        (pinv, null_space, gauge_normals)
    } else {
        let mut full = DMatrix::zeros(ng, ng);
        for (a, &fa) in free.iter().enumerate() {
            for (b, &fb) in free.iter().enumerate() {
                full[(fa, fb)] = pinv[(a, b)];
            }
        }
        let scatter = |v: DVector<f64>| {
            let mut w = DVector::zeros(ng);
            free.iter().enumerate().for_each(|(a, &fa)| w[fa] = v[a]);
            w
        };
        (full, null_space.into_iter().map(scatter).collect(), gauge_normals.into_iter().map(scatter).collect())
    };
    Ok(Covariance {
        blocks: global_blocks(layout),
        matrix: pinv * sigma2,
        sigma2,
        num_residuals: m,
        num_parameters: nparams,
        singular_values,
        null_space,
        gauge_normals,
    })
}

/// How many eigenvalues [`linalg::null_from_eigen`] would count as a null space.
fn null_count(vals: &DVector<f64>, rel_tol: f64) -> usize {
    let max = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    vals.iter().filter(|&&v| !(v > rel_tol * max && v > 0.0)).count()
}

/// `(A + Aᵀ)/2`.
fn symmetric(a: &DMatrix<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |r, c| 0.5 * (a[(r, c)] + a[(c, r)]))
}

/// An orthonormal basis (n_G × r) of the free coordinates' complement of
/// `dirs` (directions over every global coordinate, zero on held ones;
/// orthonormalised here unless `orthonormal_already`, as a layout's held
/// directions are), zero on the held coordinates.
fn complement(dirs: &[DVector<f64>], free: &[usize], ng: usize, orthonormal_already: bool) -> DMatrix<f64> {
    let restricted = dirs.iter().map(|v| DVector::from_fn(free.len(), |a, _| v[free[a]]));
    let on_free: Vec<DVector<f64>> = if orthonormal_already { restricted.collect() } else { orthonormal(restricted) };
    let vf = DMatrix::from_fn(free.len(), on_free.len(), |a, k| on_free[k][a]);
    let proj = DMatrix::identity(free.len(), free.len()) - &vf * vf.transpose();
    let (pv, pvec) = linalg::sym_eigen(&proj);
    let keep: Vec<usize> = (0..pv.len()).filter(|&i| pv[i] > 0.5).collect();
    let qf = DMatrix::from_fn(free.len(), keep.len(), |a, c| pvec[(a, keep[c])]);
    let mut at = vec![None; ng];
    free.iter().enumerate().for_each(|(a, &f)| at[f] = Some(a));
    DMatrix::from_fn(ng, keep.len(), |r, c| at[r].map_or(0.0, |a| qf[(a, c)]))
}

/// `S⁺` on the complement of `null` (orthonormal): `(P S P + N Nᵀ)⁻¹ − N
/// Nᵀ`, `P = I − N Nᵀ` (the covariance with those directions held, as a
/// gauge's); where the Cholesky fails, by the eigen-decomposition of its
/// scaling by `d` (the inverse units; none: unscaled).
fn inverse_on_complement(s: &DMatrix<f64>, null: &[DVector<f64>], d: &[f64], rel_tol: f64) -> DMatrix<f64> {
    let n = s.nrows();
    let mut nn = DMatrix::zeros(n, n);
    for v in null {
        nn += v * v.transpose();
    }
    let p = DMatrix::identity(n, n) - &nn;
    let a = symmetric(&(&p * s * &p)) + &nn;
    let inv = linalg::spd_inverse_scaled(&a).unwrap_or_else(|| {
        let d: Vec<f64> = if d.len() == n { d.to_vec() } else { vec![1.0; n] };
        let (v, e) = linalg::sym_eigen(&scaled(&a, &d));
        scaled(&linalg::pinv_from_eigen(&v, &e, rel_tol).0, &d)
    });
    inv - nn
}

/// The covariance (σ² = 1), null space and singular values on the
/// complement of the held coordinates and directions: with `Q` an
/// orthonormal basis of that complement (n_G × r), `Q (QᵀSQ)⁺ Qᵀ`, the
/// null space of `QᵀSQ` mapped by `Q`, the singular values of `J_red Q`.
fn on_complement(
    s: &DMatrix<f64>,
    p: &Problem,
    layout: &Layout,
    x: &Values,
    cinv: &[DMatrix<f64>],
    free: &[usize],
    opts: &CovarianceOptions,
) -> (DMatrix<f64>, NullAndNormals, Vec<f64>) {
    let rel = opts.rel_tol;
    let q = complement(&layout.held_dirs, free, layout.n_global, true);
    let sq = symmetric(&(q.transpose() * s * &q));
    let (vals, vecs) = linalg::sym_eigen(&sq);
    let null_q = linalg::null_from_eigen(&vals, &vecs, rel);
    let mut null_space: Vec<DVector<f64>> = null_q.iter().map(|v| &q * v).collect();
    let mut normals = null_space.clone();
    let mut own = true;
    // In the problem's units (`units_null`): in the scaled coordinates `y =
    // D⁻¹ x` a held direction `v` (`vᵀx = 0`) is `D v` (`(D v)ᵀ y = 0`;
    // a gauge's normal `D⁻¹u` is `u` there).
    if let Some(d) = inverse_units(layout, &opts.units) {
        let dv: Vec<DVector<f64>> = layout.held_dirs.iter().map(|v| v.component_mul(&DVector::from_column_slice(&d))).collect();
        let qs = complement(&dv, free, layout.n_global, false);
        let c = symmetric(&(qs.transpose() * scaled(s, &d) * &qs));
        // (its eigenvalues first: its vectors only where they do not decide)
        if !linalg::sym_eigenvalues_large(&c).is_some_and(|cv| own_certain(s, &null_space, &cv, &d, rel)) {
            let (cv, cvecs) = linalg::sym_eigen(&c);
            let found: Vec<DVector<f64>> = linalg::null_from_eigen(&cv, &cvecs, rel).iter().map(|u| &qs * u).collect();
            if !same_null(s, &null_space, &found, &cv, &d, rel) {
                (null_space, normals) = mapped(&found, &d);
                own = false;
            }
        }
    }
    let pinv = if own {
        let scaled = if null_q.is_empty() { linalg::spd_inverse_scaled(&sq) } else { None };
        Some(scaled.unwrap_or_else(|| linalg::pinv_from_eigen(&vals, &vecs, rel).0))
    } else {
        None
    };
    let singular_values = if !opts.singular_values {
        Vec::new()
    } else {
        let sv: Vec<f64> = vals.iter().rev().map(|v| v.max(0.0).sqrt()).collect();
        let (max, min) = (sv.first().copied().unwrap_or(0.0), sv.last().copied().unwrap_or(0.0));
        if min > 0.0 && max / min <= tol::PROFILED_KAPPA {
            sv
        } else {
            linalg::singular_values(&(profiled_jacobian(p, layout, x, cinv) * &q))
        }
    };
    let matrix = match pinv {
        Some(pinv) => &q * pinv * q.transpose(),
        // the inverse on the complement of the held directions and the null space the units decide
        None => {
            let mut dirs = layout.held_dirs.clone();
            dirs.extend(normals.iter().cloned());
            let q2 = complement(&dirs, free, layout.n_global, false);
            let s2 = symmetric(&(q2.transpose() * s * &q2));
            let inv = linalg::spd_inverse_scaled(&s2).unwrap_or_else(|| {
                let (v2, e2) = linalg::sym_eigen(&s2);
                linalg::pinv_from_eigen(&v2, &e2, rel).0
            });
            &q2 * inv * q2.transpose()
        }
    };
    (matrix, (null_space, normals), singular_values)
}

/// Singular values of the profiled Jacobian from the eigenvalues `vals` of
/// `S = J_redᵀ J_red`: √eig(S), accurate to about ε·κ² relative for the
/// smallest; where κ > [`tol::PROFILED_KAPPA`] that is not good enough and
/// J_red is decomposed itself.
fn singular_values_of_j(vals: &DVector<f64>, p: &Problem, layout: &Layout, x: &Values, cinv: &[DMatrix<f64>], free: &[usize]) -> Vec<f64> {
    let sv: Vec<f64> = vals.iter().rev().map(|v| v.max(0.0).sqrt()).collect();
    let (max, min) = (sv.first().copied().unwrap_or(0.0), sv.last().copied().unwrap_or(0.0));
    if min > 0.0 && max / min <= tol::PROFILED_KAPPA {
        return sv;
    }
    profiled_singular_values(p, layout, x, cinv, free)
}

/// The profiled Jacobian's singular values over the free global
/// coordinates `free` (held ones are no columns of it).
fn profiled_singular_values(p: &Problem, layout: &Layout, x: &Values, cinv: &[DMatrix<f64>], free: &[usize]) -> Vec<f64> {
    if layout.n_global == 0 {
        return Vec::new();
    }
    let mut jg = profiled_jacobian(p, layout, x, cinv);
    if free.len() < layout.n_global {
        jg = jg.select_columns(free);
    }
    linalg::singular_values(&jg)
}

/// `J_red` over every global coordinate (m × n_G).
fn profiled_jacobian(p: &Problem, layout: &Layout, x: &Values, cinv: &[DMatrix<f64>]) -> DMatrix<f64> {
    let ng = layout.n_global;
    let m = p.scalar_residual_count();
    let mut jg = DMatrix::zeros(m, ng);
    // Rows of each eliminated block: (row start, rows, J_E rows).
    let mut je_rows: Vec<Vec<(usize, DMatrix<f64>)>> = vec![Vec::new(); layout.elim.len()];
    let mut row = 0;
    let _ = p.linearize_dense(layout, x, |i, r, jac| {
        let params = p.residual_params(i);
        let mm = r.len();
        for (k, j) in jac {
            match layout.slots[params[*k].0] {
                Slot::Global { off, t } => {
                    for rr in 0..mm {
                        for c in 0..t {
                            jg[(row + rr, off + c)] += j[rr * t + c];
                        }
                    }
                }
                Slot::Elim { e, t } => je_rows[e].push((row, DMatrix::from_row_slice(mm, t, j))),
                Slot::Const => {}
            }
        }
        row += mm;
    });
    for (e, rows) in je_rows.iter().enumerate() {
        // J_Eᵀ J_G over this block's rows, then subtract J_E C⁻¹ (J_Eᵀ J_G).
        let t = layout.elim[e].t;
        let mut etg = DMatrix::zeros(t, ng);
        for (r0, je) in rows {
            etg += je.transpose() * jg.rows(*r0, je.nrows());
        }
        let w = &cinv[e] * etg;
        for (r0, je) in rows {
            let upd = je * &w;
            let mut block = jg.rows_mut(*r0, je.nrows());
            block -= upd;
        }
    }
    jg
}
