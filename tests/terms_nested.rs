//! Honest selection (issue #21 item 1): `--terms auto`'s nested
//! cross-validation estimate and its keep-the-geometry rule, over many
//! small simulated datasets, against the held-out error measured on
//! independent validation poses of the same simulated robot (the truth
//! the estimate promises; never the engine compared with itself).
mod common;
use axcal::calib::terms_auto::AutoOptions;
use axcal::calib::{identify, verify, Calibration, IdentifyOptions, Robot, TermKind, TermSet};
use axcal::formats::result_file;
use axcal::sim::{simulate, Noise, SimOptions};
use common::terms::{six, truth_terms};
use rayon::prelude::*;

/// The validation poses whose every reading lies inside the calibration
/// poses' range keep their points (both models are scored on the same
/// ones): a curve table is never extrapolated, verify refuses a row
/// beyond its range.
fn inside_ranges(cal: &axcal::calib::Dataset, val: &axcal::calib::Dataset) -> axcal::calib::Dataset {
    let n = cal.poses.iter().find_map(|p| p.q.as_ref()).map_or(0, Vec::len);
    let ranges = axcal::calib::curve_fit::ranges(cal, n);
    let mut inside = val.clone();
    for p in inside.poses.iter_mut() {
        let q = p.q.clone().unwrap();
        if !q.iter().zip(&ranges).all(|(v, r)| (r.0..=r.1).contains(v)) {
            p.points.iter_mut().for_each(|x| *x = None);
        }
    }
    inside
}

/// One trial: (auto's true held-out mean, geometric's, auto's nested estimate, auto kept the geometry).
fn trial(robot: &Robot, set: &TermSet, c: &[f64], seed: u64, poses: usize, targets: usize) -> (f64, f64, f64, bool) {
    let s = simulate(
        robot,
        &SimOptions {
            seed,
            noise: Noise::Isotropic { sigma: 0.01 },
            readings: true,
            free_poses: poses,
            targets,
            // the true held-out error: many fresh poses of the same robot, measured with the same noise
            validation_poses: 300,
            terms: (!set.is_empty()).then(|| (set.clone(), c.to_vec())),
            ..Default::default()
        },
    );
    let inside = inside_ranges(&s.dataset, &s.validation);
    let held_out = |cal: &Calibration| {
        let file = result_file(cal, s.robot.length_unit, 0.5, false).unwrap();
        verify(&file.model_for(&s.robot).unwrap(), None, &inside).unwrap().after.mean
    };
    let auto = identify(&s.robot, &s.dataset, &IdentifyOptions { auto_terms: Some(AutoOptions::default()), ..Default::default() }).unwrap();
    let geo = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
    let t = auto.terms.as_ref().expect("auto records its selection");
    let nested = t.selection.as_ref().and_then(|s| s.nested.clone()).expect("nested CV ran");
    // kept: no term, no table, no drift (a model of tables alone has an empty term set)
    let kept = t.set.is_empty() && auto.curves.is_none() && auto.drift.is_none();
    assert_eq!(kept, nested.kept_geometric || t.selection.as_ref().unwrap().path.len() == 1, "seed {seed}");
    let estimate = nested.expected().0;
    (held_out(&auto), held_out(&geo), estimate, kept)
}

