use super::check_not_input;
use axcal::calib::{verify, ErrorStats, PointCheck, Verification};
use axcal::error::Result;
use axcal::io::{read_result, read_robot, write_json_atomic};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Robot file (TOML); its nominal model gives the "before" figures.
    #[arg(long)]
    robot: PathBuf,
    /// Result of `axcal identify` (JSON).
    #[arg(long)]
    result: PathBuf,
    /// Validation poses with joint readings (CSV), not used in the fit.
    #[arg(long)]
    measurements: PathBuf,
    #[command(flatten)]
    import: super::import_args::ImportArgs,
    /// Also write the verification as JSON here (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// How many of the worst points to list.
    #[arg(long, default_value_t = 5)]
    worst: usize,
}

/// The verification file, written as it is serialised: its `points` (one
/// per measured point: 1.6M in a 250 MB file) are never built as JSON values
/// (a serde_json::Value per point took 13.7x the input's size, issue #25
/// item 12). Fields in the order the file has always had.
#[derive(serde::Serialize)]
struct Doc<'a> {
    length_unit: &'a str,
    after: Stats,
    before: Option<Stats>,
    per_target: Vec<TargetOut<'a>>,
    worst: Vec<PointOut<'a>>,
    points: Points<'a>,
}

#[derive(serde::Serialize)]
struct Stats {
    count: usize,
    mean: f64,
    rms: f64,
    p95: f64,
    max: f64,
}

impl Stats {
    fn of(s: &ErrorStats, k: f64) -> Stats {
        Stats { count: s.count, mean: s.mean / k, rms: s.rms / k, p95: s.p95 / k, max: s.max / k }
    }
}

#[derive(serde::Serialize)]
struct TargetOut<'a> {
    target: &'a str,
    after: Stats,
    before: Option<Stats>,
}

#[derive(serde::Serialize)]
struct PointOut<'a> {
    pose: &'a str,
    target: &'a str,
    after: f64,
    before: Option<f64>,
}

impl<'a> PointOut<'a> {
    fn of(p: &'a PointCheck, k: f64) -> Self {
        PointOut { pose: &p.pose, target: &p.target, after: p.after / k, before: p.before.map(|b| b / k) }
    }
}

struct Points<'a>(&'a [PointCheck], f64);

impl serde::Serialize for Points<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for p in self.0 {
            seq.serialize_element(&PointOut::of(p, self.1))?;
        }
        seq.end()
    }
}

pub fn run(a: Args) -> Result<()> {
    let mut inputs = vec![a.robot.as_path(), a.result.as_path(), a.measurements.as_path()];
    inputs.extend(a.import.poses.as_deref());
    super::one_stdin(&inputs)?;
    if let Some(out) = &a.out {
        check_not_input(out, &inputs)?;
    }
    let robot = read_robot(&a.robot)?;
    if let (Some(out), Some(u)) = (&a.out, &robot.nominal_urdf) {
        check_not_input(out, &[u.as_path()])?;
    }
    let res = read_result(&a.result)?;
    res.check_robot(&robot, &a.result, &a.robot)?;
    let ds = axcal::io::import::read_points(&a.measurements, &robot, &a.import.options()?)?;
    ds.validate_for_prediction(&robot)?;
    let reg = res.registration(&robot);
    let model = res.model_for(&robot)?;
    let v = verify(&model, reg.as_ref(), &ds).map_err(|e| ds.locate(e))?;
    let has_direction =
        model.terms.as_ref().is_some_and(|t| t.set.per_joint.iter().flatten().any(|k| *k == axcal::calib::TermKind::Direction));
    if has_direction && ds.approach.is_none() {
        let first = ds
            .poses
            .iter()
            .filter(|p| p.q.is_some())
            .min_by(|a, b| a.time.unwrap_or(f64::NEG_INFINITY).total_cmp(&b.time.unwrap_or(f64::NEG_INFINITY)));
        if let Some(p) = first {
            eprintln!(
                "axcal: warning: the direction terms take each joint's approach from this file's measuring order: pose '{}' comes first and is predicted as before any motion (give dir1..dirN columns, -1/0/+1, to state the approach)",
                p.id
            );
        }
    }
    if let Some(p) = v.points.iter().find(|p| !p.after.is_finite() || p.before.is_some_and(|b| !b.is_finite())) {
        let line = ds.poses.iter().find(|q| q.id == p.pose).map(|q| q.line);
        return Err(axcal::Error::input(
            &ds.source,
            line,
            format!("the prediction of pose '{}' target '{}' is not finite", p.pose, p.target),
        ));
    }
    let k = robot.length_unit.to_mm();
    let u = robot.length_unit.name();
    print_table(&v, k, u);
    let mut worst: Vec<_> = v.points.iter().collect();
    worst.sort_by(|x, y| y.after.total_cmp(&x.after));
    println!("worst points after calibration:");
    for p in worst.iter().take(a.worst) {
        println!(
            "  pose {} target {}: {:.4} {u}{}",
            p.pose,
            p.target,
            p.after / k,
            p.before.map_or(String::new(), |b| format!(" (nominal {:.4})", b / k))
        );
    }
    if let Some(out) = &a.out {
        let doc = Doc {
            length_unit: u,
            after: Stats::of(&v.after, k),
            before: v.before.as_ref().map(|b| Stats::of(b, k)),
            per_target: v
                .per_target
                .iter()
                .map(|(n, a, b)| TargetOut { target: n, after: Stats::of(a, k), before: b.as_ref().map(|b| Stats::of(b, k)) })
                .collect(),
            worst: worst.iter().take(a.worst).map(|p| PointOut::of(p, k)).collect(),
            points: Points(&v.points, k),
        };
        write_json_atomic(out, &doc)?;
    }
    Ok(())
}

fn print_table(v: &Verification, k: f64, u: &str) {
    println!("axcal verify: {} points ({u})", v.after.count);
    println!("{:<12} {:>10} {:>10} {:>10} {:>10}", "", "mean", "rms", "p95", "max");
    let row = |name: &str, s: &ErrorStats| {
        println!("{:<12} {:>10.4} {:>10.4} {:>10.4} {:>10.4}", name, s.mean / k, s.rms / k, s.p95 / k, s.max / k)
    };
    if let Some(b) = &v.before {
        row("before", b);
    }
    row("after", &v.after);
    if v.per_target.len() > 1 {
        for (n, a, b) in &v.per_target {
            if let Some(b) = b {
                row(&format!("{n} before"), b);
            }
            row(&format!("{n} after"), a);
        }
    }
    if v.before.is_none() {
        println!("(no 'before' figures: the robot file has no [[nominal]] model, or the result holds no registration)");
    }
}
