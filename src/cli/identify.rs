use super::check_not_input;
use super::choice_arg::choice;
use axcal::calib::{identify, HoldFrom, IdentifyOptions, JointAngles, Method};
use axcal::error::{Error, Result};
use axcal::formats::{read_robot_hashed, result_file, write_json_atomic, InputOut, ResultFile};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Robot file (TOML).
    #[arg(long)]
    robot: PathBuf,
    /// Measurement file (CSV).
    #[arg(long)]
    measurements: PathBuf,
    #[command(flatten)]
    import: super::import_args::ImportArgs,
    /// Result file to write (JSON, written atomically).
    #[arg(long)]
    out: PathBuf,
    /// Estimator: closed-form (seed paper, two poses per sweep), circle, chain.
    #[arg(long, value_parser = choice::<Method>(), default_value = "chain")]
    method: Method,
    /// Consecutive axes within this angle (deg) of parallel get Hayati's beta.
    #[arg(long, default_value_t = axcal::tol::PARALLEL_AXES_DEG, value_parser = super::parallel_deg)]
    parallel_deg: f64,
    /// Without readings: refuse, instead of warning, when a sweep's home moved.
    #[arg(long)]
    refuse_moved_home: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
    /// Print every table (axes with 1σ, tracker-frame DH, identifiability,
    /// terms); by default a short summary (the result file holds everything).
    #[arg(long, conflicts_with = "quiet")]
    verbose: bool,
    /// Joint-angle error terms fitted with the chain (needs readings):
    /// `none`, `auto` (chosen per joint by k-fold cross-validation), or a
    /// list such as `2:scale+harmonic1,3:gravity` or `scale,direction` (every
    /// joint). `curve` items fit a smooth correction table per joint in its
    /// own angle (cubic B-spline): `curve` (every joint), `J:curve` (knots
    /// and penalty by GCV), `J:curve:2deg` (knots every 2°),
    /// `J:curve:2deg:30arcsec` (and the penalty σ_Δ of a second difference,
    /// relative to the noise: its effective prior σ is σ_Δ·σ̂, σ̂ the fit's
    /// sigma_hat; inf: none). Default: the robot file's [[terms]], else none.
    #[arg(long)]
    terms: Option<String>,
    /// Folds of the `--terms auto` cross-validation (by pose).
    #[arg(long, default_value_t = 5)]
    cv_folds: usize,
    /// Seed of the `--terms auto` fold assignment.
    #[arg(long, default_value_t = 1)]
    cv_seed: u64,
    /// Parameters to hold instead of fit (chain), comma-separated, named as
    /// the result names them: "axis 1 direction", "axis 2 position",
    /// "target S1", "terms", "joint 3 *", "axes", "targets". Added to the
    /// robot file's [[fix]].
    #[arg(long)]
    fix: Option<String>,
    /// Where --fix takes the held values from: seed (the chain's seed) or
    /// nominal (the nominal model registered to the tracker; terms: zero).
    #[arg(long, value_parser = choice::<HoldFrom>(), default_value = "seed")]
    fix_from: HoldFrom,
    /// Fit the directions these data cannot determine too (the chain holds
    /// them at the seed by default, the gauge: reported as held).
    #[arg(long)]
    free_unidentifiable: bool,
    /// Model the tracker's drift over the run (readings; the measurement
    /// order from the `time`/`order` column, else the rows): `auto` (a cubic
    /// spline in time with the most knot intervals the run allows and its
    /// stiffness chosen by cross-validation by pose, none kept when no
    /// drift pays), N knot intervals of a cubic spline in time per segment,
    /// or `none`. With --terms auto and a `time` or `order` column a drift
    /// is weighed by default, as `auto` among the selection's candidates;
    /// `--drift none` leaves it out.
    #[arg(long)]
    drift: Option<String>,
    /// With --drift N: the spline's stiffness K, a penalty Δ/K on each second
    /// difference of its coefficients (length unit; a rotation as its arc
    /// at 1000 mm), relative to the noise: its effective prior σ is K·σ̂
    /// (σ̂ the fit's sigma_hat: K with right point σs, K times the points'
    /// scatter in mm without); without it the spline is unpenalised.
    #[arg(long, requires = "drift")]
    drift_stiffness: Option<String>,
    /// With --drift: times (the `time`/`order` column's units, or pose
    /// index without one) where the drift may step (a re-initialised
    /// tracker, a bumped stand), comma-separated; `auto` among them: also
    /// find steps in the data (a likelihood-ratio scan of the residuals
    /// over time, a 1 % false-alarm rate).
    #[arg(long, requires = "drift")]
    drift_breaks: Option<String>,
    /// Estimate the noise from the data (LS-VCE/REML, chain method) and
    /// weigh the rows with it: `auto` (the [tracker]'s range and angle σ,
    /// else one isotropic σ; plus the robot's repeatability, a random offset
    /// per pose shared by its points, where poses have readings and two or
    /// more points) or a list of range, angle, isotropic, repeatability.
    /// Off by default: the robot file's noise model scaled by σ̂.
    #[arg(long, value_name = "SET")]
    variance_components: Option<String>,
    /// The joint angles of each pose (chain method, readings): `readings`
    /// (the default: the readings, with any terms) or `latent` (an unknown
    /// per pose and joint tied to its reading and, where the file has
    /// c1..cN, its command by σs estimated from the data; eliminated).
    #[arg(long, value_parser = choice::<JointAngles>(), default_value = "readings")]
    joint_angles: JointAngles,
}

