use super::check_not_input;
use axcal::calib::compensate_pose::{
    compensate_pose, has_direction, pose, rotation_from_quaternion, rotation_from_rpy, rpy_of, PoseModel, PoseSetup, TOOL_FRAME_NOTE,
};
use axcal::calib::{compensate_row_approach, nominal_ik, Registration, Robot, RowStatus};
use axcal::error::{quote, Error, Result};
use axcal::formats::{read_result, read_robot};
use axcal::geom::Vec3;
use axcal::io::{read_text, write_atomic};
use axcal::kin::JointKind;
use nalgebra::UnitQuaternion;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// Robot file (TOML) with the nominal model the controller uses.
    #[arg(long)]
    robot: PathBuf,
    /// Result of `axcal identify` (JSON) holding the nominal registration.
    #[arg(long)]
    result: PathBuf,
    /// Desired positions (CSV): id, target, x, y, z in the robot's base frame
    /// (length unit), optional q1..qN seed (else the nominal IK from home),
    /// optional dir1..dirN approach signs. Or desired poses: id, tool (a
    /// [[tool]] of the robot file), x, y, z and rx, ry, rz (degrees, R =
    /// Rz(rz)·Ry(ry)·Rx(rx)) or qw, qx, qy, qz (docs/formats.md).
    #[arg(long)]
    targets: PathBuf,
    /// Write the CSV here instead of standard output (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// A solve whose residual exceeds this (µm) is reported unreachable.
    #[arg(long, default_value_t = 1.0, value_parser = tol_um)]
    tol_um: f64,
    /// Poses: an orientation error beyond this (µrad) is not reached.
    #[arg(long, default_value_t = 1.0, value_parser = tol_um)]
    tol_urad: f64,
    /// Poses: axes within this of parallel get Hayati's β in the calibrated
    /// flange frame's DH rows (as `convert --parallel-deg`).
    #[arg(long, default_value_t = axcal::tol::PARALLEL_AXES_DEG, value_parser = super::parallel_deg)]
    parallel_deg: f64,
    /// A solution whose position Jacobian's smallest singular value is below
    /// this (length unit of target motion per radian, or per length unit for
    /// prismatic joints) is reported near a singularity.
    #[arg(long, default_value_t = 10.0)]
    singular: f64,
}

fn tol_um(s: &str) -> std::result::Result<f64, String> {
    let v = super::positive(s)?;
    axcal::limits::check_range(v, axcal::limits::TOL_UM_RANGE, "the tolerance")
}

/// How a pose file gives its orientations.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Orientation {
    /// rx, ry, rz in degrees, R = Rz(rz)·Ry(ry)·Rx(rx).
    Rpy,
    /// qw, qx, qy, qz.
    Quaternion,
}

struct Row {
    id: String,
    /// The target (position files) or the tool (pose files).
    target: String,
    p: Vec3,
    /// The desired orientation (pose files).
    rot: Option<UnitQuaternion<f64>>,
    q: Option<Vec<f64>>,
    /// Approach signs dir1..dirN (−1, 0, +1).
    dir: Option<Vec<f64>>,
    /// The row's `time` (or `order`) on the calibration run's clock, for a drift model.
    time: Option<f64>,
    line: usize,
}

struct Rows {
    rows: Vec<Row>,
    /// Some for a pose file.
    orientation: Option<Orientation>,
}

