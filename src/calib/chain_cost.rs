//! The chain model's residual for a pose with joint readings (INTERFACE.md
//! "model", docs/theory.md §5): `r = E1(θ1)···En(θn) t − m`, as an nlls
//! sized cost function (three rows, any number of joints). The point and
//! its columns are [`ChainFrames`]' (the chain written once, `chain_jac.rs`).

use super::chain_jac::ChainFrames;
use super::params::{Family, Slots};
use crate::geom::Vec3;
use crate::kin::JointKind;
use crate::nlls::{Blocks, SizedCostFunction};
use std::sync::Arc;

/// Whether the chain residual reads the family's blocks, and where: every
/// family says (the compiler lists this match). The family table's walk
/// (`params/tests.rs`) fails where a residual's slots hold a family this
/// says it does not read, or this says it reads one no residual holds.
pub const fn reads(f: Family) -> bool {
    match f {
        // the joints' lines or directions (`ChainFrames::axis_columns`), the target
        Family::Axis | Family::Target => true,
        // the sweep residual's: with readings a pose's values are the readings
        Family::Value => false,
        // Σ c φ and Σ c B added to the joint values, columns φ or B × the screw
        Family::Terms | Family::Curve => true,
        // the point moved by the pose's drift (`ChainPoint::drifted`)
        Family::Drift => true,
    }
}

/// One point of a pose with readings. Parameter blocks (found through
/// `slots`, the family table's order): the family `Axis`, one per joint
/// (revolute: line `[c, n]`; prismatic: direction `n`), the `Target` `t`,
/// and with terms the `Terms` block.
/// `theta` and `extra` are shared by the points of a pose: the per-pose
/// transforms are computed once per pose, keyed by `theta`'s allocation.
/// The joints' kinds are a bit mask (bit k set: joint k prismatic;
/// [`crate::limits::MAX_JOINTS`] is 64), 8 bytes a point where a shared
/// `Arc<[JointKind]>` took 16; with the terms, drift and curves behind one
/// optional per-pose `Arc` a point is 72 bytes instead of 104 (issue #25
/// item 12, identify's peak memory).
///
/// With joint-angle terms (`terms`: every coefficient's joint and φ at this
/// pose, docs/theory.md §8) the `Terms` block holds the coefficients c, the joint
/// values are `theta + Σ c φ`, and the coefficient columns are
/// `∂r/∂c_m = φ_m ∂r/∂θ_j` with the screw column `∂r/∂θ_k = R_k (n_k × (s_k − c_k))`
/// (revolute; `s_k` the point after joints k..n) or `R_k n_k` (prismatic).
pub struct ChainPoint {
    pub theta: Arc<[f64]>,
    pub measured: Vec3,
    /// Terms, drift and curves of the pose; None for the geometric model.
    pub extra: Option<Arc<ChainExtra>>,
    pub slots: Slots,
    /// Bit k set: joint k is prismatic.
    pub prismatic: u64,
    /// With a repeatability component (`calib::variance`): the pose's
    /// offset `δ` is the block after the families' (`Slots::end`), added to
    /// the prediction (columns I).
    pub offset: bool,
}

// (one per point of every chain problem: its size is identify's peak memory)
const _: () = assert!(std::mem::size_of::<ChainPoint>() <= 72, "ChainPoint grew beyond 72 bytes");

/// What a pose's points share beyond their joint values, with terms, a
/// drift model or curve tables (absent from the geometric model's points).
pub struct ChainExtra {
    pub terms: Option<Arc<[(usize, f64)]>>,
    /// With a drift model: the weights of the pose's existing `Drift`
    /// blocks (the basis functions at its time, in block order) and the
    /// centre of rotation ([`super::drift`]).
    pub drift: Option<DriftAt>,
    /// With `curve` tables: the pose's touched spline coefficients (global
    /// index, joint, basis value), each its own `Curve` block in this order;
    /// the joint values gain `Σ c_k B_k(q)`, the columns are `B_k ∂r/∂θ_j`.
    pub curve: Option<Vec<(usize, usize, f64)>>,
    /// With latent joint angles ([`super::latent`]): the latent joints; the
    /// pose's offsets δ are the block after the families' (`Slots::end`),
    /// the joint values gain `δ_k` at joint `latent[k]`, the columns are the
    /// joints' screws.
    pub latent: Option<Arc<[usize]>>,
}

impl ChainExtra {
    /// The pose's extras, None when it has none.
    pub fn of(
        terms: Option<Arc<[(usize, f64)]>>,
        drift: Option<DriftAt>,
        curve: Option<Vec<(usize, usize, f64)>>,
    ) -> Option<Arc<ChainExtra>> {
        (terms.is_some() || drift.is_some() || curve.is_some()).then(|| Arc::new(ChainExtra { terms, drift, curve, latent: None }))
    }