pub fn run(a: Args) -> Result<()> {
    let method = a.method;
    let mut inputs = vec![a.robot.as_path(), a.measurements.as_path()];
    if let Some(p) = &a.import.poses {
        inputs.push(p.as_path());
    }
    super::one_stdin(&inputs)?;
    check_not_input(&a.out, &inputs)?;
    // Each input read once: the provenance hashes the bytes parsed.
    let (mut robot, robot_in) = read_robot_hashed(&a.robot)?;
    let fix_from = a.fix_from;
    for name in a.fix.as_deref().map(|l| l.split(',').collect::<Vec<_>>()).unwrap_or_default() {
        let name = axcal::calib::fix_name(name).map_err(|m| Error::Options(format!("--fix: {m}")))?;
        if fix_from == HoldFrom::Nominal && robot.nominal.is_none() {
            // what the robot file lacks as a whole: no line holds it (fuzz seed 31337 #12599)
            return Err(Error::input(&a.robot, None, "has no [[nominal]] model (or [nominal_urdf]): --fix-from nominal needs it"));
        }
        robot.fix.push(axcal::calib::Fix { name, from: fix_from, source: "--fix".into() });
    }
    if let Some(u) = &robot.nominal_urdf {
        check_not_input(&a.out, &[u.as_path()])?;
    }
    let (ds, measurements_in) = axcal::formats::import::read_points_hashed(&a.measurements, &robot, &a.import.options()?)?;
    let mut opts = IdentifyOptions { method, parallel_deg: a.parallel_deg, refuse_moved_home: a.refuse_moved_home, ..Default::default() };
    opts.set_terms(&robot, a.terms.as_deref(), a.cv_folds, a.cv_seed)?;
    opts.refine.gauge = !a.free_unidentifiable;
    opts.set_drift(a.drift.as_deref(), a.drift_breaks.as_deref(), a.drift_stiffness.as_deref(), robot.length_unit.to_mm())?;
    if let Some(v) = &a.variance_components {
        use axcal::calib::variance::{VcRefusal, VcSpec};
        // a file that lacks what the components need is named, whole or at the data's header
        opts.refine.variance = Some(VcSpec::parse_for(v, &robot, &ds).map_err(|e| match e {
            VcRefusal::Option(m) => Error::Options(m),
            VcRefusal::Robot(m) => Error::input(&a.robot, None, m),
            VcRefusal::Data(m) => Error::input(&ds.source, Some(ds.header_line.max(1)), m),
        })?);
    }
    opts.latent = a.joint_angles.latent();
    if opts.latent && method != Method::Chain {
        return Err(Error::Options("--joint-angles latent needs --method chain".into()));
    }
    let t0 = std::time::Instant::now();
    let cal = identify(&robot, &ds, &opts)?;
    let seconds = t0.elapsed().as_secs_f64();
    // A fit with a null space (parameters the data do not determine at all,
    // e.g. a joint that never moves) has an infinite condition number and,
    // on those parameters, a pseudo-inverse σ that means nothing: refused at
    // the data's header, naming them (the finite guard refused it unlocated).
    if let Some(id) = cal.identifiability.as_ref().filter(|i| !i.condition_number.is_finite()) {
        let what = if id.unidentifiable.is_empty() { "a combination of parameters".to_string() } else { brief(&id.unidentifiable) };
        return Err(Error::input(
            &ds.source,
            Some(ds.header_line.max(1)),
            format!("these data cannot determine every parameter (the fit's information matrix is singular): {what}"),
        ));
    }
    let noise_model = ds.has_noise_model(&robot);
    let mut file = result_file(&cal, robot.length_unit, a.parallel_deg, noise_model).map_err(|e| ds.locate(e))?;
    if let Some(p) = file.provenance.as_mut() {
        p.command = "identify".into();
        p.argv = super::entry::argv();
        p.seconds = seconds;
        p.inputs.push(robot_in);
        p.inputs.push(measurements_in);
        if let Some(log) = &a.import.poses {
            p.inputs.push(InputOut::of("joint log", log)?);
        }
        if let Some(u) = &robot.nominal_urdf {
            p.inputs.push(InputOut::of("nominal URDF", u)?);
        }
        let o = &mut p.options;
        o.insert("method".into(), method.name().into());
        o.insert("parallel_deg".into(), a.parallel_deg.into());
        o.insert("refuse_moved_home".into(), a.refuse_moved_home.into());
        if a.free_unidentifiable {
            o.insert("free_unidentifiable".into(), true.into());
        }
        if let Some(v) = &a.variance_components {
            o.insert("variance_components".into(), v.clone().into());
        }
        if opts.latent {
            o.insert("joint_angles".into(), a.joint_angles.name().into());
        }
        if a.fix.is_some() {
            o.insert("fix".into(), a.fix.clone().into());
            o.insert("fix_from".into(), a.fix_from.name().into());
        }
        o.insert("format".into(), a.import.format.map_or("sniffed", |f| f.name()).into());
        o.insert("columns".into(), a.import.columns.clone().into());
        o.insert("delimiter".into(), a.import.delimiter.map(|d| d.name()).into());
        o.insert("decimal_comma".into(), a.import.decimal_comma.into());
        o.insert("length_unit".into(), a.import.length_unit.map_or(robot.length_unit.name(), |u| u.name()).into());
        o.insert("angle_unit".into(), a.import.angle_unit().name().into());
        o.insert("sa_pose".into(), a.import.sa_pose.name().into());
        o.insert("sa_target".into(), a.import.sa_target.clone().unwrap_or_else(|| axcal::formats::import::DEFAULT_SA_TARGET.into()).into());
        o.insert("sa_split".into(), a.import.sa_split.map(|c| c.to_string()).into());
    }
    write_json_atomic(&a.out, &file).map_err(|e| ds.locate(e))?;
    // With the result on standard output, the summary would corrupt it.
    if !a.quiet && !axcal::io::is_stdio(&a.out) {
        if a.verbose {
            print_summary(&file, ds.point_count(), ds.poses.len());
        } else {
            print_short(&file, &robot, &a, ds.point_count(), ds.poses.len());
        }
    }
    for w in &file.warnings {
        eprintln!("axcal: warning: {w}");
    }
    // The process ends next and the OS takes its memory back at once:
    // freeing the result, the fit and the data one allocation at a time
    // cost 0.9 M instructions of the 720-point case (2 % of the process).
    std::mem::forget((file, cal, ds));
    Ok(())
}