fn read_rows(path: &Path, robot: &Robot) -> Result<Rows> {
    let text = read_text(path)?;
    let s = robot.length_unit.to_mm();
    let n = robot.joints.len();
    let mut rdr = csv::ReaderBuilder::new().comment(Some(b'#')).trim(csv::Trim::All).flexible(true).from_reader(text.as_bytes());
    let mut lines = axcal::io::CsvLines::new(&text);
    let hrec = rdr.headers().map_err(|e| Error::input(path, e.position().map(|p| lines.line(p)).or(Some(1)), format!("CSV: {e}")))?.clone();
    let hline = hrec.position().map_or(1, |p| lines.line(p));
    let headers: Vec<String> = hrec.iter().map(|h| h.to_ascii_lowercase()).collect();
    for (i, h) in headers.iter().enumerate() {
        if !h.is_empty() && headers[..i].contains(h) {
            return Err(Error::input(path, Some(hline), format!("column {} appears twice in the header", quote(h))));
        }
    }
    let col = |name: &str| headers.iter().position(|h| h == name);
    let at_head = |m: String| Error::input(path, Some(hline), m);
    let (rpy, quat) = (["rx", "ry", "rz"], ["qw", "qx", "qy", "qz"]);
    let (has_rpy, has_quat) = (rpy.iter().any(|c| col(c).is_some()), quat.iter().any(|c| col(c).is_some()));
    let orientation = match (has_rpy, has_quat) {
        (true, true) => return Err(at_head("give the orientation as rx, ry, rz or as qw, qx, qy, qz, not both".into())),
        (true, false) => Some(Orientation::Rpy),
        (false, true) => Some(Orientation::Quaternion),
        (false, false) => None,
    };
    let oc: Vec<usize> = match orientation {
        Some(o) => {
            let (names, what) = if o == Orientation::Rpy {
                (&rpy[..], "rx, ry, rz in degrees, R = Rz(rz)·Ry(ry)·Rx(rx)")
            } else {
                (&quat[..], "qw, qx, qy, qz, w first")
            };
            names
                .iter()
                .map(|c| col(c).ok_or_else(|| at_head(format!("missing column '{c}' (an orientation is {what})"))))
                .collect::<Result<_>>()?
        }
        None => vec![],
    };
    if orientation.is_some() && col("target").is_some() {
        return Err(at_head("a pose file names its tool (column 'tool', a [[tool]] of the robot file), not a target".into()));
    }
    if orientation.is_none() && col("tool").is_some() {
        return Err(at_head(
            "column 'tool' needs an orientation per row: rx, ry, rz (degrees, R = Rz(rz)·Ry(ry)·Rx(rx)) or qw, qx, qy, qz".into(),
        ));
    }
    let name_col = if orientation.is_some() { "tool" } else { "target" };
    let need = |name: &str| {
        col(name).ok_or_else(|| {
            let cols = if orientation.is_some() { "id, tool, x, y, z and the orientation" } else { "id, target, x, y, z" };
            Error::input(path, Some(hline), format!("missing column '{name}' (need {cols})"))
        })
    };
    let (ci, ct, cx, cy, cz) = (need("id")?, need(name_col)?, need("x")?, need("y")?, need("z")?);
    let dir_cols: Vec<usize> = headers.iter().filter_map(|h| h.strip_prefix("dir").and_then(|d| d.parse::<usize>().ok())).collect();
    if let Some(bad) = dir_cols.iter().find(|&&k| k < 1 || k > n) {
        return Err(at_head(format!("column 'dir{bad}': the robot has {n} joints (dir1..dir{n})")));
    }
    let cdir: Vec<usize> = if dir_cols.is_empty() {
        vec![]
    } else {
        (1..=n)
            .map(|k| {
                col(&format!("dir{k}"))
                    .ok_or_else(|| at_head(format!("missing column 'dir{k}': approach directions are all (dir1..dir{n}) or none")))
            })
            .collect::<Result<_>>()?
    };
    let ctime = match (col("time"), col("order")) {
        (Some(_), Some(_)) => return Err(at_head("columns 'time' and 'order' both give the measurement order: keep one".into())),
        (t, o) => t.map(|c| (c, "time")).or(o.map(|c| (c, "order"))),
    };
    let cq: Vec<Option<usize>> = (1..=n).map(|k| col(&format!("q{k}"))).collect();
    let has_q = cq.iter().any(|c| c.is_some());
    if has_q && cq.iter().any(|c| c.is_none()) {
        return Err(Error::input(path, Some(hline), format!("joint seeds are all q1..q{n} or none")));
    }
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| Error::input(path, e.position().map(|p| lines.line(p)), format!("CSV: {e}")))?;
        let line = rec.position().map_or(0, |p| lines.line(p));
        if rec.len() != headers.len() {
            return Err(Error::input(path, Some(line), format!("{} fields, but the header has {}", rec.len(), headers.len())));
        }
        let num = |c: usize, name: &str| -> Result<f64> {
            let f = rec.get(c).unwrap_or("");
            f.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::input(path, Some(line), format!("column '{name}': {} is not a finite number", quote(f))))
        };
        let len = |c: usize, name: &str| -> Result<f64> {
            let v = num(c, name)?;
            axcal::limits::check_length(v * s, v, &format!("column '{name}'")).map_err(|m| Error::input(path, Some(line), m))
        };
        let q = if has_q {
            Some(
                (0..n)
                    .map(|k| {
                        let name = format!("q{}", k + 1);
                        let v = num(cq[k].unwrap(), &name)?;
                        axcal::limits::check_joint_value(robot.joints[k], v, s, &format!("column '{name}'"))
                            .map_err(|m| Error::input(path, Some(line), m))?;
                        Ok(if robot.joints[k] == JointKind::Revolute { v.to_radians() } else { v * s })
                    })
                    .collect::<Result<Vec<_>>>()?,
            )
        } else {
            None
        };
        let text_field = |c: usize, name: &str| -> Result<String> {
            match rec.get(c).unwrap_or("") {
                "" => Err(Error::input(path, Some(line), format!("column '{name}' is empty"))),
                f => Ok(f.to_string()),
            }
        };
        let at = |m: String| Error::input(path, Some(line), m);
        let rot = match orientation {
            Some(Orientation::Rpy) => {
                let mut a = [0.0; 3];
                for (k, c) in oc.iter().enumerate() {
                    let v = num(*c, rpy[k])?;
                    a[k] = axcal::limits::check_range(v, axcal::limits::POSE_ANGLE_DEG_RANGE, &format!("column '{}'", rpy[k]))
                        .map_err(at)?
                        .to_radians();
                }
                Some(rotation_from_rpy(a[0], a[1], a[2]))
            }
            Some(Orientation::Quaternion) => {
                let v = oc.iter().zip(quat).map(|(c, nm)| num(*c, nm)).collect::<Result<Vec<f64>>>()?;
                Some(rotation_from_quaternion(v[0], v[1], v[2], v[3]).map_err(at)?)
            }
            None => None,
        };
        let dir = if cdir.is_empty() {
            None
        } else {
            Some(
                cdir.iter()
                    .enumerate()
                    .map(|(k, c)| {
                        let what = format!("dir{}", k + 1);
                        let v = num(*c, &what)?;
                        if v != -1.0 && v != 0.0 && v != 1.0 {
                            return Err(at(format!("column '{what}': {v} is not an approach direction (-1, 0 before any motion, or +1)")));
                        }
                        Ok(v)
                    })
                    .collect::<Result<Vec<f64>>>()?,
            )
        };
        let time = ctime.map(|(c, name)| num(c, name)).transpose()?;
        rows.push(Row {
            time,
            id: text_field(ci, "id")?,
            target: text_field(ct, name_col)?,
            p: Vec3::new(len(cx, "x")?, len(cy, "y")?, len(cz, "z")?),
            rot,
            q: q.map(|q| robot.apply_coupling(&q)),
            dir,
            line,
        });
    }
    if rows.is_empty() {
        return Err(Error::input(path, Some(hline), if orientation.is_some() { "no desired poses" } else { "no desired positions" }));
    }
    Ok(Rows { rows, orientation })
}

