//! A serializer that passes everything to another but refuses a
//! non-finite number (setting `found`), for [`super::to_writer_finite`].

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
