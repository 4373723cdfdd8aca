use super::check_not_input;
use axcal::error::{Error, Result};
use axcal::geom::{Motion, Vec3};
use axcal::io::base_frame::{BaseModel, BASE_NOTE};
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
    /// dh (standard DH), mdh (modified DH, Craig), dh-deltas (per-joint
    /// deltas to the nominal DH in Universal Robots' calibration.conf
    /// convention; base frame), urdf, or json (the result with every derived field).
    #[arg(long, value_enum)]
    to: To,
    /// Table format for dh/mdh: md (Markdown) or csv.
    #[arg(long, value_enum, default_value = "md")]
    format: TableFormat,
    /// Write here instead of standard output (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Consecutive axes within this angle (deg) of parallel get Hayati's beta.
    #[arg(long, default_value_t = axcal::tol::PARALLEL_AXES_DEG, value_parser = super::parallel_deg)]
    parallel_deg: f64,
    /// Frame of every output: tracker, or base (the robot file's nominal base
    /// frame as registered on the calibration data and stored in the result;
    /// needs --robot). In the base frame DH/MDH tables are anchored to the base
    /// (θ₁, d₁ measured from it) at zero joint values, with a mounting row.
    #[arg(long, value_enum, default_value = "tracker")]
    frame: Frame,
    /// For --to dh: print nominal, calibrated, difference and 1σ per
    /// parameter (base frame; needs --robot with a nominal model).
    #[arg(long)]
    compare_nominal: bool,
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

/// `--to`: the output written.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum To {
    Dh,
    Mdh,
    DhDeltas,
    Urdf,
    Json,
}

/// `--format`: the DH/MDH table's format.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum TableFormat {
    Md,
    Csv,
}

