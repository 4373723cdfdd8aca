//! The Monte Carlo for RP (JCGM 101 §7.9, adaptive; docs/iso9283.md §5):
//! the parametric bootstrap of RP's sampling distribution with the
//! bias correction for the sample covariance's shape.

use super::super::formulas as f;
use crate::geom::{Mat3, Vec3};
use rand::rngs::ChaCha8Rng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Monte Carlo settings (JCGM 101 §7.9, adaptive).
#[derive(Clone, Copy, Debug)]
pub struct McOptions {
    pub seed: u64,
    /// Trials per batch.
    pub batch: usize,
    /// At most this many batches.
    pub max_batches: usize,
    /// Significant digits the standard uncertainty must be stable to.
    pub digits: i32,
}

impl Default for McOptions {
    fn default() -> Self {
        McOptions { seed: 9283, batch: 1000, max_batches: 100, digits: 1 }
    }
}

/// Most trials `--mc-batch` × `--mc-max-batches` may ask for: ten times the
/// defaults' 100,000 (a scatter that does not settle within the default
/// cap), about a CPU-second an RP of a few cycles; the file's own bound
/// ([`super::bounds::MAX_MC_TRIALS`]) is the reader's, far above.
pub const MAX_MC_ASKED: usize = 1_000_000;

impl McOptions {
    /// The Monte Carlo `--mc-batch` and `--mc-max-batches` ask for (the
    /// default digits): a batch holds at least one shape group
    /// ([`SHAPE_TRIALS`]), two batches are the fewest the stop rule
    /// compares, and their product is at most [`MAX_MC_ASKED`]. Errors
    /// name the option and echo the value.
    pub fn asked(seed: u64, batch: usize, max_batches: usize) -> Result<McOptions, String> {
        crate::limits::check_count(batch, (SHAPE_TRIALS, MAX_MC_ASKED / 2), "--mc-batch")?;
        crate::limits::check_count(max_batches, (2, MAX_MC_ASKED / SHAPE_TRIALS), "--mc-max-batches")?;
        if batch.saturating_mul(max_batches) > MAX_MC_ASKED {
            return Err(format!(
                "--mc-batch {batch} x --mc-max-batches {max_batches}: at most {} Monte Carlo trials",
                crate::limits::show(MAX_MC_ASKED as f64)
            ));
        }
        Ok(McOptions { seed, batch, max_batches, ..McOptions::default() })
    }
}

/// Sample covariance (n − 1) of points.
pub(super) fn sample_cov(p: &[Vec3]) -> Mat3 {
    let c = f::barycentre(p);
    p.iter().map(|x| (x - c) * (x - c).transpose()).sum::<Mat3>() / (p.len() - 1) as f64
}

/// A square root L (L Lᵀ = C) of a symmetric positive semi-definite matrix, by eigen-decomposition (negative eigenvalues clamped to 0).
pub(super) fn sqrt_psd(c: &Mat3) -> Mat3 {
    let e = nalgebra::SymmetricEigen::new(*c);
    let d = Mat3::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()));
    e.eigenvectors * d
}

/// Trials per resampled covariance in [`rp_monte_carlo`]'s shape correction
/// (the within-group variances are unbiased for any count ≥ 2; few trials per
/// shape and many shapes average the spread between shapes down fastest).
pub const SHAPE_TRIALS: usize = 5;

/// RP of the points `l · z_i` (the formula of [`f::position_repeatability`], over reused buffers).
fn rp_of(l: &Mat3, z: &[Vec3], buf: &mut Vec<Vec3>, d: &mut [f64]) -> f64 {
    let n = z.len();
    buf.clear();
    let mut c = Vec3::zeros();
    for g in z {
        let p = l * g;
        c += p;
        buf.push(p);
    }
    c /= n as f64;
    let mut sum = 0.0;
    for (di, p) in d.iter_mut().zip(buf.iter()) {
        *di = (p - c).norm();
        sum += *di;
    }
    let m = sum / n as f64;
    let ss: f64 = d.iter().map(|v| (v - m) * (v - m)).sum();
    m + 3.0 * (ss / (n - 1) as f64).sqrt()
}

/// A square root T/√m of the sample covariance of n = m + 1 standard normal
/// points, by Bartlett's decomposition of the Wishart(m, I) matrix T Tᵀ:
/// T lower triangular, T_kk² ~ χ²(m − k) (k = 0, 1, 2), T_jk ~ N(0, 1) below (m ≥ 3).
fn bartlett(rng: &mut ChaCha8Rng, m: usize) -> Mat3 {
    let mut t = Mat3::zeros();
    for k in 0..3 {
        let dof = (m - k) as f64;
        t[(k, k)] = rand_distr::ChiSquared::new(dof).expect("positive dof").sample(rng).sqrt();
        for j in 0..k {
            t[(k, j)] = StandardNormal.sample(rng);
        }
    }
    t / (m as f64).sqrt()
}