pub fn run(a: Args) -> Result<()> {
    super::one_stdin(&[&a.robot, &a.result, &a.targets])?;
    if let Some(out) = &a.out {
        check_not_input(out, &[&a.robot, &a.result, &a.targets])?;
    }
    let robot = read_robot(&a.robot)?;
    if let (Some(out), Some(u)) = (&a.out, &robot.nominal_urdf) {
        check_not_input(out, &[u.as_path()])?;
    }
    let res = read_result(&a.result)?;
    res.check_robot(&robot, &a.result, &a.robot)?;
    let Rows { rows, orientation } = read_rows(&a.targets, &robot)?;
    let reg = res.base_registration(&robot, &a.robot, Some(&a.result), "compensate needs the base frame")?;
    let model = res.model_for(&robot)?;
    if model.drift.is_some() && rows.iter().any(|r| r.time.is_none()) {
        eprintln!(
            "axcal: warning: the result models the tracker's drift and {} has no time (or order) column: rows without one are compensated through the transform at the calibration run's end",
            a.targets.display()
        );
    }
    let out = match orientation {
        None => positions(&a, &robot, &reg, &model, &rows)?,
        Some(o) => poses(&a, &robot, &reg, &model, &rows, o)?,
    };
    match a.out {
        Some(p) => write_atomic(&p, out.as_bytes()),
        None => {
            print!("{out}");
            Ok(())
        }
    }
}

