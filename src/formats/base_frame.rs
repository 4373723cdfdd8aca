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
        let reg = r.base_registration(&robot, rp, Some(result), "the base frame is not available")?;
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

    /// The Jacobian of row 1's θ and d (rad, mm), which depend on the base
    /// frame, over axes 1 and 2's tangent coordinates (each axis' manifold's:
    /// a revolute line's two tilts and two moves across, a prismatic
    /// direction's two tilts), in closed form (`calib::uncertainty::
    /// dh_jacobian` of the base-frame table, the chain already in the base
    /// frame). None when the table cannot be formed.
    fn row1_jacobian(&self, parallel_deg: f64) -> Option<nalgebra::DMatrix<f64>> {
        use crate::calib::uncertainty::{dh_jacobian, DhOf};
        if self.chain.len() < 2 {
            return None;
        }
        dh_in_base(&self.chain, self.nominal(), parallel_deg).ok()?;
        let at = Motion::identity();
        let of = DhOf::InBase { base_from_tracker: &at, nominal: self.nominal() };
        Some(dh_jacobian(&self.chain, &[0, 1], parallel_deg, &of).rows(0, 2).into_owned())
    }

    /// 1σ of row 1's θ and d, which depend on the base frame: propagated
    /// through [`BaseModel::row1_jacobian`] from axes 1 and 2's reported σ
    /// (each split equally over its two components; the axes taken
    /// independent).
    fn row1_std(&self, r: &ResultFile, parallel_deg: f64) -> Option<(f64, f64)> {
        let g = self.row1_jacobian(parallel_deg)?;
        let s = r.unit().to_mm();
        let mut var = (0.0, 0.0);
        let mut col = 0;
        for j in 0..2 {
            let ax = r.axes.get(j)?;
            let sd_dir = ax.direction_std_urad? * 1e-6 / 2f64.sqrt();
            let sd_pt = ax.point_std.unwrap_or(0.0) * s / 2f64.sqrt();
            let t = crate::calib::params::axis_manifold(self.chain.joints[j].kind).tangent_size();
            for c in 0..t {
                let sd = if c < 2 { sd_dir } else { sd_pt };
                var.0 += (g[(0, col + c)] * sd).powi(2);
                var.1 += (g[(1, col + c)] * sd).powi(2);
            }
            col += t;
        }
        Some((var.0.sqrt(), var.1.sqrt()))
    }

    /// Mounting, DH and MDH rows in the base frame (result units), with 1σ
    /// where the result gives it: a row that is the same geometric
    /// quantities as the tracker-frame table's ([`carried_rows`]: common
    /// normals between consecutive axes) carries its propagated σ; row 1's θ
    /// and d are propagated by [`BaseModel::row1_std`]; a row placed from
    /// frame 0 through Hayati frames has none ([`BaseModel::uncarried_note`]
    /// says which); the last row is the nominal convention (no σ).
    pub fn tables(&self, r: &ResultFile, parallel_deg: f64) -> Result<(MountingOut, Vec<DhOut>, Vec<MdhOut>)> {
        let s = r.unit().to_mm();
        let (mount, t) = self.table(parallel_deg)?;
        let n = t.rows.len();
        let row1 = self.row1_std(r, parallel_deg);
        let carried = carried_rows(&t.rows);
        let std_of = |i: usize| -> Option<DhStdOut> {
            if i + 1 == n || !carried[i] {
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
        let note = match self.uncarried_note(parallel_deg)? {
            Some(w) => format!("{BASE_NOTE} {w}"),
            None => BASE_NOTE.into(),
        };
        Ok(BaseFrameOut { mounting, dh, mdh, note })
    }

    /// Which rows of the base-frame table have no 1σ although the
    /// tracker-frame table gives one (rows before the last that
    /// [`carried_rows`] does not carry), as one sentence naming them; None
    /// when every row is carried.
    pub fn uncarried_note(&self, parallel_deg: f64) -> Result<Option<String>> {
        let (_, t) = self.table(parallel_deg)?;
        let n = t.rows.len();
        let rows: Vec<String> =
            carried_rows(&t.rows).iter().enumerate().filter(|&(i, c)| !c && i + 1 < n).map(|(i, _)| (i + 1).to_string()).collect();
        Ok((!rows.is_empty()).then(|| {
            format!(
                "DH rows {}: no 1σ in the base frame. Their frames are placed from frame 0 through near-parallel (Hayati) pairs, so their entries depend on where the base puts frame 0 and are not the tracker-frame table's, whose σ does not apply (the result's per-axis σ cannot form theirs).",
                rows.join(", ")
            )
        }))
    }
}

/// Per row of a base-frame DH table (`kin::dh_in_base`), whether its
/// entries are the tracker-frame table's (`kin::dh_from_chain`, the result's
/// `dh` with its σ), the two differing only in frame 0 and the sign flips
/// that follow the nominal (which leave a σ as it is). Frame 0 differs (its
/// origin the base origin's foot on axis 1, its x the base's). A common-
/// normal frame (origin at the foot of the common normal, x along it) is
/// the same in both; a Hayati frame (a near-parallel pair: origin where the
/// next axis crosses the plane through the frame before's origin, x through
/// that point) differs when the frame before does. Row i (from 0) goes from
/// frame i (its θ, d) to frame i + 1 (its a, α, β): row 0's θ and d are
/// propagated apart ([`BaseModel::row1_std`]), so row 0 is carried when
/// frame 1 is the same, row i ≥ 1 when frame i is (frame i + 1 then is).
pub fn carried_rows(rows: &[DhRow]) -> Vec<bool> {
    let mut differs = vec![true];
    for r in rows {
        let before = *differs.last().expect("frame 0");
        differs.push(before && r.beta.is_some());
    }
    (0..rows.len()).map(|i| !differs[i.max(1)]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row 1's θ and d by Richardson-extrapolated central differences over
    /// axis `j`'s tangent coordinate `c` (the manifold's own step,
    /// calib::params::nudge_axis).
    fn richardson(m: &BaseModel, j: usize, c: usize, h: f64) -> (f64, f64) {
        let row0 = |ch: &Chain| dh_in_base(ch, m.nominal(), 1.0).map(|(_, t)| (t.rows[0].theta, t.rows[0].d)).unwrap();
        let at = |x: f64| {
            let mut ch = m.chain.clone();
            crate::calib::params::nudge_axis(&mut ch.joints[j], c, x);
            row0(&ch)
        };
        let central = |h: f64| {
            let (p, q) = (at(h), at(-h));
            (crate::geom::wrap_pi(p.0 - q.0) / (2.0 * h), (p.1 - q.1) / (2.0 * h))
        };
        let (a, b) = (central(h), central(h / 2.0));
        ((4.0 * b.0 - a.0) / 3.0, (4.0 * b.1 - a.1) / 3.0)
    }

    /// The closed-form row-1 Jacobian equals Richardson-extrapolated central
    /// differences (error O(h⁴)) on a perturbed industrial6 (every axis
    /// tilted and moved off the nominal, the base moved off the origin), over
    /// the two axes' eight coordinates.
    #[test]
    fn row1_jacobian_matches_richardson_differences() {
        let robot = crate::sim::presets::industrial6();
        let nominal = robot.nominal.clone().unwrap();
        let (mut chain, _) = crate::kin::chain_from_dh(&nominal, &robot.joints, &Motion::identity());
        for (i, jt) in chain.joints.iter_mut().enumerate() {
            let k = i as f64 + 1.0;
            for (c, v) in [0.003 * k, -0.002 * k, 0.3 * k, -0.2].into_iter().enumerate() {
                crate::calib::params::nudge_axis(jt, c, v);
            }
        }
        let m = BaseModel { robot, chain, targets: vec![] };
        let g = m.row1_jacobian(1.0).unwrap();
        assert_eq!(g.shape(), (2, 8));
        let mut worst = 0.0f64;
        for j in 0..2 {
            for c in 0..4 {
                let h = if c < 2 { 1e-3 } else { 1.0 };
                let (dt, dd) = richardson(&m, j, c, h);
                let (gt, gd) = (g[(0, 4 * j + c)], g[(1, 4 * j + c)]);
                // relative to the entry's column scale (θ in rad per unit, d in mm per unit)
                let et = (gt - dt).abs() / dt.abs().max(1e-3);
                let ed = (gd - dd).abs() / dd.abs().max(1.0);
                worst = worst.max(et).max(ed);
                assert!(et <= 1e-8 && ed <= 1e-8, "axis {} coordinate {c}: θ {gt} vs {dt}, d {gd} vs {dd}", j + 1);
            }
        }
        // (measured 1.4e-10: the differences' own error)
        eprintln!("row 1 Jacobian vs Richardson differences: worst {worst:.2e}");
        // the Jacobian is not zero (the test could pass on an empty one otherwise)
        assert!(g.iter().any(|v| v.abs() > 0.1), "{g}");
    }

    /// [`carried_rows`] against the two tables' values, formed apart (the
    /// base-frame table and `kin::dh_from_chain`'s of the same axes): on
    /// robots near each preset (every DH entry moved at random, the robot
    /// placed at random), every carried row's entries agree to rounding
    /// (a, α, β up to the sign flip that follows the nominal; θ up to π and
    /// d from row 2 on), and scara's rows 1-3 (axes 1-4 parallel: Hayati
    /// frames from frame 0; row 3 the prismatic axis placed through axis 4)
    /// are not carried and differ by far more than rounding.
    #[test]
    fn carried_rows_are_the_tracker_frame_tables_rows() {
        use nalgebra::{Translation3, UnitQuaternion};
        use rand::rngs::ChaCha8Rng;
        use rand::{RngExt, SeedableRng};
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let (mut worst_same, mut least_differing) = (0.0f64, f64::INFINITY);
        for name in crate::sim::presets::NAMES {
            let robot = crate::sim::presets::by_name(name).unwrap();
            let nominal = robot.nominal.clone().unwrap();
            for _ in 0..4 {
                let mut r = |s: f64| rng.random_range(-s..s);
                let rows = crate::kin::perturbed_rows(&nominal, &mut r);
                let place = Motion::from_parts(
                    Translation3::new(r(300.0), r(300.0), r(300.0)),
                    UnitQuaternion::from_scaled_axis(Vec3::new(r(0.2), r(0.2), r(0.2))),
                );
                let (chain, _) = crate::kin::chain_from_dh(&rows, &robot.joints, &place);
                let m = BaseModel { robot: robot.clone(), chain, targets: vec![] };
                let (_, base) = m.table(1.0).unwrap();
                let own = crate::kin::dh_from_chain(&m.chain, 1.0).unwrap();
                let carried = carried_rows(&base.rows);
                let n = base.rows.len();
                let want: Vec<bool> = (0..n - 1).map(|i| !(name == "scara" && i < 3)).collect();
                assert_eq!(&carried[..n - 1], &want[..], "{name}: carried rows");
                for i in 0..n - 1 {
                    let (b, t) = (base.rows[i], own.rows[i]);
                    let th = crate::geom::wrap_pi(b.theta - t.theta).abs();
                    let mut d = vec![
                        (b.a.abs() - t.a.abs()).abs(),
                        (b.alpha.abs() - t.alpha.abs()).abs(),
                        (b.beta.unwrap_or(0.0).abs() - t.beta.unwrap_or(0.0).abs()).abs(),
                    ];
                    if i > 0 {
                        d.extend([th.min(std::f64::consts::PI - th), (b.d - t.d).abs()]);
                    }
                    let worst = d.into_iter().fold(0.0, f64::max);
                    // carried: the same numbers by two routes (mm-size lengths, rad), equal to
                    // rounding (measured ≤ 6e-16): 1e-9; not carried: moved by frame 0's change
                    // (measured ≥ 1.9e-5): 1e-6 keeps a wide gap to both
                    if carried[i] {
                        worst_same = worst_same.max(worst);
                        assert!(worst < 1e-9, "{name} row {}: carried but differs by {worst:e}", i + 1);
                    } else {
                        least_differing = least_differing.min(worst);
                        assert!(worst > 1e-6, "{name} row {}: not carried but the same to {worst:e}", i + 1);
                    }
                }
            }
        }
        // (measured: the carried rows to 5.6e-16, scara's others by at least 1.9e-5)
        eprintln!("carried rows: worst difference {worst_same:.2e}; not carried: least difference {least_differing:.2e}");
    }
}
