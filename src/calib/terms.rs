//! Joint-angle error terms (INTERFACE.md `[[terms]]`, docs/theory.md §8):
//! with readings, the chain's joint value of a pose is
//! `θ_i = q_i − ref_i + Σ_k c_ik φ_k(q, context)`, each φ a known function
//! of the readings (and of the measurement order, for `direction`) and each
//! c a fitted coefficient.
//!
//! | term | φ | physical cause |
//! |---|---|---|
//! | `scale` | q_i | gear-ratio error |
//! | `harmonic1` | sin q_i, cos q_i | encoder eccentricity, first-order cyclic error |
//! | `harmonic2` | sin 2q_i, cos 2q_i | second-order cyclic error |
//! | `gravity` | τ_i(q), N·m (N on a prismatic joint) | joint compliance under gravity (needs `[[mass]]`) |
//! | `gravity@k` | τ_k(q), N·m (N when joint k is prismatic) | cross compliance: cable-coupled or differential joints |
//! | `direction` | sign of joint i's last motion | backlash, cable hysteresis |
//! | `commanded` | c_i − q_i, the commanded angle less the reading | reading noise the pose does not follow: θ = q + w (c − q), w the blend |
//!
//! Each kind's φ, the unit of φ and its names are [`TermKind`]'s methods
//! (every match exhaustive: a new kind is listed by the compiler).
//! Here q is the physical reading (coupling applied). The gravity torque is
//! computed from the nominal DH model and the mass table, gravity along the
//! robot file's `gravity` direction in the nominal base frame (default −z).
//!
//! The files: `terms/kind.rs` the kinds' table (`term_kinds!`, φ, units,
//! labels); `terms/parse.rs` reading the labels back (names, descriptions,
//! `--terms LIST`, [`check_term`]); this one the term sets ([`TermSet`]),
//! what φ needs beyond the readings ([`TermContext`], the gravity torques,
//! the last motion's signs) and the fitted terms ([`FittedTerms`], what
//! `--terms auto` weighed).

mod kind;
mod parse;

pub use kind::{PhiUnit, TermKind};
pub use parse::check_term;

use crate::geom::Vec3;
use crate::kin::{dh_transform, DhRow, JointKind};
use nalgebra::Point3;

/// The terms of every joint (0-based), each list sorted and without repeats.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TermSet {
    pub per_joint: Vec<Vec<TermKind>>,
}

impl TermSet {
    /// No terms on `n` joints.
    pub fn none(n: usize) -> TermSet {
        TermSet { per_joint: vec![Vec::new(); n] }
    }

    pub fn is_empty(&self) -> bool {
        self.per_joint.iter().all(Vec::is_empty)
    }

    /// Total coefficient count.
    pub fn coefficient_count(&self) -> usize {
        self.per_joint.iter().flatten().map(|t| t.width()).sum()
    }

    /// The terms of joint `j` (0-based; none beyond the set).
    pub fn of(&self, j: usize) -> &[TermKind] {
        self.per_joint.get(j).map_or(&[], Vec::as_slice)
    }

    /// Adds a term (kept sorted, no repeat).
    pub fn insert(&mut self, j: usize, t: TermKind) {
        if self.per_joint.len() <= j {
            self.per_joint.resize(j + 1, Vec::new());
        }
        let v = &mut self.per_joint[j];
        if !v.contains(&t) {
            v.push(t);
            v.sort();
        }
    }

    /// `2:scale+harmonic1,3:gravity`, or `none`: the terms only (a model's
    /// curves and drift: [`FittedTerms::label`]).
    pub fn describe(&self) -> String {
        let parts: Vec<String> = self
            .per_joint
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_empty())
            .map(|(j, v)| format!("{}:{}", j + 1, v.iter().map(|t| t.name()).collect::<Vec<_>>().join("+")))
            .collect();
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join(",")
        }
    }
}

