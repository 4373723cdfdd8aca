//! The one measurement writer (fixed decimals, or exact for a pickled dataset).

use crate::calib::{Dataset, Robot};
use std::fmt::Write as _;

/// A text field as CSV: quoted (quotes doubled) where it holds a comma, a
/// quote or a line break, starts with the comment sign `#` or has spaces at
/// its ends (which the reader trims), else as it is.
fn csv_field(f: &str) -> std::borrow::Cow<'_, str> {
    if f.contains([',', '"', '\n', '\r']) || f.starts_with('#') || f.trim() != f {
        format!("\"{}\"", f.replace('"', "\"\"")).into()
    } else {
        f.into()
    }
}

/// Formats a dataset as a measurement CSV in the robot's units, the joint
/// values written as controller readings (the robot's couplings inverted:
/// reading the file with the same robot gives the same physical values).
/// Ids and names are quoted where CSV needs it; row σ and the pose's
/// `time` are written when the data have them (`time` also for an `order`
/// column: the same number). Coordinates have 9 decimals, readings 12.
pub fn write_measurements(ds: &Dataset, robot: &Robot, header_comment: &str) -> String {
    write_rows(ds, robot, header_comment, Style { decimals: Some((9, 12)), sweep_column: false }).0
}

/// How [`write_measurements_styled`] writes a dataset.
#[derive(Clone, Copy, Debug)]
pub struct Style {
    /// Decimals of the coordinates and of the joint values; None: every
    /// number in shortest round-trip form, rows in source-line order.
    pub decimals: Option<(usize, usize)>,
    /// The sweep column even where no sweep has a label of its own (a
    /// plan's free poses: the column empty).
    pub sweep_column: bool,
}

/// The dataset as [`write_measurements`] writes it, in `style` (a plan's
/// file: 6 decimals, the sweep column always).
pub fn write_measurements_styled(ds: &Dataset, robot: &Robot, header_comment: &str, style: Style) -> String {
    write_rows(ds, robot, header_comment, style).0
}

/// The dataset as [`write_measurements`] writes it, but every number in
/// shortest round-trip form and the rows in the order of the lines they were
/// read from; with each row's line (a pickled dataset's state: read back, it
/// is the same dataset and its errors name the original lines).
pub fn write_measurements_exact(ds: &Dataset, robot: &Robot) -> (String, Vec<usize>) {
    write_rows(ds, robot, "", Style { decimals: None, sweep_column: false })
}

/// The one measurement writer: `style.decimals` None selects shortest
/// round-trip numbers and rows in source-line order (else fixed decimals,
/// rows pose by pose).
fn write_rows(ds: &Dataset, robot: &Robot, header_comment: &str, style: Style) -> (String, Vec<usize>) {
    let s = robot.length_unit.to_mm();
    let n = robot.joints.len();
    let exact = style.decimals.is_none();
    let (dx, dq) = style.decimals.unwrap_or((0, 0));
    let with_sweep = style.sweep_column || ds.sweeps.iter().any(|w| w.label != w.joint.to_string());
    let with_sigma = ds.poses.iter().flat_map(|p| p.points.iter().flatten()).any(|pt| pt.sigma.is_some());
    let with_time = ds.poses.iter().any(|p| p.time.is_some());
    let mut out = String::new();
    for l in header_comment.lines() {
        let _ = writeln!(out, "# {l}");
    }
    out.push_str("pose,joint,");
    if with_sweep {
        out.push_str("sweep,");
    }
    out.push_str("target,x,y,z");
    if ds.has_readings {
        for k in 1..=n {
            let _ = write!(out, ",q{k}");
        }
    }
    if with_sigma {
        out.push_str(",sigma");
    }
    if with_time {
        out.push_str(",time");
    }
    if ds.approach.is_some() {
        for k in 1..=n {
            let _ = write!(out, ",dir{k}");
        }
    }
    if ds.commanded.is_some() {
        for k in 1..=n {
            let _ = write!(out, ",c{k}");
        }
    }
    out.push('\n');
    let mut rows: Vec<(usize, usize, usize)> = ds
        .poses
        .iter()
        .enumerate()
        .flat_map(|(pi, p)| p.points.iter().enumerate().filter_map(move |(t, pt)| pt.as_ref().map(|pt| (pt.line, pi, t))))
        .collect();
    if exact {
        rows.sort_unstable();
    }
    for &(_, pi, t) in &rows {
        {
            let p = &ds.poses[pi];
            let pt = p.points[t].as_ref().expect("listed above");
            let _ = write!(out, "{},{},", csv_field(&p.id), p.joint);
            if with_sweep {
                let _ = write!(out, "{},", csv_field(p.sweep.map(|w| ds.sweeps[w].label.as_str()).unwrap_or("")));
            }
            let (x, y, z) = (pt.pos.x / s, pt.pos.y / s, pt.pos.z / s);
            let _ = if exact {
                write!(out, "{},{x},{y},{z}", csv_field(&ds.targets[t]))
            } else {
                write!(out, "{},{x:.dx$},{y:.dx$},{z:.dx$}", csv_field(&ds.targets[t]))
            };
            if let Some(q) = &p.q {
                let q = robot.readings_from_physical(q).unwrap_or_else(|| q.clone());
                for (v, k) in q.iter().zip(&robot.joints) {
                    let v = k.value_to_file(*v, s);
                    let _ = if exact { write!(out, ",{v}") } else { write!(out, ",{v:.dq$}") };
                }
            }
            if with_sigma {
                // Shortest round-trip form: a σ keeps every digit.
                let _ = match pt.sigma {
                    Some(v) => write!(out, ",{}", v / s),
                    None => write!(out, ","),
                };
            }
            if with_time {
                let _ = match p.time {
                    Some(v) => write!(out, ",{v}"),
                    None => write!(out, ","),
                };
            }
            if let Some(a) = &ds.approach {
                for v in &a[pi] {
                    let _ = write!(out, ",{v}");
                }
            }
            if let Some(c) = ds.commanded_of(pi) {
                let c = robot.readings_from_physical(c).unwrap_or_else(|| c.to_vec());
                for (v, k) in c.iter().zip(&robot.joints) {
                    let v = k.value_to_file(*v, s);
                    let _ = if exact { write!(out, ",{v}") } else { write!(out, ",{v:.dq$}") };
                }
            }
            out.push('\n');
        }
    }
    (out, rows.into_iter().map(|r| r.0).collect())
}
