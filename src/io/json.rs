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

/// A serializer that passes everything to another but refuses a
/// non-finite number (setting `found`), for [`to_writer_finite`].
mod guard {
    use serde::ser::{self, Serialize, Serializer};
    use std::cell::Cell;
    use std::fmt::Display;

    pub struct Guard<'f, S> {
        pub s: S,
        pub found: &'f Cell<bool>,
    }

    /// A value serialised through a [`Guard`].
    struct Val<'f, 'v, T: ?Sized> {
        v: &'v T,
        found: &'f Cell<bool>,
    }

    impl<T: Serialize + ?Sized> Serialize for Val<'_, '_, T> {
        #[inline]
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            self.v.serialize(Guard { s, found: self.found })
        }
    }

    impl<'f, S> Guard<'f, S> {
        #[inline]
        fn val<'v, T: ?Sized>(&self, v: &'v T) -> Val<'f, 'v, T> {
            Val { v, found: self.found }
        }
        #[cold]
        fn stop<E: ser::Error>(&self) -> E {
            self.found.set(true);
            E::custom("non-finite number")
        }
    }

    macro_rules! pass {
        ($($name:ident($t:ty)),*) => {$(
            #[inline]
            fn $name(self, v: $t) -> Result<S::Ok, S::Error> {
                self.s.$name(v)
            }
        )*};
    }

    impl<'f, S: Serializer> Serializer for Guard<'f, S> {
        type Ok = S::Ok;
        type Error = S::Error;
        type SerializeSeq = Guard<'f, S::SerializeSeq>;
        type SerializeTuple = Guard<'f, S::SerializeTuple>;
        type SerializeTupleStruct = Guard<'f, S::SerializeTupleStruct>;
        type SerializeTupleVariant = Guard<'f, S::SerializeTupleVariant>;
        type SerializeMap = Guard<'f, S::SerializeMap>;
        type SerializeStruct = Guard<'f, S::SerializeStruct>;
        type SerializeStructVariant = Guard<'f, S::SerializeStructVariant>;
        pass!(
            serialize_bool(bool),
            serialize_i8(i8),
            serialize_i16(i16),
            serialize_i32(i32),
            serialize_i64(i64),
            serialize_i128(i128),
            serialize_u8(u8),
            serialize_u16(u16),
            serialize_u32(u32),
            serialize_u64(u64),
            serialize_u128(u128),
            serialize_char(char),
            serialize_str(&str),
            serialize_bytes(&[u8]),
            serialize_unit_struct(&'static str)
        );
        #[inline]
        fn serialize_f32(self, v: f32) -> Result<S::Ok, S::Error> {
            if v.is_finite() {
                self.s.serialize_f32(v)
            } else {
                Err(self.stop())
            }
        }
        #[inline]
        fn serialize_f64(self, v: f64) -> Result<S::Ok, S::Error> {
            if v.is_finite() {
                self.s.serialize_f64(v)
            } else {
                Err(self.stop())
            }
        }
        #[inline]
        fn serialize_none(self) -> Result<S::Ok, S::Error> {
            self.s.serialize_none()
        }
        #[inline]
        fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<S::Ok, S::Error> {
            let v = self.val(v);
            self.s.serialize_some(&v)
        }
        #[inline]
        fn serialize_unit(self) -> Result<S::Ok, S::Error> {
            self.s.serialize_unit()
        }
        #[inline]
        fn serialize_unit_variant(self, name: &'static str, i: u32, var: &'static str) -> Result<S::Ok, S::Error> {
            self.s.serialize_unit_variant(name, i, var)
        }
        #[inline]
        fn serialize_newtype_struct<T: Serialize + ?Sized>(self, name: &'static str, v: &T) -> Result<S::Ok, S::Error> {
            let v = self.val(v);
            self.s.serialize_newtype_struct(name, &v)
        }
        #[inline]
        fn serialize_newtype_variant<T: Serialize + ?Sized>(
            self,
            name: &'static str,
            i: u32,
            var: &'static str,
            v: &T,
        ) -> Result<S::Ok, S::Error> {
            let v = self.val(v);
            self.s.serialize_newtype_variant(name, i, var, &v)
        }
        #[inline]
        fn serialize_seq(self, len: Option<usize>) -> Result<Self::SerializeSeq, S::Error> {
            let f = self.found;
            Ok(Guard { s: self.s.serialize_seq(len)?, found: f })
        }
        #[inline]
        fn serialize_tuple(self, len: usize) -> Result<Self::SerializeTuple, S::Error> {
            let f = self.found;
            Ok(Guard { s: self.s.serialize_tuple(len)?, found: f })
        }
        #[inline]
        fn serialize_tuple_struct(self, name: &'static str, len: usize) -> Result<Self::SerializeTupleStruct, S::Error> {
            let f = self.found;
            Ok(Guard { s: self.s.serialize_tuple_struct(name, len)?, found: f })
        }
        #[inline]
        fn serialize_tuple_variant(
            self,
            name: &'static str,
            i: u32,
            var: &'static str,
            len: usize,
        ) -> Result<Self::SerializeTupleVariant, S::Error> {
            let f = self.found;
            Ok(Guard { s: self.s.serialize_tuple_variant(name, i, var, len)?, found: f })
        }
        #[inline]
        fn serialize_map(self, len: Option<usize>) -> Result<Self::SerializeMap, S::Error> {
            let f = self.found;
            Ok(Guard { s: self.s.serialize_map(len)?, found: f })
        }
        #[inline]
        fn serialize_struct(self, name: &'static str, len: usize) -> Result<Self::SerializeStruct, S::Error> {
            let f = self.found;
            Ok(Guard { s: self.s.serialize_struct(name, len)?, found: f })
        }
        #[inline]
        fn serialize_struct_variant(
            self,
            name: &'static str,
            i: u32,
            var: &'static str,
            len: usize,
        ) -> Result<Self::SerializeStructVariant, S::Error> {
            let f = self.found;
            Ok(Guard { s: self.s.serialize_struct_variant(name, i, var, len)?, found: f })
        }
        #[inline]
        fn collect_str<T: Display + ?Sized>(self, v: &T) -> Result<S::Ok, S::Error> {
            self.s.collect_str(v)
        }
        #[inline]
        fn is_human_readable(&self) -> bool {
            self.s.is_human_readable()
        }
    }

    macro_rules! seq_like {
        ($($tr:ident :: $m:ident),*) => {$(
            impl<S: ser::$tr> ser::$tr for Guard<'_, S> {
                type Ok = S::Ok;
                type Error = S::Error;
                #[inline]
                fn $m<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), S::Error> {
                    let v = self.val(v);
                    self.s.$m(&v)
                }
                #[inline]
                fn end(self) -> Result<S::Ok, S::Error> {
                    self.s.end()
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

    /// Keys pass unguarded, as [`super::first_non_finite`] reads them.
    impl<S: ser::SerializeMap> ser::SerializeMap for Guard<'_, S> {
        type Ok = S::Ok;
        type Error = S::Error;
        #[inline]
        fn serialize_key<T: Serialize + ?Sized>(&mut self, k: &T) -> Result<(), S::Error> {
            self.s.serialize_key(k)
        }
        #[inline]
        fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), S::Error> {
            let v = self.val(v);
            self.s.serialize_value(&v)
        }
        #[inline]
        fn serialize_entry<K: Serialize + ?Sized, V: Serialize + ?Sized>(&mut self, k: &K, v: &V) -> Result<(), S::Error> {
            let v = self.val(v);
            self.s.serialize_entry(k, &v)
        }
        #[inline]
        fn end(self) -> Result<S::Ok, S::Error> {
            self.s.end()
        }
    }

    macro_rules! struct_like {
        ($($tr:ident),*) => {$(
            impl<S: ser::$tr> ser::$tr for Guard<'_, S> {
                type Ok = S::Ok;
                type Error = S::Error;
                #[inline]
                fn serialize_field<T: Serialize + ?Sized>(&mut self, k: &'static str, v: &T) -> Result<(), S::Error> {
                    let v = self.val(v);
                    self.s.serialize_field(k, &v)
                }
                #[inline]
                fn skip_field(&mut self, k: &'static str) -> Result<(), S::Error> {
                    self.s.skip_field(k)
                }
                #[inline]
                fn end(self) -> Result<S::Ok, S::Error> {
                    self.s.end()
                }
            }
        )*};
    }
    struct_like!(SerializeStruct, SerializeStructVariant);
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