/// The joint-value column names (q1_deg, q2_mm, …).
fn q_columns(robot: &Robot) -> Vec<String> {
    let u = robot.length_unit.name();
    robot
        .joints
        .iter()
        .enumerate()
        .map(|(k, kind)| if *kind == JointKind::Revolute { format!("q{}_deg", k + 1) } else { format!("q{}_{u}", k + 1) })
        .collect()
}

/// Approach signs per row for a model with a `direction` term: the file's
/// dir1..dirN, else from the file's order (each joint's sign of motion from
/// the previous row's joint values to this row's seed, kept while it does
/// not move; the first row approached from nowhere, sign 0, said once on
/// stderr). Empty (sign 0, no effect) without such a term.
struct Approach {
    active: bool,
    prev: Option<Vec<f64>>,
    sign: Vec<f64>,
}

impl Approach {
    fn new(model: &axcal::calib::Model, rows: &[Row], n: usize) -> Approach {
        let active = has_direction(model);
        if active && rows.first().is_some_and(|r| r.dir.is_none()) {
            eprintln!(
                "axcal: warning: the direction terms take each joint's approach from this file's row order: row '{}' comes first and is compensated as before any motion (give dir1..dirN columns, -1/0/+1, to state the approach)",
                rows[0].id
            );
        }
        Approach { active, prev: None, sign: vec![0.0; n] }
    }

    /// The signs for a row with `seed`, then remember `reached`.
    fn signs(&mut self, row: &Row, seed: &[f64]) -> Vec<f64> {
        if !self.active {
            return vec![];
        }
        if let Some(d) = &row.dir {
            return d.clone();
        }
        if let Some(p) = &self.prev {
            for (j, s) in self.sign.iter_mut().enumerate() {
                let d = seed[j] - p[j];
                if d.abs() > axcal::tol::MOVED_EPS {
                    *s = d.signum();
                }
            }
        }
        self.sign.clone()
    }

    fn reached(&mut self, q: Option<&[f64]>) {
        if let Some(q) = q {
            self.prev = Some(q.to_vec());
        }
    }
}

/// The warning for a solved row whose status needs one (outside the
/// limits, near a singularity with its σ_min in `u`/rad, outside a table's
/// range); None for a plain solution. Shared by positions and poses.
fn solved_warning(r: &Row, status: &RowStatus, message: Option<&str>, smin: f64, u: &str) -> Option<String> {
    match status {
        RowStatus::OutsideLimits => Some(format!("{} (line {}): reached only outside the [[limits]]", r.id, r.line)),
        RowStatus::NearSingularity => Some(format!("{} (line {}): near a singularity ({smin:.3} {u}/rad)", r.id, r.line)),
        RowStatus::OutsideTableRange => Some(format!(
            "{} (line {}): outside-table-range, the solution's {}",
            r.id,
            r.line,
            message.unwrap_or("joint values leave a table's calibrated range")
        )),
        _ => None,
    }
}

