//! The range every number of iso.json (docs/formats.md "ISO 9283
//! evaluation") is read with: each field of [`super::figures`] names its
//! check here (`#[serde(deserialize_with)]`), so a number is refused where
//! the parser meets it, at its line (serde_json places a field's error
//! there); `formats::iso_file` reads the file.
//!
//! A length's range is in the file's unit and its names (poses `P<i>`, the
//! targets) are the file's own: the reader parses the file's header first
//! and reads the rest inside [`with_header`]. Outside it (the writer's
//! round trip, a test) lengths are taken in mm and any pose or target name
//! is accepted.

use crate::limits::{MAX_ANGLE_DEG, MAX_ISO_CYCLES, MAX_ISO_POSES, MAX_LENGTH_MM, POSE_ANGLE_DEG_RANGE};
use serde::de::{Deserialize, Deserializer, Error as _};
use std::cell::RefCell;

/// Most Monte Carlo trials an RP may quote: `batch × max_batches` at their
/// largest below (far above the defaults' 100,000).
pub const MAX_MC_TRIALS: usize = MAX_MC_BATCH * MAX_MC_BATCHES;
/// Most trials per Monte Carlo batch a file may state (the default is 1,000).
pub const MAX_MC_BATCH: usize = 1_000_000;
/// Most Monte Carlo batches a file may state (the default is 100).
pub const MAX_MC_BATCHES: usize = 10_000;
/// Significant digits of u's stability a file may state: 1 (the default)
/// to 15 (beyond f64's digits no Monte Carlo is stable).
pub const MC_DIGITS_RANGE: (i32, i32) = (1, 15);

/// What the rest of the file is checked against: its header.
#[derive(Clone, Debug)]
pub struct Header {
    /// The largest length, in the file's unit (`MAX_LENGTH_MM` over mm per unit).
    pub max_length: f64,
    /// The file's `poses` (a pose name `P<i>` has 1 ≤ i ≤ this).
    pub poses: usize,
    /// The file's `cycles` (no pose has more).
    pub cycles: usize,
    /// The file's `targets` (every target named is one of them).
    pub targets: Vec<String>,
}

impl Default for Header {
    fn default() -> Self {
        Header { max_length: MAX_LENGTH_MM, poses: MAX_ISO_POSES, cycles: MAX_ISO_CYCLES, targets: Vec::new() }
    }
}

thread_local! {
    static HEADER: RefCell<Option<Header>> = const { RefCell::new(None) };
}

/// Runs `f` (a parse of the file) with the file's header as the bounds.
pub fn with_header<R>(h: Header, f: impl FnOnce() -> R) -> R {
    struct Reset(Option<Header>);
    impl Drop for Reset {
        fn drop(&mut self) {
            HEADER.with(|c| *c.borrow_mut() = self.0.take());
        }
    }
    let _reset = Reset(HEADER.with(|c| c.borrow_mut().replace(h)));
    f()
}

fn header<R>(f: impl FnOnce(&Header) -> R) -> R {
    HEADER.with(|c| match &*c.borrow() {
        Some(h) => f(h),
        None => f(&Header::default()),
    })
}

fn show(v: f64) -> String {
    crate::limits::show(v)
}

fn in_range<E: serde::de::Error>(v: f64, lo: f64, hi: f64, what: &str) -> Result<f64, E> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(E::custom(format!("{what} {}: must lie in [{}, {}]", show(v), show(lo), show(hi))))
    }
}

/// A number checked inside the parser's visit, so that serde_json places a
/// refusal at the number itself (checked after the visit, an array's
/// element was placed at the next element's line).
struct Num<'a> {
    lo: f64,
    hi: f64,
    what: &'a str,
}

impl<'de> serde::de::Visitor<'de> for Num<'_> {
    type Value = f64;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "a number ({})", self.what)
    }
    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<f64, E> {
        in_range(v, self.lo, self.hi, self.what)
    }
    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<f64, E> {
        self.visit_f64(v as f64)
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<f64, E> {
        self.visit_f64(v as f64)
    }
}

fn num<'de, D: Deserializer<'de>>(d: D, lo: f64, hi: f64, what: &str) -> Result<f64, D::Error> {
    d.deserialize_f64(Num { lo, hi, what })
}