/// 100 datasets without true terms (6R arm with a mass table, 40 poses,
/// 2 targets, 0.01 mm), 60 small ones like the FANUC-type arm's (36
/// poses, 3 targets, no true terms: every candidate, the curve tables
/// included, has the most room to fit noise there) and 50 with terms (joint 2 harmonic1, joint 3
/// gravity, joint 5 direction: tests/terms_sim.rs' case, 100 poses, 3
/// targets, where the selection finds the true set in ≥ 90 %):
///
/// - without terms the geometric model is kept in ≥ 95 % of the trials. A
///   rule that keeps it with probability 0.98 per trial fails this with
///   probability P(Bin(100, 0.02) ≥ 6) ≈ 1.5 % (P(Bin(60, 0.02) ≥ 4) ≈ 3 %),
///   one at 0.90 passes with P(Bin(100, 0.1) ≤ 5) ≈ 6 % (P(Bin(60, 0.1) ≤ 3) ≈ 6 %);
/// - auto's true held-out error exceeds the geometric model's by more than
///   2 % in at most 5 % of all trials.
///
/// The true held-out error is measured on 300 fresh poses, those inside
/// the calibration poses' reading ranges ([`inside_ranges`]).
///
/// - the nested-CV estimate is within ±15 % of the true held-out error on
///   average (the mean of estimate/true over each case). Its spread per
///   trial is that of a 40-pose sample: the mean over ≥ 50 trials has a
///   standard error of a few per cent, so ±15 % is a bias bound.
#[test]
fn nested_cv_is_honest_and_auto_never_loses_to_geometry() {
    let robot = six();
    let mut all = Vec::new();
    for (kinds, trials, base, poses, targets) in [
        (vec![], 100u64, 31_000u64, 40, 2),
        (vec![], 60, 33_000, 36, 3),
        (vec![TermKind::Harmonic1, TermKind::Gravity, TermKind::Direction], 50, 32_000, 100, 3),
    ] {
        let (set, c) = truth_terms(&robot, &kinds);
        let res: Vec<(f64, f64, f64, bool)> =
            (0..trials).into_par_iter().map(|k| trial(&robot, &set, &c, base + k, poses, targets)).collect();
        let kept = res.iter().filter(|r| r.3).count();
        let ratio = res.iter().map(|r| r.2 / r.0).sum::<f64>() / res.len() as f64;
        let worse = res.iter().filter(|r| r.0 > 1.02 * r.1).count();
        let mean = |f: fn(&(f64, f64, f64, bool)) -> f64| res.iter().map(f).sum::<f64>() / res.len() as f64;
        println!(
            "truth {} ({poses} poses, {targets} targets): geometric kept {kept}/{trials}; estimate/true {ratio:.3}; auto worse than geometric by > 2 % in {worse}; mean true auto {:.4} geometric {:.4} estimate {:.4} mm",
            set.describe(),
            mean(|r| r.0),
            mean(|r| r.1),
            mean(|r| r.2)
        );
        if set.is_empty() {
            assert!(kept as f64 >= 0.95 * trials as f64, "no true terms ({poses} poses): the geometric model kept in only {kept}/{trials}");
        } else {
            // the full-data selection finds them in ≥ 90 % (tests/terms_sim.rs): the nested check must not throw them away
            assert!(kept <= trials as usize / 10, "true terms the selection finds: geometric kept in {kept}/{trials}");
        }
        assert!(
            (0.85..=1.15).contains(&ratio),
            "truth {}: nested-CV estimate / true held-out error = {ratio:.3} on average",
            set.describe()
        );
        all.extend(res);
    }
    let worse = all.iter().filter(|r| r.0 > 1.02 * r.1).count();
    assert!(worse as f64 <= 0.05 * all.len() as f64, "auto worse than geometric by > 2 % in {worse}/{}", all.len());
}

