//! What the user states about the chain fit's coordinates before the data:
//! held coordinates ([`Fix`], [`HoldFrom`], `[[fix]]` / `--fix`) and
//! Gaussian priors ([`PriorSpec`], `[[prior]]`).

/// `[[prior]]`: a coordinate of the chain fit known before the data, as a
/// Gaussian `N(value, sigma²)` (docs/formats.md). `parameter` is the
/// coordinate's name as the result prints it (a target's "target S1 x", a
/// term coefficient's "joint 2 scale"); value and σ in the result's units
/// (length_unit for a target, the coefficient's unit for a term).
#[derive(Clone, Debug, PartialEq)]
pub struct PriorSpec {
    pub parameter: String,
    pub value: f64,
    pub sigma: f64,
    /// Where it was given: "robot file line N".
    pub source: String,
}

crate::choice! {
    /// Where a held coordinate's value comes from (`[[fix]]`'s `from`,
    /// `identify --fix-from`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
    pub enum HoldFrom ("--fix-from", "seed or nominal") {
        /// The chain fit's seed (the circle fits, or the registered nominal).
        #[default]
        Seed => ["seed"],
        /// The nominal model registered to the tracker (axes), zero (terms).
        Nominal => ["nominal"],
    }
}

/// A result file holds a held coordinate's `from` as its word (`"seed"`,
/// `"nominal"`); another word is refused where it is read, at its line.
impl serde::Serialize for HoldFrom {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for HoldFrom {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<HoldFrom, D::Error> {
        let w = String::deserialize(d)?;
        HoldFrom::parse(&w).ok_or_else(|| {
            serde::de::Error::custom(format!("held from {}: use {}", crate::error::quote(&w), <HoldFrom as crate::choice::Choice>::USE))
        })
    }
}

/// One held name (docs/formats.md `[[fix]]`): a fitted coordinate as the
/// result names it (`identifiability.parameter_names`), a prefix of such
/// names at a word boundary ("axis 1 direction", "target S1", "axis 2"),
/// a prefix ending in `*` ("joint 3 *"), or a family: "terms", "targets",
/// "axes".
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fix {
    pub name: String,
    pub from: HoldFrom,
    /// Where it was given: "robot file line N", "--fix".
    pub source: String,
}

/// A `[[fix]]` / `--fix` name checked: trimmed, not empty, printable.
pub fn fix_name(name: &str) -> std::result::Result<String, String> {
    let n = name.trim();
    if n.is_empty() || n == "*" {
        return Err(format!(
            "name \"{name}\": name a parameter as the result does (\"axis 1 direction\", \"target S1\", \"terms\", \"joint 3 *\")"
        ));
    }
    if n.chars().any(char::is_control) {
        return Err("name has a control character".into());
    }
    Ok(n.to_string())
}

impl Fix {
    /// Whether it holds the coordinate named `coord` (of family `family`:
    /// "axes", "targets", "terms").
    pub fn matches(&self, coord: &str, family: &str) -> bool {
        let n = self.name.as_str();
        if n == family {
            return true;
        }
        if let Some(prefix) = n.strip_suffix('*') {
            return coord.starts_with(prefix);
        }
        coord == n || (coord.starts_with(n) && coord.as_bytes().get(n.len()) == Some(&b' '))
    }
}
