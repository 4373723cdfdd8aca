//! JSON layout of the files axcal writes: serde_json's pretty layout (two
//! spaces, one key per line), except that an array of scalars stays on one
//! line — `"point": [812.4, -3.1, 640.0]`, `"r": [0.012, -0.004, 0.021]` —
//! so that a result with thousands of residuals reads (and writes) as one
//! line per number triple instead of five.

use serde::Serialize;
use serde_json::ser::{CompactFormatter, Formatter};
use std::io::{self, Write};

/// Serialises `value` to `w` in the layout above.
pub fn to_writer<T: Serialize + ?Sized, W: Write>(w: &mut W, value: &T) -> io::Result<()> {
    let mut ser = serde_json::Serializer::with_formatter(w, Layout::default());
    value.serialize(&mut ser).map_err(io::Error::other)
}

/// The same, as a string.
pub fn to_string<T: Serialize + ?Sized>(value: &T) -> io::Result<String> {
    let mut out = Vec::new();
    to_writer(&mut out, value)?;
    String::from_utf8(out).map_err(io::Error::other)
}

/// Why [`to_writer_finite`] stopped.
#[derive(Debug)]
pub enum Unwritten {
    /// The path of the first non-finite number ([`first_non_finite`]'s).
    NonFinite(String),
    Io(io::Error),
}

/// [`to_writer`] that stops at the first non-finite number, which
/// serde_json would write as `null`: the guard of [`first_non_finite`]
/// kept within the one serialisation (a second pass over the value cost
/// 0.7 M instructions of a 720-point result, 1.5 % of the process). What
/// was written before the stop is the caller's to discard; the path is
/// formed only then.
pub fn to_writer_finite<T: Serialize + ?Sized, W: Write>(w: &mut W, value: &T) -> Result<(), Unwritten> {
    let found = std::cell::Cell::new(false);
    let mut ser = serde_json::Serializer::with_formatter(w, Layout::default());
    match value.serialize(guard::Guard { s: &mut ser, found: &found }) {
        Ok(()) => Ok(()),
        Err(_) if found.get() => Err(Unwritten::NonFinite(first_non_finite(value).unwrap_or_else(|| "(value)".into()))),
        Err(e) => Err(Unwritten::Io(io::Error::other(e))),
    }
}

/// [`to_writer_finite`] as a string.
pub fn to_string_finite<T: Serialize + ?Sized>(value: &T) -> Result<String, Unwritten> {
    let mut out = Vec::new();
    to_writer_finite(&mut out, value)?;
    String::from_utf8(out).map_err(|e| Unwritten::Io(io::Error::other(e)))
}

#[derive(Clone, Copy)]
enum Open {
    /// `multiline`: some element is an array or an object.
    Array {
        multiline: bool,
        has_value: bool,
    },
    Object {
        has_value: bool,
    },
}

/// `,`, a line break and 16 levels of indentation, sliced by [`Layout::comma_newline`].
const INDENT: &[u8; 34] = b",\n                                ";

#[derive(Default)]
struct Layout {
    open: Vec<Open>,
    /// An array element is next; `Some(first)` until it starts.
    pending: Option<bool>,
}

impl Layout {
    fn newline(&self, w: &mut (impl Write + ?Sized)) -> io::Result<()> {
        self.comma_newline(w, false)
    }

    /// `,` (with `comma`), a line break and the indentation: one write
    /// while the depth fits [`INDENT`] (the result file's always does; two
    /// spaces a level), else the break and two spaces at a time.
    fn comma_newline(&self, w: &mut (impl Write + ?Sized), comma: bool) -> io::Result<()> {
        let (from, to) = (usize::from(!comma), 2 + 2 * self.open.len());
        if let Some(s) = INDENT.get(from..to) {
            return w.write_all(s);
        }
        w.write_all(&b",\n"[from..])?;
        for _ in 0..self.open.len() {
            w.write_all(b"  ")?;
        }
        Ok(())
    }

    /// Before any value: lays out the array element it may be.
    fn value(&mut self, w: &mut (impl Write + ?Sized), compound: bool) -> io::Result<()> {
        let Some(first) = self.pending.take() else { return Ok(()) };
        let multiline = match self.open.last_mut() {
            Some(Open::Array { multiline, .. }) => {
                *multiline |= compound;
                *multiline
            }
            _ => compound,
        };
        if multiline {
            self.newline(w)
        } else if first {
            Ok(())
        } else {
            w.write_all(b" ")
        }
    }
}

macro_rules! scalar {
    ($($name:ident($t:ty)),*) => {$(
        fn $name<W: ?Sized + Write>(&mut self, w: &mut W, v: $t) -> io::Result<()> {
            self.value(w, false)?;
            CompactFormatter.$name(w, v)
        }
    )*};
}

impl Formatter for Layout {
    scalar!(
        write_bool(bool),
        write_i8(i8),
        write_i16(i16),
        write_i32(i32),
        write_i64(i64),
        write_i128(i128),
        write_u8(u8),
        write_u16(u16),
        write_u32(u32),
        write_u64(u64),
        write_u128(u128),
        write_f32(f32),
        write_f64(f64),
        write_number_str(&str),
        write_byte_array(&[u8]),
        write_raw_fragment(&str)
    );