/// The variance components in one line (`--variance-components`).
fn print_variance(f: &ResultFile) {
    let Some(v) = &f.variance_components else { return };
    let parts: Vec<String> = v
        .components
        .iter()
        .map(|c| match c.std {
            Some(s) => format!("{} {:.4} ± {:.4} {}", c.component, c.sigma, s, c.unit),
            None => format!("{} {:.3e} {} (at its boundary: not told from zero)", c.component, c.sigma, c.unit),
        })
        .collect();
    println!(
        "noise from the data (variance components, 1σ): {} ({} rounds{}; the weights and every σ use them)",
        parts.join(", "),
        v.iterations,
        if v.converged { "" } else { ", NOT settled" }
    );
}

/// The default summary: accuracy on these data against the nominal model,
/// the model in one line, the base-frame DH against the nominal (when the
/// robot file has one), what is poorly determined; the warnings follow on
/// standard error. `--verbose` prints [`print_summary`]'s tables.
fn print_short(f: &ResultFile, robot: &axcal::calib::Robot, a: &Args, points: usize, poses: usize) {
    let u = &f.length_unit;
    let r = &f.residuals;
    println!("axcal identify ({}): {points} points, {poses} poses, {} axes, {} targets", f.method, f.axes.len(), f.targets.len());
    let nominal = f.nominal_rms.map_or(String::new(), |n| format!("; the nominal model (registered) {n:.4} {u}"));
    println!(
        "accuracy on these data: rms {:.4} {u}, max {:.4} {u}, {} outliers rejected{nominal} (held-out poses: axcal verify)",
        r.rms, r.max, r.outliers
    );
    println!("model: {}", model_line(f));
    if let Some(n) = f.terms.as_ref().and_then(|t| t.selection.as_ref()).and_then(|s| s.nested.as_ref()) {
        println!("{}", expected_line(n, u));
    }
    print_variance(f);
    if let Some(d) = &f.drift {
        let l: Vec<String> = d.segments.iter().map(|s| s.intervals.to_string()).collect();
        println!(
            "drift of the tracker over the run ({} segment(s), {} knot intervals, {}, {}): up to {:.4} {u} and {:.1} µrad, {:.4} {u} and {:.1} µrad at the run's end",
            d.segments.len(),
            l.join("+"),
            d.stiffness.map_or("unpenalised".to_string(), |k| format!("stiffness {k:.3e} {u}")),
            d.source,
            d.magnitude.max_translation,
            d.magnitude.max_rotation_urad,
            d.magnitude.end_translation,
            d.magnitude.end_rotation_urad
        );
        for b in &d.detected {
            println!(
                "  step found at time {}: {:.4} {u} and {:.1} µrad (likelihood ratio {:.1}, threshold {:.1})",
                b.time, b.translation, b.rotation_urad, b.statistic, b.threshold
            );
        }
    }
    // a drift --terms auto weighed by default (a time or order column, no --drift) and did not keep
    let weighed =
        f.terms.as_ref().and_then(|t| t.selection.as_ref()).is_some_and(|s| s.candidates.iter().any(|c| c.term.starts_with("drift")));
    if f.drift.is_none() && a.drift.is_none() && weighed {
        println!("drift of the tracker: weighed by --terms auto (the measurements have a time or order column; --drift none leaves it out), not kept");
    }
    if robot.nominal.is_some() {
        match axcal::formats::base_frame::BaseModel::new(robot.clone(), &a.robot, f, &a.out).and_then(|b| {
            let (_, dh, _) = b.tables(f, a.parallel_deg)?;
            Ok((dh, b.nominal().to_vec()))
        }) {
            Ok((dh, nom)) => {
                let s = f.unit().to_mm();
                let wrap = |d: f64| axcal::geom::wrap_pi(d.to_radians()).to_degrees();
                println!("DH in the robot's base frame, calibrated − nominal (deg, {u}; full table: axcal convert --from {} --to dh --frame base --compare-nominal --robot {}):", a.out.display(), a.robot.display());
                println!("  {:>5} {:>10} {:>10} {:>10} {:>10} {:>10}", "joint", "Δθ", "Δd", "Δa", "Δα", "Δβ");
                for (row, n) in dh.iter().zip(&nom) {
                    let b = match (row.beta, n.beta) {
                        (None, None) => "—".to_string(),
                        (b, nb) => format!("{:+.4}", b.unwrap_or(0.0) - nb.unwrap_or(0.0).to_degrees()),
                    };
                    println!(
                        "  {:>5} {:>+10.4} {:>+10.4} {:>+10.4} {:>+10.4} {:>10}",
                        row.joint,
                        wrap(row.theta - n.theta.to_degrees()),
                        row.d - n.d / s,
                        row.a - n.a / s,
                        wrap(row.alpha - n.alpha.to_degrees()),
                        b
                    );
                }
                println!("  (mounting and the last row: --compare-nominal; the last row is the nominal flange, which target points do not identify)");
            }
            Err(e) => println!("DH in the base frame: not available ({e})"),
        }
    } else {
        println!("DH: the robot file has no [[nominal]] model, so no base frame to compare in (the tracker-frame table: --verbose)");
    }
    if let Some(id) = &f.identifiability {
        print_priors(id);
        let limit = axcal::report::FLAG_LENGTH_MM / f.unit().to_mm();
        let flags = axcal::report::poorly_determined(f, limit);
        if flags.is_empty() && id.unidentifiable.is_empty() {
            println!("identifiability: every fitted parameter is determined by these data (condition number {:.3e})", id.condition_number);
        } else {
            let names: Vec<&str> = id.unidentifiable.iter().map(String::as_str).chain(flags.iter().map(|f| f.what.as_str())).collect();
            let shown = names.iter().take(4).copied().collect::<Vec<_>>().join("; ");
            let more = if names.len() > 4 { format!(" and {} more", names.len() - 4) } else { String::new() };
            println!("identifiability: {} poorly determined: {shown}{more} (--verbose says why)", names.len());
        }
    }
    println!("every table (axes, DH in the tracker frame, terms, identifiability): --verbose, and in {}", a.out.display());
}

