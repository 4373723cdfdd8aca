//! `identify --method chain` (docs/theory.md): the whole chain fitted at
//! once, seeded by the circle fits ([`super::methods`]) when every joint has
//! a sweep, else by the registered nominal model; the checks around that
//! fit (fixed parameters against the data, parameters held at nominal,
//! the home pose) and the assembly of its [`Calibration`].

use super::methods::{centroid, finish_residuals, identify_circle, sense_check};
use super::params::{Family, Sigma};
use super::refine::{refine, Estimate, RefineOptions, Refined, Scope};
use super::register::register_nominal;
use super::uncertainty::{dh_std, identifiability, relocate};
use super::SolverStage;
use super::{Calibration, Dataset, IdentifyOptions, Method, Robot};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::kin::{Chain, Joint, JointKind};
use crate::nlls;

/// Fewest poses per knot interval `identify --drift N` takes (per segment):
/// each interval adds six coefficients, and a cubic piece fitted to fewer
/// poses follows their noise (`--drift auto` asks for 20,
/// drift::MIN_POSES_PER_INTERVAL).
pub const MIN_POSES_PER_GIVEN_INTERVAL: usize = 4;

/// `identify --method chain`: the whole chain at once, seeded by the circle
/// fits when every joint has a sweep, else by the registered nominal model.
pub fn identify_chain(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions) -> Result<Calibration> {
    identify_chain_seeded(robot, ds, opts, false)
}

