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
            Block::Target(_) | Block::Value(_) | Block::Term(_) | Block::Drift(_) => String::new(),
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

impl Coord {
    /// Where the robot is known (a result file's axes and targets): Err
    /// where the coordinate names a joint the robot does not have (an axis,
    /// a term's joint or the joint of its `gravity@K`, a curve table), an
    /// axis position of a prismatic joint, a term its joint cannot take, or
    /// a target `has_target` does not know. Drift functions and poses are
    /// not the robot's and pass.
    pub fn check_in(&self, kinds: &[crate::kin::JointKind], has_target: impl Fn(&str) -> bool) -> Result<(), String> {
        let n = kinds.len();
        let name = || crate::error::quote(&self.to_string());
        let joint = |j: usize| {
            if j < n {
                Ok(())
            } else {
                Err(format!("{} names joint {}: the robot has joints 1..{n}", name(), j + 1))
            }
        };
        match self {
            Coord::AxisTilt { joint: j, .. } | Coord::Curve { joint: j, .. } => joint(*j),
            Coord::AxisAcross { joint: j, .. } => {
                joint(*j)?;
                if kinds[*j] == crate::kin::JointKind::Prismatic {
                    return Err(format!("{}: joint {} is prismatic, its axis has no position across", name(), j + 1));
                }
                Ok(())
            }
            Coord::Term { joint: j, kind, .. } => {
                joint(*j)?;
                if let TermKind::GravityOf(k) = kind {
                    joint(*k)?;
                }
                crate::calib::terms::check_term(*j, *kind, kinds).map_err(|e| format!("{}: {e}", name()))
            }
            Coord::Target { name: t, .. } => {
                if has_target(t) {
                    Ok(())
                } else {
                    Err(format!("{} names target {}: the result has no such target", name(), crate::error::quote(t)))
                }
            }
            Coord::Value { .. } | Coord::Drift { .. } => Ok(()),
        }
    }

    /// The coordinate a result file names `text` ([`Coord`]'s `Display`,
    /// `identifiability.parameter_names`): the one parser of those names,
    /// the inverse of `Display` (`Coord::parse(&c.to_string()) == Ok(c)`
    /// for every coordinate; the property test holds it over random robots).
    /// Err says what the name is not.
    pub fn parse(text: &str) -> Result<Coord, String> {
        let bad = || {
            format!(
                "{} is not a coordinate's name (axis J direction (tilt K), axis J position (across K), target NAME x|y|z, \
                 pose ID joint value, joint J TERM, drift F x|y|z|rotation x|y|z, joint J curve coefficient K)",
                crate::error::quote(text)
            )
        };
        let parsed = Self::parse_parts(text).ok_or_else(bad)?;
        // numbers as the engine writes them (no "01", "+1"): the name is the display
        if parsed.to_string() == text {
            Ok(parsed)
        } else {
            Err(bad())
        }
    }

    /// Each family's names tried in turn (every family says how its
    /// coordinates are written back: the compiler lists this match).
    fn parse_parts(text: &str) -> Option<Coord> {
        Family::ALL.into_iter().find_map(|f| match f {
            Family::Axis => Self::parse_axis(text),
            Family::Target => {
                let (name, c) = text.strip_prefix("target ")?.rsplit_once(' ')?;
                Some(Coord::Target { name: name.to_string(), c: xyz(c)? })
            }
            Family::Value => Some(Coord::Value { pose: text.strip_prefix("pose ")?.strip_suffix(" joint value")?.to_string() }),
            Family::Terms => Self::parse_term(text),
            Family::Drift => {
                let (f, what) = text.strip_prefix("drift ")?.split_once(' ')?;
                let c = match what.strip_prefix("rotation ") {
                    Some(r) => 3 + xyz(r)?,
                    None => xyz(what)?,
                };
                Some(Coord::Drift { function: index(f)?, c })
            }
            Family::Curve => {
                let (j, what) = text.strip_prefix("joint ")?.split_once(' ')?;
                Some(Coord::Curve { joint: index(j)?, k: index(what.strip_prefix("curve coefficient ")?)? })
            }
        })
    }

