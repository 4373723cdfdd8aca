//! The term kinds' table: [`TermKind`] declared from one list
//! (`term_kinds!`, so [`TermKind::EVERY`] holds every kind), and what each
//! kind is, one exhaustive `match` per method: its φ (the one definition of
//! every term's basis function), φ's unit and so its coefficient's, its
//! width, the joints it applies to, whether `--terms auto` tries it and what
//! `simulate --inject` bounds it by, and its labels (name, description,
//! coefficient names). Reading those labels back is `parse.rs`'s.

use crate::kin::JointKind;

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
    /// joint; [`super::gravity_torques`]), the sign `dir_j` of the joint's last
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

    /// The kind's word in `parse`'s list of kinds: its name, `gravity@K`
    /// for the cross terms.
    pub(super) fn word(self) -> String {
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

    /// How many standard errors its fall of the CV error must exceed for
    /// `--terms auto` to add the kind (`terms_auto`'s verdict; docs/theory.md
    /// §8): two for the second harmonic, one for the others.
    pub fn auto_gain_se(self) -> f64 {
        match self {
            TermKind::Harmonic2 => 2.0,
            TermKind::Scale
            | TermKind::Harmonic1
            | TermKind::Gravity
            | TermKind::GravityOf(_)
            | TermKind::Direction
            | TermKind::Commanded => 1.0,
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
}
