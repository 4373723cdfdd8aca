//! Reading the term kinds' labels back: a kind's name (`TermKind::parse`,
//! every word walked from [`TermKind::EVERY`]), its description
//! (`TermKind::from_description`, for the result's coordinate names),
//! `--terms LIST` (`TermSet::parse`) and whether a kind makes sense on a
//! joint ([`check_term`]). The labels themselves are `kind.rs`'s.

use super::{TermKind, TermSet};
use crate::kin::JointKind;

impl TermKind {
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
}

impl TermSet {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
