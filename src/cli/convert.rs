use super::check_not_input;
use axcal::error::{Error, Result};
use axcal::io::{read_result, write_atomic, ResultFile};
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
    /// Robot file, for --frame base.
    #[arg(long)]
    robot: Option<PathBuf>,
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
        "urdf" => {
            let export_from_tracker = match a.frame.as_str() {
                "tracker" => axcal::geom::Motion::identity(),
                "base" => {
                    let rp =
                        a.robot.as_ref().ok_or_else(|| Error::Options("--frame base needs --robot R.toml (the nominal model)".into()))?;
                    let robot = axcal::io::read_robot(rp)?;
                    r.registration(&robot)
                        .ok_or_else(|| {
                            Error::input(&a.from, None, "the result holds no nominal registration: --frame base is not available")
                        })?
                        .tracker_from_base
                        .inverse()
                }
                other => return Err(Error::Options(format!("--frame '{other}': use tracker or base"))),
            };
            axcal::io::to_urdf("axcal_calibrated", &r.chain(), &r.target_list(), &export_from_tracker)
        }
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
