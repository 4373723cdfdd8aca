//! The family-table walk: every family declared consistently with the
//! problems `refine` builds from it (blocks, slots and Jacobian columns
//! against central differences, names, degrees of freedom, values read back).

use super::test_cases::{drift_case, terms_case, truth};
use super::*;
use crate::calib::refine::inspect;
use crate::calib::terms::TermKind;
use crate::nlls::{check_columns, check_gradients, covariance, ColumnOptions, CovarianceOptions};
use crate::sim::{presets, simulate, Noise, SimOptions, Simulation};

/// Central differences at h = 1e-6 agree with a right Jacobian to ~1e-8
/// relative on these millimetre-scale residuals; a wrong column is O(1) off.
const JACOBIAN_REL_TOL: f64 = 1e-6;
/// `AxisLine::new` renormalises a direction: a round trip may move it by an ulp or two.
const ROUND_TRIP_ULPS: f64 = 4.0;

/// The cases the table must describe: each preset (the SCARA has a
/// prismatic joint) with and without readings, free poses, joint-angle
/// terms, and a target that one sweep never sees.
fn cases() -> Vec<(String, Simulation, Estimate)> {
    let mut out = Vec::new();
    for name in presets::NAMES {
        for readings in [false, true] {
            let robot = presets::by_name(name).unwrap();
            let opts = SimOptions { seed: 3, readings, poses_per_sweep: 5, noise: Noise::Isotropic { sigma: 0.02 }, ..Default::default() };
            let mut s = simulate(&robot, &opts);
            // target 1 unseen in the first sweep: no block for it in that scope
            for p in s.dataset.sweeps[0].poses.clone() {
                s.dataset.poses[p].points[1] = None;
            }
            let est = truth(&s);
            out.push((format!("{name} readings={readings}"), s, est));
        }
    }
    for (robot, terms) in [
        (presets::industrial6(), "2:scale+harmonic1,5:scale"),
        (presets::scara(), "3:scale,4:harmonic1"),
        (presets::industrial6(), "1:commanded,2:scale+commanded,6:commanded"),
    ] {
        out.push(terms_case(robot, terms, 4, 40));
    }
    out.push(drift_case(presets::ur_like(), "", 5, 40, 3, &[20.0]));
    out.push(drift_case(presets::scara(), "2:scale", 6, 30, 1, &[]));
    out.push(test_cases::curve_case(presets::industrial6(), "2:scale,3:harmonic1", &[1, 2], 0.3, 4, 40));
    out
}