    /// "axis J direction (tilt K)", "axis J position (across K)".
    fn parse_axis(text: &str) -> Option<Coord> {
        let (j, what) = text.strip_prefix("axis ")?.split_once(' ')?;
        let joint = index(j)?;
        let (k, across) =
            if let Some(k) = what.strip_prefix("direction (tilt ") { (k, false) } else { (what.strip_prefix("position (across ")?, true) };
        // an axis has two tilts and two moves across (its line's tangent)
        let k = index(k.strip_suffix(')')?).filter(|k| *k < 2)?;
        Some(if across { Coord::AxisAcross { joint, k } } else { Coord::AxisTilt { joint, k } })
    }

    /// "joint J DESCRIPTION", with " (sin)" / " (cos)" for a two-coefficient kind.
    fn parse_term(text: &str) -> Option<Coord> {
        let (j, what) = text.strip_prefix("joint ")?.split_once(' ')?;
        let joint = index(j)?;
        // a two-coefficient term's part, else the whole description is the kind
        // (backlash's own description ends in a parenthesis)
        for (suffix, part) in [(" (sin)", Some(0)), (" (cos)", Some(1)), ("", None)] {
            // a part exactly where the kind has two coefficients (review: "scale (sin)" displays back too)
            if let Some(kind) =
                what.strip_suffix(suffix).and_then(TermKind::from_description).filter(|k| part.is_some() == (k.width() == 2))
            {
                return Some(Coord::Term { joint, kind, part });
            }
        }
        None
    }
}

/// A 1-based number as `Display` writes it, 0-based.
fn index(s: &str) -> Option<usize> {
    s.parse::<usize>().ok().and_then(|n| n.checked_sub(1))
}