fn print_summary(f: &ResultFile, points: usize, poses: usize) {
    let u = &f.length_unit;
    println!("axcal identify ({}): {points} points, {poses} poses, {} axes", f.method, f.axes.len());
    println!(
        "{:>5} {:>4} {:>34} {:>30} {:>12} {:>12}",
        "joint",
        "kind",
        format!("point [{u}]"),
        "direction",
        "dir σ [µrad]",
        format!("pt σ [{u}]")
    );
    for ax in &f.axes {
        let p = format!("[{:.4}, {:.4}, {:.4}]", ax.point[0], ax.point[1], ax.point[2]);
        let d = format!("[{:.6}, {:.6}, {:.6}]", ax.direction[0], ax.direction[1], ax.direction[2]);
        let ds = ax.direction_std_urad.map_or("—".into(), |v| format!("{v:.2}"));
        let ps = ax.point_std.map_or("—".into(), |v| format!("{v:.5}"));
        println!(
            "{:>5} {:>4} {:>34} {:>30} {:>12} {:>12}",
            ax.joint,
            serde_json::to_value(ax.kind).unwrap().as_str().unwrap_or(""),
            p,
            d,
            ds,
            ps
        );
    }
    println!("DH (standard; deg, {u}):");
    for r in &f.dh {
        let b = r.beta.map_or(String::new(), |b| format!("  beta {b:.5} (parallel)"));
        println!("  {:>2}: theta {:>11.5}  d {:>11.4}  a {:>11.4}  alpha {:>10.5}{b}", r.joint, r.theta, r.d, r.a, r.alpha);
    }
    let r = &f.residuals;
    println!("residuals: {} points, rms {:.4} {u}, max {:.4} {u}, {} outliers rejected", r.count, r.rms, r.max, r.outliers);
    print_variance(f);
    if let (Some(s), Some(unit)) = (f.sigma_hat, &f.sigma_hat_unit) {
        if unit == "noise model" {
            println!("a-posteriori sigma: {s:.3} x the noise model (1 = residuals as modelled; uncertainties are scaled by it)");
        } else {
            println!("a-posteriori sigma: {s:.5} {unit} per coordinate (no noise model given; uncertainties use it)");
        }
    }
    for o in r.outlier_points.iter().take(10) {
        println!("  outlier: pose {} target {}", o.pose, o.target);
    }
    if r.outlier_points.len() > 10 {
        println!("  ... {} more in the result file", r.outlier_points.len() - 10);
    }
    if let Some(id) = &f.identifiability {
        let o = id.observability;
        println!(
            "identifiability: {} residuals, {} parameters, condition number {:.3e}; O1 {:.3e} O2 {:.3e} O3 {:.3e} O4 {:.3e} O5 {:.3e}",
            id.residuals, id.parameters, id.condition_number, o[0], o[1], o[2], o[3], o[4]
        );
        println!("  O1 (geometric mean of σᵢ / √m), O2 (inverse condition number), O3 (smallest σᵢ), O4 (noise amplification σ_L²/σ₁), O5 (harmonic 1/Σ 1/σᵢ)");
        for s in &id.unidentifiable {
            println!("  {s}");
        }
        if !id.held.is_empty() {
            println!("  held, not fitted (σ 0: the data decided nothing about them):");
            for h in &id.held {
                println!("    {}: at the {}, by {}", h.parameter, h.from.name(), h.by);
            }
        }
        let limit = axcal::report::FLAG_LENGTH_MM / f.unit().to_mm();
        let flags = axcal::report::poorly_determined(f, limit);
        if flags.is_empty() && id.unidentifiable.is_empty() {
            println!(
                "  every fitted parameter is determined by these data (none is poorly determined: {})",
                axcal::report::flag_rule(f, limit)
            );
        } else if !flags.is_empty() {
            println!("  POORLY DETERMINED ({}):", axcal::report::flag_rule(f, limit));
            for fl in flags.iter().take(12) {
                println!("    {}: {}", fl.what, fl.why);
            }
            if flags.len() > 12 {
                println!("    ... {} more (axcal report lists them all)", flags.len() - 12);
            }
        }
    }
    if let Some(t) = &f.terms {
        print_terms(t, u);
    }
    if let Some(n) = f.nominal_rms {
        println!("nominal model (registered) on these data: rms {n:.4} {u}");
    }
}