fn positions(a: &Args, robot: &Robot, reg: &Registration, model: &axcal::calib::Model, rows: &[Row]) -> Result<String> {
    let s = robot.length_unit.to_mm();
    let u = robot.length_unit.name();
    let fmt_q = |q: &[f64]| -> Vec<String> { q.iter().zip(&robot.joints).map(|(v, k)| format!("{:.9}", k.value_to_file(*v, s))).collect() };
    let mut out = String::new();
    let n = robot.joints.len();
    let _ = writeln!(out, "id,target,{},fx_{u},fy_{u},fz_{u},residual_um,sigma_min_{u}_per_rad,status", q_columns(robot).join(","));
    let mut warnings = Vec::new();
    let mut approach = Approach::new(model, rows, n);
    for r in rows {
        let t = reg.names.iter().position(|x| *x == r.target).ok_or_else(|| {
            Error::input(&a.targets, Some(r.line), format!("target {} is not in the result ({})", quote(&r.target), reg.names.join(", ")))
        })?;
        let seed = match &r.q {
            Some(q) => q.clone(),
            None => nominal_ik(reg, t, &r.p, &robot.home_q).unwrap_or_else(|| robot.home_q.clone()),
        };
        let dir = approach.signs(r, &seed);
        let row =
            compensate_row_approach(model, reg, robot, t, &r.target, &r.p, Some(&seed), (&dir, r.time), a.tol_um * 1e-3, a.singular * s);
        approach.reached(row.solution.as_ref().map(|c| c.q.as_slice()));
        let (Some(c), Some(smin)) = (row.solution, row.sigma_min) else {
            match row.residual {
                Some(res) => {
                    let st = row.status.name();
                    warnings.push(format!("{} (line {}): {st}, {:.3} {u} short", r.id, r.line, res / s));
                    let _ = writeln!(out, "{},{},{},,,,{:.4},,{st}", r.id, r.target, vec![""; n].join(","), res * 1e3);
                }
                None => {
                    warnings.push(format!("{} (line {}): unreachable, the model cannot be evaluated there", r.id, r.line));
                    let _ = writeln!(out, "{},{},{},,,,,,unreachable", r.id, r.target, vec![""; n].join(","));
                }
            }
            continue;
        };
        warnings.extend(solved_warning(r, &row.status, row.message.as_deref(), smin / s, u));
        let _ = writeln!(
            out,
            "{},{},{},{:.6},{:.6},{:.6},{:.4},{:.4},{}",
            r.id,
            r.target,
            fmt_q(&c.q).join(","),
            c.filtered.x / s,
            c.filtered.y / s,
            c.filtered.z / s,
            c.residual * 1e3,
            smin / s,
            row.status.name()
        );
    }
    if !warnings.is_empty() {
        eprintln!("axcal compensate: {} of {} rows not ok (status column): {}", warnings.len(), rows.len(), warnings.join("; "));
    }
    Ok(out)
}

