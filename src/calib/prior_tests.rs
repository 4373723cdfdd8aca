//! `[[prior]]` through the calibration (docs/theory.md §5.4b): with every
//! axis held, a chain fit of the targets is linear (`p = R_i t + c_i`, the
//! held chain's motion at pose i), so the posterior is the closed form,
//! formed here independently of nlls: σ̂² = RSS/(3N − p) of the measurement
//! rows at the posterior mode (iterated to its fixed point), mean
//! `(Σ RᵢᵀRᵢ/σ̂² + P)⁻¹ (Σ Rᵢᵀ(mᵢ − cᵢ)/σ̂² + P μ)`, covariance the inverse.

use super::{identify, Fix, HoldFrom, IdentifyOptions, Method, PriorSpec};
use crate::nlls;
use crate::sim::{presets, simulate, Noise, SimOptions};
use nalgebra::{DMatrix, DVector, Matrix3};

/// The chain fit run to its fixed point (the closed forms are compared at
/// 1e-12): function and parameter tolerances at rounding, no gradient stop.
fn tight_chain() -> IdentifyOptions {
    let mut opts = IdentifyOptions { method: Method::Chain, ..Default::default() };
    opts.refine.solver =
        nlls::Options { function_tolerance: 1e-20, parameter_tolerance: 1e-16, gradient_tolerance: 0.0, ..Default::default() };
    opts
}

/// 60 free poses of industrial6 with readings (`perfect` nominal, 0.02 mm
/// noise), and its robot with every axis direction held from `from`.
fn directions_held(seed: u64, from: HoldFrom) -> (crate::sim::Simulation, super::Robot) {
    let robot = presets::industrial6();
    let s = simulate(
        &robot,
        &SimOptions { seed, readings: true, free_poses: 60, perfect: true, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() },
    );
    let mut robot = s.robot.clone();
    let n = robot.joints.len();
    robot.fix = (1..=n).map(|j| Fix { name: format!("axis {j} direction"), from, source: "test".into() }).collect();
    (s, robot)
}