/// What the result's model is, for the short summary's "model:" line: the
/// geometry and what it carries beside it, each named as the result names
/// it: the joint-angle terms, the curve tables and a drift `--terms auto`
/// chose (all three in `terms.model`), the latent joint angles. A model of
/// tables or a drift alone has no term: before, it read "geometry only".
fn model_line(f: &ResultFile) -> String {
    let mut words = Vec::new();
    if let Some(t) = &f.terms {
        // (the label was checked when the result was formed; a piece it cannot split is shown whole)
        match axcal::formats::result_terms::model_parts(&t.model) {
            Ok((terms, curves, drift)) => {
                if terms != "none" {
                    words.push(format!("joint-angle terms {terms}"));
                }
                if !curves.is_empty() {
                    words.push(format!("curve tables {}", curves.iter().map(|c| c.1.as_str()).collect::<Vec<_>>().join(",")));
                }
                if let Some(l) = drift {
                    // steps --terms auto found and kept (drift:N+step@T…)
                    let steps = t.model.split(',').find_map(|i| axcal::calib::drift::parse_label(i.trim())).map_or(vec![], |x| x.1);
                    let at: Vec<String> = steps.iter().map(|t| format!("a step at time {t}")).collect();
                    match at.is_empty() {
                        true => words.push(format!("tracker drift ({l} knot intervals)")),
                        false => words.push(format!("tracker drift ({l} knot intervals per segment, {})", at.join(", "))),
                    }
                }
            }
            Err(_) => words.push(format!("joint-angle terms {}", t.model)),
        }
    }
    // tables the label does not name: given without terms (`--terms J:curve`: no terms
    // section) or beside terms in a list (`--terms 2:scale,3:curve`: the label is the list's terms)
    let named = words.iter().any(|w| w.starts_with("curve tables"));
    if let (false, Some(tables)) = (named, f.joint_tables.as_ref().filter(|t| !t.tables.is_empty())) {
        let j: Vec<String> = tables.tables.iter().map(|t| t.joint.to_string()).collect();
        words.push(format!("curve tables on joint(s) {}", j.join(", ")));
    }
    let latent = if f.joint_angles.is_some() { " + latent joint angles" } else { "" };
    match (&f.terms, words.is_empty()) {
        (Some(t), false) => format!("geometry + {} ({}){latent}", words.join(" + "), t.source),
        (None, false) => format!("geometry + {}{latent}", words.join(" + ")),
        // --terms auto kept the latent angles and no term beside them
        (Some(t), true) if f.joint_angles.is_some() => format!("geometry + latent joint angles (joint-angle terms: none, {})", t.source),
        (Some(t), true) => format!("geometry only (joint-angle terms: none, {})", t.source),
        (None, true) if f.joint_angles.is_some() => "geometry + latent joint angles (no joint-angle terms)".to_string(),
        (None, true) => "geometry only (no joint-angle terms)".to_string(),
    }
}