/// One link's mass (INTERFACE.md `[[mass]]`): link `link` (0-based) is the
/// body moved by joint `link`, its centre of mass in that joint's
/// standard-DH frame (frame `link + 1`), mm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkMass {
    pub link: usize,
    pub kg: f64,
    pub com: Vec3,
}

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// Gravity torques (N·m; N for a prismatic joint: the force along it) about
/// every joint at physical joint values `q`, from the nominal DH rows, the
/// masses and the gravity direction `g_dir` (unit, nominal base frame).
/// `τ_i = Σ_{k ≥ i} m_k ((c_k − o_i) × g) · z_i` with z_i, o_i joint i's axis
/// and origin (frame i−1), c_k link k's centre of mass.
///
/// ```
/// use axcal::calib::{gravity_torques, LinkMass};
/// use axcal::kin::{DhRow, JointKind};
/// use axcal::geom::Vec3;
/// // One revolute joint about frame 0's z, a 1 m link along x, gravity along −y.
/// let rows = [DhRow { a: 1000.0, ..Default::default() }];
/// let m = [LinkMass { link: 0, kg: 2.0, com: Vec3::new(-500.0, 0.0, 0.0) }];
/// let t = gravity_torques(&rows, &[JointKind::Revolute], &m, &Vec3::new(0.0, -1.0, 0.0), &[0.0]);
/// // centre of mass 0.5 m out along x, gravity −y: τ = 0.5 m × 2 kg × g about +z, negative
/// assert!((t[0] + 0.5 * 2.0 * axcal::calib::G).abs() < 1e-9);
/// ```
pub fn gravity_torques(rows: &[DhRow], kinds: &[JointKind], masses: &[LinkMass], g_dir: &Vec3, q: &[f64]) -> Vec<f64> {
    let n = rows.len();
    // frames[i] = base_from_frame_i
    let mut frames = Vec::with_capacity(n + 1);
    let mut m = crate::geom::Motion::identity();
    frames.push(m);
    for (i, r) in rows.iter().enumerate() {
        let mut row = *r;
        match kinds[i] {
            JointKind::Revolute => row.theta += q[i],
            JointKind::Prismatic => row.d += q[i],
        }
        m *= dh_transform(&row);
        frames.push(m);
    }
    let g = g_dir * G;
    // centres of mass in the base frame (m), kg
    let coms: Vec<(usize, Vec3, f64)> =
        masses.iter().map(|lm| (lm.link, (frames[lm.link + 1] * Point3::from(lm.com)).coords / 1000.0, lm.kg)).collect();
    (0..n)
        .map(|i| {
            let z = frames[i].rotation * Vec3::z();
            let o = frames[i].translation.vector / 1000.0;
            coms.iter()
                .filter(|(k, _, _)| *k >= i)
                .map(|(_, c, kg)| match kinds[i] {
                    JointKind::Revolute => ((c - o).cross(&(g * *kg))).dot(&z),
                    JointKind::Prismatic => (g * *kg).dot(&z),
                })
                .sum()
        })
        .collect()
}

/// A joint's reading change that counts as a motion (the reason is at [`crate::tol::MOVED_EPS`]).
pub use crate::tol::MOVED_EPS;

/// Per pose (in `ds.poses` order), the sign of each joint's last motion
/// before it in measurement order (`time`/`order` column, else row order):
/// +1, −1, or 0 before the joint's first motion.
///
/// Where the file gives the approach directions (`dir1..dirN`), those.
pub fn last_motion_signs(ds: &super::Dataset) -> Vec<Vec<f64>> {
    if let Some(a) = &ds.approach {
        return a.clone();
    }
    let n = ds.poses.first().and_then(|p| p.q.as_ref()).map_or(0, Vec::len);
    let mut order: Vec<usize> = (0..ds.poses.len()).collect();
    if ds.poses.iter().any(|p| p.time.is_some()) {
        order.sort_by(|&a, &b| ds.poses[a].time.unwrap_or(f64::NEG_INFINITY).total_cmp(&ds.poses[b].time.unwrap_or(f64::NEG_INFINITY)));
    }
    let mut out = vec![vec![0.0; n]; ds.poses.len()];
    let mut sign = vec![0.0; n];
    let mut prev: Option<&Vec<f64>> = None;
    for &p in &order {
        let Some(q) = ds.poses[p].q.as_ref() else { continue };
        if let Some(pq) = prev {
            for j in 0..n {
                let d = q[j] - pq[j];
                if d.abs() > MOVED_EPS {
                    sign[j] = d.signum();
                }
            }
        }
        out[p].clone_from(&sign);
        prev = Some(q);
    }
    out
}

/// What the φ functions of a term set need beyond the readings: the nominal
/// model and masses (gravity).
#[derive(Clone, Debug)]
pub struct TermContext {
    pub kinds: Vec<JointKind>,
    pub nominal: Option<Vec<DhRow>>,
    pub masses: Vec<LinkMass>,
    pub gravity: Vec3,
}

impl TermContext {
    pub fn of(robot: &super::Robot) -> TermContext {
        TermContext {
            kinds: robot.joints.clone(),
            nominal: robot.nominal.clone(),
            masses: robot.masses.clone(),
            gravity: robot.gravity_dir(),
        }
    }

    /// Every coefficient's (joint, φ) at physical readings `q` with last
    /// motion signs `dir` and commanded values `cmd` (physical; None: the
    /// file has none), in the set's coefficient order (joint by joint,
    /// kinds in order, sin before cos).
    pub fn phi(&self, set: &TermSet, q: &[f64], dir: &[f64], cmd: Option<&[f64]>) -> Vec<(usize, f64)> {
        let needs_tau = set.per_joint.iter().flatten().any(|t| t.needs_masses());
        let tau = match (&self.nominal, needs_tau) {
            (Some(rows), true) => gravity_torques(rows, &self.kinds, &self.masses, &self.gravity, q),
            _ => vec![0.0; q.len()],
        };
        let mut out = Vec::with_capacity(set.coefficient_count());
        for (j, kinds) in set.per_joint.iter().enumerate() {
            let d = dir.get(j).copied().unwrap_or(0.0);
            let c = cmd.and_then(|c| c.get(j).copied());
            for t in kinds {
                out.extend((0..t.width()).map(|k| (j, t.phi(k, j, q[j], &tau, d, c))));
            }
        }
        out
    }