#[test]
fn target_priors_give_the_closed_form_posterior() {
    let robot = presets::industrial6();
    let s = simulate(
        &robot,
        &SimOptions { seed: 21, readings: true, free_poses: 60, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() },
    );
    let ds = &s.dataset;
    let mut robot = s.robot.clone();
    robot.fix = vec![Fix { name: "axes".into(), from: HoldFrom::Seed, source: "test".into() }];
    let (t1, t2) = (ds.targets[0].clone(), ds.targets[1].clone());
    // priors near the truth: 0.05 mm off, σ 0.004 and 0.01 mm (the axes held at the nominal seed: σ̂ ~1 mm)
    let truth = &s.truth.targets;
    let priors = [(0usize, 0usize, truth[0].x + 0.05, 0.004), (1, 2, truth[1].z - 0.05, 0.01)];
    robot.priors = priors
        .iter()
        .map(|&(t, c, v, sg)| PriorSpec {
            parameter: format!("target {} {}", [&t1, &t2][t], ["x", "y", "z"][c]),
            value: v,
            sigma: sg,
            source: "test".into(),
        })
        .collect();
    let opts = tight_chain();
    let cal = identify(&robot, ds, &opts).unwrap();
    assert_eq!(cal.residuals.points.iter().filter(|p| p.3).count(), 0, "no outliers");
    // the reference: the held chain's motion per pose, the normal equations by hand
    let nt = ds.targets.len();
    // per point: (flange rotation, flange translation, measured point, target index)
    type Row = (Matrix3<f64>, nalgebra::Vector3<f64>, nalgebra::Vector3<f64>, usize);
    let mut rows: Vec<Row> = Vec::new();
    for p in &ds.poses {
        let th: Vec<f64> = p.q.as_ref().unwrap().iter().zip(&cal.reference_q).map(|(a, b)| a - b).collect();
        let f = cal.chain.forward(&th);
        let r = f.rotation.to_rotation_matrix().into_inner();
        for (t, pt) in p.points.iter().enumerate() {
            if let Some(pt) = pt {
                rows.push((r, f.translation.vector, pt.pos, t));
            }
        }
    }
    let n = 3 * nt;
    let mut sigma2 = 1.0;
    let (mut mean, mut cov) = (DVector::zeros(n), DMatrix::zeros(n, n));
    for _ in 0..200 {
        let (mut a, mut b) = (DMatrix::<f64>::zeros(n, n), DVector::<f64>::zeros(n));
        for (r, c, m, t) in &rows {
            let rtr = r.transpose() * r;
            let rtm = r.transpose() * (m - c);
            for i in 0..3 {
                b[3 * t + i] += rtm[i] / sigma2;
                for j in 0..3 {
                    a[(3 * t + i, 3 * t + j)] += rtr[(i, j)] / sigma2;
                }
            }
        }
        for &(t, c, v, sg) in &priors {
            a[(3 * t + c, 3 * t + c)] += 1.0 / (sg * sg);
            b[3 * t + c] += v / (sg * sg);
        }
        cov = a.try_inverse().unwrap();
        mean = &cov * b;
        let rss: f64 = rows
            .iter()
            .map(|(r, c, m, t)| (r * nalgebra::Vector3::new(mean[3 * t], mean[3 * t + 1], mean[3 * t + 2]) + c - m).norm_squared())
            .sum();
        let next = rss / (3 * rows.len() - n) as f64;
        let done = (next / sigma2 - 1.0).abs() < 1e-15;
        sigma2 = next;
        if done {
            break;
        }
    }
    for t in 0..nt {
        for c in 0..3 {
            let (got, want) = (cal.targets[t].1[c], mean[3 * t + c]);
            assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "target {t} {c}: {got} vs {want}");
        }
    }
    let id = cal.identifiability.as_ref().unwrap();
    assert_eq!(id.priors.len(), 2);
    for (k, &(t, c, v, sg)) in priors.iter().enumerate() {
        let name = format!("target {} {}", [&t1, &t2][t], ["x", "y", "z"][c]);
        let i = id.coordinates.iter().position(|x| x.to_string() == name).unwrap();
        let want = cov[(3 * t + c, 3 * t + c)].sqrt();
        let got = id.parameter_std[i];
        assert!((got - want).abs() <= 1e-12 * want, "{name} σ {got} vs {want}");
        let p = &id.priors[k];
        assert_eq!((p.parameter.as_str(), p.prior_value, p.prior_sigma), (name.as_str(), v, sg));
        assert!((p.posterior_sigma.unwrap() - want).abs() <= 1e-12 * want && (p.posterior_value.unwrap() - mean[3 * t + c]).abs() <= 1e-9);
        assert_eq!(p.prior_dominated, p.posterior_sigma.unwrap() > 0.9 * sg, "{p:?}");
    }
    // σ̂ is not stationary in the mean once priors pull it (dRSS/dt ≠ 0): it
    // follows the mean's 1e-12 to ~1e-10 (measured 7e-11)
    let sh = cal.sigma_hat.unwrap();
    assert!((sh * sh / sigma2 - 1.0).abs() <= 1e-9, "σ̂ {sh} vs {}", sigma2.sqrt());
}

