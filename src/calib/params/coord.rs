//! The typed names of the fit's tangent coordinates ([`Coord`]) and of the
//! blocks they belong to ([`Block`]): identifiability's messages are formed
//! from these, and their `Display` is the result file's parameter names.

use super::Family;
use crate::calib::terms::TermKind;
use std::fmt;

/// One tangent coordinate of the fit (joints numbered from 0): what it is,
/// so that identifiability messages are formed from the type (block,
/// joint) instead of by parsing names back. `Display` gives the names the
/// result's `identifiability.parameter_names` carries (docs/formats.md).
#[derive(Clone, Debug, PartialEq)]
pub enum Coord {
    /// Axis direction, tilt 1 or 2 (k = 0, 1) in the line's tangent basis.
    AxisTilt { joint: usize, k: usize },
    /// Axis position across the line, 1 or 2 (revolute joints only).
    AxisAcross { joint: usize, k: usize },
    /// Target position coordinate x, y, z (c = 0, 1, 2).
    Target { name: String, c: usize },
    /// A pose's value of its swept joint (eliminated: never in the covariance).
    Value { pose: String },
    /// A joint-angle term's coefficient; `part` 0/1 = sin/cos of a
    /// two-coefficient term, None for one coefficient.
    Term { joint: usize, kind: TermKind, part: Option<usize> },
    /// A drift basis function's coefficient: translation x, y, z (c = 0-2,
    /// mm) or rotation about x, y, z (c = 3-5).
    Drift { function: usize, c: usize },
    /// Coefficient `k` of joint `joint`'s curve table.
    Curve { joint: usize, k: usize },
}

/// The parameter block a coordinate belongs to (an axis, a target, a pose's
/// value, the joint-angle terms' block as named by its first coefficient).
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    Axis(usize),
    Target(String),
    Value(String),
    Term(String),
    Drift(usize),
}

impl Coord {
    pub fn block(&self) -> Block {
        match self {
            Coord::AxisTilt { joint, .. } | Coord::AxisAcross { joint, .. } => Block::Axis(*joint),
            Coord::Target { name, .. } => Block::Target(name.clone()),
            Coord::Value { pose } => Block::Value(pose.clone()),
            Coord::Term { .. } | Coord::Curve { .. } => Block::Term(self.to_string()),
            Coord::Drift { function, .. } => Block::Drift(*function),
        }
    }

    /// The family the coordinate belongs to.
    pub fn family(&self) -> Family {
        match self {
            Coord::AxisTilt { .. } | Coord::AxisAcross { .. } => Family::Axis,
            Coord::Target { .. } => Family::Target,
            Coord::Value { .. } => Family::Value,
            Coord::Term { .. } => Family::Terms,
            Coord::Drift { .. } => Family::Drift,
            Coord::Curve { .. } => Family::Curve,
        }
    }
}

impl Block {
    /// The hint after "cannot identify … at all" (an axis whose joint may not move).
    pub fn hint(&self) -> String {
        match self {
            Block::Axis(j) => format!(" (does joint {} move in these data?)", j + 1),
            _ => String::new(),
        }
    }
}

impl Coord {
    /// Whether the coordinate is a length (mm inside, the robot's
    /// `length_unit` in result files): an axis position, a target
    /// coordinate, a drift translation. Directions and drift rotations are
    /// in rad; term and curve coefficients keep their internal unit (rad, or
    /// mm on a prismatic joint: `TermKind::coefficient_unit`); a pose's
    /// value is never in the covariance.
    pub fn is_length(&self) -> bool {
        match self {
            Coord::AxisAcross { .. } | Coord::Target { .. } => true,
            Coord::Drift { c, .. } => *c < 3,
            Coord::AxisTilt { .. } | Coord::Value { .. } | Coord::Term { .. } | Coord::Curve { .. } => false,
        }
    }
}

/// [`Coord::is_length`] of a coordinate given by its name (the result
/// file's `parameter_names`, [`Coord`]'s `Display`): the readers of result
/// files convert σs with it. The unit test holds it to `is_length` on every
/// kind of coordinate.
pub fn is_length_name(name: &str) -> bool {
    (name.starts_with("axis ") && name.contains(" position (across "))
        || name.starts_with("target ")
        || (name.starts_with("drift ") && !name.contains(" rotation "))
}

impl fmt::Display for Coord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Coord::AxisTilt { joint, k } => write!(f, "axis {} direction (tilt {})", joint + 1, k + 1),
            Coord::AxisAcross { joint, k } => write!(f, "axis {} position (across {})", joint + 1, k + 1),
            Coord::Target { name, c } => write!(f, "target {name} {}", ["x", "y", "z"][*c]),
            Coord::Value { pose } => write!(f, "pose {pose} joint value"),
            Coord::Term { joint, kind, part } => {
                let part = match part {
                    Some(0) => " (sin)",
                    Some(_) => " (cos)",
                    None => "",
                };
                write!(f, "joint {} {}{part}", joint + 1, kind.describe())
            }
            Coord::Drift { function, c } => {
                write!(f, "drift {} {}", function + 1, ["x", "y", "z", "rotation x", "rotation y", "rotation z"][*c])
            }
            Coord::Curve { joint, k } => write!(f, "joint {} curve coefficient {}", joint + 1, k + 1),
        }
    }
}

impl fmt::Display for Block {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Block::Axis(j) => write!(f, "axis {}", j + 1),
            Block::Target(n) => write!(f, "target {n}"),
            Block::Value(p) => write!(f, "pose {p}'s joint value"),
            Block::Term(n) => f.write_str(n),
            Block::Drift(k) => write!(f, "drift {}", k + 1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind of coordinate, named as the result file names it, is a
    /// length by its name exactly when it is one by its type.
    #[test]
    fn length_by_name_is_length_by_type() {
        let mut all = vec![Coord::Value { pose: "p7".into() }];
        for joint in [0, 5] {
            all.extend((0..2).map(|k| Coord::AxisTilt { joint, k }));
            all.extend((0..2).map(|k| Coord::AxisAcross { joint, k }));
            all.extend((0..3).map(|k| Coord::Curve { joint, k }));
            for kind in [
                TermKind::Scale,
                TermKind::Harmonic1,
                TermKind::Harmonic2,
                TermKind::Gravity,
                TermKind::GravityOf(2),
                TermKind::Direction,
                TermKind::Commanded,
            ] {
                all.push(Coord::Term { joint, kind, part: None });
                all.push(Coord::Term { joint, kind, part: Some(0) });
                all.push(Coord::Term { joint, kind, part: Some(1) });
            }
        }
        for name in ["S1", "flange target", "axis 2 position"] {
            all.extend((0..3).map(|c| Coord::Target { name: name.into(), c }));
        }
        all.extend((0..12).map(|i| Coord::Drift { function: i / 6, c: i % 6 }));
        for c in &all {
            assert_eq!(is_length_name(&c.to_string()), c.is_length(), "{c}");
        }
        assert_eq!(all.iter().filter(|c| c.is_length()).count(), 2 * 2 + 9 + 6, "axis positions, targets, drift translations");
    }
}