    fn write_null<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.value(w, false)?;
        w.write_all(b"null")
    }

    fn begin_string<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.value(w, false)?;
        w.write_all(b"\"")
    }

    fn begin_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.value(w, true)?;
        self.open.push(Open::Array { multiline: false, has_value: false });
        w.write_all(b"[")
    }

    fn end_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        if let Some(Open::Array { multiline: true, has_value: true }) = self.open.pop() {
            self.newline(w)?;
        }
        w.write_all(b"]")
    }

    fn begin_array_value<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.pending = Some(first);
        if first {
            Ok(())
        } else {
            w.write_all(b",")
        }
    }

    fn end_array_value<W: ?Sized + Write>(&mut self, _w: &mut W) -> io::Result<()> {
        if let Some(Open::Array { has_value, .. }) = self.open.last_mut() {
            *has_value = true;
        }
        Ok(())
    }

    fn begin_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.value(w, true)?;
        self.open.push(Open::Object { has_value: false });
        w.write_all(b"{")
    }

    fn end_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        if let Some(Open::Object { has_value: true }) = self.open.pop() {
            self.newline(w)?;
        }
        w.write_all(b"}")
    }

    fn begin_object_key<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.comma_newline(w, !first)
    }

    fn begin_object_value<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        w.write_all(b": ")
    }

    fn end_object_value<W: ?Sized + Write>(&mut self, _w: &mut W) -> io::Result<()> {
        if let Some(Open::Object { has_value }) = self.open.last_mut() {
            *has_value = true;
        }
        Ok(())
    }
}

/// The path (`dh[3].a`) of the first number in `value` that is not finite,
/// if any: the final guard before a file is written (serde_json would write
/// NaN and inf as `null`, indistinguishable from a field that is absent).
///
/// ```
/// let v = serde_json::json!({"a": [1.0, 2.0]});
/// assert_eq!(axcal::io::json::first_non_finite(&v), None);
/// #[derive(serde::Serialize)]
/// struct S { x: Vec<f64> }
/// assert_eq!(axcal::io::json::first_non_finite(&S { x: vec![0.0, f64::NAN] }).as_deref(), Some("x[1]"));
/// ```
pub fn first_non_finite<T: Serialize + ?Sized>(value: &T) -> Option<String> {
    let mut c = finite::Check { path: Vec::new(), found: None };
    let _ = value.serialize(&mut c);
    c.found
}

mod guard;

mod finite;

#[cfg(test)]
mod tests {
    use serde_json::json;

    #[test]
    fn scalar_arrays_stay_on_one_line() {
        let v = json!({"a": [1.5, -2, 3], "b": [{"r": [0.1, 0.2], "s": "x"}, {"r": [], "s": null}], "c": {}, "d": [], "e": [[1, 2], [3]]});
        let s = super::to_string(&v).unwrap();
        let want = "{\n  \"a\": [1.5, -2, 3],\n  \"b\": [\n    {\n      \"r\": [0.1, 0.2],\n      \"s\": \"x\"\n    },\n    {\n      \"r\": [],\n      \"s\": null\n    }\n  ],\n  \"c\": {},\n  \"d\": [],\n  \"e\": [\n    [1, 2],\n    [3]\n  ]\n}";
        assert_eq!(s, want);
        let back: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(back, v);
    }

    /// Objects nest deeper than the one-write indentation (16 levels): the
    /// same text as serde_json's own pretty printer at every depth (objects
    /// of objects are laid out alike by both).
    #[test]
    fn deep_objects_indent_as_serde_json_pretty() {
        for depth in [1, 15, 16, 17, 40] {
            let mut v = json!({"x": 1, "y": "s"});
            for k in 0..depth {
                v = json!({"k": k, "inner": v, "z": null});
            }
            assert_eq!(super::to_string(&v).unwrap(), serde_json::to_string_pretty(&v).unwrap(), "depth {depth}");
        }
    }

    #[test]
    fn the_finite_guard_names_the_field() {
        let v = json!({"dh": [{"a": 1.0}, {"a": 2.0}]});
        assert_eq!(super::first_non_finite(&v), None);
        let mut m = std::collections::BTreeMap::new();
        m.insert("S1", vec![0.0, f64::INFINITY]);
        assert_eq!(super::first_non_finite(&m).as_deref(), Some("S1[1]"));
        assert_eq!(super::first_non_finite(&Some(f64::NAN)).as_deref(), Some("(value)"));
        #[derive(serde::Serialize)]
        struct In {
            b: f64,
        }
        #[derive(serde::Serialize)]
        struct Out {
            a: Vec<In>,
            m: std::collections::BTreeMap<&'static str, [f64; 2]>,
        }
        let mut o = Out { a: vec![In { b: 1.0 }, In { b: f64::NAN }], m: [("k", [0.0, 1.0])].into() };
        assert_eq!(super::first_non_finite(&o).as_deref(), Some("a[1].b"));
        o.a[1].b = 0.0;
        o.m.insert("z", [f64::NEG_INFINITY, 0.0]);
        assert_eq!(super::first_non_finite(&o).as_deref(), Some("m.z[0]"));
    }
}