fn poses(a: &Args, robot: &Robot, reg: &Registration, model: &axcal::calib::Model, rows: &[Row], o: Orientation) -> Result<String> {
    let s = robot.length_unit.to_mm();
    let u = robot.length_unit.name();
    let n = robot.joints.len();
    let nominal = robot.nominal.as_deref().expect("checked by the caller");
    let pm = PoseModel::new(model, reg, nominal, a.parallel_deg)
        .map_err(|e| Error::input(&a.result, None, format!("the calibrated flange frame: {e}")))?;
    let setup = PoseSetup { model: &pm, reg, robot, tol_mm: a.tol_um * 1e-3, tol_rad: a.tol_urad * 1e-6, singular: a.singular * s };
    let fmt_q = |q: &[f64]| -> Vec<String> { q.iter().zip(&robot.joints).map(|(v, k)| format!("{:.9}", k.value_to_file(*v, s))).collect() };
    let rot_cols = match o {
        Orientation::Rpy => "frx_deg,fry_deg,frz_deg",
        Orientation::Quaternion => "fqw,fqx,fqy,fqz",
    };
    let blanks = if o == Orientation::Rpy { 3 } else { 4 };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "id,tool,{},fx_{u},fy_{u},fz_{u},{rot_cols},residual_um,residual_urad,sigma_min_{u}_per_rad,status",
        q_columns(robot).join(",")
    );
    let mut warnings = Vec::new();
    let mut approach = Approach::new(model, rows, n);
    let tools = rows
        .iter()
        .map(|r| {
            robot.tools.iter().find(|t| t.name == r.target).ok_or_else(|| {
                if robot.tools.is_empty() {
                    // a pose file needs the robot file's tools and it has none: the robot
                    // file is named, the row asking for one quoted (campaign seed 19)
                    let name = a.targets.file_name().map_or_else(|| a.targets.display().to_string(), |n| n.to_string_lossy().into_owned());
                    return Error::input(
                        &a.robot,
                        None,
                        format!(
                            "has no [[tool]] tables: {} line {} asks for tool {} (a pose row's tool is a [[tool]] of the robot file)",
                            quote(&name),
                            r.line,
                            quote(&r.target)
                        ),
                    );
                }
                let have = robot.tools.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ");
                Error::input(
                    &a.targets,
                    Some(r.line),
                    format!("tool {} is not defined (the robot file's [[tool]]s: {have})", quote(&r.target)),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    eprintln!("axcal compensate: {TOOL_FRAME_NOTE}");
    for (r, tool) in rows.iter().zip(tools) {
        let goal = pose(r.p, r.rot.expect("a pose file"));
        let seed = match &r.q {
            Some(q) => q.clone(),
            None => axcal::calib::compensate_pose::nominal_pose_ik(reg, tool, &goal, &robot.home_q)
                .map_or_else(|| robot.home_q.clone(), |x| x.q),
        };
        let dir = approach.signs(r, &seed);
        let row = compensate_pose(&setup, tool, &goal, Some(&seed), (&dir, r.time));
        approach.reached(row.q.as_deref());
        let st = row.status.name();
        let res = |x: Option<(f64, f64)>| x.map_or(",".to_string(), |(p, w)| format!("{:.4},{:.4}", p * 1e3, w * 1e6));
        let (Some(q), Some(f), Some(smin)) = (&row.q, &row.filtered, row.sigma_min) else {
            let short = row.residual.map_or(String::new(), |(p, w)| format!(", {:.3} {u} and {:.4} deg short", p / s, w.to_degrees()));
            warnings.push(format!("{} (line {}): {st}{short}", r.id, r.line));
            let _ = writeln!(
                out,
                "{},{},{},,,,{},{},,{st}",
                r.id,
                r.target,
                vec![""; n].join(","),
                vec![""; blanks].join(","),
                res(row.residual)
            );
            continue;
        };
        warnings.extend(solved_warning(r, &row.status, row.message.as_deref(), smin / s, u));
        let p = f.translation.vector / s;
        let rot = match o {
            Orientation::Rpy => rpy_of(&f.rotation).iter().map(|v| format!("{:.9}", v.to_degrees())).collect::<Vec<_>>().join(","),
            Orientation::Quaternion => {
                // the sign with w ≥ 0 (q and −q are one rotation)
                let c = f.rotation.coords;
                let sg = if c.w < 0.0 { -1.0 } else { 1.0 };
                [c.w, c.x, c.y, c.z].iter().map(|v| format!("{:.12}", sg * v)).collect::<Vec<_>>().join(",")
            }
        };
        let _ = writeln!(
            out,
            "{},{},{},{:.6},{:.6},{:.6},{rot},{},{:.4},{st}",
            r.id,
            r.target,
            fmt_q(q).join(","),
            p.x,
            p.y,
            p.z,
            res(row.residual),
            smin / s
        );
    }
    if !warnings.is_empty() {
        eprintln!("axcal compensate: {} of {} rows not ok (status column): {}", warnings.len(), rows.len(), warnings.join("; "));
    }
    Ok(out)
}
