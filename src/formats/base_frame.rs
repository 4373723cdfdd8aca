//! The calibrated model in the robot file's nominal base frame (`convert
//! --frame base`, `--compare-nominal`, `dh-deltas`, and the report's
//! nominal-vs-calibrated table): the result's axes and targets at zero joint
//! values moved by the registered `tracker_from_base`, as DH/MDH anchored to
//! the base, with 1σ (docs/formats.md "Base frame").

use super::result::{BaseFrameOut, DhOut, DhStdOut, MdhOut, MountingOut, ResultFile};
use super::urdf::at_zero_reading;
use crate::calib::Robot;
use crate::error::{Error, Result};
use crate::geom::{Motion, Vec3};
use crate::kin::{dh_in_base, mdh_from_dh, Chain, DhRow, DhTable, Joint};
use nalgebra::Point3;
use std::path::Path;

/// What "base frame" means, for every output that uses it.
pub const BASE_NOTE: &str = "Base frame = the robot file's nominal base, registered on the calibration data (the result's nominal_registration). DH at zero joint values (the controller's zero); frame 0: z on axis 1, origin at the foot of the base origin on axis 1, x = base x made perpendicular to axis 1; the last row is the nominal model's (the flange is not identified by target points).";

/// The calibrated model in the robot's base frame at zero joint values.
pub struct BaseModel {
    pub robot: Robot,
    /// The calibrated axes at zero joint values, base frame (mm).
    pub chain: Chain,
    /// Targets at zero joint values, base frame (mm).
    pub targets: Vec<(String, Vec3)>,
}

fn rpy_deg(m: &Motion) -> [f64; 3] {
    let (r, p, y) = m.rotation.euler_angles();
    [r.to_degrees(), p.to_degrees(), y.to_degrees()]
}

impl BaseModel {
    /// The calibrated model of `r` (read from `result`) in the base frame of
    /// `robot`'s nominal model (read from `robot_path`), registered on the
    /// calibration data (the result's `nominal_registration`).
    pub fn new(robot: Robot, robot_path: &Path, r: &ResultFile, result: &Path) -> Result<BaseModel> {
        let rp = robot_path;
        if robot.nominal.is_none() {
            return Err(Error::input(rp, None, "no nominal model ([[nominal]]): the base frame is the nominal model's"));
        }
        let reg = r.registration(&robot).ok_or_else(|| {
            Error::input(result, None, "the result holds no nominal registration (identify with a robot file that has a nominal model): the base frame is not available")
        })?;
        if reg.chain_base.len() != r.axes.len() {
            return Err(Error::input(
                rp,
                None,
                format!("the robot file has {} joints, the result {} axes", reg.chain_base.len(), r.axes.len()),
            ));
        }
        let (c0, t0) = at_zero_reading(&r.model());
        let m = reg.tracker_from_base.inverse();
        let chain = Chain { joints: c0.joints.iter().map(|j| Joint { kind: j.kind, line: j.line.transformed(&m) }).collect() };
        let targets = t0.iter().map(|(n, t)| (n.clone(), (m * Point3::from(*t)).coords)).collect();
        Ok(BaseModel { robot, chain, targets })
    }

    /// The robot file's nominal DH rows (rad, mm).
    pub fn nominal(&self) -> &[DhRow] {
        self.robot.nominal.as_deref().expect("checked in new")
    }

    /// The calibrated DH table in the base frame (internal units) and `base_from_frame0`.
    pub fn table(&self, parallel_deg: f64) -> Result<(Motion, DhTable)> {
        dh_in_base(&self.chain, self.nominal(), parallel_deg)
    }