/// An optional [`num`] (null: not known).
struct OptNum<'a>(Num<'a>);

impl<'de> serde::de::Visitor<'de> for OptNum<'_> {
    type Value = Option<f64>;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "a number ({}) or null", self.0.what)
    }
    fn visit_none<E: serde::de::Error>(self) -> Result<Option<f64>, E> {
        Ok(None)
    }
    fn visit_unit<E: serde::de::Error>(self) -> Result<Option<f64>, E> {
        Ok(None)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Option<f64>, D::Error> {
        d.deserialize_f64(self.0).map(Some)
    }
}

fn opt_num<'de, D: Deserializer<'de>>(d: D, lo: f64, hi: f64, what: &str) -> Result<Option<f64>, D::Error> {
    d.deserialize_option(OptNum(Num { lo, hi, what }))
}

/// A count checked inside the parser's visit (as [`Num`]).
struct Count<'a> {
    lo: usize,
    hi: usize,
    what: &'a str,
}

impl<'de> serde::de::Visitor<'de> for Count<'_> {
    type Value = usize;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "a whole number ({})", self.what)
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<usize, E> {
        match usize::try_from(v) {
            Ok(v) if (self.lo..=self.hi).contains(&v) => Ok(v),
            _ => Err(E::custom(format!("{} {v}: must lie in [{}, {}]", self.what, self.lo, self.hi))),
        }
    }
    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<usize, E> {
        match u64::try_from(v) {
            Ok(u) => self.visit_u64(u),
            Err(_) => Err(E::custom(format!("{} {v}: must lie in [{}, {}]", self.what, self.lo, self.hi))),
        }
    }
}

fn count<'de, D: Deserializer<'de>>(d: D, lo: usize, hi: usize, what: &str) -> Result<usize, D::Error> {
    d.deserialize_u64(Count { lo, hi, what })
}

/// A name checked inside the parser's visit (as [`Num`]).
struct Name<F>(F);

impl<'de, F: FnOnce(&str) -> Result<(), String>> serde::de::Visitor<'de> for Name<F> {
    type Value = String;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a name")
    }
    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<String, E> {
        (self.0)(v).map(|_| v.to_string()).map_err(E::custom)
    }
}

/// A signed length (a coordinate, a component): within ±the largest length.
pub fn length<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let m = header(|h| h.max_length);
    num(d, -m, m, "length")
}

/// A length that is never negative (AP, RP, u, U, a distance).
pub fn size<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let m = header(|h| h.max_length);
    num(d, 0.0, m, "length")
}

/// An optional [`size`] (null: not known).
pub fn opt_size<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let m = header(|h| h.max_length);
    opt_num(d, 0.0, m, "length")
}

/// An array's element, checked as the parser meets it (at its own line).
struct Elem<const KIND: u8>(f64);

const LENGTH: u8 = 0;
const SIZE: u8 = 1;
const ANGLE_SIZE: u8 = 2;

impl<'de, const KIND: u8> Deserialize<'de> for Elem<KIND> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match KIND {
            LENGTH => length(d),
            SIZE => size(d),
            _ => num(d, 0.0, MAX_ANGLE_DEG, "angle (degrees)"),
        }
        .map(Elem)
    }
}

/// Three signed lengths (a position).
pub fn length3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    Ok(<[Elem<LENGTH>; 3]>::deserialize(d)?.map(|e| e.0))
}

/// A 95 % interval of a length: 0 ≤ low ≤ high ≤ the largest length.
pub fn interval<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let v = <[Elem<SIZE>; 2]>::deserialize(d)?.map(|e| e.0);
    if v[0] > v[1] {
        return Err(D::Error::custom(format!("interval [{}, {}]: its low end is above its high end", show(v[0]), show(v[1]))));
    }
    Ok(v)
}

/// An optional signed variance (length²: a registration's, which may be negative).
pub fn opt_variance<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let m = header(|h| h.max_length);
    opt_num(d, -m * m, m * m, "variance")
}

/// An optional variance that is never negative (length²).
pub fn opt_variance_size<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let m = header(|h| h.max_length);
    opt_num(d, 0.0, m * m, "variance")
}

