use super::check_not_input;
use axcal::error::{Error, Result};
use axcal::geom::{Motion, Vec3};
use axcal::io::{align_chains, at_zero_reading, read_result, read_urdf, to_urdf, update_urdf, write_atomic, ResultFile, UrdfSpec};
use axcal::kin::{Chain, Joint};
use nalgebra::Point3;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Result file (JSON); only `axes` is required.
    #[arg(long)]
    from: PathBuf,
    /// dh (standard DH), mdh (modified DH, Craig), urdf, or json (the result with every derived field).
    #[arg(long)]
    to: String,
    /// Table format for dh/mdh: md (Markdown) or csv.
    #[arg(long, default_value = "md")]
    format: String,
    /// Write here instead of standard output (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Consecutive axes within this angle (deg) of parallel get Hayati's beta.
    #[arg(long, default_value_t = axcal::tol::PARALLEL_AXES_DEG)]
    parallel_deg: f64,
    /// URDF frame: tracker, or base (the nominal model's base frame, from the
    /// registration stored in the result; needs --robot).
    #[arg(long, default_value = "tracker")]
    frame: String,
    /// Robot file: for --frame base (its nominal model), URDF joint limits
    /// ([[limits]]) and --update.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// For --to urdf: write the calibrated kinematics into this nominal URDF
    /// (its links, visuals, inertias and names kept; only the movable joints'
    /// origins change). Implies --frame base; needs --robot.
    #[arg(long)]
    update: Option<PathBuf>,
    /// For --update: the URDF link the chain ends at (default: the leaf with
    /// the most movable joints).
    #[arg(long)]
    tip: Option<String>,
}

pub fn run(a: Args) -> Result<()> {
    let mut r = read_result(&a.from)?;
    r.fill_derived(a.parallel_deg)?;
    let csv = match a.format.as_str() {
        "md" => false,
        "csv" => true,
        other => return Err(Error::Options(format!("--format '{other}': use md or csv"))),
    };
    let text = match a.to.as_str() {
        "json" => axcal::io::json::to_string(&r).map_err(|e| Error::Options(e.to_string()))? + "\n",
        "dh" => dh_table(&r, csv),
        "mdh" => mdh_table(&r, csv),
        "urdf" => urdf(&a, &r)?,
        other => return Err(Error::Options(format!("--to '{other}': use dh, mdh, urdf or json"))),
    };
    match a.out {
        Some(out) => {
            check_not_input(&out, &[&a.from])?;
            write_atomic(&out, text.as_bytes())
        }
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

fn urdf(a: &Args, r: &ResultFile) -> Result<String> {
    let robot = a.robot.as_ref().map(|p| axcal::io::read_robot(p)).transpose()?;
    let (chain0, targets0) = at_zero_reading(&r.model());
    let base_from_tracker = || -> Result<Motion> {
        let robot =
            robot.as_ref().ok_or_else(|| Error::Options("--frame base and --update need --robot R.toml (the nominal model)".into()))?;
        Ok(r.registration(robot)
            .ok_or_else(|| Error::input(&a.from, None, "the result holds no nominal registration (identify with a robot file that has a nominal model): the base frame is not available"))?
            .tracker_from_base
            .inverse())
    };
    let in_frame = |m: &Motion| -> (Chain, Vec<(String, Vec3)>) {
        let c = Chain { joints: chain0.joints.iter().map(|j| Joint { kind: j.kind, line: j.line.transformed(m) }).collect() };
        (c, targets0.iter().map(|(n, t)| (n.clone(), (m * Point3::from(*t)).coords)).collect())
    };
    if let Some(up) = &a.update {
        if a.frame != "base" && a.frame != "tracker" {
            return Err(Error::Options(format!("--frame '{}': use tracker or base", a.frame)));
        }
        let robot = robot.as_ref().ok_or_else(|| Error::Options("--update needs --robot R.toml (the nominal model)".into()))?;
        let u = read_urdf(up)?;
        let uc = u.chain(a.tip.as_deref(), Some(&robot.joints))?;
        let (nominal_root, _, _) = u.nominal(&uc);
        let reg = r.registration(robot).ok_or_else(|| {
            Error::input(&a.from, None, "the result holds no nominal registration (identify with a robot file that has a nominal model): --update needs the base frame")
        })?;
        // base_from_root: the URDF's nominal chain on the robot file's.
        let (base_from_root, worst) = align_chains(&nominal_root, &reg.chain_base)
            .ok_or_else(|| Error::Degenerate("cannot align the URDF's chain with the robot file's nominal model".into()))?;
        if worst > axcal::io::NOMINAL_MATCH_MM {
            return Err(Error::input(
                up,
                None,
                format!("this URDF's chain {} → {} is not the robot file's nominal model (they differ by {worst:.3} mm at their axes; zero offsets, senses or lengths disagree)", uc.root, uc.tip),
            ));
        }
        let root_from_tracker = base_from_root.inverse() * reg.tracker_from_base.inverse();
        let (c, t) = in_frame(&root_from_tracker);
        return update_urdf(&u, &uc, &c, &t, &root_from_tracker);
    }
    let limits = robot.as_ref().map(|r| r.limits.clone()).unwrap_or_default();
    let (export, note, tracker) = match a.frame.as_str() {
        "tracker" => (Motion::identity(), "the tracker frame".to_string(), None),
        "base" => {
            let m = base_from_tracker()?;
            (
                m,
                "the robot's base frame (the nominal model's base, registered on the calibration data); link tracker = the tracker frame"
                    .to_string(),
                Some(m),
            )
        }
        other => return Err(Error::Options(format!("--frame '{other}': use tracker or base"))),
    };
    let (c, t) = in_frame(&export);
    to_urdf(&UrdfSpec { name: "axcal_calibrated", chain: &c, targets: &t, limits: &limits, tracker, frame_note: &note })
}

fn fmt_beta(b: Option<f64>) -> String {
    b.map_or(String::new(), |b| format!("{b:.6}"))
}

fn pm(v: f64, sd: Option<f64>, prec: usize) -> String {
    match sd {
        Some(sd) => format!("{v:.prec$} ± {sd:.prec$}"),
        None => format!("{v:.prec$}"),
    }
}

fn dh_table(r: &ResultFile, csv: bool) -> String {
    let u = &r.length_unit;
    let mut s = String::new();
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.9}"));
    if csv {
        let _ = writeln!(
            s,
            "joint,theta_deg,d_{u},a_{u},alpha_deg,beta_deg,parallel,theta_std_deg,d_std_{u},a_std_{u},alpha_std_deg,beta_std_deg"
        );
        for row in &r.dh {
            let sd = row.std.as_ref();
            let _ = writeln!(
                s,
                "{},{:.9},{:.9},{:.9},{:.9},{},{},{},{},{},{},{}",
                row.joint,
                row.theta,
                row.d,
                row.a,
                row.alpha,
                fmt_beta(row.beta),
                row.parallel,
                opt(sd.map(|x| x.theta)),
                opt(sd.map(|x| x.d)),
                opt(sd.map(|x| x.a)),
                opt(sd.map(|x| x.alpha)),
                opt(sd.and_then(|x| x.beta))
            );
        }
    } else {
        let _ = writeln!(s, "| joint | theta (deg) | d ({u}) | a ({u}) | alpha (deg) | beta (deg) |\n|---:|---:|---:|---:|---:|---:|");
        for row in &r.dh {
            let sd = row.std.as_ref();
            let beta = row.beta.map_or(String::new(), |b| pm(b, sd.and_then(|x| x.beta), 6));
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                row.joint,
                pm(row.theta, sd.map(|x| x.theta), 6),
                pm(row.d, sd.map(|x| x.d), 4),
                pm(row.a, sd.map(|x| x.a), 4),
                pm(row.alpha, sd.map(|x| x.alpha), 6),
                beta
            );
        }
        if r.dh.iter().any(|d| d.std.is_some()) {
            let _ = writeln!(s, "\n± is 1σ, propagated from the axes' covariance.");
        }
    }
    s
}

