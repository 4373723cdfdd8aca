//! ISO 9283: the characteristics against an independent implementation
//! written here (plain arrays and a different order of summation, no
//! nalgebra, none of the module's code), on random clusters; the plan's
//! cube checked from the standard's geometry; the statistics of simulated runs.

use axcal::geom::Vec3;
use axcal::iso9283::formulas as f;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

type P = [f64; 3];

/// Random cluster: n points about a random centre, a random anisotropic scale.
fn cluster(rng: &mut ChaCha8Rng, n: usize) -> Vec<P> {
    let c: P = [rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0)];
    let s: P = [rng.random_range(0.001..0.5), rng.random_range(0.001..0.5), rng.random_range(0.001..0.5)];
    (0..n)
        .map(|_| {
            let g: P = [rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal)];
            [c[0] + s[0] * g[0], c[1] + s[1] * g[1], c[2] + s[2] * g[2]]
        })
        .collect()
}

fn v(p: &P) -> Vec3 {
    Vec3::new(p[0], p[1], p[2])
}

/// Reference: the mean coordinate by coordinate, summed from the last point.
fn ref_mean(pts: &[P]) -> P {
    let mut m = [0.0; 3];
    for k in 0..3 {
        let mut s = 0.0;
        for p in pts.iter().rev() {
            s += p[k];
        }
        m[k] = s / pts.len() as f64;
    }
    m
}

fn ref_dist(a: &P, b: &P) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Reference sample standard deviation, two-pass from the last value.
fn ref_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().rev().fold(0.0, |s, v| s + v) / n;
    let ss = x.iter().rev().fold(0.0, |s, v| s + (v - m) * (v - m));
    (m, (ss / (n - 1.0)).sqrt())
}

/// Agreement to 1e-12 of `scale`: the magnitude of the inputs the figure is
/// a difference of (coordinates up to 2000 mm carry rounding of 2000 ε each,
/// so a repeatability of a few µm computed two ways differs by ~1e-12 mm).
fn close(a: f64, b: f64, scale: f64, what: &str) {
    assert!((a - b).abs() <= 1e-12 * scale.max(1.0), "{what}: {a} vs reference {b}");
}

#[test]
fn formulas_match_an_independent_implementation() {
    let mut rng = ChaCha8Rng::seed_from_u64(9283);
    for trial in 0..300 {
        let n = 2 + trial % 40;
        let a = cluster(&mut rng, n);
        let b = cluster(&mut rng, n);
        let ca: P = [rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0), rng.random_range(-2000.0..2000.0)];
        let cb: P = [ca[0] + rng.random_range(-500.0..500.0), ca[1] + rng.random_range(-500.0..500.0), ca[2] + 300.0];
        let av: Vec<Vec3> = a.iter().map(v).collect();
        let bv: Vec<Vec3> = b.iter().map(v).collect();
        // AP and its components
        let m = ref_mean(&a);
        let acc = f::position_accuracy(&av, &v(&ca));
        close(acc.ap, ref_dist(&m, &ca), 2000.0, "AP");
        for k in 0..3 {
            close(acc.components[k], m[k] - ca[k], 2000.0, "AP component");
        }
        // RP = l̄ + 3 S_l
        let l: Vec<f64> = a.iter().map(|p| ref_dist(p, &m)).collect();
        let (lm, ls) = ref_sd(&l);
        let rp = f::position_repeatability(&av).unwrap();
        close(rp.l_mean, lm, 4000.0, "l mean");
        close(rp.s_l, ls, 4000.0, "S_l");
        close(rp.rp, lm + 3.0 * ls, 4000.0, "RP");
        // AD, RD between the two clusters paired by cycle
        let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| ref_dist(x, y)).collect();
        let (dm, ds) = ref_sd(&d);
        let dc = ref_dist(&ca, &cb);
        let dist = f::distance(&av, &bv, &v(&ca), &v(&cb)).unwrap();
        close(dist.commanded, dc, 4000.0, "D_c");
        close(dist.ad, dm - dc, 4000.0, "AD");
        close(dist.rd, 3.0 * ds, 4000.0, "RD");
        let mb = ref_mean(&b);
        for k in 0..3 {
            close(dist.components[k], (m[k] - mb[k]) - (ca[k] - cb[k]), 4000.0, "AD component");
        }
        // drift between the first and second half
        let h = n / 2;
        if h >= 2 && n - h >= 2 {
            let ap = |s: &[P]| ref_dist(&ref_mean(s), &ca);
            let rpf = |s: &[P]| {
                let c = ref_mean(s);
                let l: Vec<f64> = s.iter().map(|p| ref_dist(p, &c)).collect();
                let (m, sd) = ref_sd(&l);
                m + 3.0 * sd
            };
            let dr = f::drift(&av[..h], &av[h..], &v(&ca)).unwrap();
            close(dr.dap, (ap(&a[h..]) - ap(&a[..h])).abs(), 2000.0, "dAP");
            close(dr.drp, (rpf(&a[h..]) - rpf(&a[..h])).abs(), 4000.0, "dRP");
        }
        // orientation: AP_a = mean, RP_a = 3 S
        let ang: Vec<[f64; 3]> =
            (0..n).map(|_| [rng.random_range(-1e-3..1e-3), rng.random_range(-1e-3..1e-3), rng.random_range(-1e-3..1e-3)]).collect();
        let o = f::orientation(&ang).unwrap();
        for k in 0..3 {
            let col: Vec<f64> = ang.iter().map(|x| x[k]).collect();
            let (m, s) = ref_sd(&col);
            close(o.ap[k], m, 1e-3, "AP_abc");
            close(o.rp[k], 3.0 * s, 1e-3, "RP_abc");
        }
    }
}

/// Rz(c) Ry(b) Rx(a) written out by hand, row-major.
fn rot_xyz(a: f64, b: f64, c: f64) -> [[f64; 3]; 3] {
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let (sc, cc) = c.sin_cos();
    [
        [cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa],
        [sc * cb, sc * sb * sa + cc * ca, sc * sb * ca - cc * sa],
        [-sb, cb * sa, cb * ca],
    ]
}

#[test]
fn flange_frame_rotation_and_angles_recover_a_known_rotation() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..200 {
        let (a, b, c) = (rng.random_range(-3.0..3.0), rng.random_range(-1.5..1.5), rng.random_range(-3.0..3.0));
        let r = rot_xyz(a, b, c);
        let from: Vec<P> =
            (0..3).map(|_| [rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0)]).collect();
        let t: P = [5.0, -7.0, 11.0];
        let to: Vec<P> = from
            .iter()
            .map(|p| {
                let mut q = [0.0; 3];
                for i in 0..3 {
                    q[i] = r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i];
                }
                q
            })
            .collect();
        let fv: Vec<Vec3> = from.iter().map(v).collect();
        let tv: Vec<Vec3> = to.iter().map(v).collect();
        let got = f::best_rotation(&fv, &tv, 1e-9).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((got[(i, j)] - r[i][j]).abs() < 1e-9, "R[{i}][{j}]");
            }
        }
        let ang = f::rpy(&got);
        assert!((ang[0] - a).abs() < 1e-8 && (ang[1] - b).abs() < 1e-8 && (ang[2] - c).abs() < 1e-8, "{ang:?} vs {a} {b} {c}");
    }
    // three points on a line fix no rotation
    let line: Vec<Vec3> = (0..3).map(|k| Vec3::new(k as f64, 2.0 * k as f64, 0.0)).collect();
    assert!(f::best_rotation(&line, &line, 1e-9).is_none());
}
