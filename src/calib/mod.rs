//! The calibration pipeline: dataset → closed form → circle fits → chain
//! refinement → result (docs/theory.md §6).

mod assemble;
mod chain_auto;
mod chain_cost;
pub mod chain_jac;
pub mod chi2;
mod closed_form;
mod compensate;
pub mod compensate_pose;
pub mod curve;
pub mod curve_fit;
mod data;
mod dh_tangent;
pub mod drift;
#[cfg(test)]
mod fix_tests;
#[cfg(test)]
mod gauge_tests;
#[cfg(test)]
mod held_pull_tests;
mod kernel;
pub mod latent;
#[cfg(test)]
mod latent_tests;
mod method_chain;
mod methods;
pub mod params;
pub mod predict_cov;
#[cfg(test)]
mod prior_tests;
pub mod priors;
pub mod refine;
pub mod register;
mod result;
mod short_sweep;
pub mod terms;
pub mod terms_auto;
pub mod terms_cost;
mod terms_cv;
pub mod terms_extra;
pub mod terms_nested;
pub mod uncertainty;
pub mod variance;
mod verify;

pub use assemble::assemble;
pub use chain_cost::ChainPoint;
pub use closed_form::{closed_form_sweep, SweepFit};
pub use compensate::{
    compensate, compensate_approach, compensate_row, compensate_row_approach, fit_limits, fit_limits_tables, nominal_ik, nominal_ik_within,
    position_sigma_min, solve_ik, Compensation, IkSolution, RowResult, RowStatus,
};
pub use data::{
    fix_name, Cell, Coupling, Dataset, Fix, HoldFrom, JointLimit, LengthUnit, NominalUrdf, Point, Pose, PriorSpec, ReportMeta, Robot,
    Sweep, SweepsFrom, TargetSpec, TrackerModel, DEFAULT_CONE_DEG,
};
pub use method_chain::identify_chain;
pub use methods::{circle_sweep, identify_circle};
pub use register::{register_nominal, register_nominal_at, register_nominal_least_squares, Registration};
pub use result::{AxisStd, Calibration, DhStd, Held, Identifiability, Method, PriorReport, Residuals, SolverStage, SweepReport};
pub use terms::{gravity_torques, last_motion_signs, Candidate, FittedTerms, LinkMass, Selection, TermContext, TermKind, TermSet, G};
pub use verify::{verify, ErrorStats, Model, ModelTerms, PointCheck, Verification};

use crate::error::Result;

/// Options of [`identify`].
#[derive(Clone, Debug)]
pub struct IdentifyOptions {
    pub method: Method,
    /// Consecutive axes within this angle (deg) of parallel get Hayati's β.
    pub parallel_deg: f64,
    /// Robust refinement (circle and chain).
    pub refine: refine::RefineOptions,
    /// Without readings: refuse (instead of warning) when a sweep's home moved.
    pub refuse_moved_home: bool,
    /// Compute what a report needs beyond the axes and targets: covariance,
    /// uncertainties, identifiability, the nominal registration (off in
    /// Monte Carlo studies, which need only the estimates).
    pub full_outputs: bool,
    /// Joint-angle terms to fit with the chain (readings only): `None` for
    /// the geometric model (bit for bit today's), or a set.
    pub terms: Option<TermSet>,
    /// Choose the terms by cross-validation (`--terms auto`).
    pub auto_terms: Option<terms_auto::AutoOptions>,
    /// How the set was named, for the result ("robot file", "list").
    pub terms_source: String,
    /// Model the tracker's drift over the run (`identify --drift`; readings only).
    pub drift: Option<drift::DriftOptions>,
    /// Find steps of the drift in the data (`--drift-breaks auto`): [`drift::detect_breaks`].
    pub drift_detect: bool,
    /// The drift spline's stiffness with given intervals (`--drift-stiffness`,
    /// mm: [`drift::DriftFit::stiffness`]); None: unpenalised (`--drift auto`
    /// chooses its own).
    pub drift_stiffness: Option<f64>,
    /// `curve` tables to fit with the chain (readings only; `calib::curve`).
    pub curves: curve::CurveSpec,
    /// Each pose's joint angles as unknowns tied to the readings and the
    /// commands by variance-component σs (`--joint-angles latent`, [`latent`]).
    pub latent: bool,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            method: Method::Chain,
            parallel_deg: crate::tol::PARALLEL_AXES_DEG,
            refine: refine::RefineOptions::default(),
            refuse_moved_home: false,
            full_outputs: true,
            terms: None,
            auto_terms: None,
            terms_source: String::new(),
            drift: None,
            drift_detect: false,
            drift_stiffness: None,
            curves: Default::default(),
            latent: false,
        }
    }
}