/// The nested CV's line of the model `--terms auto` chose without the latent angles.
fn auto_line(n: &axcal::formats::result_terms::NestedOut, u: &str, lead: &str) -> String {
    format!(
        "{lead} {:.4} ± {:.4} {u} (nested CV), geometric {:.4} ± {:.4} {u}; gain {:.4} ± {:.4} {u}: {}",
        n.auto_mean,
        n.auto_se,
        n.geometric_mean,
        n.geometric_se,
        n.gain,
        n.gain_se,
        if n.kept_geometric { "the geometric model is kept" } else { "the terms are kept" }
    )
}

/// `--terms auto`'s expected held-out error of the model it returned (the
/// short summary prints it under "model:", `--verbose` above its details).
fn expected_line(n: &axcal::formats::result_terms::NestedOut, u: &str) -> String {
    match &n.latent {
        // the model returned carries the latent angles: the first figure is theirs
        Some(l) if l.chosen => format!(
            "expected held-out error {:.4} ± {:.4} {u} (nested CV, with latent joint angles), geometric {:.4} ± {:.4} {u}; gain {:.4} ± {:.4} {u}: {}",
            l.mean,
            l.se,
            n.geometric_mean,
            n.geometric_se,
            l.over_geometric,
            l.over_geometric_se,
            if l.forced { "the latent joint angles are kept (--joint-angles latent)" } else { "the latent joint angles are kept" }
        ),
        _ => auto_line(n, u, "expected held-out error"),
    }
}