/// [`identify_chain`]; `robust_seed`: with every joint swept, seed from
/// robust circle fits (`--method circle`'s own, outliers dropped in rounds)
/// instead of least-squares ones. A gross error in one point (a coordinate
/// metres off) pulls a least-squares circle away, and the chain started
/// there ends reversed or rejects most of the sweep; calib::identify refits
/// from a robust seed then (the least-squares seed stays the default: it
/// costs one solve a sweep).
pub fn identify_chain_seeded(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions, robust_seed: bool) -> Result<Calibration> {
    // --terms auto weighs a drift by default where the file has a time or order column
    let defaulted = super::terms_auto::with_default_drift(opts, ds);
    let opts = defaulted.as_ref().unwrap_or(opts);
    let n = robot.joints.len();
    let all_swept = (1..=n).all(|j| ds.sweeps_of(j).next().is_some());
    let mut nominal_rms = None;
    let mut registration = None;
    let mut warnings = Vec::new();
    // Every nonlinear solve, in order: the seed's (circle fits or the
    // nominal registration), --terms auto's geometric fit, the chain's.
    let mut stages: Vec<SolverStage> = Vec::new();
    let (mut seed, reference_q) = if all_swept {
        // The circles only seed the chain, which has its own robust stage:
        // least squares, no rounds, no covariance, and converged only to
        // 1e-4 of the cost (the chain converges from there to its own
        // tolerance; a seed needs to be in the basin, not at the minimum).
        let solver = nlls::Options { function_tolerance: crate::tol::CIRCLE_SEED_FTOL, ..opts.refine.solver.clone() };
        let seed_opts = if robust_seed {
            IdentifyOptions { refine: RefineOptions { covariance: false, ..opts.refine.clone() }, ..opts.clone() }
        } else {
            IdentifyOptions {
                refine: RefineOptions { robust: false, max_rounds: 1, covariance: false, solver, ..opts.refine.clone() },
                ..opts.clone()
            }
        };
        let c = identify_circle(robot, ds, &seed_opts)?;
        stages.extend(c.solver.iter().map(|st| SolverStage { stage: format!("chain seed: {}", st.stage), ..st.clone() }));
        let est = Estimate {
            lines: c.chain.joints.iter().map(|j| j.line).collect(),
            targets: c.targets.iter().map(|t| t.1).collect(),
            thetas: c.joint_values.into_iter().map(|v| v.1).collect(),
            ..Default::default()
        };
        (est, c.reference_q)
    } else {
        if !ds.has_readings {
            return Err(Error::Unidentifiable("without joint readings every joint needs a sweep".into()));
        }
        let reg = register_nominal(robot, ds)?;
        stages.extend(reg.solver.iter().map(|st| SolverStage { stage: format!("chain seed: {}", st.stage), ..st.clone() }));
        nominal_rms = Some(reg.rms);
        warnings.push(format!("seeded from the nominal model registered to the tracker (RMS {:.3} mm before calibration)", reg.rms));
        let seed = reg.seed(ds);
        // the same registration the result keeps for verify (at the readings)
        registration = Some(reg);
        (seed, vec![0.0; n])
    };
    if robot.fix.iter().any(|f| f.from == super::HoldFrom::Nominal) {
        hold_at_nominal(robot, ds, registration.as_ref(), &mut seed)?;
    }
    // A circle seed is already a least-squares fit; the nominal one is not.
    // (variance components only in the final fit: every fit before it seeds or chooses)
    let ropts = RefineOptions {
        seed_least_squares: !all_swept,
        covariance: opts.refine.covariance && opts.full_outputs,
        variance: None,
        ..opts.refine.clone()
    };
    let wants_terms = opts.auto_terms.is_some() || opts.terms.as_ref().is_some_and(|t| !t.is_empty()) || !opts.curves.is_empty();
    if wants_terms && !ds.has_readings {
        return Err(Error::Options(
            "--terms needs joint readings (q1..qN): without them each pose's joint value is free and no term of it can be identified; use --terms none"
                .into(),
        ));
    }
    let mut selection = None;
    let mut set = opts.terms.clone().filter(|t| !t.is_empty());
    // what --terms auto chose, curves and drift included
    let mut auto_model: Option<super::terms_auto::AutoModel> = None;
    let mut detected = Vec::new();
    // --terms auto chose the latent angles (the nested CV's outer folds)
    let mut auto_latent = false;
    // the latent model's σs fitted on all the data by --terms auto (the final fit's rounds start there)
    let mut latent_start: Option<std::sync::Arc<super::latent::LatentFit>> = None;
    if let Some(auto) = &opts.auto_terms {
        let c = super::chain_auto::choose(robot, ds, opts, auto, &seed, &ropts, &mut stages, &mut warnings)?;
        seed = c.seed;
        set = c.set;
        selection = Some(c.selection);
        auto_model = Some(c.model);
        detected = c.detected;
        auto_latent = c.latent;
        latent_start = c.latent_start;
    }
    if let (Some(set), None) = (&set, &auto_model) {
        let raw = super::terms_auto::term_fit(robot, ds, set, &seed.thetas);
        // a φ that vanishes on every pose (gravity about a vertical axis) has no column: name it instead of a singular fit
        for (i, (j, kind, _)) in super::terms::layout(set).into_iter().enumerate() {
            if raw.phi.iter().all(|row| row.get(i).is_none_or(|(_, f)| f.abs() <= crate::tol::TERM_PHI_ZERO)) {
                return Err(Error::Options(format!(
                    "--terms: joint {}'s {} ({}) is zero on every pose (for gravity: an axis along gravity), so the data cannot identify it: leave it out",
                    j + 1,
                    kind.describe(),
                    kind.name()
                )));
            }
        }
        seed.terms = Some(std::sync::Arc::new(raw.normalised()));
        seed.coefficients = vec![0.0; set.coefficient_count()];
    }
    let mut drift_choice: Option<(String, Vec<super::drift::CvRow>)> = None;
    if let Some(k) = opts.drift_stiffness {
        // a σ like any other (mm internally): 1e-300 once reached the LM as a zero held direction
        if !(k.is_finite() && (crate::limits::MIN_SIGMA_MM..=crate::limits::MAX_LENGTH_MM).contains(&k)) {
            return Err(Error::Options(format!(
                "--drift-stiffness {}: give the σ of a second difference, within [{}, {}] mm (length unit)",
                crate::limits::show(k),
                crate::limits::show(crate::limits::MIN_SIGMA_MM),
                crate::limits::show(crate::limits::MAX_LENGTH_MM)
            )));
        }
        if opts.drift.as_ref().is_none_or(|d| d.intervals.is_none()) || auto_model.is_some() {
            return Err(Error::Options(
                "--drift-stiffness needs --drift N (given intervals) and named terms: --drift auto chooses its own stiffness by cross-validation".into(),
            ));
        }
    }
    if let (Some(d), Some(m)) = (&opts.drift, &auto_model) {
        if m.drift.is_some() {
            drift_choice = Some((if d.intervals.is_some() { "given" } else { "cross-validated" }.into(), vec![]));
        }
    } else if let Some(d) = &opts.drift {
        let mut d = d.clone();
        if !ds.has_readings {
            return Err(Error::Options("--drift needs joint readings (q1..qN): without them each pose's joint value is free".into()));
        }
        let folds = 5;
        let mut base_outliers = Vec::new();
        let mut stiffness: Option<f64>;
        let mut intervals = match d.intervals {
            Some(l) => {
                // a knot interval per few poses: the spline follows the
                // noise, and its coefficients outgrow the data (255
                // intervals on 120 poses ran for minutes, 320 MB)
                let segments = super::drift::fit_for(ds, &d, 1).basis.segments.len().max(1);
                let most = ds.poses.len() / (MIN_POSES_PER_GIVEN_INTERVAL * segments);
                if l > most {
                    return Err(Error::Options(format!(
                        "--drift: too few poses for {l} knot intervals: the run has {} poses in {segments} segment(s), at most {most} intervals per segment ({MIN_POSES_PER_GIVEN_INTERVAL} poses each; a spline piece on fewer follows the noise)",
                        ds.poses.len()
                    )));
                }
                drift_choice = Some(("given".into(), vec![]));
                stiffness = opts.drift_stiffness;
                l
            }
            None => {
                // the fit without drift first: the candidates start there, and its outliers are not scored
                let base = refine(ds, robot, &seed, Scope::Chain, &RefineOptions { covariance: false, ..ropts.clone() })?;
                let (l, k, cv) = super::drift::choose_intervals(ds, robot, &base.estimate, &base.outliers, &d, &ropts, (folds, 1))?;
                stiffness = k;
                seed = base.estimate;
                base_outliers = base.outliers;
                drift_choice = Some(("cross-validated".into(), cv));
                l
            }
        };
        if opts.drift_detect {
            // steps scanned with the smooth drift chosen so far, then the intervals chosen again with them
            detected = super::drift::detect_breaks(ds, robot, &seed, &d, &ropts, intervals.max(1))?;
            d.breaks.extend(detected.iter().map(|b| b.time));
            d.breaks.sort_by(f64::total_cmp);
            if !detected.is_empty() {
                if d.intervals.is_none() {
                    let (l, k, cv) = super::drift::choose_intervals(ds, robot, &seed, &base_outliers, &d, &ropts, (folds, 1))?;
                    drift_choice = Some(("cross-validated".into(), cv));
                    (intervals, stiffness) = if l == 0 { (1, None) } else { (l, k) };
                }
                break_warnings(&detected, &mut warnings);
            }
        }
        seed = super::drift::with_drift_stiffness(&seed, ds, &d, intervals, stiffness);
        if intervals == 0 {
            warnings.push("--drift auto: cross-validation kept the model without drift (no candidate predicted held-out poses better by more than its standard error)".into());
        }
    }
    let mut curve_choice = Vec::new();
    if !opts.curves.is_empty() {
        let (s, rows) = super::curve_fit::seed_curves(robot, ds, &seed, &opts.curves, set.as_ref(), &ropts)?;
        seed = s;
        curve_choice = rows;
    }
    check_fixes(robot, ds, &seed)?;
    if opts.latent || auto_latent {
        seed = super::latent::with_latent(robot, ds, seed, opts.refine.variance.as_ref(), &mut warnings)?;
        super::terms_nested::warm_sigmas(&mut seed, latent_start.as_deref());
    }
    let r = super::refine::refine_owned(
        ds,
        robot,
        seed,
        Scope::Chain,
        &RefineOptions { variance: opts.refine.variance.clone(), ..ropts.clone() },
    )?;
    let est = &r.estimate;
    if !ds.has_readings {
        // The sign check (issue #25 item 11): without readings each pose's
        // value is free and the chain could end on a reversed axis; turning
        // it would leave its covariance and DH σ behind, so it is refused.
        let mut outl = r.outliers.clone();
        outl.sort_unstable();
        for (si, sw) in ds.sweeps.iter().enumerate() {
            let j = sw.joint - 1;
            let (mut line, mut values): (_, Vec<f64>) = (est.lines[j], sw.poses.iter().map(|&p| est.thetas[p][j]).collect());
            if let Some(note) = sense_check(ds, si, robot.joints[j], (&mut line, &mut values), &est.targets, &outl, "chain")? {
                return Err(Error::Degenerate(format!(
                    "{note}: refused, as the chain's uncertainties belong to the reversed fit; check the sweep's data"
                )));
            }
        }
    }
    // each family's fitted values and 1σ into the result: every family
    // says where they go (the compiler lists this match)
    let centre = centroid(&est.targets);
    let (mut fitted_terms, mut fitted_drift, mut curves) = (None, None, None);
    let (mut joints, mut stds, mut target_std) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::new());
    for f in Family::ALL {
        match f {
            Family::Axis => {
                for j in 0..n {
                    let (line, _) = relocate(&est.lines[j], &centre);
                    stds.push(r.sigma(robot, Family::Axis, j, &centre).and_then(Sigma::axis).unwrap_or_default());
                    joints.push(Joint {
                        kind: robot.joints[j],
                        line: if robot.joints[j] == JointKind::Revolute { line } else { est.lines[j] },
                    });
                }
            }
            Family::Target => {
                target_std = (0..est.targets.len()).map(|t| r.sigma(robot, Family::Target, t, &centre).and_then(Sigma::rss)).collect();
            }
            // eliminated: each pose's value is in the result's joint values, with no σ
            Family::Value => {}
            Family::Terms => {
                fitted_terms = match (&set, &selection) {
                    (None, None) => None,
                    _ => {
                        // in physical units (params::Family::sigma)
                        let cov = r.sigma(robot, Family::Terms, 0, &Vec3::zeros()).and_then(Sigma::covariance);
                        let m = est.coefficients.len();
                        Some(super::FittedTerms {
                            set: set.clone().unwrap_or_else(|| super::TermSet::none(n)),
                            coefficients: est.terms.as_ref().map_or_else(Vec::new, |f| f.to_physical(&est.coefficients)),
                            std: (0..m).map(|i| cov.as_ref().map(|c| c[(i, i)].max(0.0).sqrt())).collect(),
                            covariance: cov,
                            selection: selection.take(),
                            source: if opts.auto_terms.is_some() { "auto".into() } else { opts.terms_source.clone() },
                            // curves and a drift auto chose are in the label too (an empty set alone reads `none`)
                            model: auto_model
                                .as_ref()
                                .map(|m| m.chosen(&robot.joints, opts.drift.as_ref().is_some_and(|d| d.intervals.is_some()))),
                        })
                    }
                };
            }
            Family::Drift => {
                fitted_drift = match (&est.drift, drift_choice.take()) {
                    (Some(d), Some((source, cv))) => {
                        use super::drift::{physical, DRIFT_LEVER_MM};
                        let std = (0..d.basis.count())
                            .map(|i| {
                                let c = r.sigma(robot, Family::Drift, i, &Vec3::zeros()).and_then(Sigma::covariance);
                                let mut s = [0.0; 6];
                                if let Some(c) = c {
                                    for k in 0..6 {
                                        s[k] = c[(k, k)].max(0.0).sqrt() / if k >= 3 { DRIFT_LEVER_MM } else { 1.0 };
                                    }
                                }
                                s
                            })
                            .collect();
                        Some(super::drift::FittedDrift {
                            basis: d.basis.clone(),
                            coefficients: est.drift_coefficients.iter().map(|b| physical(*b)).collect(),
                            std,
                            source,
                            cv,
                            stiffness: d.stiffness,
                            detected: std::mem::take(&mut detected),
                        })
                    }
                    _ => None,
                };
            }
            // the tables, their σ and covariance (curve_fit::fitted)
            Family::Curve => {
                curves = (!opts.curves.is_empty() || est.curve.is_some())
                    .then(|| super::curve_fit::fitted(&r, std::mem::take(&mut curve_choice)));
            }
        }
    }
    let chain = Chain { joints };
    let ident = if ropts.covariance { identifiability(&r, robot) } else { Default::default() };
    warnings.extend(ident.unidentifiable.iter().cloned());
    if ropts.covariance {
        warnings.extend(super::uncertainty::gauge_warnings(&r));
        warnings.extend(super::priors::unformed_warnings(&r.priors));
        for p in super::refine::held_pulls(ds, robot, &r, crate::tol::HELD_PULL_SIGMA)? {
            let f = &robot.fix[p.fix];
            let size = p.size.map_or(String::new(), |(s, u)| format!(" {s:.4} {u} away"));
            warnings.push(format!(
                "{} is held at the {} (fix \"{}\", {}) but the data pull it{size} ({:.1}σ, score test at the fit: one Gauss–Newton step with it freed): the held value disagrees with these data; free it or check the value it is held at",
                p.name,
                f.from.name(),
                f.name,
                f.source,
                p.z
            ));
        }
    }
    let noise_model = ds.has_noise_model(robot);
    if noise_model && r.sigma_hat > super::WARN_NOISE_FACTOR {
        warnings.push(format!(
            "the residuals are {:.1}x the noise model: the geometric model does not explain these data to the tracker's accuracy (non-geometric errors such as compliance or cable stretch, a wrong noise model, or a setup that moved); the quoted uncertainties are scaled by this factor",
            r.sigma_hat
        ));
    }
    if !ds.has_readings {
        home_check(ds, &r, opts, &mut warnings)?;
    }
    for s in &r.summaries {
        if !s.converged() {
            warnings.push(format!("the chain fit stopped before converging ({:?}); the result is its last iterate", s.termination));
        }
    }
    let dh_std = if ropts.covariance { dh_std(&chain, &r, opts.parallel_deg) } else { vec![] };
    let targets = ds.targets.iter().cloned().zip(est.targets.iter().copied()).collect();
    let sigma_hat = ropts.covariance.then_some(r.sigma_hat);
    let n_sum = r.summaries.len();
    stages.extend(r.summaries.iter().enumerate().map(|(i, s)| SolverStage::from_summary(format!("chain LM {}/{n_sum}", i + 1), s)));
    if let Some(l) = &r.latent {
        warnings.extend(l.warnings.iter().cloned());
    }
    warnings.extend(r.variance_warnings.iter().cloned());
    let Refined { estimate, outliers, variance, latent, .. } = r;
    let mut cal = Calibration {
        solver: stages,
        method: Method::Chain,
        dh_std,
        chain,
        reference_q,
        targets,
        joint_values: ds.poses.iter().map(|p| p.id.clone()).zip(estimate.thetas).collect(),
        axis_std: stds,
        residuals: Default::default(),
        sweeps: vec![],
        warnings,
        target_std,
        identifiability: ropts.covariance.then_some(ident),
        sigma_hat,
        nominal_rms,
        registration,
        terms: fitted_terms,
        drift: fitted_drift,
        curves,
        variance,
        joint_angles: latent,
    };
    finish_residuals(ds, &mut cal, &outliers);
    Ok(cal)
}

