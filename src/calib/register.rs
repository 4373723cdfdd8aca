//! Registering the nominal model to the tracker (docs/theory.md §5.3): the
//! base transform `tracker_from_base` and each target's position on the
//! flange, from poses with readings, so that free poses can be seeded and a
//! "before calibration" figure computed.
//!
//! Start: the flange origins of the nominal model at every pose, matched to
//! the measured target centroids by Horn/Kabsch (SVD). Then LM over the base
//! rotation (unit quaternion), translation and the flange targets:
//! `r = R · F(q) · t_f + b − m`.

use super::refine::Estimate;
use super::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::geom::{Mat3, Motion, Vec3};
use crate::kin::{chain_from_dh, Chain};
use crate::nlls::{
    add_runs3, apply_loss3, mirror_upper, solve_with, Kernel, Layout, Loss, Manifold, Normal, Options, ParamId, Problem, Run, Slot, Values,
};
use nalgebra::{Point3, Quaternion, Rotation3, Translation3, UnitQuaternion};

/// The nominal model placed in the tracker frame.
#[derive(Clone, Debug)]
pub struct Registration {
    /// Target names, in the order of `targets_flange`.
    pub names: Vec<String>,
    pub tracker_from_base: Motion,
    /// Nominal chain at zero reading, base frame.
    pub chain_base: Chain,
    /// `base_from_flange` at zero reading.
    pub flange_zero: Motion,
    /// Targets in the flange frame (None: not seen in any pose with readings).
    pub targets_flange: Vec<Option<Vec3>>,
    /// RMS of the registration residuals (mm): the nominal model's error.
    pub rms: f64,
}

impl Registration {
    /// Where the nominal model puts target `t` at physical joint values `q`.
    pub fn predict(&self, q: &[f64], t: usize) -> Option<Vec3> {
        let f = self.chain_base.forward(q) * self.flange_zero;
        Some((self.tracker_from_base * f * Point3::from(self.targets_flange[t]?)).coords)
    }

    /// As [`Registration::predict`], by target name.
    pub fn predict_named(&self, q: &[f64], name: &str) -> Option<Vec3> {
        self.predict(q, self.names.iter().position(|n| n == name)?)
    }

    /// Rebuilds a stored registration for a robot's nominal model.
    pub fn from_parts(
        robot: &Robot,
        tracker_from_base: Motion,
        names: Vec<String>,
        targets_flange: Vec<Option<Vec3>>,
        rms: f64,
    ) -> Result<Registration> {
        let nominal = robot.nominal.as_ref().ok_or_else(|| Error::Unidentifiable("no [[nominal]] model in the robot file".into()))?;
        let (chain_base, frames) = chain_from_dh(nominal, &robot.joints, &Motion::identity());
        Ok(Registration { names, tracker_from_base, chain_base, flange_zero: *frames.last().expect("flange"), targets_flange, rms })
    }

    /// The nominal model as a seed in the chain's terms (reference = zero reading).
    pub fn seed(&self, ds: &Dataset) -> Estimate {
        let lines = self.chain_base.joints.iter().map(|j| j.line.transformed(&self.tracker_from_base)).collect();
        let f0 = self.tracker_from_base * self.flange_zero;
        let targets = self.targets_flange.iter().map(|t| (f0 * Point3::from(t.unwrap_or_default())).coords).collect();
        let thetas = ds.poses.iter().map(|p| p.q.clone().expect("readings")).collect();
        Estimate { lines, targets, thetas }
    }
}

/// A motion as its rotation matrix and translation.
fn flange_parts(m: &Motion) -> (Mat3, Vec3) {
    (m.rotation.to_rotation_matrix().into_inner(), m.translation.vector)
}

/// The registration residual `R · F · t_f + b − m` over every point,
/// linearised by hand (nlls `Kernel`; the unit test checks it against the
/// same residual as a generic cost function):
/// the base rotation is formed once per evaluation and `R·F` once per pose,
/// and `∂r/∂δ_R = −R [u]× = −[Ru]× R` for the rotation's tangent `q ⊗ exp(δ)`.
struct RegisterKernel<'a> {
    rot: usize,
    tr: usize,
    loss: Loss,
    /// Per pose: base_from_flange's rotation and translation.
    flanges: &'a [(Mat3, Vec3)],
    /// Per point, in residual-block order: pose, measured, target block.
    points: Vec<(usize, Vec3, usize)>,
}