    /// 1σ of row 1's θ and d, which depend on the base frame: propagated by
    /// central differences from axes 1 and 2's reported σ (each split equally
    /// over its two components across the axis; the axes taken independent).
    fn row1_std(&self, r: &ResultFile, parallel_deg: f64) -> Option<(f64, f64)> {
        let n = self.chain.len();
        if n < 2 {
            return None;
        }
        let s = r.unit().to_mm();
        let mut var = (0.0, 0.0);
        let row0 = |c: &Chain| dh_in_base(c, self.nominal(), parallel_deg).ok().map(|(_, t)| (t.rows[0].theta, t.rows[0].d));
        row0(&self.chain)?;
        for j in 0..2 {
            let ax = r.axes.get(j)?;
            let sd_dir = ax.direction_std_urad? * 1e-6 / 2f64.sqrt();
            let sd_pt = ax.point_std.unwrap_or(0.0) * s / 2f64.sqrt();
            let l = self.chain.joints[j].line;
            let (b1, b2) = crate::geom::tangent_basis(&l.dir);
            for (is_dir, e, sd) in [(true, b1, sd_dir), (true, b2, sd_dir), (false, b1, sd_pt), (false, b2, sd_pt)] {
                if sd == 0.0 {
                    continue;
                }
                let h = if is_dir { crate::tol::FD_STEP_RAD } else { crate::tol::FD_STEP_MM };
                let bump = |sign: f64| {
                    let mut c = self.chain.clone();
                    let lj = &mut c.joints[j].line;
                    if is_dir {
                        lj.dir = (lj.dir + e * (sign * h)).normalize();
                    } else {
                        lj.point += e * (sign * h);
                    }
                    row0(&c)
                };
                let (p, m) = (bump(1.0)?, bump(-1.0)?);
                let dt = crate::geom::wrap_pi(p.0 - m.0) / (2.0 * h);
                let dd = (p.1 - m.1) / (2.0 * h);
                var.0 += (dt * sd).powi(2);
                var.1 += (dd * sd).powi(2);
            }
        }
        Some((var.0.sqrt(), var.1.sqrt()))
    }

    /// Mounting, DH and MDH rows in the base frame (result units), with 1σ
    /// where the result gives it: rows 2..n−1 and row 1's a, α are the same
    /// geometric quantities as the tracker-frame table's (common normals
    /// between consecutive axes), so they carry its propagated σ; row 1's θ
    /// and d are propagated by [`BaseModel::row1_std`]; the last row is
    /// the nominal convention (no σ).
    pub fn tables(&self, r: &ResultFile, parallel_deg: f64) -> Result<(MountingOut, Vec<DhOut>, Vec<MdhOut>)> {
        let s = r.unit().to_mm();
        let (mount, t) = self.table(parallel_deg)?;
        let n = t.rows.len();
        let row1 = self.row1_std(r, parallel_deg);
        let std_of = |i: usize| -> Option<DhStdOut> {
            if i + 1 == n {
                return None;
            }
            let sd = r.dh.get(i)?.std.clone()?;
            if i == 0 {
                let (th, d) = row1?;
                return Some(DhStdOut { theta: th.to_degrees(), d: d / s, ..sd });
            }
            Some(sd)
        };
        let dh: Vec<DhOut> = t.rows.iter().enumerate().map(|(i, row)| super::result::dh_out(i, row, s, std_of(i))).collect();
        let mdh = mdh_from_dh(&t.rows)
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let std = match (dh[i].std.as_ref(), if i == 0 { None } else { dh[i - 1].std.as_ref() }) {
                    (Some(cur), Some(prev)) => Some(DhStdOut { theta: cur.theta, d: cur.d, a: prev.a, alpha: prev.alpha, beta: prev.beta }),
                    (Some(cur), None) if i == 0 => Some(DhStdOut { theta: cur.theta, d: cur.d, a: 0.0, alpha: 0.0, beta: None }),
                    _ => None,
                };
                super::result::mdh_out(i, row, s, std)
            })
            .collect();
        let v = mount.translation.vector / s;
        Ok((MountingOut { xyz: [v.x, v.y, v.z], rpy_deg: rpy_deg(&mount) }, dh, mdh))
    }

    /// The result file's `base_frame` section (what `convert --to json --frame base` writes).
    pub fn section(&self, r: &ResultFile, parallel_deg: f64) -> Result<BaseFrameOut> {
        let (mounting, dh, mdh) = self.tables(r, parallel_deg)?;
        Ok(BaseFrameOut { mounting, dh, mdh, note: BASE_NOTE.into() })
    }
}