/// Walks the family table against the problems `refine` builds from it:
/// a family declared inconsistently (a block size, a manifold, a
/// residual reading the wrong block or writing the wrong columns, a
/// missing coordinate name, a degree of freedom miscounted, values not
/// written back where they were taken) fails here.
#[test]
fn the_family_table_describes_the_problem() {
    let mut families_seen = [0usize; Family::COUNT];
    // per residual (chain, sweep): the families some residual's slots held
    let mut read = [[false; Family::COUNT]; 2];
    let reads = |r: Residual| match r {
        Residual::Chain => crate::calib::chain_cost::reads,
        Residual::Sweep => crate::calib::kernel::reads,
    };
    for (label, s, est) in &cases() {
        let (ds, robot) = (&s.dataset, &s.robot);
        let scopes = std::iter::once(Scope::Chain).chain((0..ds.sweeps.len()).map(Scope::Sweep));
        for scope in scopes {
            let at = format!("{label} {scope:?}");
            let (problem, table, cx, coords, dof) = inspect(ds, robot, est, scope);
            // every block is one table entry, as declared
            let mut owner = vec![None; problem.num_parameter_blocks()];
            let mut buf = Vec::new();
            for f in Family::ALL {
                assert_eq!(table.of(f).len(), f.instances(&cx).len(), "{at}: {f:?} instances");
                for i in f.instances(&cx) {
                    assert_eq!(table.get(f, i).is_some(), f.exists(&cx, i), "{at}: {f:?} {i} exists");
                    let Some(id) = table.get(f, i) else { continue };
                    families_seen[f.index()] += 1;
                    assert!(owner[id.0].replace((f, i)).is_none(), "{at}: block {id:?} twice");
                    let m = f.manifold(&cx, i);
                    assert_eq!(problem.manifold(id), m, "{at}: {f:?} {i} manifold");
                    assert_eq!(problem.params[id.0].eliminate, f.eliminated(), "{at}: {f:?} {i} eliminated");
                    buf.clear();
                    f.take(&cx, est, i, &mut buf);
                    assert_eq!(buf.len(), m.ambient_size(), "{at}: {f:?} {i} block size");
                    assert_eq!(problem.values(id), &buf[..], "{at}: {f:?} {i} values");
                }
            }
            assert!(owner.iter().all(Option::is_some), "{at}: a block outside the table");
            if let Scope::Sweep(0) = scope {
                assert!(!Family::Target.exists(&cx, 1), "{at}: the unseen target has a block");
            }
            // each residual's blocks: the families in table order, and
            // its Jacobian (so the columns its slots gave) against central differences
            let mut r = 0;
            let mut ids = Vec::new();
            for &p in cx.poses() {
                for t in (0..ds.targets.len()).filter(|&t| ds.poses[p].points[t].is_some()) {
                    let slots = table.for_point(&cx, p, t, &mut ids);
                    assert_eq!(problem.residual_params(r), &ids[..], "{at}: residual {r}'s blocks");
                    let fam: Vec<usize> = ids.iter().map(|id| owner[id.0].unwrap().0.index()).collect();
                    assert!(fam.windows(2).all(|w| w[0] <= w[1]), "{at}: residual {r}'s blocks out of table order");
                    for f in Family::ALL {
                        assert_eq!(fam.iter().filter(|&&k| k == f.index()).count(), slots.blocks(f), "{at}: {f:?} slots");
                        if slots.blocks(f) > 0 {
                            // the cost function says it reads what its slots hold
                            assert!(reads(cx.residual)(f), "{at}: the {:?} residual holds {f:?} blocks it does not read", cx.residual);
                            read[(cx.residual == Residual::Sweep) as usize][f.index()] = true;
                        }
                        let before: usize = ids[..slots.block(f)].iter().map(|id| problem.manifold(*id).tangent_size()).sum();
                        assert_eq!(slots.col(f), before, "{at}: {f:?} columns");
                    }
                    r += 1;
                }
            }
            assert_eq!(r, problem.num_residual_blocks(), "{at}: residual count");
            for c in check_gradients(&problem, 1e-6) {
                assert!(c.max_rel_error < JACOBIAN_REL_TOL, "{at}: {c:?} (block of {:?})", owner[c.param.0]);
            }
            // and column by column: a family's small columns (an (I − R) b at
            // a small turn) hide from the block-scale check above
            for c in check_columns(&problem, &ColumnOptions::default()) {
                assert!(c.passed(), "{at}: {c:?}");
            }
            // the degrees of freedom the outlier tests use: nlls' own count
            let (m, p) = (3.0 * r as f64, problem.num_free_parameters());
            assert_eq!(parameter_count(&cx), p, "{at}: parameter count");
            assert_eq!(dof, if m > p as f64 { (m / (m - p as f64)).sqrt() } else { 1.0 }, "{at}: dof factor");
            // a name for every coordinate of the covariance, each of its block's family
            let cov = covariance(&problem, &CovarianceOptions { sigma2: Some(1.0), singular_values: false, ..Default::default() }).unwrap();
            assert_eq!(coords.len(), cov.matrix.nrows(), "{at}: names vs covariance size");
            for (id, off, size) in &cov.blocks {
                let (f, i) = owner[id.0].unwrap();
                assert_eq!(*size, f.manifold(&cx, i).tangent_size(), "{at}: {f:?} {i} tangent size");
                assert!(coords[*off..off + size].iter().all(|c| c.family() == f), "{at}: {f:?} {i} names {:?}", &coords[*off..off + size]);
                assert!(table.sigma(&cov, robot, est, f, i, &Vec3::zeros()).is_some(), "{at}: {f:?} {i} σ");
            }
            // values written back where they were taken from
            let mut scrambled = est.clone();
            for f in Family::ALL {
                for i in f.instances(&cx).filter(|&i| f.exists(&cx, i)) {
                    buf.clear();
                    f.take(&cx, est, i, &mut buf);
                    buf.iter_mut().enumerate().for_each(|(k, v)| *v = 0.3 + k as f64);
                    f.put(&cx, &mut scrambled, i, &buf);
                }
            }
            table.read_back(&problem, &cx, &mut scrambled);
            for f in Family::ALL {
                for i in f.instances(&cx).filter(|&i| f.exists(&cx, i)) {
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    f.take(&cx, est, i, &mut a);
                    f.take(&cx, &scrambled, i, &mut b);
                    let same = a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= ROUND_TRIP_ULPS * f64::EPSILON * x.abs().max(1.0));
                    assert!(a.len() == b.len() && same, "{at}: {f:?} {i} read back: {a:?} vs {b:?}");
                }
            }
        }
    }
    // every family was exercised
    assert!(families_seen.iter().all(|&n| n > 0), "{families_seen:?}");
    // and each residual reads only families some case gives it
    for (k, r) in [Residual::Chain, Residual::Sweep].into_iter().enumerate() {
        for f in Family::ALL {
            assert!(!reads(r)(f) || read[k][f.index()], "the {r:?} residual says it reads {f:?}, which no case gave it");
        }
    }
}

/// The names are the result file's (and the blocks those the messages use).
#[test]
fn names_and_blocks() {
    let c = Coord::AxisAcross { joint: 2, k: 1 };
    assert_eq!(c.to_string(), "axis 3 position (across 2)");
    assert_eq!(c.block().to_string(), "axis 3");
    assert_eq!(c.block().hint(), " (does joint 3 move in these data?)");
    let t = Coord::Target { name: "S 1".into(), c: 2 };
    assert_eq!(t.to_string(), "target S 1 z");
    assert_eq!(t.block(), Block::Target("S 1".into()));
    assert_eq!(Coord::AxisTilt { joint: 0, k: 0 }.to_string(), "axis 1 direction (tilt 1)");
    let h = Coord::Term { joint: 1, kind: TermKind::Harmonic1, part: Some(1) };
    assert_eq!(h.to_string(), format!("joint 2 {} (cos)", TermKind::Harmonic1.describe()));
    assert_eq!(h.block().hint(), "");
    assert_eq!(h.family(), Family::Terms);
}