/// Every `[[fix]]` / `--fix` entry holds some coordinate of the chain fit
/// seeded by `seed`, else the error names it and the names there are.
fn check_fixes(robot: &Robot, ds: &Dataset, seed: &Estimate) -> Result<()> {
    if robot.fix.is_empty() {
        return Ok(());
    }
    let cx = super::params::Context::new(ds, robot, Scope::Chain, seed);
    let mut used = vec![false; robot.fix.len()];
    for f in Family::ALL {
        for i in f.instances(&cx) {
            cx.held(f, i).iter().for_each(|&(_, x)| used[x] = true);
        }
    }
    if let Some(k) = used.iter().position(|u| !u) {
        let f = &robot.fix[k];
        return Err(Error::Options(format!(
            "fix \"{}\" ({}) names no parameter of this fit: hold a coordinate as the result names it (\"axis 2 direction (tilt 1)\"), its start (\"axis 2 direction\", \"axis 2 position\", \"axis 2\", \"target {}\"), a prefix ending in * (\"joint 3 *\" for its terms), or a family: {}",
            f.name,
            f.source,
            ds.targets.first().map_or("NAME", String::as_str),
            Family::ALL.iter().filter(|f| !f.eliminated()).map(|f| format!("\"{}\"", f.plural())).collect::<Vec<_>>().join(", ")
        )));
    }
    // half an axis' direction or position is no fixed set of lines (its
    // tangent basis turns with the direction): held whole or not at all
    for j in Family::Axis.instances(&cx) {
        let h = cx.held(Family::Axis, j);
        for (what, range) in [("direction", 0..2), ("position", 2..4)] {
            if h.iter().filter(|x| range.contains(&x.0)).count() == 1 {
                let x = h.iter().find(|x| range.contains(&x.0)).expect("one").1;
                return Err(Error::Options(format!(
                    "fix \"{}\" ({}) holds one of axis {}'s two {what} coordinates: hold \"axis {} {what}\" whole",
                    robot.fix[x].name,
                    robot.fix[x].source,
                    j + 1,
                    j + 1
                )));
            }
        }
    }
    if cx.held_count() == parameter_total(&cx) {
        return Err(Error::Options("every parameter of the fit is held: nothing is left to identify".into()));
    }
    Ok(())
}

