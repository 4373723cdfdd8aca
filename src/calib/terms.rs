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

use crate::geom::Vec3;
use crate::kin::{dh_transform, DhRow, JointKind};
use nalgebra::Point3;

/// Declares [`TermKind`] and [`TermKind::EVERY`] from one list, so a new
/// kind is in `EVERY` by construction; what differs per kind is a method with
/// an exhaustive `match` (the compiler lists each), and every list of kinds
/// (`parse`'s words, [`TermKind::AUTO`], `from_description`) walks `EVERY`.
/// A kind with a parameter names the value that stands for it in `EVERY`
/// (`GravityOf(usize) = 0`).
macro_rules! term_kinds {
    (
        $(#[$m:meta])*
        pub enum $name:ident { $( $(#[$vm:meta])* $var:ident $(($t:ty) = $rep:expr)? ),+ $(,)? }
    ) => {
        $(#[$m])*
        pub enum $name {
            $( $(#[$vm])* $var $(($t))? ),+
        }

        impl $name {
            /// Every kind once, in declaration order (a kind with a parameter
            /// once, by a representative: `GravityOf(0)` stands for every
            /// cross term `gravity@K`).
            pub const EVERY: &'static [$name] = &[$( $name::$var $(($rep))? ),+];
        }
    };
}

term_kinds! {
    /// One kind of term of one joint (a family of one or two coefficients).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
    pub enum TermKind {
        Scale,
        Harmonic1,
        Harmonic2,
        Gravity,
        /// The gravity torque about another joint (0-based), for coupled joints.
        GravityOf(usize) = 0,
        Direction,
        /// The blend toward the commanded angle: φ = c − q (the pose's commanded
        /// joint value `c1..cN` less its reading; 0 where the file has no
        /// commanded columns), so θ = q + w (c − q) with w the fitted blend.
        Commanded,
    }
}

/// How many kinds of `EVERY` `--terms auto` tries (for [`TermKind::AUTO`]'s length).
const AUTO_COUNT: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < TermKind::EVERY.len() {
        if TermKind::EVERY[i].auto() {
            n += 1;
        }
        i += 1;
    }
    n
};

impl TermKind {
    /// The candidate kinds `--terms auto` tries, in that order (harmonic2
    /// and the cross terms only when named; `commanded` only where the data
    /// give commanded values that differ from the readings): the kinds
    /// whose [`TermKind::auto`] is true, in `EVERY`'s order.
    pub const AUTO: [TermKind; AUTO_COUNT] = {
        let mut out = [TermKind::Scale; AUTO_COUNT];
        let (mut i, mut o) = (0, 0);
        while i < TermKind::EVERY.len() {
            if TermKind::EVERY[i].auto() {
                out[o] = TermKind::EVERY[i];
                o += 1;
            }
            i += 1;
        }
        out
    };

    /// Whether `--terms auto` tries the kind ([`TermKind::AUTO`]): not the
    /// second harmonic nor the cross terms (only when named).
    pub const fn auto(self) -> bool {
        match self {
            TermKind::Scale | TermKind::Harmonic1 | TermKind::Gravity | TermKind::Direction | TermKind::Commanded => true,
            TermKind::Harmonic2 | TermKind::GravityOf(_) => false,
        }
    }

    /// The largest |value| `simulate --inject` takes for a coefficient of the
    /// kind, in its file units for a revolute joint (degrees per unit of φ;
    /// `scale` dimensionless) and in mm for a prismatic one.
    pub fn injected_limit(self) -> f64 {
        match self {
            TermKind::Scale => crate::limits::MAX_INJECTED_SCALE,
            TermKind::Harmonic1
            | TermKind::Harmonic2
            | TermKind::Gravity
            | TermKind::GravityOf(_)
            | TermKind::Direction
            | TermKind::Commanded => crate::limits::MAX_INJECTED_CORRECTION,
        }
    }

    /// Number of coefficients (φ functions) of the kind.
    pub fn width(self) -> usize {
        match self {
            TermKind::Harmonic1 | TermKind::Harmonic2 => 2,
            TermKind::Scale | TermKind::Gravity | TermKind::GravityOf(_) | TermKind::Direction | TermKind::Commanded => 1,
        }
    }

    /// φ of coefficient `k` (0-based, below [`TermKind::width`]) of this kind
    /// on joint `j`: from the joint's physical reading `q_j` (rad or mm), the
    /// gravity torques `tau` of every joint (N·m, or N for a prismatic
    /// joint; [`gravity_torques`]), the sign `dir_j` of the joint's last
    /// motion and its commanded value `cmd_j` (None: the file has none, and
    /// the blend is not applied). The one definition of every term's basis
    /// function (the fit, the result's curves and compensation all call it).
    pub fn phi(self, k: usize, j: usize, q_j: f64, tau: &[f64], dir_j: f64, cmd_j: Option<f64>) -> f64 {
        match (self, k) {
            (TermKind::Scale, _) => q_j,
            (TermKind::Harmonic1, 0) => q_j.sin(),
            (TermKind::Harmonic1, _) => q_j.cos(),
            (TermKind::Harmonic2, 0) => (2.0 * q_j).sin(),
            (TermKind::Harmonic2, _) => (2.0 * q_j).cos(),
            (TermKind::Gravity, _) => tau[j],
            (TermKind::GravityOf(i), _) => tau[i],
            (TermKind::Direction, _) => dir_j,
            (TermKind::Commanded, _) => cmd_j.map_or(0.0, |c| c - q_j),
        }
    }

    /// Whether φ is a function of the joint's own reading alone (the result
    /// draws such terms as a correction curve against the reading).
    pub fn reading_only(self) -> bool {
        match self {
            TermKind::Scale | TermKind::Harmonic1 | TermKind::Harmonic2 => true,
            TermKind::Gravity | TermKind::GravityOf(_) | TermKind::Direction | TermKind::Commanded => false,
        }
    }

    /// What φ is measured in, on joint `j` of a robot with joints `kinds`.
    pub fn phi_unit(self, j: usize, kinds: &[JointKind]) -> PhiUnit {
        let torque = |i: usize| match kinds[i] {
            JointKind::Revolute => PhiUnit::NewtonMetre,
            JointKind::Prismatic => PhiUnit::Newton,
        };
        match self {
            TermKind::Scale | TermKind::Commanded => PhiUnit::Reading,
            TermKind::Harmonic1 | TermKind::Harmonic2 | TermKind::Direction => PhiUnit::None,
            TermKind::Gravity => torque(j),
            TermKind::GravityOf(i) => torque(i),
        }
    }

    /// Whether the kind applies to a joint of kind `jk` (harmonics: revolute only).
    pub fn applies_to(self, jk: JointKind) -> bool {
        match self {
            TermKind::Harmonic1 | TermKind::Harmonic2 => jk == JointKind::Revolute,
            TermKind::Scale | TermKind::Gravity | TermKind::GravityOf(_) | TermKind::Direction | TermKind::Commanded => true,
        }
    }

    /// The name used in files and on the command line (`gravity@3` for a
    /// cross term on joint 3, 1-based).
    pub fn name(self) -> String {
        match self {
            TermKind::Scale => "scale".into(),
            TermKind::Harmonic1 => "harmonic1".into(),
            TermKind::Harmonic2 => "harmonic2".into(),
            TermKind::Gravity => "gravity".into(),
            TermKind::GravityOf(k) => format!("gravity@{}", k + 1),
            TermKind::Direction => "direction".into(),
            TermKind::Commanded => "commanded".into(),
        }
    }

    /// Parses a name; `n` is the joint count (for `gravity@k`).
    ///
    /// ```
    /// use axcal::calib::TermKind;
    /// assert_eq!(TermKind::parse("harmonic1", 6), Ok(TermKind::Harmonic1));
    /// assert_eq!(TermKind::parse("gravity@3", 6), Ok(TermKind::GravityOf(2)));
    /// assert!(TermKind::parse("gravity@9", 6).is_err());
    /// ```
    pub fn parse(s: &str, n: usize) -> Result<TermKind, String> {
        let s = s.trim().to_ascii_lowercase();
        for &kind in TermKind::EVERY {
            match kind {
                TermKind::GravityOf(_) => match s.strip_prefix("gravity@").map(str::parse::<usize>) {
                    Some(Ok(k)) if (1..=n).contains(&k) => return Ok(TermKind::GravityOf(k - 1)),
                    Some(_) => return Err(format!("term '{s}': gravity@K needs a joint K in 1..{n}")),
                    None => {}
                },
                TermKind::Scale
                | TermKind::Harmonic1
                | TermKind::Harmonic2
                | TermKind::Gravity
                | TermKind::Direction
                | TermKind::Commanded => {
                    if kind.name() == s {
                        return Ok(kind);
                    }
                }
            }
        }
        let words: Vec<String> = TermKind::EVERY.iter().map(|k| k.word()).collect();
        Err(format!("unknown term '{s}' (terms: {})", words.join(", ")))
    }

    /// The kind's word in `parse`'s list of kinds: its name, `gravity@K`
    /// for the cross terms.
    fn word(self) -> String {
        match self {
            TermKind::GravityOf(_) => "gravity@K".into(),
            TermKind::Scale | TermKind::Harmonic1 | TermKind::Harmonic2 | TermKind::Gravity | TermKind::Direction | TermKind::Commanded => {
                self.name()
            }
        }
    }

    /// Plain words for messages: "joint 2's gear-ratio scale".
    pub fn describe(self) -> String {
        match self {
            TermKind::Scale => "gear-ratio scale".into(),
            TermKind::Harmonic1 => "first harmonic (encoder eccentricity)".into(),
            TermKind::Harmonic2 => "second harmonic".into(),
            TermKind::Gravity => "gravity compliance".into(),
            TermKind::GravityOf(k) => format!("compliance to joint {}'s gravity torque", k + 1),
            TermKind::Direction => "backlash (direction of the last motion)".into(),
            TermKind::Commanded => "blend toward the commanded angle (reading noise)".into(),
        }
    }

    /// The kind [`TermKind::describe`] gives `text` for (None for any other
    /// text): the inverse of `describe`, for [`crate::calib::params::Coord::parse`].
    pub fn from_description(text: &str) -> Option<TermKind> {
        TermKind::EVERY.iter().find_map(|&kind| match kind {
            TermKind::GravityOf(_) => {
                let k = text.strip_prefix("compliance to joint ")?.strip_suffix("'s gravity torque")?.parse::<usize>().ok()?;
                let kind = TermKind::GravityOf(k.checked_sub(1)?);
                (kind.describe() == text).then_some(kind)
            }
            TermKind::Scale | TermKind::Harmonic1 | TermKind::Harmonic2 | TermKind::Gravity | TermKind::Direction | TermKind::Commanded => {
                (kind.describe() == text).then_some(kind)
            }
        })
    }

    /// Name of coefficient `k` of the kind (for the result file and tables).
    pub fn coefficient_name(self, k: usize) -> String {
        match (self, k) {
            (TermKind::Harmonic1, 0) => "harmonic1 sin".into(),
            (TermKind::Harmonic1, _) => "harmonic1 cos".into(),
            (TermKind::Harmonic2, 0) => "harmonic2 sin".into(),
            (TermKind::Harmonic2, _) => "harmonic2 cos".into(),
            (TermKind::Scale | TermKind::Gravity | TermKind::GravityOf(_) | TermKind::Direction | TermKind::Commanded, _) => self.name(),
        }
    }

    /// The file units of a coefficient of this kind on joint `j` (of joints
    /// `kinds`): the factor from internal units (the joint's correction in
    /// rad or mm per unit of φ) and the unit's name. The correction is in
    /// degrees (revolute) or length_unit (prismatic, `mm_per_unit` mm each);
    /// a coefficient is the correction per unit of φ ([`TermKind::phi_unit`]).
    pub fn coefficient_unit(self, j: usize, kinds: &[JointKind], mm_per_unit: f64) -> (f64, String) {
        let (corr, cu) = match kinds[j] {
            JointKind::Revolute => (180.0 / std::f64::consts::PI, "deg"),
            JointKind::Prismatic => (1.0 / mm_per_unit, "length_unit"),
        };
        match self.phi_unit(j, kinds) {
            // the correction per unit of the reading itself: dimensionless
            PhiUnit::Reading => (1.0, "1".into()),
            PhiUnit::None => (corr, cu.into()),
            PhiUnit::NewtonMetre => (corr, format!("{cu}/(N·m)")),
            PhiUnit::Newton => (corr, format!("{cu}/N")),
        }
    }

    /// Whether the kind needs the mass table and the nominal model.
    pub fn needs_masses(self) -> bool {
        match self {
            TermKind::Gravity | TermKind::GravityOf(_) => true,
            TermKind::Scale | TermKind::Harmonic1 | TermKind::Harmonic2 | TermKind::Direction | TermKind::Commanded => false,
        }
    }
}

/// The unit of a term's φ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhiUnit {
    /// The joint's own reading (rad or mm): the coefficient is dimensionless.
    Reading,
    /// Dimensionless (sin/cos, ±1): the coefficient is a correction.
    None,
    /// A revolute joint's gravity torque.
    NewtonMetre,
    /// A prismatic joint's gravity force (along it).
    Newton,
}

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

    /// `2:scale+harmonic1 3:gravity`, or `none`.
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

    /// Parses `--terms LIST`: comma-separated items, each `KIND` (every
    /// joint it applies to: harmonics only on revolute joints) or `J:KIND`
    /// or `J:KIND+KIND`.
    ///
    /// ```
    /// use axcal::calib::{TermKind, TermSet};
    /// use axcal::kin::JointKind;
    /// let t = TermSet::parse("2:scale+harmonic1,3:direction", &[JointKind::Revolute; 3]).unwrap();
    /// assert_eq!(t.of(1), &[TermKind::Scale, TermKind::Harmonic1]);
    /// assert_eq!(t.of(2), &[TermKind::Direction]);
    /// ```
    pub fn parse(s: &str, joints: &[JointKind]) -> Result<TermSet, String> {
        let n = joints.len();
        let mut set = TermSet::none(n);
        for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            match item.split_once(':') {
                Some((j, kinds)) => {
                    let j: usize = match j.trim().parse() {
                        Ok(j) if (1..=n).contains(&j) => j,
                        _ => return Err(format!("'{item}': joint '{j}' is not in 1..{n}")),
                    };
                    for k in kinds.split('+') {
                        let t = TermKind::parse(k, n)?;
                        check_term(j - 1, t, joints)?;
                        set.insert(j - 1, t);
                    }
                }
                None => {
                    let t = TermKind::parse(item, n)?;
                    for (j, kind) in joints.iter().enumerate() {
                        if !t.applies_to(*kind) || t == TermKind::GravityOf(j) {
                            continue;
                        }
                        set.insert(j, t);
                    }
                }
            }
        }
        Ok(set)
    }
}

/// Whether term `t` makes sense on joint `j` (0-based).
pub fn check_term(j: usize, t: TermKind, joints: &[JointKind]) -> Result<(), String> {
    if !t.applies_to(joints[j]) {
        return Err(format!("joint {}: {} applies to revolute joints only (joint {} is prismatic)", j + 1, t.name(), j + 1));
    }
    match t {
        TermKind::GravityOf(k) if k == j => {
            Err(format!("joint {}: gravity@{} is joint {}'s own gravity term: use \"gravity\"", j + 1, k + 1, j + 1))
        }
        TermKind::Scale
        | TermKind::Harmonic1
        | TermKind::Harmonic2
        | TermKind::Gravity
        | TermKind::GravityOf(_)
        | TermKind::Direction
        | TermKind::Commanded => Ok(()),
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
}

impl FittedTerms {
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

    /// The coefficient units follow φ's unit: a prismatic joint's gravity φ is
    /// a force (N), so its coefficient is length_unit/N (it was labelled
    /// "/(N·m)"); a cross term takes the unit of the other joint's torque.
    #[test]
    fn coefficient_units_follow_phi() {
        let kinds = [JointKind::Revolute, JointKind::Prismatic];
        let deg = 180.0 / std::f64::consts::PI;
        assert_eq!(TermKind::Gravity.coefficient_unit(0, &kinds, 1.0), (deg, "deg/(N·m)".to_string()));
        assert_eq!(TermKind::Gravity.coefficient_unit(1, &kinds, 2.0), (0.5, "length_unit/N".to_string()));
        assert_eq!(TermKind::GravityOf(1).coefficient_unit(0, &kinds, 1.0), (deg, "deg/N".to_string()));
        assert_eq!(TermKind::GravityOf(0).coefficient_unit(1, &kinds, 1.0), (1.0, "length_unit/(N·m)".to_string()));
        assert_eq!(TermKind::Scale.coefficient_unit(1, &kinds, 2.0), (1.0, "1".to_string()));
        assert_eq!(TermKind::Direction.coefficient_unit(1, &kinds, 2.0), (0.5, "length_unit".to_string()));
        assert_eq!(TermKind::Harmonic1.coefficient_unit(0, &kinds, 2.0), (deg, "deg".to_string()));
    }

    /// The lists walked from `EVERY` say what the hand-written lists said:
    /// `--terms auto`'s candidates and order, `parse`'s message, and every
    /// kind's name and description read back (cross terms on every joint).
    #[test]
    fn lists_from_every() {
        use TermKind::*;
        assert_eq!(TermKind::AUTO, [Scale, Harmonic1, Gravity, Direction, Commanded]);
        assert_eq!(
            TermKind::parse(" Wobble ", 6),
            Err("unknown term 'wobble' (terms: scale, harmonic1, harmonic2, gravity, gravity@K, direction, commanded)".into())
        );
        assert_eq!(TermKind::parse("gravity@7", 6), Err("term 'gravity@7': gravity@K needs a joint K in 1..6".into()));
        assert_eq!(TermKind::parse("gravity@x", 6), Err("term 'gravity@x': gravity@K needs a joint K in 1..6".into()));
        let every: Vec<TermKind> =
            [Scale, Harmonic1, Harmonic2, Gravity, Direction, Commanded].into_iter().chain((0..6).map(GravityOf)).collect();
        for k in every {
            assert_eq!(TermKind::parse(&k.name().to_ascii_uppercase(), 6), Ok(k));
            assert_eq!(TermKind::from_description(&k.describe()), Some(k));
        }
        assert_eq!(TermKind::from_description("compliance to joint 0's gravity torque"), None);
        assert_eq!(TermKind::from_description("compliance to joint 02's gravity torque"), None);
        assert_eq!(TermKind::from_description("gear-ratio"), None);
        assert_eq!(
            (Scale.injected_limit(), Direction.injected_limit()),
            (crate::limits::MAX_INJECTED_SCALE, crate::limits::MAX_INJECTED_CORRECTION)
        );
    }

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