crate::choice! {
    /// What a pose's joint angles are in the chain fit (`identify
    /// --joint-angles`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
    pub enum JointAngles ("--joint-angles", "readings or latent") {
        /// The controller's readings, taken as exact.
        #[default]
        Readings => ["readings"],
        /// Unknowns tied to the readings and the commands ([`IdentifyOptions::latent`]).
        Latent => ["latent"],
    }
}

impl JointAngles {
    /// [`IdentifyOptions::latent`] for this choice.
    pub const fn latent(self) -> bool {
        match self {
            JointAngles::Readings => false,
            JointAngles::Latent => true,
        }
    }
}

impl IdentifyOptions {
    /// Sets the joint-angle terms as `identify --terms` names them: `None`
    /// (the robot file's `[[terms]]`, else none), `"none"`, `"auto"`
    /// (chosen by `folds`-fold cross-validation by pose, folds seeded by
    /// `seed`), or a list such as `2:scale+harmonic1,3:gravity`. Terms are
    /// fitted by the chain only: set `method` first.
    pub fn set_terms(&mut self, robot: &Robot, spec: Option<&str>, folds: usize, seed: u64) -> Result<()> {
        match spec.map(str::trim) {
            None if !robot.terms.is_empty() => {
                self.terms = Some(robot.terms.clone());
                self.terms_source = "robot file".into();
            }
            None | Some("none") => {}
            Some("auto") => {
                crate::limits::check_count(folds, crate::limits::CV_FOLDS_RANGE, "--cv-folds").map_err(crate::error::Error::Options)?;
                self.auto_terms = Some(terms_auto::AutoOptions { folds, seed, ..Default::default() })
            }
            Some(list) => {
                let (list, curves) =
                    curve::split_curves(list, &robot.joints).map_err(|e| crate::Error::Options(format!("--terms: {e}")))?;
                self.curves = curves;
                let set = TermSet::parse(&list, &robot.joints).map_err(|e| crate::Error::Options(format!("--terms: {e}")))?;
                if set.per_joint.iter().flatten().any(|t| t.needs_masses()) && (robot.masses.is_empty() || robot.nominal.is_none()) {
                    return Err(crate::Error::Options(
                        "--terms: the gravity term needs a [[mass]] table and a [[nominal]] model in the robot file".into(),
                    ));
                }
                self.terms = Some(set);
                self.terms_source = "list".into();
            }
        }
        if (self.terms.is_some() || self.auto_terms.is_some() || !self.curves.is_empty()) && self.method != Method::Chain {
            return Err(crate::Error::Options("--terms is fitted by --method chain only".into()));
        }
        Ok(())
    }

