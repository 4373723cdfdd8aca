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
    /// dh (standard DH), mdh (modified DH, Craig) or json (the result with every derived field).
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
        "json" => serde_json::to_string_pretty(&r).map_err(|e| Error::Options(e.to_string()))? + "\n",
        "dh" => dh_table(&r, csv),
        "mdh" => mdh_table(&r, csv),
        other => return Err(Error::Options(format!("--to '{other}': use dh, mdh or json"))),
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

fn dh_table(r: &ResultFile, csv: bool) -> String {
    let u = &r.length_unit;
    let mut s = String::new();
    if csv {
        let _ = writeln!(s, "joint,theta_deg,d_{u},a_{u},alpha_deg,beta_deg,parallel");
        for row in &r.dh {
            let _ = writeln!(
                s,
                "{},{:.9},{:.9},{:.9},{:.9},{},{}",
                row.joint,
                row.theta,
                row.d,
                row.a,
                row.alpha,
                fmt_beta(row.beta),
                row.parallel
            );
        }
    } else {
        let _ = writeln!(s, "| joint | theta (deg) | d ({u}) | a ({u}) | alpha (deg) | beta (deg) |\n|---:|---:|---:|---:|---:|---:|");
        for row in &r.dh {
            let _ = writeln!(
                s,
                "| {} | {:.6} | {:.6} | {:.6} | {:.6} | {} |",
                row.joint,
                row.theta,
                row.d,
                row.a,
                row.alpha,
                fmt_beta(row.beta)
            );
        }
    }
    s
}

fn mdh_table(r: &ResultFile, csv: bool) -> String {
    let u = &r.length_unit;
    let mut s = String::new();
    if csv {
        let _ = writeln!(s, "joint,alpha_prev_deg,a_prev_{u},beta_prev_deg,theta_deg,d_{u},parallel");
        for row in &r.mdh {
            let _ = writeln!(
                s,
                "{},{:.9},{:.9},{},{:.9},{:.9},{}",
                row.joint,
                row.alpha,
                row.a,
                fmt_beta(row.beta),
                row.theta,
                row.d,
                row.parallel
            );
        }
    } else {
        let _ = writeln!(
            s,
            "| joint | alpha(i-1) (deg) | a(i-1) ({u}) | beta(i-1) (deg) | theta (deg) | d ({u}) |\n|---:|---:|---:|---:|---:|---:|"
        );
        for row in &r.mdh {
            let _ = writeln!(
                s,
                "| {} | {:.6} | {:.6} | {} | {:.6} | {:.6} |",
                row.joint,
                row.alpha,
                row.a,
                fmt_beta(row.beta),
                row.theta,
                row.d
            );
        }
    }
    s
}