    /// The joint-value correction `Σ c φ` of every joint.
    pub fn correction(&self, set: &TermSet, coefficients: &[f64], q: &[f64], dir: &[f64], cmd: Option<&[f64]>) -> Vec<f64> {
        let mut d = vec![0.0; q.len()];
        for ((j, f), c) in self.phi(set, q, dir, cmd).into_iter().zip(coefficients) {
            d[j] += c * f;
        }
        d
    }
}

/// The fitted terms of a calibration: the set, its coefficients (in the
/// set's order) and their 1σ, and what `--terms auto` weighed.
#[derive(Clone, Debug, Default)]
pub struct FittedTerms {
    pub set: TermSet,
    pub coefficients: Vec<f64>,
    pub std: Vec<Option<f64>>,
    /// The coefficients' covariance (set order), for correction bands.
    pub covariance: Option<nalgebra::DMatrix<f64>>,
    /// `--terms auto`: the selection's record.
    pub selection: Option<Selection>,
    /// How the set was chosen: "none", "robot file", "list", "auto".
    pub source: String,
    /// `--terms auto`: the whole model it returned, terms, `J:curve:…`
    /// tables and a drift it chose (`drift:N`), as
    /// [`super::terms_auto::AutoModel::chosen`] names it; None: the set alone.
    /// A model of tables or a drift alone has an empty set, so the set's
    /// own label (`none`) would name the geometric model.
    pub model: Option<String>,
}

impl FittedTerms {
    /// The model's label (the result's `terms.model`): [`FittedTerms::model`],
    /// else the set's ([`TermSet::describe`], `none` when empty).
    pub fn label(&self) -> String {
        self.model.clone().unwrap_or_else(|| self.set.describe())
    }

    /// (joint, kind, coefficient index within the kind) of every coefficient.
    pub fn layout(&self) -> Vec<(usize, TermKind, usize)> {
        layout(&self.set)
    }
}

/// (joint, kind, k) of every coefficient of `set`, in order.
pub fn layout(set: &TermSet) -> Vec<(usize, TermKind, usize)> {
    set.per_joint.iter().enumerate().flat_map(|(j, v)| v.iter().flat_map(move |t| (0..t.width()).map(move |k| (j, *t, k)))).collect()
}

/// One row of the `--terms auto` candidate table.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Selection step (1 = tried against the geometric model).
    pub step: usize,
    /// 0-based (0 for the drift, which belongs to no joint).
    pub joint: usize,
    /// The term (None: a `curve` table or the drift).
    pub kind: Option<TermKind>,
    /// Its name in the table: the term's, `curve:4deg:30arcsec`, `drift:8`.
    pub label: String,
    /// CV mean held-out point error with the candidate added (mm).
    pub cv_error: f64,
    /// Its fall from the step's model, and the standard error of that fall (mm).
    pub gain: f64,
    pub gain_se: f64,
    /// "added", "below its standard error", "correlated 0.97 with …", …
    pub verdict: String,
}

/// What `--terms auto` weighed and chose.
#[derive(Clone, Debug, Default)]
pub struct Selection {
    pub folds: usize,
    pub seed: u64,
    /// CV error of the geometric model and of each accepted step (mm).
    pub path: Vec<(String, f64)>,
    pub candidates: Vec<Candidate>,
    /// The nested cross-validation's estimate of the held-out error (None
    /// until [`super::terms_nested::nested_cv`] ran).
    pub nested: Option<super::terms_nested::NestedCv>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind's φ, as the fit sees it, against its definition written out.
    #[test]
    fn phi_of_every_kind() {
        let set = TermSet::parse("1:scale+harmonic1+harmonic2+direction,2:gravity+gravity@1", &[JointKind::Revolute; 2]).unwrap();
        let ctx = TermContext { kinds: vec![JointKind::Revolute; 2], nominal: None, masses: vec![], gravity: Vec3::z() };
        let q = [0.7, -1.1];
        let got = ctx.phi(&set, &q, &[-1.0, 1.0], None);
        let want = [(0, 0.7), (0, 0.7f64.sin()), (0, 0.7f64.cos()), (0, 1.4f64.sin()), (0, 1.4f64.cos()), (0, -1.0), (1, 0.0), (1, 0.0)];
        assert_eq!(got, want);
    }
}