    /// Sets the tracker's drift as `identify --drift SPEC --drift-breaks B
    /// --drift-stiffness K` takes them (the CLI and the Python module share
    /// this check): `auto`, a number of knot intervals in
    /// 1..[`drift::MAX_INTERVALS`], or `none` (no drift, and `--terms auto`
    /// weighs none; without a spec it weighs one where the data have a time
    /// or order column). `breaks`: increasing times, or `auto` among them to
    /// find steps in the data; `stiffness` in the robot's length unit
    /// (`unit_mm` of it is a millimetre). Call after [`Self::set_terms`].
    pub fn set_drift(&mut self, spec: Option<&str>, breaks: Option<&str>, stiffness: Option<&str>, unit_mm: f64) -> Result<()> {
        use crate::Error::Options;
        let spec = spec.map(str::trim);
        if spec.is_none() && (breaks.is_some() || stiffness.is_some()) {
            // the CLI's `requires = "drift"` says so first; the Python module reaches this
            return Err(Options("--drift-breaks and --drift-stiffness need --drift (auto or N)".into()));
        }
        if spec == Some("none") {
            if breaks.is_some() || stiffness.is_some() {
                return Err(Options(
                    "--drift none with --drift-breaks or --drift-stiffness: those need a drift (--drift auto or N)".into(),
                ));
            }
            (self.drift, self.drift_detect) = (None, false);
            if let Some(t) = self.auto_terms.as_mut() {
                t.weigh_drift = false;
            }
            return Ok(());
        }
        (self.drift, self.drift_detect) = drift::parse_options(spec, breaks).map_err(Options)?;
        if let Some(k) = stiffness {
            let v = k.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0).ok_or_else(|| {
                Options(format!("--drift-stiffness '{}': give a positive finite number (length unit)", crate::error::cut(k, 40)))
            })?;
            self.drift_stiffness = Some(v * unit_mm);
        }
        Ok(())
    }
}

/// Identifies the robot's axes and targets from a dataset.
///
/// The dataset is checked first ([`Dataset::validate_for_fit`]), and every
/// error is placed in the dataset's file ([`Dataset::locate`]).
pub fn identify(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions) -> Result<Calibration> {
    identify_unlocated(robot, ds, opts).map_err(|e| held_at_nominal(robot, ds, e).unwrap_or_else(|e| ds.locate(e)))
}

/// A fit that failed on a sweep whose axis is held at the nominal model
/// (`--fix` with `--fix-from nominal`): the nominal, which placed the axis,
/// is named (the file that states its lengths, [`Robot::nominal_at`]),
/// whole, with the sweep's refusal and the measurement file quoted: a
/// nominal length far off (campaign seed 18: `a = 5e-324` for 700) puts the
/// held axis where no point of its sweep is, and the sweep was blamed.
/// `Err(e)`: not such a failure.
fn held_at_nominal(robot: &Robot, ds: &Dataset, e: crate::Error) -> std::result::Result<crate::Error, crate::Error> {
    use params::Coord;
    let Some(k) = ds.sweep_named(&e) else { return Err(e) };
    let (j, Some((file, _, _))) = (ds.sweeps[k].joint, &robot.nominal_at) else { return Err(e) };
    if matches!(e, crate::Error::Input { .. } | crate::Error::Options(_) | crate::Error::Io { .. }) || j == 0 {
        return Err(e);
    }
    let coords: Vec<String> = (0..2)
        .flat_map(|c| [Coord::AxisTilt { joint: j - 1, k: c }, Coord::AxisAcross { joint: j - 1, k: c }])
        .map(|c| c.to_string())
        .collect();
    let Some(fix) = robot.fix.iter().find(|f| f.from == HoldFrom::Nominal && coords.iter().any(|c| f.matches(c, "axes"))) else {
        return Err(e);
    };
    let name = ds.source.file_name().map_or_else(|| ds.source.display().to_string(), |n| n.to_string_lossy().into_owned());
    Ok(crate::Error::input(
        file,
        None,
        format!(
            "the nominal model holds axis {j} ({} \"{}\", --fix-from nominal) and the fit fails on its sweep in {}: {e}; check the nominal model's lengths (one far off places the held axis away from the data)",
            fix.source,
            crate::error::cut(&fix.name, 40),
            crate::error::quote(&name)
        ),
    ))
}