impl RegisterKernel<'_> {
    fn base(&self, x: &Values) -> (Mat3, Vec3) {
        let q = &x[self.rot];
        let rq = UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3])).to_rotation_matrix().into_inner();
        (rq, Vec3::new(x[self.tr][0], x[self.tr][1], x[self.tr][2]))
    }
}

impl Kernel for RegisterKernel<'_> {
    fn cost(&self, x: &Values) -> Option<f64> {
        let (rq, b) = self.base(x);
        let mut cost = 0.0;
        for (pose, m, t) in &self.points {
            let (fr, ft) = &self.flanges[*pose];
            let e = rq * (fr * Vec3::new(x[*t][0], x[*t][1], x[*t][2]) + ft) + b - m;
            if !e.iter().all(|v| v.is_finite()) {
                return None;
            }
            cost += 0.5 * self.loss.evaluate(e.norm_squared())[0];
        }
        Some(cost)
    }

    fn normal(&self, layout: &Layout, x: &Values) -> Option<(f64, Normal)> {
        let (rq, b) = self.base(x);
        let mut n = Normal::new(layout);
        let mut cost = 0.0;
        let off = |blk: usize| match layout.slots[blk] {
            Slot::Global { off, .. } => Some(off),
            _ => None,
        };
        let (o_rot, o_tr) = (off(self.rot), off(self.tr));
        let mut last_pose = usize::MAX;
        let (mut rf, mut rft) = (Mat3::zeros(), Vec3::zeros());
        for (pose, m, t) in &self.points {
            if *pose != last_pose {
                let (fr, ft) = &self.flanges[*pose];
                (rf, rft, last_pose) = (rq * fr, rq * ft, *pose);
            }
            let w = rf * Vec3::new(x[*t][0], x[*t][1], x[*t][2]) + rft; // R u
            let e = w + b - m;
            if !e.iter().all(|v| v.is_finite()) {
                return None;
            }
            let mut j = [[0.0f64; 3]; 9];
            for c in 0..3 {
                let d = rq.column(c).cross(&w); // −[Ru]× R e_c
                j[c] = [d.x, d.y, d.z];
                j[3 + c][c] = 1.0;
                j[6 + c] = [rf[(0, c)], rf[(1, c)], rf[(2, c)]];
            }
            let mut r = [e.x, e.y, e.z];
            cost += apply_loss3(&self.loss, &mut r, &mut j);
            let mut runs = [Run { col: 0, off: 0, len: 0 }; 3];
            let mut nr = 0;
            for (col, o) in [(0, o_rot), (3, o_tr), (6, off(*t))] {
                if let Some(off) = o {
                    runs[nr] = Run { col, off, len: 3 };
                    nr += 1;
                }
            }
            add_runs3(&mut n, &j, &runs[..nr], &r);
        }
        mirror_upper(&mut n);
        Some((cost, n))
    }
}

/// Kabsch: the rotation and translation with `R a_i + t ≈ b_i`.
fn kabsch(a: &[Vec3], b: &[Vec3]) -> Option<Motion> {
    let ca = a.iter().sum::<Vec3>() / a.len() as f64;
    let cb = b.iter().sum::<Vec3>() / b.len() as f64;
    let h: Mat3 = a.iter().zip(b).map(|(x, y)| (x - ca) * (y - cb).transpose()).sum();
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Mat3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Some(Motion::from_parts(Translation3::from(cb - rot * ca), rot))
}

/// Values of a registration: base rotation `[w, x, y, z]`, translation, flange targets.
#[derive(Clone)]
struct RegisterValues {
    rotation: [f64; 4],
    translation: Vec3,
    targets: Vec<Vec3>,
}

/// The registration's nlls problem and kernel over every `stride`-th pose.
struct RegisterProblem<'a> {
    problem: Problem,
    kernel: RegisterKernel<'a>,
    rot: ParamId,
    tr: ParamId,
    targets: Vec<ParamId>,
    /// Targets seen by these poses (the others are held constant).
    seen: Vec<bool>,
    n_res: usize,
}