/// `--frame`: the frame of every output.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Frame {
    Tracker,
    Base,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(out) = &a.out {
        // the robot's URDF too (`[nominal_urdf]`): read the robot file for its path
        let urdf = match &a.robot {
            Some(p) => axcal::io::read_robot(p)?.nominal_urdf,
            None => None,
        };
        let inputs: Vec<&std::path::Path> =
            [Some(a.from.as_path()), a.robot.as_deref(), a.update.as_deref(), urdf.as_deref()].into_iter().flatten().collect();
        check_not_input(out, &inputs)?;
    }
    let mut r = read_result(&a.from)?;
    r.fill_derived(a.parallel_deg).map_err(|e| e.located(&a.from, None))?;
    if let Some(field) = axcal::io::json::first_non_finite(&r) {
        return Err(Error::input(&a.from, None, format!("the derived {field} is not a finite number (degenerate axes)")));
    }
    let csv = match a.format {
        TableFormat::Md => false,
        TableFormat::Csv => true,
    };
    let base = a.frame == Frame::Base || a.compare_nominal || a.to == To::DhDeltas;
    let text = match a.to {
        To::Json if base => {
            r.base_frame = Some(base_model(&a, &r)?.section(&r, a.parallel_deg)?);
            axcal::io::json::to_string(&r).map_err(|e| Error::Options(e.to_string()))? + "\n"
        }
        To::Json => axcal::io::json::to_string(&r).map_err(|e| Error::Options(e.to_string()))? + "\n",
        To::Dh if a.compare_nominal => base_model(&a, &r)?.compare(&r, a.parallel_deg, csv)?,
        To::Dh | To::Mdh if base => {
            let b = base_model(&a, &r)?;
            let (mount, dh, mdh) = b.tables(&r, a.parallel_deg)?;
            let mut rb = r.clone();
            (rb.dh, rb.mdh) = (dh, mdh);
            let table = if a.to == To::Dh { dh_table(&rb, csv) } else { mdh_table(&rb, csv) };
            let u = &r.length_unit;
            if csv {
                format!("# {BASE_NOTE}\n# mounting (base_from_frame0): x,y,z {u} = {:.9},{:.9},{:.9}; roll,pitch,yaw deg = {:.9},{:.9},{:.9}\n{table}", mount.xyz[0], mount.xyz[1], mount.xyz[2], mount.rpy_deg[0], mount.rpy_deg[1], mount.rpy_deg[2])
            } else {
                format!("{BASE_NOTE}\n\nMounting (base_from_frame0): xyz = ({:.6}, {:.6}, {:.6}) {u}, rpy = ({:.6}, {:.6}, {:.6}) deg\n\n{table}", mount.xyz[0], mount.xyz[1], mount.xyz[2], mount.rpy_deg[0], mount.rpy_deg[1], mount.rpy_deg[2])
            }
        }
        To::Dh => dh_table(&r, csv),
        To::Mdh => mdh_table(&r, csv),
        To::DhDeltas => base_model(&a, &r)?.deltas()?,
        To::Urdf => urdf(&a, &r)?,
    };
    let text = match terms_note(&r, a.to) {
        Some(note) => {
            eprintln!("axcal: warning: {note}");
            with_note(a.to, csv, &text, &note)
        }
        None => text,
    };
    match a.out {
        Some(out) => write_atomic(&out, text.as_bytes()),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

/// The warning for an output that cannot carry the result's joint-angle
/// terms (every `--to` but json, which keeps the `terms` section), naming
/// them and the largest q-only correction over the calibration readings.
fn terms_note(r: &ResultFile, to: To) -> Option<String> {
    let t = r.terms.as_ref().filter(|t| !t.coefficients.is_empty())?;
    let what = match to {
        To::Urdf => "URDF",
        To::Dh | To::Mdh => "a DH table",
        To::DhDeltas => "a DH delta table",
        To::Json => return None, // the result itself, `terms` kept
    };
    let mut worst: Option<(f64, usize)> = None;
    for c in &t.curves {
        let m = c.correction.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if worst.is_none_or(|(w, _)| m > w) {
            worst = Some((m, c.joint));
        }
    }
    let size = match worst {
        Some((m, j)) => {
            let unit =
                if r.axes.get(j - 1).is_some_and(|a| a.kind == axcal::kin::JointKind::Prismatic) { r.length_unit.as_str() } else { "deg" };
            format!("; the largest q-only correction over the calibration readings is {m:.4} {unit} (joint {j})")
        }
        None => String::new(),
    };
    Some(format!(
        "the result has joint-angle terms ({}) that {what} cannot carry: this file holds the geometric model only, joint value = reading without the terms' correction{size}; verify and compensate with the result apply them",
        t.model
    ))
}

/// `text` with `note` as a comment the format allows: an XML comment after
/// the declaration (URDF), `#` lines (CSV tables, dh-deltas), a paragraph
/// ahead of a Markdown table.
fn with_note(to: To, csv: bool, text: &str, note: &str) -> String {
    match to {
        To::Urdf => {
            let c = format!("<!-- WARNING: {} -->\n", note.replace("--", "- -"));
            match text.strip_prefix("<?xml").and_then(|_| text.find("?>")) {
                Some(i) => {
                    let at = text[i..].find('\n').map_or(text.len(), |k| i + k + 1);
                    format!("{}{c}{}", &text[..at], &text[at..])
                }
                None => format!("{c}{text}"),
            }
        }
        To::DhDeltas => format!("# WARNING: {note}\n{text}"),
        To::Dh | To::Mdh | To::Json if csv => format!("# WARNING: {note}\n{text}"),
        To::Dh | To::Mdh | To::Json => format!("**Warning:** {note}.\n\n{text}"),
    }
}

/// joint, parameter, unit, nominal, calibrated, difference, 1σ
type CompareRow = (String, String, String, f64, f64, f64, Option<f64>);

/// The calibrated model in `--robot`'s base frame.
fn base_model(a: &Args, r: &ResultFile) -> Result<BaseModel> {
    let rp = a.robot.as_ref().ok_or_else(|| {
        Error::Options("the base frame (--frame base, --compare-nominal, dh-deltas) needs --robot R.toml with the nominal model".into())
    })?;
    BaseModel::new(axcal::io::read_robot(rp)?, rp, r, &a.from)
}

/// The base-frame outputs beyond the DH/MDH tables of [`BaseModel`].
trait BaseOutputs {
    fn compare(&self, r: &ResultFile, parallel_deg: f64, csv: bool) -> Result<String>;
    fn deltas(&self) -> Result<String>;
}

impl BaseOutputs for BaseModel {
    /// `--compare-nominal`: per joint and parameter, nominal, calibrated,
    /// calibrated − nominal (θ, α wrapped to ±180°) and 1σ.
    fn compare(&self, r: &ResultFile, parallel_deg: f64, csv: bool) -> Result<String> {
        let s = r.unit().to_mm();
        let u = r.length_unit.clone();
        let (mount, dh, _) = self.tables(r, parallel_deg)?;
        let wrap = |d: f64| axcal::geom::wrap_pi(d.to_radians()).to_degrees();
        let mut rows: Vec<CompareRow> = Vec::new();
        for (k, nm) in ["x", "y", "z"].iter().enumerate() {
            rows.push(("mounting".into(), (*nm).into(), u.clone(), 0.0, mount.xyz[k], mount.xyz[k], None));
        }
        for (k, nm) in ["roll", "pitch", "yaw"].iter().enumerate() {
            rows.push(("mounting".into(), (*nm).into(), "deg".into(), 0.0, mount.rpy_deg[k], wrap(mount.rpy_deg[k]), None));
        }
        for (i, (row, nom)) in dh.iter().zip(self.nominal()).enumerate() {
            let j = format!("{}", i + 1);
            let sd = row.std.as_ref();
            let (nt, nd, na, nal) = (nom.theta.to_degrees(), nom.d / s, nom.a / s, nom.alpha.to_degrees());
            rows.push((j.clone(), "theta".into(), "deg".into(), nt, row.theta, wrap(row.theta - nt), sd.map(|x| x.theta)));
            rows.push((j.clone(), "d".into(), u.clone(), nd, row.d, row.d - nd, sd.map(|x| x.d)));
            rows.push((j.clone(), "a".into(), u.clone(), na, row.a, row.a - na, sd.map(|x| x.a)));
            rows.push((j.clone(), "alpha".into(), "deg".into(), nal, row.alpha, wrap(row.alpha - nal), sd.map(|x| x.alpha)));
            if row.beta.is_some() || nom.beta.is_some() {
                let nb = nom.beta.unwrap_or(0.0).to_degrees();
                let b = row.beta.unwrap_or(0.0);
                rows.push((j.clone(), "beta".into(), "deg".into(), nb, b, b - nb, sd.and_then(|x| x.beta)));
            }
        }
        let mut out = String::new();
        if csv {
            let _ = writeln!(out, "# {BASE_NOTE}");
            let _ = writeln!(out, "joint,parameter,unit,nominal,calibrated,difference,std");
            for (j, p, un, n, c, d, sd) in &rows {
                let _ = writeln!(out, "{j},{p},{un},{n:.9},{c:.9},{d:.9},{}", sd.map_or(String::new(), |v| format!("{v:.9}")));
            }
        } else {
            let _ = writeln!(out, "{BASE_NOTE}\n");
            let _ =
                writeln!(out, "| joint | parameter | unit | nominal | calibrated | difference | 1σ |\n|---:|---|---|---:|---:|---:|---:|");
            for (j, p, un, n, c, d, sd) in &rows {
                let _ = writeln!(
                    out,
                    "| {j} | {p} | {un} | {n:.6} | {c:.6} | {d:+.6} | {} |",
                    sd.map_or("—".to_string(), |v| format!("{v:.6}"))
                );
            }
            let _ = writeln!(out, "\n1σ propagated from the axes' covariance (row 1's θ and d from axes 1-2's σ, taken independent); — where not identified or not given.");
        }
        Ok(out)
    }

    /// `--to dh-deltas`: Universal Robots' calibration.conf `[mounting]`
    /// layout (metres, radians; calibrated = nominal + delta, pure DH as UR
    /// stores it: no Hayati β unless two axes are exactly parallel), and an
    /// `[axcal]` section with what exact reproduction needs beyond it.
    fn deltas(&self) -> Result<String> {
        let (mount, t) = self.table(0.0)?;
        let nom = self.nominal();
        let n = t.rows.len();
        let list = |f: &dyn Fn(usize) -> f64| -> String { (0..n).map(|i| format!("{:.17e}", f(i))).collect::<Vec<_>>().join(", ") };
        let m = 1e-3;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# written by axcal {}: calibrated DH as deltas to the robot file's nominal DH, in the layout of Universal Robots'\n# calibration.conf. Per joint i (standard DH, A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha) [Ry(beta)]):\n#   theta_i = q_i + nominal theta_i + delta_theta[i], d_i = nominal d_i + delta_d[i], a_i = nominal a_i + delta_a[i],\n#   alpha_i = nominal alpha_i + delta_alpha[i]; q = physical joint values (controller's zero). Metres and radians.\n# Base frame: the nominal model's base registered on the calibration data; base_from_flange = mounting * A_1 ... A_n.\n# The last row is the nominal flange (not identified by target points): its deltas are 0.",
            env!("CARGO_PKG_VERSION")
        );
        // Nominally parallel consecutive axes (Hayati's case) in pure DH:
        // the common normal of two slightly skew axes lies far away, so
        // delta_d and delta_theta of such rows can be metres and tenths of
        // a radian; they compensate each other and the chain is exact.
        let parallel: Vec<String> = (0..n.saturating_sub(1))
            .filter(|&i| nom[i].alpha.sin().abs() < axcal::tol::PARALLEL_AXES_DEG.to_radians().sin())
            .map(|i| format!("{}-{}", i + 1, i + 2))
            .collect();
        if !parallel.is_empty() {
            let _ = writeln!(
                out,
                "# Joints {} are nominally parallel: pure DH puts the common normal of two slightly skew axes far along them, so\n#   those rows' delta_d / delta_theta (and the next row's) can be metres and tenths of a radian. They cancel: the chain\n#   is the calibrated one (multiplied out, these rows reproduce its predictions to 1e-9 relative: tests/urdf_dh.rs).",
                parallel.join(", ")
            );
        }
        let _ = writeln!(out, "[mounting]");
        let _ = writeln!(out, "delta_theta = [ {} ]", list(&|i| axcal::geom::wrap_pi(t.rows[i].theta - nom[i].theta)));
        let _ = writeln!(out, "delta_a = [ {} ]", list(&|i| (t.rows[i].a - nom[i].a) * m));
        let _ = writeln!(out, "delta_d = [ {} ]", list(&|i| (t.rows[i].d - nom[i].d) * m));
        let _ = writeln!(out, "delta_alpha = [ {} ]", list(&|i| axcal::geom::wrap_pi(t.rows[i].alpha - nom[i].alpha)));
        let _ =
            writeln!(out, "\n[axcal]\n# base_from_frame0 (the mounting correction: identity when axis 1 is the base z through its origin)");
        let tr = mount.translation.vector * m;
        let (ro, pi, ya) = mount.rotation.euler_angles();
        let _ = writeln!(out, "mounting_xyz = [ {:.17e}, {:.17e}, {:.17e} ]", tr.x, tr.y, tr.z);
        let _ = writeln!(out, "mounting_rpy = [ {ro:.17e}, {pi:.17e}, {ya:.17e} ]  # R = Rz(yaw) Ry(pitch) Rx(roll)");
        if t.rows.iter().chain(nom).any(|r| r.beta.is_some()) {
            let _ = writeln!(out, "delta_beta = [ {} ]", list(&|i| t.rows[i].beta.unwrap_or(0.0) - nom[i].beta.unwrap_or(0.0)));
        }
        let flange = t.frames[n];
        for (name, p) in &self.targets {
            let f = (flange.inverse() * Point3::from(*p)).coords * m;
            let _ = writeln!(out, "target.{} = [ {:.17e}, {:.17e}, {:.17e} ]  # in the flange frame", name, f.x, f.y, f.z);
        }
        Ok(out)
    }
}

fn urdf(a: &Args, r: &ResultFile) -> Result<String> {
    let robot = a.robot.as_ref().map(|p| axcal::io::read_robot(p)).transpose()?;
    if let (Some(rb), Some(rp)) = (&robot, &a.robot) {
        r.check_robot(rb, &a.from, rp)?;
    }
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
    let (export, note, tracker) = match a.frame {
        Frame::Tracker => (Motion::identity(), "the tracker frame".to_string(), None),
        Frame::Base => {
            let m = base_from_tracker()?;
            (
                m,
                "the robot's base frame (the nominal model's base, registered on the calibration data); link tracker = the tracker frame"
                    .to_string(),
                Some(m),
            )
        }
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