/// `[[prior]]` on DH entries (docs/theory.md §5.4b): with every axis'
/// direction held, the chain fit is linear in the targets and the axes'
/// points (`p = R₁⋯Rₙ t + Σⱼ R₁⋯Rⱼ₋₁ (I − Rⱼ) cⱼ`), and so is a standard
/// row's `a = u · (c_{r+1} − c_r)` (`u` the held directions' common
/// normal): the posterior is the closed form, formed here by hand over the
/// targets and two moves across each axis (σ̂ of the measurement rows
/// iterated to its fixed point as the engine does). The truth is the
/// nominal (`perfect`) and the priors 0.2σ and 0.5σ from it; the engine's
/// DH rows take the DH σ's Jacobian, in closed form (calib::dh_tangent).
/// The means and σ are compared with the closed form at the engine's σ̂
/// (the posterior of a known measurement σ), σ̂ with the closed form's
/// fixed point: means to 1e-12 relative to their size (measured 1.3e-15),
/// the σ to 1e-12 (measured 7.5e-13; against the fixed point's posterior
/// 1.45e-12, which is σ̂'s rounding floor: the note at the end of this
/// file). The bound is [`crate::tol::PRIOR_SIGMA_REL`], plus rounding:
/// the engine's covariance is formed with the σ̂ of the round before its
/// last, which the refits' stop leaves within PRIOR_SIGMA_REL of the
/// reported σ̂, and a posterior σ moves with the measurement σ at most in
/// proportion; the closed form's own rounding (QR, condition ~5) is ~1e-15.
#[test]
fn dh_priors_give_the_closed_form_posterior() {
    let (s, mut robot) = directions_held(22, HoldFrom::Seed);
    let ds = &s.dataset;
    let n = robot.joints.len();
    let nom = robot.nominal.clone().unwrap();
    // (row from 0, mean, σ): joints 1 and 3's a (standard rows of industrial6)
    let priors = [(0usize, nom[0].a + 0.01, 0.05), (2usize, nom[2].a - 0.01, 0.02)];
    robot.priors = priors
        .iter()
        .map(|&(r, v, sg)| PriorSpec { parameter: format!("joint {} dh a", r + 1), value: v, sigma: sg, source: "test".into() })
        .collect();
    let mut opts = tight_chain();
    // (no robust stage: the held nominal directions leave σ̂ ~1 mm of misfit, a
    // few points of which the robust rounds would reject; the closed form is of all)
    opts.refine.robust = false;
    let cal = identify(&robot, ds, &opts).unwrap();
    assert_eq!(cal.residuals.points.iter().filter(|p| p.3).count(), 0, "no outliers");
    let id = cal.identifiability.as_ref().unwrap();
    assert_eq!(id.held.len(), 2 * n, "the six directions held, no gauge: {:?}", id.held);
    let nt = ds.targets.len();
    let np = 3 * nt + 2 * n;
    let lin = Linear::new(&cal, ds);
    let (c0, dirs, basis) = (&lin.c0, &lin.dirs, &lin.basis);
    // the priors' rows a = g·z + h (sign: a > 0 as the nominal's)
    let prior_rows: Vec<(DVector<f64>, f64, f64, f64)> = priors
        .iter()
        .map(|&(r, v, sg)| {
            let u = dirs[r].cross(&dirs[r + 1]).normalize();
            let s = (u.dot(&(c0[r + 1] - c0[r]))).signum();
            let mut g = DVector::zeros(np);
            for k in 0..2 {
                g[3 * nt + 2 * (r + 1) + k] = s * u.dot(&basis[r + 1][k]);
                g[3 * nt + 2 * r + k] = -s * u.dot(&basis[r][k]);
            }
            (g, s * u.dot(&(c0[r + 1] - c0[r])), v, sg)
        })
        .collect();
    let (_, _, sigma2) = lin.posterior(&prior_rows);
    // the mean and σ against the posterior at the engine's σ̂ (a known
    // measurement σ), σ̂ itself against the fixed point: its rounding floor
    // (the note at the end of this file) then does not enter the σ
    let sh = cal.sigma_hat.unwrap();
    let (z, cov, _) = lin.posterior_at(&prior_rows, Some(sh * sh));
    let mut worst = 0.0f64;
    for t in 0..nt {
        for c in 0..3 {
            let (got, want) = (cal.targets[t].1[c], z[3 * t + c]);
            worst = worst.max((got - want).abs() / want.abs().max(1.0));
        }
    }
    for j in 0..n {
        let c = c0[j] + basis[j][0] * z[3 * nt + 2 * j] + basis[j][1] * z[3 * nt + 2 * j + 1];
        let l = cal.chain.joints[j].line;
        assert_eq!(l.dir.map(f64::to_bits), dirs[j].map(f64::to_bits), "axis {} direction held", j + 1);
        let off = (c - l.point) - l.dir * l.dir.dot(&(c - l.point));
        worst = worst.max(off.norm() / c.norm());
    }
    eprintln!("DH priors: worst relative difference of the means {worst:.2e}");
    assert!(worst <= 1e-12, "means {worst:e}");
    let mut worst_sd = 0.0f64;
    for (k, (g, h, v, sg)) in prior_rows.iter().enumerate() {
        let p = &id.priors[k];
        assert_eq!((p.prior_value, p.prior_sigma, p.unit.as_str()), (*v, *sg, "mm"));
        let want = g.dot(&z) + h;
        // (a difference of the two axes' points: relative to their size, as the lines above)
        let r = priors[k].0;
        let size = c0[r].norm() + c0[r + 1].norm();
        assert!((p.posterior_value.unwrap() - want).abs() <= 1e-12 * size, "{}: {} vs {want}", p.parameter, p.posterior_value.unwrap());
        let sd = (g.transpose() * &cov * g)[0].sqrt();
        worst_sd = worst_sd.max((p.posterior_sigma.unwrap() - sd).abs() / sd);
        assert_eq!(p.prior_dominated, p.posterior_sigma.unwrap() > 0.9 * sg);
    }
    for t in 0..nt {
        for c in 0..3 {
            let name = format!("target {} {}", ds.targets[t], ["x", "y", "z"][c]);
            let i = id.coordinates.iter().position(|x| x.to_string() == name).unwrap();
            let want = cov[(3 * t + c, 3 * t + c)].sqrt();
            worst_sd = worst_sd.max((id.parameter_std[i] - want).abs() / want);
        }
    }
    eprintln!("DH priors: worst relative difference of the σ {worst_sd:.2e}");
    // (measured 7.5e-13 at the engine's σ̂; bound: the doc comment)
    assert!(worst_sd <= crate::tol::PRIOR_SIGMA_REL + 1e-14, "σ {worst_sd:e}");
    // (measured −5.3e-12)
    eprintln!("DH priors: σ̂² relative difference {:.2e}", sh * sh / sigma2 - 1.0);
    assert!((sh * sh / sigma2 - 1.0).abs() <= 2e-11, "σ̂ {sh} vs {}", sigma2.sqrt());
}