impl<'a> RegisterProblem<'a> {
    /// `flanges`: every pose's base_from_flange as [`flange_parts`].
    fn new(
        ds: &Dataset,
        flanges: &'a [(Mat3, Vec3)],
        stride: usize,
        excluded: &[(usize, usize)],
        start: &RegisterValues,
        loss: Loss,
    ) -> RegisterProblem<'a> {
        let mut pb = Problem::new();
        let rot = pb.add_parameter_block(&start.rotation, Manifold::Rotation);
        let tr = pb.add_parameter_block(start.translation.as_slice(), Manifold::Euclidean(3));
        let tgt: Vec<_> = start.targets.iter().map(|t| pb.add_parameter_block(t.as_slice(), Manifold::Euclidean(3))).collect();
        let mut seen = vec![false; ds.targets.len()];
        let mut n_res = 0;
        pb.reserve_structure(ds.point_count() / stride + 1, 3);
        let mut kernel = RegisterKernel { rot: rot.0, tr: tr.0, loss, flanges, points: Vec::with_capacity(ds.point_count() / stride + 1) };
        for (pi, p) in ds.poses.iter().enumerate() {
            if pi % stride != 0 {
                continue;
            }
            for (t, pt) in p.points.iter().enumerate() {
                if let Some(pt) = pt.filter(|_| excluded.binary_search(&(pi, t)).is_err()) {
                    seen[t] = true;
                    kernel.points.push((pi, pt.pos, tgt[t].0));
                    // the kernel evaluates it: the problem only needs the structure
                    pb.add_residual_structure(&[rot, tr, tgt[t]]);
                    n_res += 1;
                }
            }
        }
        for (t, s) in seen.iter().enumerate() {
            if !s {
                pb.set_constant(tgt[t], true);
            }
        }
        RegisterProblem { problem: pb, kernel, rot, tr, targets: tgt, seen, n_res }
    }

    /// The current values (targets not seen here keep `start`'s).
    fn values(&self, start: &RegisterValues) -> RegisterValues {
        let q = self.problem.values(self.rot);
        let t = self.problem.values(self.tr);
        RegisterValues {
            rotation: [q[0], q[1], q[2], q[3]],
            translation: Vec3::new(t[0], t[1], t[2]),
            targets: self
                .targets
                .iter()
                .zip(&self.seen)
                .zip(&start.targets)
                .map(|((id, s), old)| if *s { Vec3::from_column_slice(self.problem.values(*id)) } else { *old })
                .collect(),
        }
    }
}

/// Registers the robot file's nominal model on every pose with readings.
pub fn register_nominal(robot: &Robot, ds: &Dataset) -> Result<Registration> {
    if !ds.has_readings {
        return Err(Error::Unidentifiable("registering the nominal model needs joint readings".into()));
    }
    let qs: Vec<Vec<f64>> = ds.poses.iter().map(|p| p.q.clone().expect("readings")).collect();
    register_nominal_at(robot, ds, &qs)
}

/// Registers the nominal model with given physical joint values per pose
/// (readings, or without them home_q plus the identified joint values).
pub fn register_nominal_at(robot: &Robot, ds: &Dataset, qs: &[Vec<f64>]) -> Result<Registration> {
    register(robot, ds, qs, &[], Loss::Cauchy(5.0))
}

/// The nominal model registered by least squares at given joint values,
/// without the points `excluded` ((pose, target), sorted): for the "before"
/// figures once a calibration has named its outliers (the registration that
/// minimises the RMS it reports).
pub fn register_nominal_least_squares(robot: &Robot, ds: &Dataset, qs: &[Vec<f64>], excluded: &[(usize, usize)]) -> Result<Registration> {
    register(robot, ds, qs, excluded, Loss::Trivial)
}