fn identify_unlocated(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions) -> Result<Calibration> {
    crate::limits::check_parallel_deg(opts.parallel_deg).map_err(crate::Error::Options)?;
    ds.validate_for_fit(robot, opts.method != Method::Chain, opts.method.name())?;
    if let (Some(f), false) = (robot.fix.first(), opts.method == Method::Chain) {
        return Err(crate::Error::Options(format!(
            "holding \"{}\" ({}) needs --method chain: the {} method has no held parameters",
            f.name,
            f.source,
            opts.method.name()
        )));
    }
    if let (Some(p), false) = (robot.priors.first(), opts.method == Method::Chain) {
        return Err(crate::Error::Options(format!(
            "the prior on \"{}\" ({}) needs --method chain: the {} method has no prior rows",
            p.parameter,
            p.source,
            opts.method.name()
        )));
    }
    if opts.refine.variance.is_some() && opts.method != Method::Chain {
        return Err(crate::Error::Options(format!(
            "--variance-components needs --method chain: the {} method has no weights to re-estimate",
            opts.method.name()
        )));
    }
    let finish = |mut cal: Calibration| {
        if opts.full_outputs {
            attach_registration(robot, ds, &mut cal);
        }
        let cal = worse_than_nominal(robot, ds, opts, cal)?;
        let mut cal = cal;
        noise_check(robot, ds, &mut cal)?;
        short_sweep::check(robot, ds, &cal)?;
        Ok(cal)
    };
    let first = match opts.method {
        Method::ClosedForm => methods::identify_closed_form(robot, ds, opts),
        Method::Circle => identify_circle(robot, ds, opts),
        Method::Chain => identify_chain(robot, ds, opts),
    }
    .and_then(finish);
    // The chain seeded by least-squares circles, refused as degenerate (a
    // sweep ended reversed, or most of it rejected): a gross error in one
    // point can pull such a seed away where --method circle's robust fits
    // drop the point. Refitted from those robust fits; the first refusal
    // stands when that fails too.
    let all_swept = (1..=robot.joints.len()).all(|j| ds.sweeps_of(j).next().is_some());
    match first {
        Err(e @ crate::Error::Degenerate(_)) if opts.method == Method::Chain && all_swept => {
            match method_chain::identify_chain_seeded(robot, ds, opts, true).and_then(finish) {
                Ok(mut cal) => {
                    cal.warnings.insert(
                        0,
                        "chain: the fit from least-squares circle seeds was degenerate (a gross error in a sweep pulls them); refitted from robust circle seeds (--method circle's fits, outliers dropped)".into(),
                    );
                    Ok(cal)
                }
                Err(_) => Err(e),
            }
        }
        r => r,
    }
}

/// The guard of issue #25 item 11: a fit should predict its own data better
/// than the nominal model registered on them (6 parameters against the
/// fit's dozens). A circle or closed-form fit that does not (readings on 2°
/// sweeps: 0.150 mm against the nominal's 0.048, axes 3-7 quoted σ off) is
/// replaced by `--method chain`'s fit, saying so; a chain fit that does not
/// keeps a warning.
fn worse_than_nominal(robot: &Robot, ds: &Dataset, opts: &IdentifyOptions, cal: Calibration) -> Result<Calibration> {
    let Some(nominal) = cal.nominal_rms else { return Ok(cal) };
    if cal.residuals.rms <= nominal || cal.residuals.count == 0 {
        return Ok(cal);
    }
    let what = format!(
        "the {} fit predicts its own data worse (RMS {:.4} mm) than the nominal model registered on them (RMS {:.4} mm)",
        cal.method.name(),
        cal.residuals.rms,
        nominal
    );
    if cal.method == Method::Chain {
        let mut cal = cal;
        cal.warnings.push(format!("{what}: the fit did not converge to the data's minimum; do not use it"));
        return Ok(cal);
    }
    let mut chain = identify_chain(robot, ds, &IdentifyOptions { method: Method::Chain, ..opts.clone() })?;
    if opts.full_outputs {
        attach_registration(robot, ds, &mut chain);
    }
    chain.warnings.insert(0, format!("{what}, so this result is --method chain's (RMS {:.4} mm)", chain.residuals.rms));
    Ok(chain)
}