    /// [`ChainExtra::of`] with the latent joints `latent` (None: as `of`).
    pub fn with_latent(
        terms: Option<Arc<[(usize, f64)]>>,
        drift: Option<DriftAt>,
        curve: Option<Vec<(usize, usize, f64)>>,
        latent: Option<Arc<[usize]>>,
    ) -> Option<Arc<ChainExtra>> {
        match latent {
            None => ChainExtra::of(terms, drift, curve),
            l => Some(Arc::new(ChainExtra { terms, drift, curve, latent: l })),
        }
    }
}

/// The kinds' bit mask of [`ChainPoint::prismatic`].
pub fn prismatic_mask(kinds: &[JointKind]) -> u64 {
    assert!(kinds.len() <= 64, "at most 64 joints (limits::MAX_JOINTS)");
    kinds.iter().enumerate().filter(|(_, k)| **k == JointKind::Prismatic).fold(0, |m, (k, _)| m | (1 << k))
}

/// A point's place in the drift: its blocks' basis weights and the centre.
#[derive(Clone, Copy, Debug)]
pub struct DriftAt {
    pub weights: [f64; 4],
    pub centre: Vec3,
}

/// The last pose's per-joint transforms, reused by its other points.
#[derive(Default)]
pub struct ChainScratch {
    /// (address of the pose's `theta`, with Jacobian)
    key: Option<(usize, bool)>,
    /// The pose's transforms ([`ChainFrames`], the chain written once).
    frames: ChainFrames,
    /// The point after each joint, per point.
    s: Vec<Vec3>,
    /// With terms: the coefficients the transforms were made for, and the joint values.
    c: Vec<f64>,
    th: Vec<f64>,
    /// With curves: the curve coefficients the transforms were made for.
    cc: Vec<f64>,
    /// With latent angles: the offsets the transforms were made for.
    dl: Vec<f64>,
    /// The joints' kinds, from the point's mask.
    kinds: Vec<JointKind>,
}

