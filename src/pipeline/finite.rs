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
    fn serialize_bool(self, _: bool) -> Done {
        Ok(())
    }
    fn serialize_i8(self, _: i8) -> Done {
        Ok(())
    }
    fn serialize_i16(self, _: i16) -> Done {
        Ok(())
    }
    fn serialize_i32(self, _: i32) -> Done {
        Ok(())
    }
    fn serialize_i64(self, _: i64) -> Done {
        Ok(())
    }
    fn serialize_u8(self, _: u8) -> Done {
        Ok(())
    }
    fn serialize_u16(self, _: u16) -> Done {
        Ok(())
    }
    fn serialize_u32(self, _: u32) -> Done {
        Ok(())
    }
    fn serialize_u64(self, _: u64) -> Done {
        Ok(())
    }
    fn serialize_char(self, _: char) -> Done {
        Ok(())
    }
    fn serialize_str(self, _: &str) -> Done {
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Done {
        Ok(())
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

impl ser::SerializeSeq for &mut Checker {
    type Ok = ();
    type Error = NonFiniteAt;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        Ok(())
    }
}

impl ser::SerializeTuple for &mut Checker {
    type Ok = ();
    type Error = NonFiniteAt;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        Ok(())
    }
}

impl ser::SerializeTupleStruct for &mut Checker {
    type Ok = ();
    type Error = NonFiniteAt;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        Ok(())
    }
}

impl ser::SerializeTupleVariant for &mut Checker {
    type Ok = ();
    type Error = NonFiniteAt;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Done {
        value.serialize(&mut **self)
    }
    fn end(self) -> Done {
        Ok(())
    }
}

impl ser::SerializeStruct for &mut Checker {
    type Ok = ();
    type Error = NonFiniteAt;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Done {
        self.field(key.to_string(), value)
    }
    fn end(self) -> Done {
        Ok(())
    }
}

impl ser::SerializeStructVariant for &mut Checker {
    type Ok = ();
    type Error = NonFiniteAt;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Done {
        self.field(key.to_string(), value)
    }
    fn end(self) -> Done {
        Ok(())
    }
}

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