fn mdh_table(r: &ResultFile, csv: bool) -> String {
    let u = &r.length_unit;
    let mut s = String::new();
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.9}"));
    if csv {
        let _ = writeln!(s, "joint,alpha_prev_deg,a_prev_{u},beta_prev_deg,theta_deg,d_{u},parallel,alpha_prev_std_deg,a_prev_std_{u},beta_prev_std_deg,theta_std_deg,d_std_{u}");
        for row in &r.mdh {
            let sd = row.std.as_ref();
            let _ = writeln!(
                s,
                "{},{:.9},{:.9},{},{:.9},{:.9},{},{},{},{},{},{}",
                row.joint,
                row.alpha,
                row.a,
                fmt_beta(row.beta),
                row.theta,
                row.d,
                row.parallel,
                opt(sd.map(|x| x.alpha)),
                opt(sd.map(|x| x.a)),
                opt(sd.and_then(|x| x.beta)),
                opt(sd.map(|x| x.theta)),
                opt(sd.map(|x| x.d))
            );
        }
    } else {
        let _ = writeln!(
            s,
            "| joint | alpha(i-1) (deg) | a(i-1) ({u}) | beta(i-1) (deg) | theta (deg) | d ({u}) |\n|---:|---:|---:|---:|---:|---:|"
        );
        for row in &r.mdh {
            let sd = row.std.as_ref();
            let beta = row.beta.map_or(String::new(), |b| pm(b, sd.and_then(|x| x.beta), 6));
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                row.joint,
                pm(row.alpha, sd.map(|x| x.alpha), 6),
                pm(row.a, sd.map(|x| x.a), 4),
                beta,
                pm(row.theta, sd.map(|x| x.theta), 6),
                pm(row.d, sd.map(|x| x.d), 4)
            );
        }
        if r.mdh.iter().any(|d| d.std.is_some()) {
            let _ = writeln!(s, "\n± is 1σ, propagated from the axes' covariance.");
        }
    }
    s
}