/// `[[prior]]` on axis positions ("axis J position", docs/theory.md §5.4b)
/// in closed form: with every axis' direction held at the nominal
/// registered to the tracker (`from = "nominal"`), a position prior's two
/// rows `bₖ · (I − n nᵀ)(p − p₀) / σ₀` (p₀ on the nominal line, n ± its
/// direction) are linear in the axis' two moves across, as the fit is
/// ([`Linear`]): the posterior is formed by hand (σ̂ iterated to its fixed
/// point), the rows in the test's own basis across each line (the two rows'
/// information does not depend on it). The truth is the nominal
/// (`perfect`); what the priors pull against is the registration's and the
/// noise's. Means to 1e-12 relative to their size (measured 9.5e-13), the
/// reported value (the distance across of the fitted line from p₀) to
/// 1e-12 of the line's distance from the tracker. The means and σ (the
/// priors' as the RMS of their two components, the targets') are compared
/// with the closed form at the engine's σ̂ (a known measurement σ; bound
/// as in [`dh_priors_give_the_closed_form_posterior`]), σ̂ with the fixed
/// point: means measured 6.4e-16, σ 2.7e-13 (5.1e-12 against the fixed
/// point's posterior: σ̂'s rounding floor, the note at the end of this
/// file). Before nlls::polish the means were 9.5e-13 and the σ 5.2e-10
/// off: the last LM stopped ~5e-9 mm from the mode (every trial rejected
/// on a cost that rounding moves by ~1e-10), and with priors σ̂ follows the
/// mean's error at first order.
#[test]
fn axis_position_priors_give_the_closed_form_posterior() {
    let (s, mut robot) = directions_held(23, HoldFrom::Nominal);
    let ds = &s.dataset;
    let n = robot.joints.len();
    // (joint from 0, σ mm)
    let priors = [(1usize, 0.05), (3usize, 0.01)];
    robot.priors = priors
        .iter()
        .map(|&(j, sg)| PriorSpec { parameter: format!("axis {} position", j + 1), value: 0.0, sigma: sg, source: "test".into() })
        .collect();
    let mut opts = tight_chain();
    opts.refine.robust = false;
    let cal = identify(&robot, ds, &opts).unwrap();
    assert_eq!(cal.residuals.points.iter().filter(|p| p.3).count(), 0, "no outliers");
    let id = cal.identifiability.as_ref().unwrap();
    assert_eq!(id.held.len(), 2 * n, "the six directions held, no gauge: {:?}", id.held);
    let lin = Linear::new(&cal, ds);
    let (nt, np) = (lin.nt, lin.np);
    let reg = cal.registration.as_ref().unwrap();
    let nominal: Vec<_> = (0..n).map(|j| reg.chain_base.joints[j].line.transformed(&reg.tracker_from_base)).collect();
    // p₀: the nominal line's foot of the targets' centroid (the engine's is
    // the seed's centroid: the held direction is the nominal's to ~1e-15,
    // which a move of p₀ along the line by the seed's error of the
    // centroid, a fraction of a millimetre, turns into nothing seen here)
    let centre = cal.targets.iter().map(|t| t.1).sum::<nalgebra::Vector3<f64>>() / nt as f64;
    let p0: Vec<_> = nominal.iter().map(|l| l.foot(&centre)).collect();
    let mut prior_rows: Vec<(DVector<f64>, f64, f64, f64)> = Vec::new();
    for &(j, sg) in &priors {
        assert!(nominal[j].dir.cross(&lin.dirs[j]).norm() < 1e-12, "axis {} held at the nominal direction", j + 1);
        for k in 0..2 {
            let mut g = DVector::zeros(np);
            g[3 * nt + 2 * j + k] = 1.0;
            prior_rows.push((g, lin.basis[j][k].dot(&(lin.c0[j] - p0[j])), 0.0, sg));
        }
    }
    let (_, _, sigma2) = lin.posterior(&prior_rows);
    // the mean and σ against the posterior at the engine's σ̂ (a known
    // measurement σ), σ̂ itself against the fixed point: its rounding floor
    // (the note at the end of this file) then does not enter the σ
    let sh = cal.sigma_hat.unwrap();
    let (z, cov, _) = lin.posterior_at(&prior_rows, Some(sh * sh));
    let mut worst = 0.0f64;
    for t in 0..nt {
        for c in 0..3 {
            // (relative to the target's distance from the tracker, as the axes' points below)
            let (got, want) = (cal.targets[t].1[c], z[3 * t + c]);
            worst = worst.max((got - want).abs() / cal.targets[t].1.norm());
        }
    }
    for j in 0..n {
        let c = lin.point(&z, j);
        let l = cal.chain.joints[j].line;
        let off = (c - l.point) - l.dir * l.dir.dot(&(c - l.point));
        worst = worst.max(off.norm() / c.norm());
    }
    eprintln!("axis priors: worst relative difference of the means {worst:.2e}");
    assert!(worst <= 1e-12, "means {worst:e}");
    let mut worst_sd = 0.0f64;
    for (k, &(j, sg)) in priors.iter().enumerate() {
        let p = &id.priors[k];
        assert_eq!(
            (p.parameter.as_str(), p.prior_value, p.prior_sigma, p.unit.as_str()),
            (robot.priors[k].parameter.as_str(), 0.0, sg, "mm")
        );
        let (c, d) = (lin.point(&z, j), lin.dirs[j]);
        let across = (c - p0[j]) - d * d.dot(&(c - p0[j]));
        let want = across.norm();
        assert!((p.posterior_value.unwrap() - want).abs() <= 1e-12 * c.norm(), "{}: {} vs {want}", p.parameter, p.posterior_value.unwrap());
        let o = 3 * nt + 2 * j;
        let sd = ((cov[(o, o)] + cov[(o + 1, o + 1)]) / 2.0).sqrt();
        eprintln!(
            "axis {} position: prior σ {sg}, posterior σ {sd:.5} (engine {:.5}), value {want:.5} mm",
            j + 1,
            p.posterior_sigma.unwrap()
        );
        worst_sd = worst_sd.max((p.posterior_sigma.unwrap() - sd).abs() / sd);
        assert_eq!(p.prior_dominated, p.posterior_sigma.unwrap() > 0.9 * sg);
    }
    for t in 0..nt {
        for c in 0..3 {
            let name = format!("target {} {}", ds.targets[t], ["x", "y", "z"][c]);
            let i = id.coordinates.iter().position(|x| x.to_string() == name).unwrap();
            let want = cov[(3 * t + c, 3 * t + c)].sqrt();
            worst_sd = worst_sd.max((id.parameter_std[i] - want).abs() / want);
        }
    }
    eprintln!("axis priors: worst relative difference of the σ {worst_sd:.2e}");
    // (measured 2.7e-13 at the engine's σ̂; 5.2e-10 before nlls::polish)
    assert!(worst_sd <= crate::tol::PRIOR_SIGMA_REL + 1e-14, "σ {worst_sd:e}");
    // (measured 8.5e-12; 1.04e-9 before nlls::polish)
    eprintln!("axis priors: σ̂² relative difference {:.2e}", sh * sh / sigma2 - 1.0);
    assert!((sh * sh / sigma2 - 1.0).abs() <= 2e-11, "σ̂ {sh} vs {}", sigma2.sqrt());
}

