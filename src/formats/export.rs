//! `axcal convert`'s outputs from a result file: DH/MDH tables (tracker or
//! base frame, Markdown or CSV), the nominal comparison, Universal Robots'
//! DH deltas, URDF (new, or a nominal URDF updated) and the result JSON with
//! every derived field. One function, [`export`], used by the CLI and the
//! Python module so that both give the same bytes.

use crate::calib::Robot;
use crate::error::{Error, Result};
use crate::formats::base_frame::{BaseModel, BASE_NOTE};
use crate::formats::result::ResultFile;
use crate::formats::urdf::{align_chains, at_zero_reading, to_urdf, update_urdf, Urdf, UrdfSpec, NOMINAL_MATCH_MM};
use crate::geom::{Motion, Vec3};
use crate::kin::{Chain, Joint};
use nalgebra::Point3;
use std::fmt::Write as _;
use std::path::Path;

crate::choice! {
    /// What is written (`convert --to`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum ExportKind ("--to", "dh, mdh, dh-deltas, urdf, json or joint-table") {
        /// Standard DH (Hayati's β on nearly parallel axes).
        Dh => ["dh"],
        /// Modified DH (Craig).
        Mdh => ["mdh"],
        /// Per-joint deltas to the nominal DH, Universal Robots' calibration.conf layout.
        DhDeltas => ["dh-deltas"],
        /// URDF.
        Urdf => ["urdf"],
        /// The result with every derived field.
        Json => ["json"],
        /// The `curve` tables, one row per knot: a per-axis compensation table (CSV).
        JointTable => ["joint-table"],
    }
}

impl ExportKind {
    /// Whether the output is always in the robot file's base frame (else
    /// in `--frame`'s).
    pub const fn always_base(self) -> bool {
        match self {
            ExportKind::DhDeltas => true,
            ExportKind::Dh | ExportKind::Mdh | ExportKind::Urdf | ExportKind::Json | ExportKind::JointTable => false,
        }
    }

    /// Whether the output reads the robot file whatever the frame (the
    /// base frame's nominal, URDF joint limits).
    pub const fn uses_robot(self) -> bool {
        match self {
            ExportKind::DhDeltas | ExportKind::Urdf => true,
            ExportKind::Dh | ExportKind::Mdh | ExportKind::Json | ExportKind::JointTable => false,
        }
    }
}

crate::choice! {
    /// The format of a DH/MDH table (`convert --format`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum TableFormat ("--format", "md or csv") {
        /// Markdown.
        Md => ["md"],
        /// Comma-separated values.
        Csv => ["csv"],
    }
}

crate::choice! {
    /// The frame of every output (`convert --frame`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum ExportFrame ("--frame", "tracker or base") {
        /// The tracker's frame, as identified.
        Tracker => ["tracker"],
        /// The robot file's nominal base frame as registered on the calibration data.
        Base => ["base"],
    }
}

/// The options of one export; paths only name files in messages.
pub struct ExportOptions<'a> {
    pub to: ExportKind,
    /// The DH/MDH tables' format.
    pub format: TableFormat,
    pub frame: ExportFrame,
    /// For DH: nominal, calibrated, difference and 1σ per parameter.
    pub compare_nominal: bool,
    pub parallel_deg: f64,
    /// The robot file and its path (base frame, URDF limits, `update`).
    pub robot: Option<(&'a Robot, &'a Path)>,
    /// A nominal URDF to write the calibrated kinematics into, and its path.
    pub update: Option<(&'a Urdf, &'a Path)>,
    /// For `update`: the link the chain ends at.
    pub tip: Option<&'a str>,
}

/// An export's text and the warning that goes with it (an output that
/// cannot carry the result's joint-angle terms), also written into the text
/// as a comment the format allows.
pub struct Export {
    pub text: String,
    pub warning: Option<String>,
}

/// Fills the derived fields of a result read from `from` (DH, MDH, at
/// `parallel_deg`) and refuses one whose derived values are not finite.
pub fn prepare(r: &mut ResultFile, from: &Path, parallel_deg: f64) -> Result<()> {
    r.fill_derived(parallel_deg).map_err(|e| e.located(from, None))?;
    if let Some(field) = crate::io::json::first_non_finite(&*r) {
        return Err(Error::input(from, None, format!("the derived {field} is not a finite number (degenerate axes)")));
    }
    Ok(())
}