fn print_terms(t: &axcal::formats::result_terms::TermsOut, u: &str) {
    if let Some(sel) = &t.selection {
        println!(
            "joint-angle terms, chosen by {}-fold cross-validation by pose (seed {}), linearised at the geometric fit:",
            sel.folds, sel.seed
        );
        println!(
            "  {:>4} {:>5} {:<12} {:>12} {:>12} {:>10}  verdict",
            "step",
            "joint",
            "term",
            format!("CV [{u}]"),
            format!("gain [{u}]"),
            "1 SE"
        );
        for c in &sel.candidates {
            println!(
                "  {:>4} {:>5} {:<12} {:>12.4} {:>12.4} {:>10.4}  {}",
                c.step, c.joint, c.term, c.cv_mean, c.gain, c.gain_se, c.verdict
            );
        }
        for p in &sel.path {
            println!("  CV mean held-out error {:.4} {u}: {}", p.cv_mean, p.model);
        }
        if let Some(n) = &sel.nested {
            println!("{}", expected_line(n, u));
            match &n.latent {
                Some(l) if l.chosen => {
                    println!("{}", auto_line(n, u, "  without latent joint angles:"));
                    println!("  the latent joint angles' gain over that model {:.4} ± {:.4} {u}", l.gain, l.gain_se);
                }
                Some(l) => println!(
                    "  with latent joint angles {:.4} ± {:.4} {u}; gain over the model above {:.4} ± {:.4} {u}: not kept (it must exceed 2 standard errors and 1 % of that model's error)",
                    l.mean, l.se, l.gain, l.gain_se
                ),
                None => {}
            }
            println!("  outer folds chose: {}", n.fold_models.join(" | "));
        }
    }
    println!("terms ({}): {}", t.source, t.model);
    for c in &t.coefficients {
        let sd = c.std.map_or("—".into(), |s| format!("{s:.3e}"));
        println!("  joint {:>2} {:<14} {:>12.4e} ± {sd} {}", c.joint, c.name, c.value, c.unit);
    }
}