/// The chain fit with every axis direction held (at `cal`'s), linear in
/// z = [targets (3 each), per axis 2 moves across its held line]:
/// `p = R₁⋯Rₙ t + Σⱼ R₁⋯Rⱼ₋₁ (I − Rⱼ) cⱼ`, formed by hand from the readings.
struct Linear {
    nt: usize,
    np: usize,
    c0: Vec<nalgebra::Vector3<f64>>,
    dirs: Vec<nalgebra::Vector3<f64>>,
    basis: Vec<[nalgebra::Vector3<f64>; 2]>,
    /// per point: (A: 3 × np, b, measured)
    rows: Vec<(DMatrix<f64>, nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)>,
}

impl Linear {
    fn new(cal: &super::Calibration, ds: &super::Dataset) -> Linear {
        use nalgebra::{Rotation3, Vector3};
        let n = cal.chain.joints.len();
        let nt = ds.targets.len();
        let np = 3 * nt + 2 * n;
        let c0: Vec<Vector3<f64>> = cal.chain.joints.iter().map(|j| j.line.point).collect();
        let dirs: Vec<Vector3<f64>> = cal.chain.joints.iter().map(|j| j.line.dir).collect();
        let basis: Vec<[Vector3<f64>; 2]> = dirs
            .iter()
            .map(|d| {
                let e1 = d.cross(&if d.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() }).normalize();
                [e1, d.cross(&e1)]
            })
            .collect();
        let mut rows: Vec<(DMatrix<f64>, Vector3<f64>, Vector3<f64>)> = Vec::new();
        for p in &ds.poses {
            let th: Vec<f64> = p.q.as_ref().unwrap().iter().zip(&cal.reference_q).map(|(a, b)| a - b).collect();
            let mut before = Matrix3::identity();
            let mut a = DMatrix::zeros(3, np);
            let mut b = Vector3::zeros();
            for j in 0..n {
                let r = Rotation3::from_scaled_axis(dirs[j] * th[j]).into_inner();
                let g = before * (Matrix3::identity() - r);
                for (k, e) in basis[j].iter().enumerate() {
                    a.view_mut((0, 3 * nt + 2 * j + k), (3, 1)).copy_from(&(g * e));
                }
                b += g * c0[j];
                before *= r;
            }
            for (t, pt) in p.points.iter().enumerate() {
                if let Some(pt) = pt {
                    let mut at = a.clone();
                    at.view_mut((0, 3 * t), (3, 3)).copy_from(&before);
                    rows.push((at, b, pt.pos));
                }
            }
        }
        Linear { nt, np, c0, dirs, basis, rows }
    }

    /// The posterior (mean, covariance, σ̂²) under prior rows `(g·z + h −
    /// μ)/σ`, each `(g, h, μ, σ)`: σ̂² = RSS/(3N − np) of the measurement
    /// rows iterated to its fixed point, as the engine does.
    fn posterior(&self, prior_rows: &[(DVector<f64>, f64, f64, f64)]) -> (DVector<f64>, DMatrix<f64>, f64) {
        self.posterior_at(prior_rows, None)
    }

    /// [`Linear::posterior`] with σ̂² given (`Some`: one solve, the
    /// posterior of a known measurement σ) or iterated to its fixed point.
    fn posterior_at(&self, prior_rows: &[(DVector<f64>, f64, f64, f64)], known: Option<f64>) -> (DVector<f64>, DMatrix<f64>, f64) {
        let (rows, np) = (&self.rows, self.np);
        let mut sigma2: f64 = known.unwrap_or(1.0);
        let (mut z, mut cov) = (DVector::zeros(np), DMatrix::zeros(np, np));
        // (the stacked whitened rows solved by QR with the columns scaled: the
        // normal equations would square a condition number of the axes' points)
        let nr = 3 * rows.len() + prior_rows.len();
        for _ in 0..200 {
            let (mut a, mut b) = (DMatrix::<f64>::zeros(nr, np), DVector::<f64>::zeros(nr));
            let w = 1.0 / sigma2.sqrt();
            for (k, (ai, bi, m)) in rows.iter().enumerate() {
                a.view_mut((3 * k, 0), (3, np)).copy_from(&(ai * w));
                b.rows_mut(3 * k, 3).copy_from(&DVector::from_column_slice(((m - bi) * w).as_slice()));
            }
            for (k, (g, h, v, sg)) in prior_rows.iter().enumerate() {
                a.row_mut(3 * rows.len() + k).copy_from(&(g.transpose() / *sg));
                b[3 * rows.len() + k] = (v - h) / sg;
            }
            let d = DMatrix::from_diagonal(&DVector::from_iterator(np, a.column_iter().map(|c| 1.0 / c.norm())));
            let qr = (&a * &d).qr();
            let r = qr.r();
            let rinv = r.clone().try_inverse().unwrap();
            z = &d * &rinv * (qr.q().transpose() * &b);
            cov = &d * &rinv * rinv.transpose() * &d;
            let rss: f64 = rows.iter().map(|(ai, bi, m)| (ai * &z + DVector::from_column_slice((bi - m).as_slice())).norm_squared()).sum();
            if known.is_some() {
                break;
            }
            let next = rss / (3 * rows.len() - np) as f64;
            let done = (next / sigma2 - 1.0).abs() < 1e-15;
            sigma2 = next;
            if done {
                break;
            }
        }
        (z, cov, sigma2)
    }

    /// Axis j's point at the posterior mean z.
    fn point(&self, z: &DVector<f64>, j: usize) -> nalgebra::Vector3<f64> {
        let o = 3 * self.nt + 2 * j;
        self.c0[j] + self.basis[j][0] * z[o] + self.basis[j][1] * z[o + 1]
    }
}