/// The noise-factor refusal and warning thresholds (reasons at
/// [`crate::tol::MAX_NOISE_FACTOR`], [`crate::tol::WARN_NOISE_FACTOR`]).
pub use crate::tol::{MAX_NOISE_FACTOR, WARN_NOISE_FACTOR};

/// The residuals of the final fit against the data's noise model (row σ or
/// tracker model), for every method: RMS over the kept points of the
/// whitened distance, per coordinate. None without a noise model or residuals.
pub fn noise_factor(robot: &Robot, ds: &Dataset, cal: &Calibration) -> Option<f64> {
    if !ds.has_noise_model(robot) || cal.residuals.points.is_empty() {
        return None;
    }
    let (mut sum, mut n) = (0.0, 0usize);
    for &(pi, t, e, rejected) in &cal.residuals.points {
        let Some(pt) = ds.poses.get(pi).and_then(|p| p.points.get(t)).copied().flatten() else { continue };
        if rejected {
            continue;
        }
        let var = match (pt.sigma, robot.tracker) {
            (Some(s), _) => s * s,
            (None, Some(tr)) => tr.covariance(&pt.pos).trace() / 3.0,
            (None, None) => continue,
        };
        sum += e.norm_squared() / (3.0 * var);
        n += 1;
    }
    (n > 0).then(|| (sum / n as f64).sqrt())
}

fn noise_check(robot: &Robot, ds: &Dataset, cal: &mut Calibration) -> Result<()> {
    let Some(f) = noise_factor(robot, ds, cal) else { return Ok(()) };
    if !f.is_finite() || f > MAX_NOISE_FACTOR {
        return Err(crate::Error::Degenerate(format!(
            "after every stage the residuals (RMS {:.4} mm) are {}x the noise model (row sigma or [tracker]): beyond {}x the noise model is wrong (a unit mistake?) or the data do not follow the robot's geometry; fix or remove the noise model",
            cal.residuals.rms,
            crate::limits::show((f * 10.0).round() / 10.0),
            crate::limits::show(MAX_NOISE_FACTOR)
        )));
    }
    if f > WARN_NOISE_FACTOR && !cal.warnings.iter().any(|w| w.contains("x the noise model")) {
        cal.warnings.push(format!("the residuals are {f:.1}x the noise model: the geometric model does not explain these data to the noise model's accuracy (non-geometric errors, a wrong noise model, or a setup that moved)"));
    }
    Ok(())
}

/// Registers the nominal model (when the robot file has one) on the
/// calibration data, for `verify`'s "before" figures: with readings at the
/// readings, without at home_q plus the identified joint values; by least
/// squares over the points the calibration did not reject.
fn attach_registration(robot: &Robot, ds: &Dataset, cal: &mut Calibration) {
    if robot.nominal.is_none() || cal.registration.is_some() {
        return;
    }
    // The points the calibration rejected, in (pose, target) order.
    let excluded: Vec<(usize, usize)> = cal.residuals.points.iter().filter(|p| p.3).map(|p| (p.0, p.1)).collect();
    // (the readings borrowed, not copied: identify's peak memory)
    let registered = match ds.has_readings {
        true => {
            let qs: Vec<&[f64]> = ds.poses.iter().map(|p| p.q.as_deref().expect("readings")).collect();
            register_nominal_least_squares(robot, ds, &qs, &excluded)
        }
        false => {
            let qs: Vec<Vec<f64>> =
                cal.joint_values.iter().map(|(_, th)| th.iter().zip(&cal.reference_q).map(|(t, r)| t + r).collect()).collect();
            register_nominal_least_squares(robot, ds, &qs, &excluded)
        }
    };
    match registered {
        Ok(r) => {
            cal.solver.extend(r.solver.iter().map(|st| SolverStage { stage: format!("for verify: {}", st.stage), ..st.clone() }));
            cal.nominal_rms = Some(r.rms);
            cal.registration = Some(r);
        }
        Err(e) => cal.warnings.push(format!("the nominal model could not be registered for 'before' figures: {e}")),
    }
}