fn parameter_total(cx: &super::params::Context) -> usize {
    Family::ALL
        .into_iter()
        .filter(|f| !f.eliminated())
        .map(|f| f.instances(cx).filter(|&i| f.exists(cx, i)).map(|i| f.manifold(cx, i).tangent_size()).sum::<usize>())
        .sum()
}

/// The seed's coordinates held at the nominal (`from = "nominal"`): an
/// axis' direction and/or position from the nominal model registered to the
/// tracker (at zero reading, the chain's reference with readings); terms
/// are zero at the nominal, as in every seed. A target has no nominal.
fn hold_at_nominal(robot: &Robot, ds: &Dataset, reg: Option<&super::Registration>, seed: &mut Estimate) -> Result<()> {
    let cx = super::params::Context::new(ds, robot, Scope::Chain, seed);
    let nominal = |x: usize| robot.fix[x].from == super::HoldFrom::Nominal;
    let mut axes: Vec<(usize, bool, bool)> = Vec::new();
    // what each family's nominal is (the compiler lists this match)
    for f in Family::ALL {
        match f {
            Family::Axis => {
                for j in f.instances(&cx) {
                    let h = cx.held(f, j);
                    let (dir, pos) = (h.iter().any(|&(k, x)| k < 2 && nominal(x)), h.iter().any(|&(k, x)| k >= 2 && nominal(x)));
                    if dir || pos {
                        axes.push((j, dir, pos));
                    }
                }
            }
            Family::Target => {
                for t in f.instances(&cx) {
                    if let Some(&(_, x)) = cx.held(f, t).iter().find(|&&(_, x)| nominal(x)) {
                        return Err(Error::Options(format!(
                            "fix \"{}\" ({}): target {} has no nominal value: hold it at the seed",
                            robot.fix[x].name, robot.fix[x].source, ds.targets[t]
                        )));
                    }
                }
            }
            // zero at the nominal, as in every seed: held where the seed has them
            Family::Terms | Family::Drift | Family::Curve => {}
            // eliminated: never held
            Family::Value => {}
        }
    }
    if axes.is_empty() {
        return Ok(());
    }
    if !ds.has_readings || robot.nominal.is_none() {
        return Err(Error::Options(
            "an axis held at the nominal needs the nominal model ([[nominal]] or [nominal_urdf]) and joint readings (the nominal is registered to the tracker through them)".into(),
        ));
    }
    let own;
    let reg = match reg {
        Some(r) => r,
        None => {
            own = register_nominal(robot, ds)?;
            &own
        }
    };
    let nom = reg.seed(ds);
    for (j, dir, pos) in axes {
        let (n, l) = (nom.lines[j], seed.lines[j]);
        let d = if dir { n.dir } else { l.dir };
        let p = if pos { n.point + n.dir * n.dir.dot(&(l.point - n.point)) } else { l.point };
        seed.lines[j] = crate::geom::AxisLine::new(p, d);
    }
    Ok(())
}

