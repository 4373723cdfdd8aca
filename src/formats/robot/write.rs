//! The robot file's writer, inverse of [`super::read_robot`]: the robot as
//! one serde struct ([`FileRobot`], a field per key or table in the file's
//! order) written by `toml::to_string`.

use crate::calib::priors::PriorName;
use crate::calib::Robot;
use crate::geom::Vec3;
use serde::{Serialize, Serializer};

/// A number as the robot file writes it: an integral value without a
/// decimal point (`15`, as people write the file and the reader takes), any
/// other in Rust's shortest round-trip form (`toml` writes `15.0` for an
/// `f64`; the reader takes either). `-0.0` keeps its sign.
#[derive(Clone, Copy)]
struct Num(f64);

/// Integers below 2^53 are exact as `i64`.
const EXACT_INTEGER: f64 = 9_007_199_254_740_992.0;

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let v = self.0;
        if v.fract() == 0.0 && v.abs() < EXACT_INTEGER && !(v == 0.0 && v.is_sign_negative()) {
            s.serialize_i64(v as i64)
        } else {
            s.serialize_f64(v)
        }
    }
}

fn nums<const N: usize>(v: [f64; N]) -> [Num; N] {
    v.map(Num)
}

/// The robot file (INTERFACE.md "Robot file", docs/formats.md): the keys,
/// then the tables, each as [`super::RawRobot`] reads it.
#[derive(Serialize)]
struct FileRobot<'a> {
    name: &'a str,
    length_unit: &'static str,
    joints: Vec<&'static str>,
    home_q: Vec<Num>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gravity: Option<[Num; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracker: Option<FileTracker>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    target: Vec<FileTarget<'a>>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    terms: Vec<FileTerms>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    mass: Vec<FileMass>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    coupling: Vec<FileCoupling>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    limits: Vec<FileLimit>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    fix: Vec<FileFix<'a>>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    nominal: Vec<FileDh>,
    #[serde(skip_serializing_if = "Option::is_none")]
    nominal_urdf: Option<FileNominalUrdf<'a>>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    tool: Vec<FileTool<'a>>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    prior: Vec<FilePrior<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    report: Option<FileReport<'a>>,
}

#[derive(Serialize)]
struct FileTracker {
    sigma_range: Num,
    sigma_angle_urad: Num,
    #[serde(skip_serializing_if = "Option::is_none")]
    position: Option<[Num; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_range: Option<Num>,
    #[serde(skip_serializing_if = "Option::is_none")]
    position_in_base: Option<[Num; 3]>,
}

#[derive(Serialize)]
struct FileTarget<'a> {
    name: &'a str,
    position: [Num; 3],
    normal: [Num; 3],
    cone_deg: Num,
}

#[derive(Serialize)]
struct FileTerms {
    joint: usize,
    #[serde(rename = "use")]
    use_: Vec<String>,
}

#[derive(Serialize)]
struct FileMass {
    link: usize,
    kg: Num,
    com: [Num; 3],
}

#[derive(Serialize)]
struct FileCoupling {
    joint: usize,
    with: usize,
    factor: Num,
}

#[derive(Serialize)]
struct FileLimit {
    joint: usize,
    min: Num,
    max: Num,
}

#[derive(Serialize)]
struct FileFix<'a> {
    name: &'a str,
    from: &'static str,
}

#[derive(Serialize)]
struct FileDh {
    theta: Num,
    d: Num,
    a: Num,
    alpha: Num,
    #[serde(skip_serializing_if = "Option::is_none")]
    beta: Option<Num>,
}

#[derive(Serialize)]
struct FileNominalUrdf<'a> {
    file: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    base_link: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tip_link: Option<&'a str>,
}

#[derive(Serialize)]
struct FileTool<'a> {
    name: &'a str,
    xyz: [Num; 3],
    /// `[w, x, y, z]` as held (exact); absent for the identity.
    #[serde(skip_serializing_if = "Option::is_none")]
    quat: Option<[Num; 4]>,
}

#[derive(Serialize)]
struct FilePrior<'a> {
    parameter: &'a str,
    /// Absent for an axis prior (centred on the registered nominal).
    #[serde(skip_serializing_if = "Option::is_none")]
    value: Option<Num>,
    sigma: Num,
}

#[derive(Serialize)]
struct FileReport<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    customer: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    robot_model: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    robot_serial: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    controller: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracker_model: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracker_serial: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    operator: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    date: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    temperature_c: Option<Num>,
}

/// Degrees and lengths back from radians and mm, rounded to 12 decimals
/// and 15 significant digits so that 15° does not come out as
/// 14.999999999999998, and so that write → read → write gives the same
/// text (a value is a fixed point once rounded; (v·1e12).round()/1e12 is
/// not, beyond 1e3, where 1e-12 is below the spacing of doubles).
fn clean(v: f64) -> Num {
    let d12 = format!("{v:.12}").parse::<f64>().unwrap_or(v);
    Num(format!("{d12:.14e}").parse::<f64>().unwrap_or(d12))
}

fn clean3(v: Vec3) -> [Num; 3] {
    [clean(v.x), clean(v.y), clean(v.z)]
}

/// 15 significant digits: the unit and µrad products are then a fixed
/// point of write → read → write (the raw product drifts by an ulp per cycle).
fn sig15(v: f64) -> Num {
    Num(format!("{v:.14e}").parse::<f64>().unwrap_or(v))
}

