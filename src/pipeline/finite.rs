//! A serialisation pass that refuses non-finite numbers: JSON cannot hold NaN or ±∞
//! (serde_json writes `null`, and the line would not read back). [`check`] walks any
//! `Serialize` value as a serializer would and names the first field whose number is not
//! finite, so a type needs no hand-kept list of its float fields.

use serde::ser::{self, Serialize};

/// A number that is not finite, at `path` (the field names from the outside in, joined by `.`;
/// flattened parts add no name of their own).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NonFiniteAt {
    /// Where.
    pub path: String,
}

impl std::fmt::Display for NonFiniteAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} is not a finite number", self.path)
    }
}

impl std::error::Error for NonFiniteAt {}

impl ser::Error for NonFiniteAt {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        NonFiniteAt {
            path: msg.to_string(),
        }
    }
}

/// Ok when every number `value` serialises is finite; otherwise where the first one is not.
pub fn check<T: Serialize + ?Sized>(value: &T) -> Result<(), NonFiniteAt> {
    value.serialize(&mut Checker { path: Vec::new() })
}

/// The walk: the path of field names down to the value being serialised.
struct Checker {
    path: Vec<String>,
}

impl Checker {
    fn float(&self, x: f64) -> Result<(), NonFiniteAt> {
        if x.is_finite() {
            Ok(())
        } else {
            Err(NonFiniteAt {
                path: self.path.join("."),
            })
        }
    }

    fn field<T: Serialize + ?Sized>(&mut self, name: String, value: &T) -> Result<(), NonFiniteAt> {
        self.path.push(name);
        value.serialize(&mut *self)?;
        self.path.pop();
        Ok(())
    }
}

type Done = Result<(), NonFiniteAt>;

/// Serializer methods of values that hold no number: nothing to check.
macro_rules! ignore_scalars {
    ($($method:ident: $ty:ty),* $(,)?) => {
        $(fn $method(self, _: $ty) -> Done {
            Ok(())
        })*
    };
}

/// A compound whose elements carry no name: each is checked under the compound's path.
macro_rules! elements_in_place {
    ($compound:ident :: $method:ident) => {
        impl ser::$compound for &mut Checker {
            type Ok = ();
            type Error = NonFiniteAt;
            fn $method<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
                value.serialize(&mut **self)
            }
            fn end(self) -> Done {
                Ok(())
            }
        }
    };
}

/// A compound of named fields: each is checked under its name.
macro_rules! named_fields {
    ($compound:ident) => {
        impl ser::$compound for &mut Checker {
            type Ok = ();
            type Error = NonFiniteAt;
            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                key: &'static str,
                value: &T,
            ) -> Done {
                self.field(key.to_string(), value)
            }
            fn end(self) -> Done {
                Ok(())
            }
        }
    };
}

impl<'a> ser::Serializer for &'a mut Checker {
    type Ok = ();
    type Error = NonFiniteAt;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = Self;
    type SerializeMap = MapChecker<'a>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Self;

    fn serialize_f64(self, v: f64) -> Done {
        self.float(v)
    }
    fn serialize_f32(self, v: f32) -> Done {
        self.float(f64::from(v))
    }
    ignore_scalars! {
        serialize_bool: bool, serialize_i8: i8, serialize_i16: i16, serialize_i32: i32,
        serialize_i64: i64, serialize_u8: u8, serialize_u16: u16, serialize_u32: u32,
        serialize_u64: u64, serialize_char: char, serialize_str: &str, serialize_bytes: &[u8],
    }
    fn serialize_none(self) -> Done {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Done {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Done {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Done {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Done {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(self, _: &'static str, v: &T) -> Done {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        value: &T,
    ) -> Done {
        self.field(variant.to_string(), value)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self, NonFiniteAt> {
        Ok(self)
    }
    fn serialize_tuple(self, _: usize) -> Result<Self, NonFiniteAt> {
        Ok(self)
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self, NonFiniteAt> {
        Ok(self)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self, NonFiniteAt> {
        Ok(self)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<MapChecker<'a>, NonFiniteAt> {
        Ok(MapChecker {
            checker: self,
            key: String::new(),
        })
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, NonFiniteAt> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self, NonFiniteAt> {
        Ok(self)
    }
}

elements_in_place!(SerializeSeq::serialize_element);
elements_in_place!(SerializeTuple::serialize_element);
elements_in_place!(SerializeTupleStruct::serialize_field);
elements_in_place!(SerializeTupleVariant::serialize_field);

named_fields!(SerializeStruct);
named_fields!(SerializeStructVariant);

/// A map (a flattened struct serialises as one): its keys name the values.
struct MapChecker<'a> {
    checker: &'a mut Checker,
    key: String,
}

impl ser::SerializeMap for MapChecker<'_> {
    type Ok = ();
    type Error = NonFiniteAt;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Done {
        self.key = match serde_json::to_value(key) {
            Ok(serde_json::Value::String(s)) => s,
            Ok(other) => other.to_string(),
            Err(e) => e.to_string(),
        };
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        let key = std::mem::take(&mut self.key);
        self.checker.field(key, value)
    }
    fn end(self) -> Done {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Inner {
        b: Option<f64>,
    }

    #[derive(serde::Serialize)]
    struct Outer {
        a: f64,
        #[serde(flatten)]
        inner: Inner,
        list: Vec<f64>,
    }

    #[test]
    fn names_the_non_finite_field_through_flatten() {
        let ok = Outer {
            a: 1.0,
            inner: Inner { b: Some(2.0) },
            list: vec![3.0],
        };
        assert_eq!(check(&ok), Ok(()));
        let bad = Outer {
            inner: Inner { b: Some(f64::NAN) },
            ..ok
        };
        assert_eq!(check(&bad).unwrap_err().path, "b");
        let bad = Outer {
            a: 1.0,
            inner: Inner { b: None },
            list: vec![1.0, f64::INFINITY],
        };
        assert_eq!(check(&bad).unwrap_err().path, "list");
    }
}