/// The text `convert` writes for `r` (already [`prepare`]d), read from `from`.
pub fn export(r: &ResultFile, from: &Path, o: &ExportOptions) -> Result<Export> {
    let csv = match o.format {
        TableFormat::Md => false,
        TableFormat::Csv => true,
    };
    let base = o.frame == ExportFrame::Base || o.compare_nominal || o.to.always_base();
    let json = |r: &ResultFile| crate::io::json::to_string(r).map_err(|e| Error::Options(e.to_string())).map(|s| s + "\n");
    let text = match o.to {
        ExportKind::Json if base => {
            let mut r = r.clone();
            r.base_frame = Some(base_model(o, &r, from)?.section(&r, o.parallel_deg)?);
            json(&r)?
        }
        ExportKind::Json => json(r)?,
        ExportKind::Dh if o.compare_nominal => compare(&base_model(o, r, from)?, r, o.parallel_deg, csv)?,
        ExportKind::Dh | ExportKind::Mdh if base => {
            let b = base_model(o, r, from)?;
            let (mount, dh, mdh) = b.tables(r, o.parallel_deg)?;
            let mut rb = r.clone();
            (rb.dh, rb.mdh) = (dh, mdh);
            let table = if o.to == ExportKind::Dh { dh_table(&rb, csv) } else { mdh_table(&rb, csv) };
            let u = &r.length_unit;
            let note = match b.uncarried_note(o.parallel_deg)? {
                Some(w) if csv => format!("{BASE_NOTE}\n# WARNING: {w}"),
                Some(w) => format!("{BASE_NOTE}\n\n**Warning:** {w}"),
                None => BASE_NOTE.to_string(),
            };
            if csv {
                format!("# {note}\n# mounting (base_from_frame0): x,y,z {u} = {:.9},{:.9},{:.9}; roll,pitch,yaw deg = {:.9},{:.9},{:.9}\n{table}", mount.xyz[0], mount.xyz[1], mount.xyz[2], mount.rpy_deg[0], mount.rpy_deg[1], mount.rpy_deg[2])
            } else {
                format!(
                    "{note}\n\nMounting (base_from_frame0): xyz = ({:.6}, {:.6}, {:.6}) {u}, rpy = ({:.6}, {:.6}, {:.6}) deg\n\n{table}",
                    mount.xyz[0], mount.xyz[1], mount.xyz[2], mount.rpy_deg[0], mount.rpy_deg[1], mount.rpy_deg[2]
                )
            }
        }
        ExportKind::Dh => dh_table(r, csv),
        ExportKind::Mdh => mdh_table(r, csv),
        ExportKind::DhDeltas => deltas(&base_model(o, r, from)?)?,
        ExportKind::Urdf => urdf(o, r, from)?,
        ExportKind::JointTable => joint_table(r, from)?,
    };
    Ok(match terms_note(r, o.to) {
        Some(note) => Export { text: with_note(o.to, csv, &text, &note), warning: Some(note) },
        None => Export { text, warning: None },
    })
}

/// The calibrated model in the robot file's base frame.
fn base_model(o: &ExportOptions, r: &ResultFile, from: &Path) -> Result<BaseModel> {
    let (robot, rp) = o.robot.ok_or_else(|| {
        Error::Options("the base frame (--frame base, --compare-nominal, dh-deltas) needs --robot R.toml with the nominal model".into())
    })?;
    BaseModel::new(robot.clone(), rp, r, from)
}