/// "x", "y", "z" as 0, 1, 2.
fn xyz(s: &str) -> Option<usize> {
    ["x", "y", "z"].iter().position(|a| *a == s)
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

/// A coordinate in a file is its name: written as its `Display`, read
/// through [`Coord::parse`], the one place a file's coordinate names become
/// coordinates (an unknown name is refused as it is read, at its line).
impl serde::Serialize for Coord {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Coord {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Coord, D::Error> {
        struct Name;
        impl serde::de::Visitor<'_> for Name {
            type Value = Coord;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a coordinate's name")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Coord, E> {
                Coord::parse(v).map_err(E::custom)
            }
        }
        d.deserialize_str(Name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::params::{axis_coordinates, target_coordinates};
    use crate::calib::terms::{layout, TermSet};
    use crate::kin::JointKind;
    use proptest::prelude::*;

    /// Every coordinate of a robot of `kinds` with targets `targets`, terms
    /// `terms[j]` (indices into the kinds below, `GravityOf` of every other
    /// joint), `drift` basis functions, `curve[j]` coefficients and the
    /// poses `poses`: built as the engine builds them (the family table's
    /// axis and target coordinates, the term layout).
    fn coordinates(
        kinds: &[JointKind],
        targets: &[String],
        terms: &[Vec<usize>],
        drift: usize,
        curve: &[usize],
        poses: &[String],
    ) -> Vec<Coord> {
        let n = kinds.len();
        let mut all = Vec::new();
        for (j, kind) in kinds.iter().enumerate() {
            axis_coordinates(j, *kind, &mut all);
        }
        for t in targets {
            target_coordinates(t, &mut all);
        }
        let per_joint = (0..n)
            .map(|j| {
                let mut kinds = vec![
                    TermKind::Scale,
                    TermKind::Harmonic1,
                    TermKind::Harmonic2,
                    TermKind::Gravity,
                    TermKind::Direction,
                    TermKind::Commanded,
                ];
                kinds.extend((0..n).filter(|&k| k != j).map(TermKind::GravityOf));
                terms[j].iter().map(|&i| kinds[i % kinds.len()]).collect()
            })
            .collect();
        for (joint, kind, k) in layout(&TermSet { per_joint }) {
            all.push(Coord::Term { joint, kind, part: (kind.width() == 2).then_some(k) });
        }
        all.extend((0..6 * drift).map(|i| Coord::Drift { function: i / 6, c: i % 6 }));
        for (joint, &m) in curve.iter().enumerate() {
            all.extend((0..m).map(|k| Coord::Curve { joint, k }));
        }
        all.extend(poses.iter().map(|p| Coord::Value { pose: p.clone() }));
        all
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Every coordinate of a random robot displays as a name that
        /// parses back to the coordinate (names of targets and poses with
        /// spaces, digits, parentheses and the words the parser looks for).
        #[test]
        fn every_coordinate_parses_back_from_its_name(
            revolute in proptest::collection::vec(any::<bool>(), 1..12),
            targets in proptest::collection::vec("[a-zA-Z0-9 ()_µ'-]{1,12}|target x|S1 y|pose|axis 2 position", 0..5),
            terms in proptest::collection::vec(proptest::collection::vec(0usize..20, 0..4), 12),
            drift in 0usize..4,
            curve in proptest::collection::vec(0usize..5, 0..12),
            poses in proptest::collection::vec("[a-zA-Z0-9 _-]{1,10}|joint value", 0..3),
        ) {
            let kinds: Vec<JointKind> = revolute.iter().map(|r| if *r { JointKind::Revolute } else { JointKind::Prismatic }).collect();
            let curve = &curve[..curve.len().min(kinds.len())];
            for c in coordinates(&kinds, &targets, &terms, drift, curve, &poses) {
                prop_assert_eq!(Coord::parse(&c.to_string()), Ok(c.clone()), "{}", c);
                // every coordinate the engine forms passes its robot's check (a
                // term its joint cannot take is not formed); the robot without
                // its last joint refuses those naming that joint
                let formed = match &c { Coord::Term { joint, kind, .. } => crate::calib::terms::check_term(*joint, *kind, &kinds).is_ok(), _ => true };
                if formed {
                    prop_assert_eq!(c.check_in(&kinds, |t| targets.iter().any(|x| x == t)), Ok(()), "{}", c);
                    let last = kinds.len();
                    let names_last = [format!("axis {last} "), format!("joint {last} "), format!("to joint {last}'s")].iter().any(|w| c.to_string().contains(w.as_str()));
                    let is_pose_or_target = matches!(c, Coord::Value { .. } | Coord::Target { .. } | Coord::Drift { .. });
                    if !is_pose_or_target {
                        prop_assert_eq!(c.check_in(&kinds[..last - 1], |_| true).is_err(), names_last, "{}", c);
                    }
                }
            }
        }
    }

    /// Names no coordinate displays as are refused, with the name in the message.
    #[test]
    fn a_name_of_no_coordinate_is_refused() {
        for bad in [
            "",
            "axis 0 direction (tilt 1)",
            "axis 01 direction (tilt 1)",
            "axis 1 direction (tilt 1",
            "axis 1 position (across +1)",
            "axis 1 position (across 3)",
            "axis 2 direction (tilt 0)",
            "axis one direction (tilt 1)",
            "target S1 w",
            "target x",
            "joint 2 gear ratio scale",
            "joint 2 gear-ratio scale (tan)",
            "joint 1 gear-ratio scale (sin)",
            "joint 1 first harmonic (encoder eccentricity)",
            "joint 2 compliance to joint 0's gravity torque",
            "joint 2 curve coefficient 0",
            "drift 1 rotation w",
            "drift 0 x",
            "pose p1 joint",
            "Axis 1 direction (tilt 1)",
            "axis 1 direction (tilt 99999999999999999999999)",
        ] {
            let e = Coord::parse(bad).expect_err(bad);
            assert!(e.starts_with(&format!("{} is not a coordinate's name", crate::error::quote(bad))), "{e}");
        }
    }

    /// The lengths among the coordinates: axis positions, target
    /// coordinates, drift translations (what a result file writes in its
    /// length unit).
    #[test]
    fn lengths_are_positions_targets_and_drift_translations() {
        let all = coordinates(
            &[JointKind::Revolute, JointKind::Prismatic],
            &["S1".into(), "flange target".into(), "axis 2 position".into()],
            &[vec![0, 1, 3, 4, 5, 6], vec![0, 2]],
            2,
            &[3, 2],
            &["p7".into()],
        );
        let lengths: Vec<String> = all.iter().filter(|c| c.is_length()).map(|c| c.to_string()).collect();
        let mut want = vec!["axis 1 position (across 1)".to_string(), "axis 1 position (across 2)".into()];
        for t in ["S1", "flange target", "axis 2 position"] {
            want.extend(["x", "y", "z"].map(|c| format!("target {t} {c}")));
        }
        want.extend((1..=2).flat_map(|f| ["x", "y", "z"].map(|c| format!("drift {f} {c}"))));
        assert_eq!(lengths, want);
    }
}