fn register(robot: &Robot, ds: &Dataset, qs: &[Vec<f64>], excluded: &[(usize, usize)], loss: Loss) -> Result<Registration> {
    let nominal =
        robot.nominal.as_ref().ok_or_else(|| Error::Unidentifiable("no [[nominal]] model in the robot file to seed from".into()))?;
    let (chain_base, frames) = chain_from_dh(nominal, &robot.joints, &Motion::identity());
    let flange_zero = *frames.last().expect("flange");
    // base_from_flange at every pose, once
    let flanges: Vec<Motion> = qs.iter().map(|q| chain_base.forward(q) * flange_zero).collect();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (p, f) in ds.poses.iter().zip(&flanges) {
        let (sum, n) = p.points.iter().flatten().fold((Vec3::zeros(), 0usize), |(s, n), x| (s + x.pos, n + 1));
        if n == 0 {
            continue;
        }
        a.push(f.translation.vector);
        b.push(sum / n as f64);
    }
    if a.len() < 3 {
        return Err(Error::Unidentifiable("registering the nominal model needs at least 3 poses with readings".into()));
    }
    let mut t0 = kabsch(&a, &b)
        .ok_or_else(|| Error::Degenerate("the poses' flange positions are collinear: the base transform is undefined".into()))?;
    // Better start: each target's flange position averaged over the poses at
    // this base transform, then Kabsch again on the point correspondences.
    let mut tf0 = vec![Vec3::zeros(); ds.targets.len()];
    for _ in 0..2 {
        let mut sums = vec![(Vec3::zeros(), 0usize); ds.targets.len()];
        for (p, f) in ds.poses.iter().zip(&flanges) {
            let inv = (t0 * f).inverse();
            for (t, pt) in p.points.iter().enumerate() {
                if let Some(pt) = pt {
                    sums[t].0 += (inv * Point3::from(pt.pos)).coords;
                    sums[t].1 += 1;
                }
            }
        }
        for (t, (sum, n)) in sums.iter().enumerate() {
            if *n > 0 {
                tf0[t] = sum / *n as f64;
            }
        }
        let (mut a2, mut b2) = (Vec::new(), Vec::new());
        for (p, f) in ds.poses.iter().zip(&flanges) {
            for (t, pt) in p.points.iter().enumerate() {
                if let Some(pt) = pt {
                    a2.push((f * Point3::from(tf0[t])).coords);
                    b2.push(pt.pos);
                }
            }
        }
        if let Some(k) = kabsch(&a2, &b2) {
            t0 = k;
        }
    }
    let qc = t0.rotation.quaternion().coords;
    let mut start = RegisterValues { rotation: [qc[3], qc[0], qc[1], qc[2]], translation: t0.translation.vector, targets: tf0 };
    // Coarse to fine: the start is often tens of millimetres off (the poses
    // of single-joint sweeps are clustered), and the first LM steps need no
    // more than a subsample of the poses to take; every pose then polishes.
    let parts: Vec<(Mat3, Vec3)> = flanges.iter().map(flange_parts).collect();
    let stride = ds.poses.len() / 64;
    if stride > 1 {
        let mut coarse = RegisterProblem::new(ds, &parts, stride, excluded, &start, loss);
        solve_with(
            &mut coarse.problem,
            Some(&coarse.kernel),
            &Options { max_iterations: 200, function_tolerance: 1e-4, ..Default::default() },
        )?;
        start = coarse.values(&start);
    }
    let mut full = RegisterProblem::new(ds, &parts, 1, excluded, &start, loss);
    // To 1e-7 of the cost: the nominal model misses the data by millimetres, so
    // the step left at that point is ~1e-5 mm (the registration serves the
    // "before" figures and a base frame, not a calibration).
    solve_with(&mut full.problem, Some(&full.kernel), &Options { max_iterations: 200, function_tolerance: 1e-7, ..Default::default() })?;
    let (pb, rot, tr, tgt, seen, n_res) = (&full.problem, full.rot, full.tr, &full.targets, &full.seen, full.n_res);
    let qv = pb.values(rot);
    let rq = UnitQuaternion::new_normalize(Quaternion::new(qv[0], qv[1], qv[2], qv[3]));
    let tv = pb.values(tr);
    let tracker_from_base = Motion::from_parts(Translation3::new(tv[0], tv[1], tv[2]), rq);
    let targets_flange: Vec<Option<Vec3>> =
        tgt.iter().zip(seen).map(|(id, s)| s.then(|| Vec3::from_column_slice(pb.values(*id)))).collect();
    let reg = Registration { names: ds.targets.clone(), tracker_from_base, chain_base, flange_zero, targets_flange, rms: 0.0 };
    let mut s2 = 0.0;
    for (pi, (p, f)) in ds.poses.iter().zip(&flanges).enumerate() {
        let m = reg.tracker_from_base * f;
        for (t, pt) in p.points.iter().enumerate() {
            if excluded.binary_search(&(pi, t)).is_ok() {
                continue;
            }
            if let (Some(pt), Some(tf)) = (pt, reg.targets_flange[t]) {
                s2 += ((m * Point3::from(tf)).coords - pt.pos).norm_squared();
            }
        }
    }
    Ok(Registration { rms: (s2 / n_res.max(1) as f64).sqrt(), ..reg })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::skew;
    use crate::nlls::{assert_kernel_matches, CostFunction, Whitening};
    use crate::sim::{presets, simulate, SimOptions};

    /// One point's residual `R · F · t_f + b − m` as an nlls cost function: the
    /// reference the `RegisterKernel` is tested against (the solves themselves
    /// go through the kernel).
    struct RegisterPoint {
        /// `base_from_flange` as a rotation matrix and a translation, precomputed.
        flange_rot: Mat3,
        flange_t: Vec3,
        measured: Vec3,
    }

    impl RegisterPoint {
        fn new(base_from_flange: &Motion, measured: Vec3) -> RegisterPoint {
            let (flange_rot, flange_t) = flange_parts(base_from_flange);
            RegisterPoint { flange_rot, flange_t, measured }
        }
    }

    impl CostFunction for RegisterPoint {
        fn num_residuals(&self) -> usize {
            3
        }

        fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
            let (w, v) = (p[0][0], Vec3::new(p[0][1], p[0][2], p[0][3]));
            let q = UnitQuaternion::new_normalize(Quaternion::new(w, v.x, v.y, v.z));
            let b = Vec3::new(p[1][0], p[1][1], p[1][2]);
            let tf = Vec3::new(p[2][0], p[2][1], p[2][2]);
            let u = self.flange_rot * tf + self.flange_t;
            let rq = q.to_rotation_matrix().into_inner();
            let e = rq * u + b - self.measured;
            r.copy_from_slice(e.as_slice());
            if let Some(j) = jac {
                // R u = u + 2w (v × u) + 2 v × (v × u) for a unit quaternion (w, v).
                let dw = v.cross(&u) * 2.0;
                let dv = -skew(&u) * (2.0 * w) + (Mat3::identity() * v.dot(&u) + v * u.transpose() - u * v.transpose() * 2.0) * 2.0;
                for rr in 0..3 {
                    j[0][rr * 4] = dw[rr];
                    for c in 0..3 {
                        j[0][rr * 4 + 1 + c] = dv[(rr, c)];
                        j[1][rr * 3 + c] = if rr == c { 1.0 } else { 0.0 };
                    }
                }
                let m = rq * self.flange_rot;
                for rr in 0..3 {
                    for c in 0..3 {
                        j[2][rr * 3 + c] = m[(rr, c)];
                    }
                }
            }
            true
        }
    }

    /// The registration kernel gives the generic engine's linearisation.
    #[test]
    fn kernel_matches_generic_linearisation() {
        let s = simulate(
            &presets::industrial6(),
            &SimOptions { seed: 2, readings: true, poses_per_sweep: 6, targets: 3, ..Default::default() },
        );
        let (ds, robot) = (&s.dataset, &s.robot);
        let (chain_base, frames) = chain_from_dh(robot.nominal.as_ref().unwrap(), &robot.joints, &Motion::identity());
        let mut pb = Problem::new();
        // a unit quaternion, as the manifold keeps it
        let q = nalgebra::Vector4::new(0.9, 0.1, -0.3, 0.2).normalize();
        let rot = pb.add_parameter_block(q.as_slice(), Manifold::Rotation);
        let tr = pb.add_parameter_block(&[100.0, -50.0, 20.0], Manifold::Euclidean(3));
        let tgt: Vec<_> = (0..3).map(|k| pb.add_parameter_block(&[10.0 * k as f64, 5.0, 80.0], Manifold::Euclidean(3))).collect();
        pb.set_constant(tgt[2], true);
        let loss = Loss::Cauchy(5.0);
        let flanges: Vec<Motion> = ds.poses.iter().map(|p| chain_base.forward(p.q.as_ref().unwrap()) * frames.last().unwrap()).collect();
        let parts: Vec<(Mat3, Vec3)> = flanges.iter().map(flange_parts).collect();
        let mut kernel = RegisterKernel { rot: rot.0, tr: tr.0, loss, flanges: &parts, points: vec![] };
        for (pi, (p, f)) in ds.poses.iter().zip(&flanges).enumerate() {
            for (t, pt) in p.points.iter().enumerate() {
                if let Some(pt) = pt {
                    let cost = RegisterPoint::new(f, pt.pos);
                    kernel.points.push((pi, pt.pos, tgt[t].0));
                    pb.add_residual_block(Box::new(cost), &[rot, tr, tgt[t]], loss, Whitening::None);
                }
            }
        }
        let x = pb.values.clone();
        assert_kernel_matches(&pb, &kernel, &x, true, "registration");
    }
}