fn urdf(o: &ExportOptions, r: &ResultFile, from: &Path) -> Result<String> {
    if let Some((rb, rp)) = o.robot {
        r.check_robot(rb, from, rp)?;
    }
    let (chain0, targets0) = at_zero_reading(&r.model());
    let base_from_tracker = || -> Result<Motion> {
        let (robot, rp) =
            o.robot.ok_or_else(|| Error::Options("--frame base and --update need --robot R.toml (the nominal model)".into()))?;
        Ok(r.base_registration(robot, rp, Some(from), "--frame base needs the base frame")?.tracker_from_base.inverse())
    };
    let in_frame = |m: &Motion| -> (Chain, Vec<(String, Vec3)>) {
        let c = Chain { joints: chain0.joints.iter().map(|j| Joint { kind: j.kind, line: j.line.transformed(m) }).collect() };
        (c, targets0.iter().map(|(n, t)| (n.clone(), (m * Point3::from(*t)).coords)).collect())
    };
    if let Some((u, up)) = o.update {
        let (robot, rp) = o.robot.ok_or_else(|| Error::Options("--update needs --robot R.toml (the nominal model)".into()))?;
        if let Some(t) = o.tip.filter(|t| !u.links.iter().any(|l| l == t)) {
            // an option's word, not the URDF's fault: refused as the option
            return Err(Error::Options(format!("--tip '{}': {} has no link of that name", crate::error::cut(t, 40), up.display())));
        }
        let uc = u.chain(o.tip, Some(&robot.joints))?;
        let (nominal_root, _, _) = u.nominal(&uc);
        let reg = r.base_registration(robot, rp, Some(from), "--update needs the base frame")?;
        // base_from_root: the URDF's nominal chain on the robot file's.
        let (base_from_root, worst) = align_chains(&nominal_root, &reg.chain_base)
            .ok_or_else(|| Error::Degenerate("cannot align the URDF's chain with the robot file's nominal model".into()))?;
        if worst > NOMINAL_MATCH_MM {
            return Err(Error::input(
                up,
                None,
                format!("this URDF's chain {} → {} is not the robot file's nominal model (they differ by {worst:.3} mm at their axes; zero offsets, senses or lengths disagree)", uc.root, uc.tip),
            ));
        }
        let root_from_tracker = base_from_root.inverse() * reg.tracker_from_base.inverse();
        let (c, t) = in_frame(&root_from_tracker);
        return update_urdf(u, &uc, &c, &t, &root_from_tracker);
    }
    let limits = o.robot.map(|(r, _)| r.limits.clone()).unwrap_or_default();
    let (export, note, tracker) = match o.frame {
        ExportFrame::Tracker => (Motion::identity(), "the tracker frame".to_string(), None),
        ExportFrame::Base => {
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

/// The warning for an output that cannot carry the result's joint-angle
/// terms (every `--to` but json, which keeps the `terms` section), naming
/// them and the largest q-only correction over the calibration readings.
fn terms_note(r: &ResultFile, to: ExportKind) -> Option<String> {
    let what = match to {
        ExportKind::Urdf => "URDF",
        ExportKind::Dh | ExportKind::Mdh => "a DH table",
        ExportKind::DhDeltas => "a DH delta table",
        ExportKind::Json | ExportKind::JointTable => return None, // the result itself, `terms` kept; the tables themselves
    };
    let tables = r.joint_tables.as_ref().filter(|t| !t.tables.is_empty()).map(|t| {
        let j: Vec<String> = t.tables.iter().map(|x| x.joint.to_string()).collect();
        format!(
            "the result has curve tables on joint(s) {} that {what} cannot carry: this file holds the geometric model only; convert --to joint-table writes the tables, verify and compensate with the result apply them",
            j.join(", ")
        )
    });
    let Some(t) = r.terms.as_ref().filter(|t| !t.coefficients.is_empty()) else { return tables };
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
                if r.axes.get(j - 1).is_some_and(|a| a.kind == crate::kin::JointKind::Prismatic) { r.length_unit.as_str() } else { "deg" };
            format!("; the largest q-only correction over the calibration readings is {m:.4} {unit} (joint {j})")
        }
        None => String::new(),
    };
    let note = format!(
        "the result has joint-angle terms ({}) that {what} cannot carry: this file holds the geometric model only, joint value = reading without the terms' correction{size}; verify and compensate with the result apply them",
        t.model
    );
    Some(match tables {
        Some(c) => format!("{note}; {c}"),
        None => note,
    })
}

/// `convert --to joint-table`: every `curve` table at its knots (CSV, docs/formats.md "Curve tables").
fn joint_table(r: &ResultFile, from: &Path) -> Result<String> {
    let t = r.joint_tables.as_ref().filter(|t| !t.tables.is_empty()).ok_or_else(|| {
        Error::input(from, None, "the result has no curve tables (identify --terms J:curve...): nothing for a joint table")
    })?;
    let mut out = String::new();
    let _ = writeln!(out, "# axcal joint table: per-axis correction tables of {}", from.display());
    let _ = writeln!(
        out,
        "# sign: the joint's true value is its reading plus correction (theta = q + correction(q)); to reach a value v command about v - correction(v)"
    );
    let _ = writeln!(
        out,
        "# units: reading, correction, shape and std in the row's unit (deg for a revolute joint, the result's length unit {} for a prismatic one)",
        r.length_unit
    );
    let _ = writeln!(
        out,
        "# correction: with this result's kinematics (its constant, and with a scale term its linear part, belong to them); shape: the correction without them, std its 1σ"
    );
    for jt in &t.tables {
        let _ = writeln!(
            out,
            "# joint {}: calibrated range {:.6}..{:.6} {u} (not extrapolated){}, knots every {:.6} {u}",
            jt.joint,
            jt.range[0],
            jt.range[1],
            if jt.periodic { ", periodic" } else { "" },
            jt.spacing,
            u = if jt.unit == "deg" { "deg" } else { r.length_unit.as_str() }
        );
    }
    out.push_str(
        "joint,unit,reading,correction,shape,std
",
    );
    for jt in &t.tables {
        let unit = if jt.unit == "deg" { "deg" } else { r.length_unit.as_str() };
        for row in &jt.table {
            let std = row.std.map_or_else(String::new, |s| format!("{s:.9}"));
            let _ = writeln!(out, "{},{unit},{:.9},{:.9},{:.9},{std}", jt.joint, row.q, row.correction, row.shape);
        }
    }
    Ok(out)
}

/// `text` with `note` as a comment the format allows: an XML comment after
/// the declaration (URDF), `#` lines (CSV tables, dh-deltas), a paragraph
/// ahead of a Markdown table.
fn with_note(to: ExportKind, csv: bool, text: &str, note: &str) -> String {
    match to {
        ExportKind::Urdf => {
            let c = format!("<!-- WARNING: {} -->\n", note.replace("--", "- -"));
            match text.strip_prefix("<?xml").and_then(|_| text.find("?>")) {
                Some(i) => {
                    let at = text[i..].find('\n').map_or(text.len(), |k| i + k + 1);
                    format!("{}{c}{}", &text[..at], &text[at..])
                }
                None => format!("{c}{text}"),
            }
        }
        ExportKind::DhDeltas => format!("# WARNING: {note}\n{text}"),
        ExportKind::Dh | ExportKind::Mdh | ExportKind::Json | ExportKind::JointTable if csv => format!("# WARNING: {note}\n{text}"),
        ExportKind::Dh | ExportKind::Mdh | ExportKind::Json | ExportKind::JointTable => format!("**Warning:** {note}.\n\n{text}"),
    }
}

/// joint, parameter, unit, nominal, calibrated, difference, 1σ
type CompareRow = (String, String, String, f64, f64, f64, Option<f64>);

/// `--compare-nominal`: per joint and parameter, nominal, calibrated,
/// calibrated − nominal (θ, α wrapped to ±180°) and 1σ.
fn compare(base: &BaseModel, r: &ResultFile, parallel_deg: f64, csv: bool) -> Result<String> {
    let s = r.unit().to_mm();
    let u = r.length_unit.clone();
    let (mount, dh, _) = base.tables(r, parallel_deg)?;
    let warn = base.uncarried_note(parallel_deg)?;
    let wrap = |d: f64| crate::geom::wrap_pi(d.to_radians()).to_degrees();
    let mut rows: Vec<CompareRow> = Vec::new();
    for (k, nm) in ["x", "y", "z"].iter().enumerate() {
        rows.push(("mounting".into(), (*nm).into(), u.clone(), 0.0, mount.xyz[k], mount.xyz[k], None));
    }
    for (k, nm) in ["roll", "pitch", "yaw"].iter().enumerate() {
        rows.push(("mounting".into(), (*nm).into(), "deg".into(), 0.0, mount.rpy_deg[k], wrap(mount.rpy_deg[k]), None));
    }
    for (i, (row, nom)) in dh.iter().zip(base.nominal()).enumerate() {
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
        if let Some(w) = &warn {
            let _ = writeln!(out, "# WARNING: {w}");
        }
        let _ = writeln!(out, "joint,parameter,unit,nominal,calibrated,difference,std");
        for (j, p, un, n, c, d, sd) in &rows {
            let _ = writeln!(out, "{j},{p},{un},{n:.9},{c:.9},{d:.9},{}", sd.map_or(String::new(), |v| format!("{v:.9}")));
        }
    } else {
        let _ = writeln!(out, "{BASE_NOTE}\n");
        if let Some(w) = &warn {
            let _ = writeln!(out, "**Warning:** {w}\n");
        }
        let _ = writeln!(out, "| joint | parameter | unit | nominal | calibrated | difference | 1σ |\n|---:|---|---|---:|---:|---:|---:|");
        for (j, p, un, n, c, d, sd) in &rows {
            let _ =
                writeln!(out, "| {j} | {p} | {un} | {n:.6} | {c:.6} | {d:+.6} | {} |", sd.map_or("—".to_string(), |v| format!("{v:.6}")));
        }
        let _ = writeln!(out, "\n1σ propagated from the axes' covariance (row 1's θ and d from axes 1-2's σ, taken independent); — where not identified or not given.");
    }
    Ok(out)
}

/// `--to dh-deltas`: Universal Robots' calibration.conf `[mounting]`
/// layout (metres, radians; calibrated = nominal + delta, pure DH as UR
/// stores it: no Hayati β unless two axes are exactly parallel), and an
/// `[axcal]` section with what exact reproduction needs beyond it.
fn deltas(base: &BaseModel) -> Result<String> {
    let (mount, t) = base.table(0.0)?;
    let nom = base.nominal();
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
        .filter(|&i| nom[i].alpha.sin().abs() < crate::tol::PARALLEL_AXES_DEG.to_radians().sin())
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
    let _ = writeln!(out, "delta_theta = [ {} ]", list(&|i| crate::geom::wrap_pi(t.rows[i].theta - nom[i].theta)));
    let _ = writeln!(out, "delta_a = [ {} ]", list(&|i| (t.rows[i].a - nom[i].a) * m));
    let _ = writeln!(out, "delta_d = [ {} ]", list(&|i| (t.rows[i].d - nom[i].d) * m));
    let _ = writeln!(out, "delta_alpha = [ {} ]", list(&|i| crate::geom::wrap_pi(t.rows[i].alpha - nom[i].alpha)));
    let _ = writeln!(out, "\n[axcal]\n# base_from_frame0 (the mounting correction: identity when axis 1 is the base z through its origin)");
    let tr = mount.translation.vector * m;
    let (ro, pi, ya) = mount.rotation.euler_angles();
    let _ = writeln!(out, "mounting_xyz = [ {:.17e}, {:.17e}, {:.17e} ]", tr.x, tr.y, tr.z);
    let _ = writeln!(out, "mounting_rpy = [ {ro:.17e}, {pi:.17e}, {ya:.17e} ]  # R = Rz(yaw) Ry(pitch) Rx(roll)");
    if t.rows.iter().chain(nom).any(|r| r.beta.is_some()) {
        let _ = writeln!(out, "delta_beta = [ {} ]", list(&|i| t.rows[i].beta.unwrap_or(0.0) - nom[i].beta.unwrap_or(0.0)));
    }
    let flange = t.frames[n];
    for (name, p) in &base.targets {
        let f = (flange.inverse() * Point3::from(*p)).coords * m;
        let _ = writeln!(out, "target.{} = [ {:.17e}, {:.17e}, {:.17e} ]  # in the flange frame", name, f.x, f.y, f.z);
    }
    Ok(out)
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