/// A short sweep with a prior of the nominal tolerance (issue #24): every
/// joint swept over only 5° (6 poses, σ 0.02 mm, readings) leaves joint
/// 4's DH α determined by the data to ~0.12°; a prior of 0.1° (a data
/// sheet's tolerance) on it is centred, as a second measurement would be,
/// on the truth plus N(0, 0.1²) drawn per trial. Over N = 400 trials the RMS
/// of the posterior's error must lie within [0.9, 1.1] of the RMS posterior
/// σ: for a right posterior the errors are N(0, σ²), the RMS of N of them
/// has relative standard deviation 1/√(2N) = 0.035, so the band is ±2.8
/// standard deviations (a right engine fails it with probability 0.5 %),
/// while a posterior that ignored the prior (σ 0.12° against the RMS error
/// 0.077°, measured: ratio 0.988 over 400 trials in 11 s) or double-counted
/// it would fall far outside.
#[test]
fn short_sweep_prior_posterior_sigma_matches_the_monte_carlo_error() {
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    let (trials, sigma_p) = (400u64, 0.1f64);
    let row = 3; // joint 4 (standard row)
    let (mut ss_err, mut ss_sd, mut ss_z, mut ss_data) = (0.0, 0.0, 0.0, 0.0);
    for trial in 0..trials {
        let s = simulate(
            &presets::industrial6(),
            &SimOptions {
                seed: 4000 + trial,
                readings: true,
                range_deg: 5.0,
                poses_per_sweep: 6,
                noise: Noise::Isotropic { sigma: 0.02 },
                ..Default::default()
            },
        );
        let mut robot = s.robot.clone();
        let nominal = robot.nominal.clone().unwrap();
        let base = crate::kin::Chain {
            joints: s
                .truth
                .chain_zero
                .joints
                .iter()
                .map(|j| crate::kin::Joint { kind: j.kind, line: j.line.transformed(&s.truth.tracker_from_base.inverse()) })
                .collect(),
        };
        let truth = crate::kin::dh_in_base(&base, &nominal, crate::tol::PARALLEL_AXES_DEG).unwrap().1.rows[row].alpha.to_degrees();
        let mut rng = ChaCha8Rng::seed_from_u64(77 + trial);
        let noise: f64 = rng.sample(rand_distr::StandardNormal);
        robot.priors = vec![PriorSpec {
            parameter: format!("joint {} dh alpha", row + 1),
            value: truth + sigma_p * noise,
            sigma: sigma_p,
            source: "test".into(),
        }];
        let opts = IdentifyOptions { method: Method::Chain, ..Default::default() };
        let cal = identify(&robot, &s.dataset, &opts).unwrap();
        let p = &cal.identifiability.as_ref().unwrap().priors[0];
        let err = p.posterior_value.unwrap() - truth;
        ss_err += err * err;
        ss_sd += p.posterior_sigma.unwrap() * p.posterior_sigma.unwrap();
        ss_z += (err / p.posterior_sigma.unwrap()).powi(2);
        // the data's own σ of it: 1/σ_d² = 1/σ_post² − 1/σ_p²
        ss_data += 1.0 / (1.0 / (p.posterior_sigma.unwrap() * p.posterior_sigma.unwrap()) - 1.0 / (sigma_p * sigma_p));
    }
    let n = trials as f64;
    let (rms_err, rms_sd, rms_z, rms_data) = ((ss_err / n).sqrt(), (ss_sd / n).sqrt(), (ss_z / n).sqrt(), (ss_data / n).sqrt());
    eprintln!(
        "short sweep, prior {sigma_p}° on joint 4's α: RMS error {rms_err:.5}°, RMS posterior σ {rms_sd:.5}° (ratio {:.3}), RMS z {rms_z:.3}, data-only σ {rms_data:.4}°",
        rms_err / rms_sd
    );
    assert!((0.9..=1.1).contains(&(rms_err / rms_sd)), "RMS error {rms_err} vs posterior σ {rms_sd}");
    // the prior mattered: the data alone are within a factor 3 of it, neither dominates
    assert!(rms_data > sigma_p / 3.0 && rms_data < 3.0 * sigma_p, "data σ {rms_data}");
}

// The σ floor (sigma_floor): why the two DH/axis toys compare their σ at the engine's σ̂ and
// σ̂ itself with the fixed point at 2e-11 (documentation only; the figures are the two tests'): with priors the
// posterior σ scale with the measurement rows' σ̂ (the covariance
// `(J_mᵀJ_m/σ̂² + P)⁻¹`), and σ̂² = RSS/(3N − p) cannot be formed closer
// than the residuals' rounding: each chain residual is a point ~1000 mm from
// the axes formed to ε·1000 mm ≈ 2e-13 mm, 1.2e-11 of σ̂ ≈ 0.018 mm, so over
// M ≈ 360 rows δRSS/RSS ≈ 2·1.2e-11/√M ≈ 1.3e-12 and δσ̂/σ̂ ≈ 6e-13.
// Measured: at the fixed point, successive refits' σ̂ (each one polished
// step) jitter by 3e-13…1.3e-12 relative (tol::PRIOR_SIGMA_REL at 1e-13
// never settles; it stays at 1e-12). The reference (QR of the column-scaled
// stacked rows, condition number 5.0-5.7) agrees with a Cholesky and an SVD
// of the same rows to 6e-15, so the rest is the engine's σ̂, at that floor
// times the priors' leverage on it.
