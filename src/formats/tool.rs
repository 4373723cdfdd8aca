//! `[[tool]]` tables of the robot file (docs/formats.md "Tools"): a tool
//! (TCP) frame in the nominal flange frame, for `compensate` of poses.
//!
//! ```toml
//! [[tool]]
//! name = "gripper"
//! xyz = [0.0, 0.0, 150.0]        # length unit, nominal flange frame
//! rpy_deg = [0.0, 90.0, 0.0]     # or quat = [w, x, y, z]; neither: identity
//! ```

use crate::calib::compensate_pose::{pose, rotation_from_quaternion, rotation_from_rpy, Tool};
use crate::error::{quote, Error, Result};
use crate::geom::Vec3;
use crate::limits;
use nalgebra::UnitQuaternion;
use serde::Deserialize;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTool {
    name: String,
    xyz: Option<Vec<f64>>,
    rpy_deg: Option<Vec<f64>>,
    quat: Option<Vec<f64>>,
}

/// Line of the `i`-th `[[tool]]` header (else None).
fn tool_line(text: &str, i: usize) -> Option<usize> {
    text.lines().enumerate().filter(|(_, l)| l.trim_start().starts_with("[[tool]]")).nth(i).map(|(k, _)| k + 1)
}

/// The `[[tool]]` tables, checked: a name, unique and non-empty; `xyz` three
/// finite lengths (`mm_per_unit` mm each); at most one of `rpy_deg` (three
/// angles, |·| ≤ 360°) and `quat` (four numbers of norm 1 within
/// `tol::QUATERNION_NORM`). Each error at its table's line.
pub(crate) fn parse_tools(path: &Path, text: &str, raw: Option<Vec<RawTool>>, mm_per_unit: f64) -> Result<Vec<Tool>> {
    let mut out: Vec<Tool> = Vec::new();
    for (i, t) in raw.unwrap_or_default().into_iter().enumerate() {
        let err = |m: String| Error::input(path, tool_line(text, i), m);
        let name = t.name.trim().to_string();
        if name.is_empty() {
            return Err(err("[[tool]] name is empty".into()));
        }
        if out.iter().any(|o| o.name == name) {
            return Err(err(format!("[[tool]] name {} is given twice", quote(&name))));
        }
        let what = |k: &str| format!("[[tool]] {name}: {k}");
        let three = |v: &[f64], k: &str| -> Result<()> {
            if v.len() != 3 {
                return Err(err(format!("{} has {} numbers, expected 3", what(k), v.len())));
            }
            Ok(())
        };
        let p = match &t.xyz {
            Some(v) => {
                three(v, "xyz")?;
                let mut p = Vec3::zeros();
                for k in 0..3 {
                    p[k] = limits::check_length(v[k] * mm_per_unit, v[k], &what("xyz")).map_err(err)?;
                }
                p
            }
            None => Vec3::zeros(),
        };
        let r = match (&t.rpy_deg, &t.quat) {
            (Some(_), Some(_)) => return Err(err(format!("{}: give rpy_deg or quat, not both", what("orientation")))),
            (Some(v), None) => {
                three(v, "rpy_deg")?;
                for a in v {
                    limits::check_range(*a, limits::POSE_ANGLE_DEG_RANGE, &what("rpy_deg")).map_err(err)?;
                }
                rotation_from_rpy(v[0].to_radians(), v[1].to_radians(), v[2].to_radians())
            }
            (None, Some(v)) => {
                if v.len() != 4 {
                    return Err(err(format!("{} has {} numbers, expected 4 (w, x, y, z)", what("quat"), v.len())));
                }
                let q = nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]);
                if (q.norm() - 1.0).abs() <= 4.0 * f64::EPSILON {
                    // Unit to rounding: kept as written (so that write → read is exact, as `gravity`).
                    UnitQuaternion::new_unchecked(q)
                } else {
                    rotation_from_quaternion(v[0], v[1], v[2], v[3]).map_err(|m| err(format!("{}: {m}", what("quat"))))?
                }
            }
            (None, None) => UnitQuaternion::identity(),
        };
        out.push(Tool { name, frame: pose(p, r) });
    }
    Ok(out)
}