/// A mean angle (degrees): within a turn either way.
pub fn angle<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let (lo, hi) = POSE_ANGLE_DEG_RANGE;
    num(d, lo, hi, "angle (degrees)")
}

/// A spread of angles (degrees, u, U, RP): 0 to [`MAX_ANGLE_DEG`].
pub fn angle_size<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    num(d, 0.0, MAX_ANGLE_DEG, "angle (degrees)")
}

/// Three [`angle_size`]s.
pub fn angle_size3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    Ok(<[Elem<ANGLE_SIZE>; 3]>::deserialize(d)?.map(|e| e.0))
}

/// The file's count of poses: 1 to [`MAX_ISO_POSES`].
pub fn pose_count<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, 1, MAX_ISO_POSES, "poses")
}

/// The cycles of a pose (and the file's most): 2 (repeatability's fewest) to the file's `cycles`.
pub fn cycles<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let hi = header(|h| h.cycles);
    count(d, 2, hi, "cycles")
}

/// Cycles paired between poses or seen by every target (distances,
/// orientation): 1 to the file's `cycles`.
pub fn paired_cycles<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let hi = header(|h| h.cycles);
    count(d, 1, hi, "cycles")
}

/// Cycles per drift group: 2 to [`MAX_ISO_CYCLES`].
pub fn drift_cycles<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, 2, MAX_ISO_CYCLES, "drift cycles")
}

/// A cycle's number (`c<j>`): 1 to [`MAX_ISO_CYCLES`].
pub fn cycle_number<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, 1, MAX_ISO_CYCLES, "cycle number")
}

/// A cycle number as an array's element, checked where the parser meets it.
struct CycleNumber(usize);

impl<'de> Deserialize<'de> for CycleNumber {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        cycle_number(d).map(CycleNumber)
    }
}

/// A drift group's first and last cycle numbers.
pub fn cycle_numbers2<'de, D: Deserializer<'de>>(d: D) -> Result<[usize; 2], D::Error> {
    Ok(<[CycleNumber; 2]>::deserialize(d)?.map(|e| e.0))
}

/// Monte Carlo trials of an RP: 1 to [`MAX_MC_TRIALS`].
pub fn mc_trials<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, 1, MAX_MC_TRIALS, "Monte Carlo trials")
}

/// Trials per batch: 1 to [`MAX_MC_BATCH`].
pub fn mc_batch<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, 1, MAX_MC_BATCH, "Monte Carlo batch")
}

/// Batches: 1 to [`MAX_MC_BATCHES`].
pub fn mc_batches<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count(d, 1, MAX_MC_BATCHES, "Monte Carlo batches")
}

/// Stable digits: [`MC_DIGITS_RANGE`].
pub fn mc_digits<'de, D: Deserializer<'de>>(d: D) -> Result<i32, D::Error> {
    let (lo, hi) = MC_DIGITS_RANGE;
    count(d, lo as usize, hi as usize, "Monte Carlo digits").map(|v| v as i32)
}

/// The coverage factor k of U = k u: the file's is 2.
pub fn coverage<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    count(d, 2, 2, "coverage factor (U = 2u)").map(|v| v as u32)
}

/// A pose's name `P<i>`, 1 ≤ i ≤ the file's `poses`.
pub fn pose_name<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let n = header(|h| h.poses);
    d.deserialize_str(Name(|s: &str| {
        let i = s.strip_prefix('P').filter(|t| !t.is_empty() && t.len() <= 9 && t.bytes().all(|b| b.is_ascii_digit()));
        match i.and_then(|t| t.parse::<usize>().ok()) {
            Some(i) if (1..=n).contains(&i) => Ok(()),
            _ => Err(format!("pose '{}': not one of the file's poses P1..P{n}", crate::error::cut(s, 40))),
        }
    }))
}

/// A target's name: one of the file's `targets`.
pub fn target_name<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let targets = header(|h| h.targets.clone());
    d.deserialize_str(Name(|s: &str| {
        if targets.is_empty() || targets.iter().any(|t| t == s) {
            Ok(())
        } else {
            Err(format!("target '{}': not one of the file's targets", crate::error::cut(s, 40)))
        }
    }))
}