fn col(v: Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl SizedCostFunction<3> for ChainPoint {
    type Scratch = ChainScratch;

    fn evaluate(&self, p: &Blocks<'_>, sc: &mut ChainScratch, r: &mut [f64; 3], mut jac: Option<&mut [[f64; 3]]>) -> bool {
        if !self.evaluate_chain(p, sc, r, jac.as_deref_mut()) {
            return false;
        }
        if self.offset {
            let (b, c) = self.slots.end();
            let d = p.value(b);
            for k in 0..3 {
                r[k] += d[k];
            }
            if let Some(j) = jac {
                for k in 0..3 {
                    let mut e = [0.0; 3];
                    e[k] = 1.0;
                    j[c + k] = e;
                }
            }
        }
        true
    }
}

impl ChainPoint {
    /// The chain's residual and columns (without the repeatability offset).
    #[inline(always)]
    fn evaluate_chain(&self, p: &Blocks<'_>, sc: &mut ChainScratch, r: &mut [f64; 3], jac: Option<&mut [[f64; 3]]>) -> bool {
        let key = (Arc::as_ptr(&self.theta) as *const f64 as usize, jac.is_some());
        let sl = &self.slots;
        let axis = sl.block(Family::Axis);
        let (terms, drift, curve, latent) = match self.extra.as_deref() {
            Some(e) => (e.terms.as_ref(), e.drift.as_ref(), e.curve.as_ref(), e.latent.as_ref()),
            None => (None, None, None, None),
        };
        let coefficients = terms.map(|_| p.value(sl.block(Family::Terms)));
        let at_curve = sl.block(Family::Curve);
        let ncurve = curve.map_or(0, |c| c.len());
        let offsets = latent.map(|_| p.value(sl.end().0));
        let stale = coefficients.is_some_and(|c| c != sc.c.as_slice())
            || sc.cc.len() != ncurve
            || (0..ncurve).any(|i| p.value(at_curve + i)[0] != sc.cc[i])
            || offsets.is_some_and(|d| d != sc.dl.as_slice());
        if sc.key != Some(key) || stale {
            sc.key = Some(key);
            sc.th.clear();
            sc.th.extend_from_slice(&self.theta);
            if let (Some(t), Some(c)) = (terms, coefficients) {
                sc.c.clear();
                sc.c.extend_from_slice(c);
                for ((j, f), ci) in t.iter().zip(c) {
                    sc.th[*j] += ci * f;
                }
            }
            sc.cc.clear();
            if let Some(cv) = curve {
                for (i, (_, j, w)) in cv.iter().enumerate() {
                    let ci = p.value(at_curve + i)[0];
                    sc.cc.push(ci);
                    sc.th[*j] += ci * w;
                }
            }
            sc.dl.clear();
            if let (Some(l), Some(d)) = (latent, offsets) {
                sc.dl.extend_from_slice(d);
                for (j, v) in l.iter().zip(d) {
                    sc.th[*j] += v;
                }
            }
            sc.kinds.clear();
            let mask = self.prismatic;
            sc.kinds.extend((0..sc.th.len()).map(|k| if mask >> k & 1 == 1 { JointKind::Prismatic } else { JointKind::Revolute }));
            let kinds = &sc.kinds;
            let block = |k: usize| {
                let b = p.value(axis + k);
                match kinds[k] {
                    JointKind::Revolute => (Vec3::new(b[0], b[1], b[2]), Vec3::new(b[3], b[4], b[5])),
                    JointKind::Prismatic => (Vec3::zeros(), Vec3::new(b[0], b[1], b[2])),
                }
            };
            sc.frames.set(kinds, block, &sc.th, key.1);
        }
        let tb = p.value(sl.block(Family::Target));
        let x = sc.frames.point(&Vec3::new(tb[0], tb[1], tb[2]), &mut sc.s);
        if let Some(dr) = drift {
            return self.drifted(p, sc, dr, x, r, jac);
        }
        *r = col(x - self.measured);
        if let Some(j) = jac {
            self.chain_columns(sc, None, j);
        }
        true
    }

    /// The chain's columns, the one fill of both residuals: every joint's
    /// line or direction, the target, the terms' coefficients (`φ_m` × the
    /// joint's screw) and the curves' (`B_k` × the joint's screw), each at
    /// its family's column, turned by `rot` (the drift's rotation; None
    /// without a drift: the columns as they are).
    #[inline(always)]
    fn chain_columns(&self, sc: &ChainScratch, rot: Option<&crate::geom::Mat3>, j: &mut [[f64; 3]]) {
        let sl = &self.slots;
        let (terms, curve) = match self.extra.as_deref() {
            Some(e) => (e.terms.as_ref(), e.curve.as_ref()),
            None => (None, None),
        };
        let turned = |v: Vec3| match rot {
            Some(r) => col(r * v),
            None => col(v),
        };
        let at = sl.col(Family::Axis);
        sc.frames.axis_columns(&sc.s, |c, v| j[at + c] = turned(v));
        let pre = sc.frames.target_columns();
        let pre = match rot {
            Some(r) => r * pre,
            None => *pre,
        };
        let at = sl.col(Family::Target);
        for c in 0..3 {
            j[at + c] = [pre[(0, c)], pre[(1, c)], pre[(2, c)]];
        }
        let at = sl.col(Family::Terms);
        if let Some(t) = terms {
            for (i, (k, f)) in t.iter().enumerate() {
                j[at + i] = turned(sc.frames.screw(&sc.s, *k) * *f);
            }
        }
        let at = sl.col(Family::Curve);
        if let Some(cv) = curve {
            for (i, (_, k, w)) in cv.iter().enumerate() {
                j[at + i] = turned(sc.frames.screw(&sc.s, *k) * *w);
            }
        }
        if let Some(l) = self.extra.as_deref().and_then(|e| e.latent.as_ref()) {
            let at = sl.end().1;
            for (i, k) in l.iter().enumerate() {
                j[at + i] = turned(sc.frames.screw(&sc.s, *k));
            }
        }
    }

    /// The residual and columns through the drift: `x = c₀ + R (y − c₀) + p`
    /// with `(p, ρ) = Σ w_k b_k` over the point's drift blocks; every chain
    /// column is turned by `R`, a block's columns are `w_k` (translation)
    /// and `w_k ∂R/∂ρ_c (y − c₀) / lever` (rotation); the chain's columns
    /// are [`ChainPoint::chain_columns`]'s, turned.
    fn drifted(
        &self,
        p: &Blocks<'_>,
        sc: &mut ChainScratch,
        dr: &DriftAt,
        y: Vec3,
        r: &mut [f64; 3],
        jac: Option<&mut [[f64; 3]]>,
    ) -> bool {
        use super::drift::{rotation, DRIFT_LEVER_MM};
        let sl = &self.slots;
        let (first, count) = (sl.block(Family::Drift), sl.blocks(Family::Drift));
        let mut d = [0.0; 6];
        for k in 0..count {
            let b = p.value(first + k);
            for c in 0..6 {
                d[c] += dr.weights[k] * b[c];
            }
        }
        let rho = [d[3] / DRIFT_LEVER_MM, d[4] / DRIFT_LEVER_MM, d[5] / DRIFT_LEVER_MM];
        let (rot, drot) = rotation(&rho);
        let v = y - dr.centre;
        let x = dr.centre + rot * v + Vec3::new(d[0], d[1], d[2]);
        *r = col(x - self.measured);
        if let Some(j) = jac {
            self.chain_columns(sc, Some(&rot), j);
            let at = sl.col(Family::Drift);
            let dv: [Vec3; 3] = [drot[0] * v / DRIFT_LEVER_MM, drot[1] * v / DRIFT_LEVER_MM, drot[2] * v / DRIFT_LEVER_MM];
            for k in 0..count {
                let w = dr.weights[k];
                for c in 0..3 {
                    let mut e = [0.0; 3];
                    e[c] = w;
                    j[at + 6 * k + c] = e;
                    j[at + 6 * k + 3 + c] = col(dv[c] * w);
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::ChainPoint;
    use crate::calib::params::test_cases::{drift_case, terms_case, truth};
    use crate::calib::refine::{inspect, Scope};
    use crate::nlls::inject::assert_caught;
    use crate::sim::{presets, simulate, Noise, SimOptions};

    /// A 1e-5 relative error in any one Jacobian column of the chain point
    /// (every joint's line or direction, the target, joint-angle term
    /// coefficients) is caught by the per-column checker, while the
    /// unperturbed columns pass: every preset with readings (the SCARA's
    /// prismatic joint), and two term sets on free poses.
    #[test]
    fn column_checker_catches_an_error_in_any_chain_point_column() {
        let mut cases = Vec::new();
        for name in presets::NAMES {
            let robot = presets::by_name(name).unwrap();
            let opts = SimOptions {
                seed: 6,
                readings: true,
                poses_per_sweep: 4,
                targets: 2,
                noise: Noise::Isotropic { sigma: 0.02 },
                ..Default::default()
            };
            let s = simulate(&robot, &opts);
            let est = truth(&s);
            cases.push((name.to_string(), s, est));
        }
        for (robot, terms) in [
            (presets::industrial6(), "2:scale+harmonic1,5:scale"),
            (presets::scara(), "3:scale,4:harmonic1"),
            (presets::ur_like(), "2:commanded,3:scale+commanded,5:commanded"),
        ] {
            cases.push(terms_case(robot, terms, 7, 20));
        }
        // every pose at a knot (17 poses, 8 intervals on each side of the
        // break): each drift column's weight is at least 1/6 or exactly 0; a
        // weight of 1e-3 would put its 1e-5 error below the differences' rounding
        cases.push(drift_case(presets::ur_like(), "2:scale", 8, 17, 8, &[8.0]));
        // (curve coefficients are not here: a basis value near a knot's end is
        // ~1e-10, so a 1e-5 relative error of that column is below any
        // difference's rounding; their columns are checked against central
        // differences in the family-table walk and tests/curve.rs)
        let mut smallest = 0.0f64;
        for (label, s, est) in &cases {
            let (mut p, ..) = inspect(&s.dataset, &s.robot, est, Scope::Chain);
            smallest = smallest.max(assert_caught::<3, ChainPoint>(label, &mut p));
        }
        println!("ChainPoint: every column's relative error caught down to {smallest:e}");
    }

    /// Curve tables under a drift: the drifted residual's curve columns (each
    /// basis value × the joint's screw, turned by the drift's rotation)
    /// against central differences, column by column. (They were once left
    /// unwritten there, so `--terms J:curve` with `--drift` fitted no table.)
    #[test]
    fn curve_columns_through_the_drift_match_differences() {
        use crate::calib::params::test_cases::curve_case;
        use crate::nlls::{check_columns, check_gradients, ColumnOptions};
        let (label, s, est) = curve_case(presets::ur_like(), "2:scale", &[1, 2], 0.3, 9, 40);
        let d = crate::calib::drift::DriftOptions { intervals: Some(2), breaks: vec![], centre: Some(crate::geom::Vec3::zeros()) };
        let mut est = crate::calib::drift::with_drift(&est, &s.dataset, &d, 2);
        for (i, b) in est.drift_coefficients.iter_mut().enumerate().skip(1) {
            for (c, v) in b.iter_mut().enumerate() {
                *v = 0.02 * (1.0 + (i * 6 + c) as f64 % 5.0) * if c % 2 == 0 { 1.0 } else { -1.0 };
            }
        }
        let (p, ..) = inspect(&s.dataset, &s.robot, &est, Scope::Chain);
        let mut checked = 0;
        for c in check_gradients(&p, 1e-6) {
            assert!(c.max_rel_error < 1e-6, "{label} with drift: {c:?}");
            checked += 1;
        }
        for c in check_columns(&p, &ColumnOptions::default()) {
            assert!(c.passed(), "{label} with drift: {c:?}");
        }
        assert!(checked > 0);
    }
}
