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

mod finite {
    use serde::ser::{self, Serialize};
    use std::fmt;

    #[derive(Debug)]
    pub struct Stop;
    impl fmt::Display for Stop {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("non-finite number")
        }
    }
    impl std::error::Error for Stop {}
    impl ser::Error for Stop {
        fn custom<T: fmt::Display>(_: T) -> Self {
            Stop
        }
    }

    /// One step of the path to a value, rendered only when a non-finite
    /// number is found (formatting every index and key of a result file
    /// cost more than writing it).
    pub enum Seg {
        Index(usize),
        Field(&'static str),
        Key(String),
    }

    pub struct Check {
        pub path: Vec<Seg>,
        pub found: Option<String>,
    }

    impl Check {
        fn float(&mut self, v: f64) -> Result<(), Stop> {
            if v.is_finite() {
                return Ok(());
            }
            let mut p = String::new();
            for seg in &self.path {
                match seg {
                    Seg::Index(i) => p.push_str(&format!("[{i}]")),
                    Seg::Field(k) => dotted(&mut p, k),
                    Seg::Key(k) => dotted(&mut p, k),
                }
            }
            self.found = Some(if p.is_empty() { "(value)".into() } else { p });
            Err(Stop)
        }
        fn nested<T: Serialize + ?Sized>(&mut self, seg: Seg, v: &T) -> Result<(), Stop> {
            self.path.push(seg);
            let r = v.serialize(&mut *self);
            self.path.pop();
            r
        }
    }

    /// A key or field name, after a dot unless it is the first segment (or
    /// a key that reads as an index).
    fn dotted(p: &mut String, k: &str) {
        if !k.starts_with('[') && !p.is_empty() {
            p.push('.');
        }
        p.push_str(k);
    }

    macro_rules! ok {
        ($($name:ident($t:ty)),*) => {$(
            fn $name(self, _: $t) -> Result<(), Stop> { Ok(()) }
        )*};
    }

    /// Counts sequence elements and remembers the pending map key.
    pub struct Compound<'a> {
        c: &'a mut Check,
        index: usize,
        key: String,
    }

    impl<'a> ser::Serializer for &'a mut Check {
        type Ok = ();
        type Error = Stop;
        type SerializeSeq = Compound<'a>;
        type SerializeTuple = Compound<'a>;
        type SerializeTupleStruct = Compound<'a>;
        type SerializeTupleVariant = Compound<'a>;
        type SerializeMap = Compound<'a>;
        type SerializeStruct = Compound<'a>;
        type SerializeStructVariant = Compound<'a>;
        ok!(
            serialize_bool(bool),
            serialize_i8(i8),
            serialize_i16(i16),
            serialize_i32(i32),
            serialize_i64(i64),
            serialize_u8(u8),
            serialize_u16(u16),
            serialize_u32(u32),
            serialize_u64(u64),
            serialize_char(char),
            serialize_str(&str),
            serialize_bytes(&[u8]),
            serialize_unit_struct(&'static str)
        );
        fn serialize_f32(self, v: f32) -> Result<(), Stop> {
            self.float(v as f64)
        }
        fn serialize_f64(self, v: f64) -> Result<(), Stop> {
            self.float(v)
        }
        fn serialize_none(self) -> Result<(), Stop> {
            Ok(())
        }
        fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<(), Stop> {
            v.serialize(self)
        }
        fn serialize_unit(self) -> Result<(), Stop> {
            Ok(())
        }
        fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Stop> {
            Ok(())
        }
        fn serialize_newtype_struct<T: Serialize + ?Sized>(self, _: &'static str, v: &T) -> Result<(), Stop> {
            v.serialize(self)
        }
        fn serialize_newtype_variant<T: Serialize + ?Sized>(self, _: &'static str, _: u32, var: &'static str, v: &T) -> Result<(), Stop> {
            self.nested(Seg::Field(var), v)
        }
        fn serialize_seq(self, _: Option<usize>) -> Result<Compound<'a>, Stop> {
            Ok(Compound { c: self, index: 0, key: String::new() })
        }
        fn serialize_tuple(self, _: usize) -> Result<Compound<'a>, Stop> {
            self.serialize_seq(None)
        }
        fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Stop> {
            self.serialize_seq(None)
        }
        fn serialize_tuple_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Compound<'a>, Stop> {
            self.serialize_seq(None)
        }
        fn serialize_map(self, _: Option<usize>) -> Result<Compound<'a>, Stop> {
            self.serialize_seq(None)
        }
        fn serialize_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Stop> {
            self.serialize_seq(None)
        }
        fn serialize_struct_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Compound<'a>, Stop> {
            self.serialize_seq(None)
        }
    }

    impl Compound<'_> {
        fn element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Stop> {
            let seg = Seg::Index(self.index);
            self.index += 1;
            self.c.nested(seg, v)
        }
    }

    macro_rules! seq_like {
        ($($tr:ident :: $m:ident),*) => {$(
            impl ser::$tr for Compound<'_> {
                type Ok = ();
                type Error = Stop;
                fn $m<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Stop> {
                    self.element(v)
                }
                fn end(self) -> Result<(), Stop> {
                    Ok(())
                }
            }
        )*};
    }
    seq_like!(
        SerializeSeq::serialize_element,
        SerializeTuple::serialize_element,
        SerializeTupleStruct::serialize_field,
        SerializeTupleVariant::serialize_field
    );

    impl ser::SerializeMap for Compound<'_> {
        type Ok = ();
        type Error = Stop;
        fn serialize_key<T: Serialize + ?Sized>(&mut self, k: &T) -> Result<(), Stop> {
            self.key = match serde_json::to_value(k) {
                Ok(serde_json::Value::String(s)) => s,
                Ok(v) => v.to_string(),
                Err(_) => "?".into(),
            };
            Ok(())
        }
        fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), Stop> {
            let k = std::mem::take(&mut self.key);
            self.c.nested(Seg::Key(k), v)
        }
        fn end(self) -> Result<(), Stop> {
            Ok(())
        }
    }

    macro_rules! struct_like {
        ($($tr:ident),*) => {$(
            impl ser::$tr for Compound<'_> {
                type Ok = ();
                type Error = Stop;
                fn serialize_field<T: Serialize + ?Sized>(&mut self, k: &'static str, v: &T) -> Result<(), Stop> {
                    self.c.nested(Seg::Field(k), v)
                }
                fn end(self) -> Result<(), Stop> {
                    Ok(())
                }
            }
        )*};
    }
    struct_like!(SerializeStruct, SerializeStructVariant);
}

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