/// Without readings each sweep's first pose is home: a sweep whose home
/// points sit beyond 5σ̂ of the fitted home was probably measured after the
/// robot or the tracker moved.
fn home_check(ds: &Dataset, r: &Refined, opts: &IdentifyOptions, warnings: &mut Vec<String>) -> Result<()> {
    for sw in &ds.sweeps {
        let p = sw.poses[0];
        let worst = ds.poses[p]
            .points
            .iter()
            .enumerate()
            .filter_map(|(t, pt)| pt.map(|pt| (pt.pos - r.estimate.targets[t]).norm()))
            .fold(0.0f64, f64::max);
        let flagged = r.outliers.iter().any(|&(op, _)| op == p);
        if flagged {
            let msg = format!(
                "sweep '{}' starts {worst:.3} mm from the common home (beyond {}σ): was the robot or the tracker moved?",
                sw.label, opts.refine.reject_sigma
            );
            if opts.refuse_moved_home {
                return Err(Error::Degenerate(msg));
            }
            warnings.push(msg);
        }
    }
    Ok(())
}

/// One warning per step `--drift-breaks auto` found.
pub(super) fn break_warnings(detected: &[super::drift::DetectedBreak], warnings: &mut Vec<String>) {
    for b in detected {
        warnings.push(format!(
            "--drift-breaks auto: a step of the tracker-to-base transform at time {} ({:.4} mm, {:.1} µrad; likelihood ratio {:.1} > {:.1})",
            b.time,
            b.translation,
            b.rotation * 1e6,
            b.statistic,
            b.threshold
        ));
    }
}
