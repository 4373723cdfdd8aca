//! Whether the data disagree with a held coordinate (issue #24 item 5):
//! the score test at the fit. With the held coordinates `G` of one
//! `[[fix]]` entry freed (every other held one still held), the
//! information `H = JᵀJ` and gradient `g = Jᵀr` of the whitened rows (the
//! priors' included) at the fit give, the fitted coordinates `F` profiled
//! out, `M = H_GG − H_GF H_FF⁺ H_FG` and `g̃ = g_G − H_GF H_FF⁺ g_F`: one
//! Gauss–Newton step frees `G` by `δ = −M⁻¹ g̃`, and under "the held value
//! is right" `δ ~ N(0, σ² M⁻¹)`, so `z = √(g̃ᵀ M⁻¹ g̃ / σ²)` is the pull in
//! σ (√χ² with |G| degrees of freedom). `H_FF⁺`: the pseudo-inverse of the
//! column-scaled information (the gauge's directions are its null space).
//!
//! Only with joint readings (every block global: no per-pose values to
//! eliminate); the dense information is |coordinates|², built once.

use super::{build_with, Priors, Refined, Scope, Weights};
use crate::calib::params::{Context, Coord};
use crate::calib::{Dataset, Robot};
use crate::error::Result;
use crate::nlls::{Loss, ParamId};
use nalgebra::{DMatrix, DVector};

/// A held set the data pull beyond [`crate::tol::HELD_PULL_SIGMA`].
#[derive(Clone, Debug)]
pub struct Pull {
    /// "axis 2 direction", "target S1", "joint 3 scale".
    pub name: String,
    /// The `robot.fix` entry holding it.
    pub fix: usize,
    /// The pull in σ (score test).
    pub z: f64,
    /// The Gauss–Newton step's length and its unit ("deg", the length
    /// unit; None for term coefficients, normalised in the fit).
    pub size: Option<(f64, String)>,
}

/// The name a held coordinate's set goes by: an axis' direction or
/// position (its two coordinates), a target (its three), else itself.
fn set_name(c: &Coord) -> String {
    let name = c.to_string();
    match c {
        Coord::AxisTilt { .. } | Coord::AxisAcross { .. } => name.find(" (").map_or(name.clone(), |i| name[..i].to_string()),
        Coord::Target { .. } => name.rsplit_once(' ').map_or(name.clone(), |(a, _)| a.to_string()),
        _ => name,
    }
}

/// Every held set of `r` whose pull exceeds `threshold` σ (module doc).
pub fn held_pulls(ds: &Dataset, robot: &Robot, r: &Refined, threshold: f64) -> Result<Vec<Pull>> {
    if !ds.has_readings || r.held.iter().all(Option::is_none) || !r.sigma_hat.is_finite() {
        return Ok(Vec::new());
    }
    let mut free = robot.clone();
    free.fix.clear();
    let est = &r.estimate;
    let cx = Context::new(ds, &free, Scope::Chain, est);
    let wt = Weights::new(ds, &free, Scope::Chain);
    let mut pr = Priors::default();
    // with priors the measurement rows are whitened by σ̂ (calib::priors): σ² 1
    let sigma2 = if robot.priors.is_empty() {
        r.sigma_hat * r.sigma_hat
    } else {
        pr.placed = crate::calib::priors::place(&cx, est)?;
        pr.scale = r.sigma_hat;
        1.0
    };
    let mut outliers = r.outliers.clone();
    outliers.sort_unstable();
    let b = build_with(&cx, &wt, est, &outliers, Loss::Trivial, &super::Gauge::default(), &pr);
    let p = &b.problem;
    let coords = b.blocks.coordinates(&cx, est);
    let nb = p.num_parameter_blocks();
    let mut off = Vec::with_capacity(nb);
    let mut n = 0;
    for k in 0..nb {
        off.push(n);
        n += p.manifold(ParamId(k)).tangent_size();
    }
    if n != coords.len() || coords != r.coordinates {
        return Ok(Vec::new());
    }
    let (mut h, mut g) = (DMatrix::<f64>::zeros(n, n), DVector::<f64>::zeros(n));
    let mut cols = Vec::new();
    for i in 0..p.residual_count() {
        let Some((res, jac)) = p.tangent_jacobian_at(i, &p.values) else { continue };
        let m = res.len();
        // (column, its row of Jᵀ over the residual's rows)
        cols.clear();
        for (q, jk) in p.residual_params(i).iter().zip(&jac) {
            let t = jk.len() / m.max(1);
            for c in 0..t {
                cols.push((off[q.0] + c, (0..m).map(|rr| jk[rr * t + c]).collect::<Vec<f64>>()));
            }
        }
        for (a, ja) in &cols {
            g[*a] += ja.iter().zip(&res).map(|(x, y)| x * y).sum::<f64>();
            for (bc, jb) in &cols {
                h[(*a, *bc)] += ja.iter().zip(jb).map(|(x, y)| x * y).sum::<f64>();
            }
        }
    }
    // the held sets, in order: (fix, name, coordinates)
    let mut sets: Vec<(usize, String, Vec<usize>)> = Vec::new();
    for (i, hx) in r.held.iter().enumerate() {
        let Some(x) = *hx else { continue };
        let name = set_name(&r.coordinates[i]);
        match sets.iter_mut().find(|s| s.0 == x && s.1 == name) {
            Some(s) => s.2.push(i),
            None => sets.push((x, name, vec![i])),
        }
    }
    let fitted: Vec<usize> = (0..n).filter(|&i| r.held[i].is_none()).collect();
    let scale: Vec<f64> = fitted.iter().map(|&i| if h[(i, i)] > 0.0 { 1.0 / h[(i, i)].sqrt() } else { 0.0 }).collect();
    let hff = DMatrix::from_fn(fitted.len(), fitted.len(), |a, c| h[(fitted[a], fitted[c])] * scale[a] * scale[c]);
    // (unit diagonal: the tolerance is relative to 1)
    let Ok(pinv) = hff.pseudo_inverse(crate::tol::HELD_PULL_PINV_REL) else { return Ok(Vec::new()) };
    let d = DMatrix::from_diagonal(&DVector::from_vec(scale));
    let hff_inv = &d * pinv * &d;
    let g_f = DVector::from_iterator(fitted.len(), fitted.iter().map(|&i| g[i]));
    let mut out = Vec::new();
    for (x, name, set) in sets {
        let k = set.len();
        let hgf = DMatrix::from_fn(k, fitted.len(), |a, c| h[(set[a], fitted[c])]);
        let hgg = DMatrix::from_fn(k, k, |a, c| h[(set[a], set[c])]);
        let m = hgg - &hgf * &hff_inv * hgf.transpose();
        let gt = DVector::from_iterator(k, set.iter().map(|&i| g[i])) - &hgf * &hff_inv * &g_f;
        let Some(ch) = m.clone().cholesky() else { continue };
        let step = -ch.solve(&gt);
        let z = (gt.dot(&ch.solve(&gt)) / sigma2).max(0.0).sqrt();
        if z.is_nan() || z <= threshold {
            continue;
        }
        let size = match &r.coordinates[set[0]] {
            Coord::AxisTilt { .. } => Some((step.norm().to_degrees(), "deg".to_string())),
            Coord::AxisAcross { .. } | Coord::Target { .. } => {
                Some((step.norm() / robot.length_unit.to_mm(), robot.length_unit.name().to_string()))
            }
            _ => None,
        };
        out.push(Pull { name, fix: x, z, size });
    }
    Ok(out)
}