/// Writes a robot file (used by `axcal simulate`); inverse of [`read_robot`].
/// `home_q` is written as controller readings (the couplings inverted), so
/// reading the file back gives the same physical home. A nominal read from
/// a URDF is written as its `[nominal_urdf]` table (the file's absolute
/// path; no `[[nominal]]` rows, and no `[[limits]]` when they came from
/// the URDF).
///
/// [`read_robot`]: super::read_robot
pub fn robot_to_toml(r: &Robot) -> String {
    toml::to_string(&file_robot(r)).expect("a robot file holds numbers, strings, arrays and tables only")
}

fn file_robot(r: &Robot) -> FileRobot<'_> {
    let s = r.length_unit.to_mm();
    let q_out = |q: &[f64]| -> Vec<Num> { q.iter().zip(&r.joints).map(|(v, k)| clean(k.value_to_file(*v, s))).collect() };
    let home = r.readings_from_physical(&r.home_q).unwrap_or_else(|| r.home_q.clone());
    let tracker = r.tracker.map(|tr| FileTracker {
        sigma_range: sig15(tr.sigma_range / s),
        sigma_angle_urad: sig15(tr.sigma_angle * 1e6),
        position: (tr.position != Vec3::zeros()).then(|| clean3(tr.position / s)),
        max_range: r.cell.max_range.map(|m| clean(m / s)),
        position_in_base: r.cell.tracker_in_base.map(|p| clean3(p / s)),
    });
    let urdf = r.nominal_urdf.as_deref();
    let limits_written = !(urdf.is_some() && r.nominal_urdf_table.limits_from_urdf);
    FileRobot {
        name: &r.name,
        length_unit: r.length_unit.name(),
        joints: r.joints.iter().map(|k| k.letter()).collect(),
        home_q: q_out(&home),
        // Unrounded: rounding a unit vector moves its norm off 1 and the reader re-normalises.
        gravity: r.gravity.map(|g| nums([g.x, g.y, g.z])),
        tracker,
        target: r
            .cell
            .targets
            .iter()
            .map(|t| FileTarget {
                name: &t.name,
                position: clean3(t.position / s),
                normal: clean3(t.normal),
                cone_deg: clean(t.cone.to_degrees()),
            })
            .collect(),
        terms: r
            .terms
            .per_joint
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_empty())
            .map(|(j, kinds)| FileTerms { joint: j + 1, use_: kinds.iter().map(|k| k.name()).collect() })
            .collect(),
        mass: r.masses.iter().map(|m| FileMass { link: m.link + 1, kg: Num(m.kg), com: clean3(m.com / s) }).collect(),
        coupling: r.couplings.iter().map(|c| FileCoupling { joint: c.joint + 1, with: c.with + 1, factor: Num(c.factor) }).collect(),
        limits: r
            .limits
            .iter()
            .enumerate()
            .filter(|_| limits_written)
            .filter_map(|(j, l)| {
                let (l, k) = (l.as_ref()?, r.joints[j]);
                Some(FileLimit { joint: j + 1, min: clean(k.value_to_file(l.min, s)), max: clean(k.value_to_file(l.max, s)) })
            })
            .collect(),
        fix: r.fix.iter().map(|f| FileFix { name: &f.name, from: f.from.name() }).collect(),
        nominal: match (urdf, &r.nominal) {
            (None, Some(rows)) => rows
                .iter()
                .map(|row| FileDh {
                    theta: clean(row.theta.to_degrees()),
                    d: clean(row.d / s),
                    a: clean(row.a / s),
                    alpha: clean(row.alpha.to_degrees()),
                    beta: row.beta.map(|b| clean(b.to_degrees())),
                })
                .collect(),
            _ => vec![],
        },
        nominal_urdf: urdf.map(|u| FileNominalUrdf {
            file: std::path::absolute(u).unwrap_or_else(|_| u.to_path_buf()).display().to_string(),
            base_link: r.nominal_urdf_table.base_link.as_deref(),
            tip_link: r.nominal_urdf_table.tip_link.as_deref(),
        }),
        tool: r
            .tools
            .iter()
            .map(|t| {
                let (p, q) = (t.frame.translation.vector / s, t.frame.rotation);
                let identity = q.angle() == 0.0;
                FileTool { name: &t.name, xyz: clean3(p), quat: (!identity).then(|| nums([q.w, q.i, q.j, q.k])) }
            })
            .collect(),
        prior: r
            .priors
            .iter()
            .map(|p| {
                let centred = PriorName::parse(&p.parameter, &r.joints, r.nominal.as_deref()).is_ok_and(PriorName::centred_on_nominal);
                FilePrior { parameter: &p.parameter, value: (!centred).then_some(Num(p.value)), sigma: Num(p.sigma) }
            })
            .collect(),
        report: r.report.as_ref().map(|m| FileReport {
            customer: m.customer.as_deref(),
            robot_model: m.robot_model.as_deref(),
            robot_serial: m.robot_serial.as_deref(),
            controller: m.controller.as_deref(),
            tracker_model: m.tracker_model.as_deref(),
            tracker_serial: m.tracker_serial.as_deref(),
            operator: m.operator.as_deref(),
            date: m.date.as_deref(),
            temperature_c: m.temperature_c.map(Num),
        }),
    }
}
