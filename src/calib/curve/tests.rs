//! Tests of [`super`]: the basis against Cox–de Boor, the penalty rows,
//! the spec's parsing (moved from curve.rs, unchanged).
use super::*;

/// de Boor's recursion (Cox–de Boor), written out here independently of
/// [`Curve::basis`]: B_{i,0} = 1 on [u_i, u_{i+1}), B_{i,p} =
/// (x−u_i)/(u_{i+p}−u_i) B_{i,p−1} + (u_{i+p+1}−x)/(u_{i+p+1}−u_{i+1}) B_{i+1,p−1}.
fn cox_de_boor(knots: &[f64], i: usize, p: usize, x: f64) -> f64 {
    if p == 0 {
        return if knots[i] <= x && x < knots[i + 1] { 1.0 } else { 0.0 };
    }
    let a = (x - knots[i]) / (knots[i + p] - knots[i]) * cox_de_boor(knots, i, p - 1, x);
    let b = (knots[i + p + 1] - x) / (knots[i + p + 1] - knots[i + 1]) * cox_de_boor(knots, i + 1, p - 1, x);
    a + b
}

/// Every basis value against de Boor on the extended uniform knot vector
/// (non-periodic: `lo + (j − 3) h`; periodic: coefficient k's function
/// summed over its periodic images), at random readings, and a reading
/// outside the range refused.
#[test]
fn basis_matches_de_boor() {
    let c = Curve::new(1, -1.3, 2.1, 0.3f64, true, 1.0, false);
    let h = c.h();
    let n = c.count();
    let knots: Vec<f64> = (0..n + 4).map(|j| c.lo + (j as f64 - 3.0) * h).collect();
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..200 {
        let x = c.lo + rnd() * (c.hi - c.lo) * 0.999_999;
        let b = c.basis(x).unwrap();
        for k in 0..n {
            let got: f64 = b.iter().filter(|(i, _)| *i == k).map(|(_, w)| w).sum();
            let want = cox_de_boor(&knots, k, 3, x);
            assert!((got - want).abs() < 1e-12, "x {x} coefficient {k}: {got} vs de Boor {want}");
        }
    }
    assert!(c.basis(c.lo - 1e-6).is_none() && c.basis(c.hi + 1e-6).is_none());
    assert!(c.basis(c.hi).is_some() && c.basis(c.lo).is_some());
    // periodic: 24 spans over a full turn
    let p = Curve::new(0, -3.2, 3.2, 15f64.to_radians(), true, 1.0, false);
    assert!(p.periodic && p.count() == 24);
    let h = p.h();
    let n = p.count();
    let knots: Vec<f64> = (0..2 * n + 8).map(|j| p.lo + (j as f64 - 3.0) * h).collect();
    for _ in 0..200 {
        let x = -10.0 + 20.0 * rnd();
        let u = p.lo + (x - p.lo).rem_euclid(TAU);
        let b = p.basis(x).unwrap();
        for k in 0..n {
            let got: f64 = b.iter().filter(|(i, _)| *i == k).map(|(_, w)| w).sum();
            // images of coefficient k on the extended knots: B_k and B_{k+n}(u) = B_k(u − 2π)
            let want = cox_de_boor(&knots, k, 3, u) + cox_de_boor(&knots, k + n, 3, u);
            assert!((got - want).abs() < 1e-12, "periodic x {x} coefficient {k}: {got} vs {want}");
        }
    }
}

/// The shape removes exactly the constant (and with `hold_linear` the
/// line) over the knots: a spline that is a line has zero shape.
#[test]
fn shape_removes_what_the_geometry_carries() {
    for lin in [false, true] {
        let curve = Curve::new(0, 0.0, 2.0, 0.25, true, 1.0, lin);
        // coefficients of a + b x are a + b × Greville abscissa (lo + (k − 1) h)
        let (a, b) = (0.3, if lin { -0.7 } else { 0.0 });
        let c: Vec<f64> = (0..curve.count()).map(|k| a + b * (curve.lo + (k as f64 - 1.0) * curve.h())).collect();
        let f = FittedCurve { curve: curve.clone(), coefficients: c, covariance: None };
        for r in f.table() {
            assert!((r.correction - (a + b * r.q)).abs() < 1e-12);
            assert!(r.shape.abs() < 1e-12, "{r:?}");
        }
    }
}

#[test]
fn spec_syntax() {
    let mut s = CurveSpec::default();
    s.add(1, "", false).unwrap();
    s.add(2, ":2deg", false).unwrap();
    s.add(0, ":2:30arcsec", false).unwrap();
    assert_eq!(s.joints[0], (0, Some(2f64.to_radians()), Some(30f64.to_radians() / 3600.0)));
    assert_eq!(s.joints[1], (1, None, None));
    assert!(s.add(0, ":0.01deg", false).is_err());
    assert!(s.add(0, ":x", false).is_err());
    assert!(s.add(0, ":2:2:2", false).is_err());
    assert!(s.needs_choice());
}