/// Issue #21 item 5, the families together (a UR-like arm, one target, as
/// the UR10 data): per-joint tables on joints 2 and 3 (60″ and 40″, periods
/// 20° and 30°, `simulate --inject J:curve=A,P`), a tracker drift (a cubic
/// warm-up of 0.1 mm and 30 µrad over the run) and 20″ of reading noise
/// with the commanded angles beside the readings (the pose follows the
/// command), 0.01 mm measurement noise. `--terms auto --drift auto` must
/// find the curves on joints 2 and 3, the drift and the commanded blends,
/// and its nested-CV estimate must lie within ±20 % of the error measured
/// on fresh poses (their own times, readings and commands). The issue's
/// "within 10 % of the model an expert would fit knowing the families"
/// (the two tables with their spacing and penalty chosen by GCV, one drift
/// interval: the cubic exactly, and for the reading noise either the blends
/// on every joint or the latent angles between reading and command, the
/// better of the two held out) is asserted too (seed 41: auto 19 % above
/// the blends' expert before it weighed the latent angles; now the expert
/// with latent angles and the one with blends both 0.0165 mm, auto 0.0168,
/// 1.9 % above: the latent expert buys nothing over the blends at 400
/// poses, so the earlier figure was not flattered by it). One
/// seed (the validation mean over 200 poses has a relative standard error
/// near 1 %, so the bounds hold per trial). The fresh poses are scored where
/// every joint's reading lies inside the calibration poses' range: a
/// table is never extrapolated (verify refuses such a row), so the few
/// poses beyond it lose their points here.
#[test]
fn auto_finds_tables_drift_and_commanded_blends() {
    use axcal::calib::drift::DriftOptions;
    use axcal::sim::{presets, DriftShape, SimCurve, SimDrift};
    let arcsec = std::f64::consts::PI / (180.0 * 3600.0);
    {
        let seed = 41u64;
        let robot = presets::ur_like();
        let s = simulate(
            &robot,
            &SimOptions {
                seed,
                noise: Noise::Isotropic { sigma: 0.01 },
                readings: true,
                free_poses: 400,
                targets: 1,
                validation_poses: 200,
                reading_noise: 20.0 * arcsec,
                curves: vec![
                    SimCurve { joint: 1, amplitude: 60.0 * arcsec, period: 20f64.to_radians(), phase: 0.3 },
                    SimCurve { joint: 2, amplitude: 40.0 * arcsec, period: 30f64.to_radians(), phase: 1.1 },
                ],
                drift: Some(SimDrift {
                    centre: axcal::geom::Vec3::zeros(),
                    warmup: [0.06, -0.05, 0.06, 20e-6, -10e-6, 20e-6],
                    shape: DriftShape::Cubic,
                    steps: vec![],
                }),
                ..Default::default()
            },
        );
        let inside = inside_ranges(&s.dataset, &s.validation);
        assert!(inside.point_count() >= 150, "most fresh poses lie inside the calibrated ranges");
        let held_out = |cal: &Calibration| {
            let file = result_file(cal, s.robot.length_unit, 0.5, false).unwrap();
            verify(&file.model_for(&s.robot).unwrap(), None, &inside).unwrap().after.mean
        };
        let drift = |intervals: Option<usize>| Some(DriftOptions { intervals, ..Default::default() });
        let auto_opts = IdentifyOptions { auto_terms: Some(AutoOptions::default()), drift: drift(None), ..Default::default() };
        let auto = identify(&s.robot, &s.dataset, &auto_opts).unwrap();
        // the expert knows the families: the tables and one drift interval, and for the reading
        // noise with commands beside the readings either the blends or the latent angles (the
        // better of the two, as one fitting by hand would keep)
        let expert_with = |terms: &str, latent: bool| {
            let mut o = IdentifyOptions { drift: drift(Some(1)), latent, ..Default::default() };
            o.set_terms(&s.robot, Some(terms), 5, 1).unwrap();
            identify(&s.robot, &s.dataset, &o).unwrap()
        };
        let (e_blend, e_latent) =
            (held_out(&expert_with("commanded,2:curve,3:curve", false)), held_out(&expert_with("2:curve,3:curve", true)));
        let geo = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
        let (a, e, g) = (held_out(&auto), e_blend.min(e_latent), held_out(&geo));
        println!("seed {seed}: the expert's blends {e_blend:.4} mm, its latent angles {e_latent:.4} mm");
        let t = auto.terms.as_ref().unwrap();
        let nested = t.selection.as_ref().and_then(|s| s.nested.clone()).unwrap();
        let curves: Vec<usize> = auto.curves.as_ref().map_or(vec![], |c| c.tables.iter().map(|x| x.curve.joint + 1).collect());
        let blends = (0..6).filter(|&j| t.set.of(j).contains(&TermKind::Commanded)).count();
        println!(
            "seed {seed}: auto {} (curves on {curves:?}, drift {}) held-out {a:.4} mm, expert {e:.4}, geometric {g:.4}; nested estimate {:.4} ± {:.4}",
            t.set.describe(),
            auto.drift.is_some(),
            nested.auto_mean,
            nested.auto_se
        );
        assert!(!nested.kept_geometric, "seed {seed}: the gain is large and real");
        assert!(curves.contains(&2) && curves.contains(&3), "seed {seed}: the tables on joints 2 and 3 are found: {curves:?}");
        assert!(auto.drift.is_some(), "seed {seed}: the drift is found");
        // the latent angles (weighed by the nested CV where blends are chosen) replace the blends when kept
        assert!(blends >= 4 || nested.latent_chosen(), "seed {seed}: the commanded blends are found on {blends} joints");
        // within 10 % of the expert's model (issue #21's clause). Measured on seed 41: auto
        // 0.0197 mm vs the expert's 0.0165 before auto weighed the latent angles (19 % above),
        // 0.0168 with them; the expert's latent angles 0.0165 as its blends (1.9 % above; the
        // noise floor is 0.016).
        println!("seed {seed}: auto / expert = {:.3} (the issue asks ≤ 1.10)", a / e);
        assert!(a <= 1.10 * e, "seed {seed}: auto {a:.4} mm more than 10 % above the expert's {e:.4}");
        // the figure of the model returned (the latent model's when kept)
        let expected = nested.expected().0;
        println!("seed {seed}: latent {:?}", nested.latent);
        assert!((expected / a - 1.0).abs() <= 0.20, "seed {seed}: nested estimate {expected:.4} vs measured {a:.4}");
    }
}