/// Adaptive Monte Carlo for RP (JCGM 101 §7.9, docs/iso9283.md §5). Each
/// trial draws n standard normal points z_i and computes RP of L z_i
/// (L Lᵀ = S, the sample covariance: the scatter the data show, robot and
/// tracker together; the plain parametric bootstrap, variance s²).
/// A sample covariance of n points is more anisotropic than the covariance
/// it estimates, and RP's spread grows with anisotropy: s is about 8 % high
/// for isotropic scatter at n = 30. The bootstrap bias correction
/// u² = s² − (E*[s*²] − s²) removes it, with s*² the RP variance under a
/// resampled covariance S* = L A Lᵀ (A the sample covariance of n standard
/// normal points, drawn by [`bartlett`]): groups of [`SHAPE_TRIALS`] trials
/// share one A and compute RP of L A^½ z_i on the same z_i too (common
/// random numbers: the difference of the two within-group variances is
/// estimated with little noise). Measured within 1 % of the true spread
/// for isotropic to 100:1 scatter (docs/iso9283.md §5). Batches of `batch`
/// trials stop when twice the standard deviation of the batch values of u
/// and of RP is at most δ, half a unit in the last of `digits` significant
/// digits of u. Returns (u, 95 % interval: the trials' 2.5 % and 97.5 %
/// quantiles scaled about their mean by u / s, trials, stable).
pub(super) fn rp_monte_carlo(points: &[Vec3], o: &McOptions, seed: u64) -> (f64, [f64; 2], usize, bool) {
    let n = points.len();
    let l = sqrt_psd(&sample_cov(points));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let groups = (o.batch / SHAPE_TRIALS).max(1);
    let mut all = Vec::with_capacity(groups * SHAPE_TRIALS * 4);
    let (mut buf, mut z, mut d) = (Vec::with_capacity(n), Vec::with_capacity(n), vec![0.0; n]);
    let (mut raw, mut shaped) = ([0.0; SHAPE_TRIALS], [0.0; SHAPE_TRIALS]);
    let (mut us, mut ms, mut vs) = (Vec::new(), Vec::new(), Vec::new());
    let mut stable = false;
    for h in 1..=o.max_batches.max(2) {
        let start = all.len();
        let mut v = 0.0;
        for _ in 0..groups {
            // below four points the sample covariance is singular and no shape is resampled (plain bootstrap)
            let lb = if n >= 4 { l * bartlett(&mut rng, n - 1) } else { l };
            for k in 0..SHAPE_TRIALS {
                standard_points(&mut rng, n, &mut z);
                raw[k] = rp_of(&l, &z, &mut buf, &mut d);
                shaped[k] = rp_of(&lb, &z, &mut buf, &mut d);
            }
            all.extend_from_slice(&raw);
            v += (f::mean_std(&shaped).1.powi(2) - f::mean_std(&raw).1.powi(2)) / groups as f64;
        }
        let (m, s) = f::mean_std(&all[start..]);
        vs.push(v);
        us.push((s * s - v).max(0.0).sqrt());
        ms.push(m);
        if h >= 2 {
            let (u, su) = f::mean_std(&us);
            let su = su / (h as f64).sqrt();
            let sm = f::mean_std(&ms).1 / (h as f64).sqrt();
            let delta = if u > 0.0 { 0.5 * 10f64.powi(u.log10().floor() as i32 - (o.digits - 1)) } else { 0.0 };
            if u == 0.0 || (2.0 * su <= delta && 2.0 * sm <= delta) {
                stable = true;
                break;
            }
        }
    }
    let (mean, s) = f::mean_std(&all);
    let v = vs.iter().sum::<f64>() / vs.len() as f64;
    let u = (s * s - v).max(0.0).sqrt();
    let scale = if s > 0.0 { u / s } else { 1.0 };
    all.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| mean + scale * (all[((p * (all.len() - 1) as f64).round() as usize).min(all.len() - 1)] - mean);
    (u, [q(0.025), q(0.975)], all.len(), stable)
}

/// n standard normal points into `z` (cleared first).
fn standard_points(rng: &mut ChaCha8Rng, n: usize, z: &mut Vec<Vec3>) {
    z.clear();
    for _ in 0..n {
        z.push(Vec3::new(StandardNormal.sample(rng), StandardNormal.sample(rng), StandardNormal.sample(rng)));
    }
}

/// Batches' worth of trials of [`noise_rp`]: 4000 at the default batch
/// (its figure before `--mc-batch`; a smaller Monte Carlo asked for is
/// smaller here too).
pub const NOISE_RP_BATCHES: usize = 4;

/// Expected RP of `n` points scattered by covariance `c` alone (the
/// tracker), by Monte Carlo (fixed seed, [`NOISE_RP_BATCHES`] × `batch` trials).
pub(super) fn noise_rp(c: &Mat3, n: usize, seed: u64, batch: usize) -> f64 {
    let l = sqrt_psd(c);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut buf, mut z, mut d) = (Vec::with_capacity(n), Vec::with_capacity(n), vec![0.0; n]);
    let trials = NOISE_RP_BATCHES * batch.max(1);
    let mut sum = 0.0;
    for _ in 0..trials {
        standard_points(&mut rng, n, &mut z);
        sum += rp_of(&l, &z, &mut buf, &mut d);
    }
    sum / trials as f64
}