/// The unidentifiable directions for a one-line message that is never cut:
/// each combination's three largest shares, then as many items as fit in
/// about 250 characters, and how many more there are.
fn brief(items: &[String]) -> String {
    const ROOM: usize = 250;
    let short: Vec<String> = items
        .iter()
        .map(|it| match it.split_once(": ") {
            Some((head, list)) if list.matches(", ").count() >= 3 => {
                let parts: Vec<&str> = list.split(", ").collect();
                format!("{head}: {}, and {} smaller", parts[..3].join(", "), parts.len() - 3)
            }
            _ => it.clone(),
        })
        .collect();
    let mut out = String::new();
    for (k, it) in short.iter().enumerate() {
        if k > 0 && out.chars().count() + it.chars().count() > ROOM {
            out.push_str(&format!("; and {} more", short.len() - k));
            break;
        }
        if k > 0 {
            out.push_str("; ");
        }
        out.push_str(it);
    }
    out
}

/// The `[[prior]]` table: prior against posterior, each prior-dominated one flagged.
fn print_priors(id: &axcal::formats::result::IdentifiabilityOut) {
    if id.priors.is_empty() {
        return;
    }
    println!("priors ([[prior]]; posterior σ over prior σ above {} flagged):", axcal::tol::PRIOR_DOMINATED_RATIO);
    for p in &id.priors {
        let flag = if p.prior_dominated { ": PRIOR-DOMINATED, the data add little to the data sheet" } else { "" };
        let (Some(value), Some(sd), Some(ratio)) = (p.posterior_value, p.posterior_sigma, p.ratio) else {
            println!(
                "  {}: prior {} ± {} {u}, posterior none (its DH row cannot be formed from the fitted axes)",
                p.parameter,
                p.prior_value,
                p.prior_sigma,
                u = p.unit
            );
            continue;
        };
        println!(
            "  {}: prior {} ± {} {u}, posterior {:.6} ± {:.6} {u} (ratio {:.3}){flag}",
            p.parameter,
            p.prior_value,
            p.prior_sigma,
            value,
            sd,
            ratio,
            u = p.unit
        );
    }
}
