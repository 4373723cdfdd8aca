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

#[derive(Default)]
struct Layout {
    open: Vec<Open>,
    /// An array element is next; `Some(first)` until it starts.
    pending: Option<bool>,
}

impl Layout {
    fn newline(&self, w: &mut (impl Write + ?Sized)) -> io::Result<()> {
        w.write_all(b"\n")?;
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
        if !first {
            w.write_all(b",")?;
        }
        self.newline(w)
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
}
