//! A JSON Schema validator for exactly the schemas a Foxglove `jsonschema` channel may carry
//! ([`super::foxglove_views::foxglove_accepts`]: objects of single-typed properties and arrays),
//! as schemars writes them (draft 2020-12). It replaced the `jsonschema` crate, whose 23
//! packages were ~144 s of CPU in every clean CI build on the 2-core machine for the few
//! keywords below.
//!
//! - Assertions: `type` (one string; `integer` is a number with no fractional part, as the
//!   draft says), `properties` (each present key validated), `required`, `items` (one schema
//!   for every element), `minItems`, `maxItems`, `minimum`, `maximum`, and `format` where
//!   schemars writes one of the Rust number types (`uint*`/`int*` an integer, `double`/`float`
//!   a number; the draft makes `format` an annotation, so this is stricter than the draft).
//! - Annotations, read and ignored: `$schema`, `title`, `description`.
//! - Any other keyword, anywhere in the schema (checked before any message, in every
//!   subschema whether or not a message reaches it), is an error, not silently passed: a schema
//!   that grows `$ref`, `anyOf`, `enum` or `additionalProperties` fails here until the
//!   validator learns it. So is a known keyword with a value of the wrong type (`"required":
//!   "k"`, `"minimum": "0"`).

use serde_json::Value;

/// The JSON Schema types.
const TYPES: [&str; 7] = [
    "object", "array", "string", "boolean", "null", "number", "integer",
];

/// A schema checked once ([`check_schema`]), then used for any number of messages.
pub(crate) struct Validator<'s> {
    schema: &'s Value,
}

impl<'s> Validator<'s> {
    /// The validator of `schema`; `Err` when it is not one this module knows throughout.
    pub(crate) fn new(schema: &'s Value) -> Result<Validator<'s>, String> {
        check_schema(schema, "#")?;
        Ok(Validator { schema })
    }

    /// `Ok` when `value` is valid; else the first error, with the JSON path of the value (from
    /// `at`) and the keyword it breaks.
    pub(crate) fn validate(&self, value: &Value, at: &str) -> Result<(), String> {
        instance(self.schema, value, at)
    }
}

/// [`Validator::new`] and [`Validator::validate`] at once, for one message.
pub(crate) fn validate(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
    Validator::new(schema)?.validate(value, at)
}

/// `Ok` when every subschema of `schema` (under `properties` and `items`, whether or not a
/// message reaches it) uses only the keywords of the module docs, each with a value of its
/// type: a keyword with a value of the wrong type is an error, not a keyword left out.
fn check_schema(schema: &Value, at: &str) -> Result<(), String> {
    let s = schema
        .as_object()
        .ok_or(format!("{at}: the schema is not an object: {schema}"))?;
    for (k, v) in s {
        let ok = match k.as_str() {
            "$schema" | "title" | "description" | "format" => v.is_string(),
            "type" => v.as_str().is_some_and(|t| TYPES.contains(&t)),
            "minimum" | "maximum" => v.is_number(),
            "minItems" | "maxItems" => non_negative_integer(v).is_some(),
            "required" => v.as_array().is_some_and(|r| r.iter().all(Value::is_string)),
            "properties" => {
                let props = v.as_object().ok_or(format!("{at}: `properties` {v}"))?;
                for (name, p) in props {
                    check_schema(p, &format!("{at}/properties/{name}"))?;
                }
                true
            }
            "items" => {
                check_schema(v, &format!("{at}/items"))?;
                true
            }
            _ => return Err(format!("{at}: unsupported schema keyword `{k}`")),
        };
        if !ok {
            return Err(format!("{at}: `{k}` has a value of the wrong type: {v}"));
        }
    }
    Ok(())
}

/// A non-negative integer as the draft takes one (2.0 is one).
fn non_negative_integer(v: &Value) -> Option<u64> {
    let x = v.as_f64()?;
    (is_integer(v) && x >= 0.0).then_some(x as u64)
}

/// [`validate`] on a schema [`check_schema`] accepted.
fn instance(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
    let s = schema.as_object().expect("checked");
    if let Some(t) = s.get("type").and_then(Value::as_str) {
        if !has_type(value, t)? {
            return Err(format!("{at}: {value} is not of type {t}"));
        }
    }
    if let Some(f) = s.get("format").and_then(Value::as_str) {
        check_format(value, f, at)?;
    }
    if let Some(x) = value.as_f64() {
        if let Some(m) = s.get("minimum").and_then(Value::as_f64) {
            if x < m {
                return Err(format!("{at}: {x} is below the minimum {m}"));
            }
        }
        if let Some(m) = s.get("maximum").and_then(Value::as_f64) {
            if x > m {
                return Err(format!("{at}: {x} is above the maximum {m}"));
            }
        }
    }
    if let Some(obj) = value.as_object() {
        let required = s.get("required").and_then(Value::as_array);
        for r in required.into_iter().flatten().filter_map(Value::as_str) {
            if !obj.contains_key(r) {
                return Err(format!("{at}: the required property `{r}` is missing"));
            }
        }
        if let Some(props) = s.get("properties").and_then(Value::as_object) {
            for (k, v) in obj {
                if let Some(p) = props.get(k) {
                    instance(p, v, &format!("{at}.{k}"))?;
                }
            }
        }
    }
    if let Some(arr) = value.as_array() {
        let len = arr.len() as u64;
        if let Some(n) = s.get("minItems").and_then(non_negative_integer) {
            if len < n {
                return Err(format!("{at}: {len} items, fewer than minItems {n}"));
            }
        }
        if let Some(n) = s.get("maxItems").and_then(non_negative_integer) {
            if len > n {
                return Err(format!("{at}: {len} items, more than maxItems {n}"));
            }
        }
        if let Some(items) = s.get("items") {
            for (i, v) in arr.iter().enumerate() {
                instance(items, v, &format!("{at}[{i}]"))?;
            }
        }
    }
    Ok(())
}

/// Whether `v` is of the JSON Schema type `t` (one of [`TYPES`]).
fn has_type(v: &Value, t: &str) -> Result<bool, String> {
    Ok(match t {
        "object" => v.is_object(),
        "array" => v.is_array(),
        "string" => v.is_string(),
        "boolean" => v.is_boolean(),
        "null" => v.is_null(),
        "number" => v.is_number(),
        "integer" => is_integer(v),
        other => return Err(format!("unknown type `{other}`")),
    })
}

/// A number with no fractional part (the draft's `integer`: 1.0 is one).
fn is_integer(v: &Value) -> bool {
    v.is_i64()
        || v.is_u64()
        || v.as_f64()
            .is_some_and(|x| x.is_finite() && x.fract() == 0.0)
}

/// schemars' Rust number formats, checked on a number (module docs); other formats, or a
/// format on a value that is no number, are left to `type`.
fn check_format(v: &Value, f: &str, at: &str) -> Result<(), String> {
    let Some(x) = v.as_f64() else {
        return Ok(());
    };
    let ok = if f.starts_with("uint") {
        is_integer(v) && x >= 0.0
    } else if f.starts_with("int") {
        is_integer(v)
    } else {
        // "double", "float" and any other format: a number, as `type` already checks.
        true
    };
    if ok {
        Ok(())
    } else {
        Err(format!("{at}: {v} is not of format {f}"))
    }
}

#[test]
fn the_validator_accepts_what_the_schema_allows_and_names_what_it_does_not() {
    let schema = serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "T", "description": "d", "type": "object",
        "required": ["k", "x", "v"],
        "properties": {
            "k": {"type": "integer", "format": "uint", "minimum": 0},
            "x": {"type": "number", "format": "double"},
            "ok": {"type": "boolean"},
            "name": {"type": "string"},
            "v": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
            "rows": {"type": "array", "items": {"type": "object", "required": ["i"],
                "properties": {"i": {"type": "integer", "format": "int32"}}}}
        }
    });
    let good = serde_json::json!({"k": 3, "x": -1.5, "ok": true, "name": "a",
        "v": [1.0, 2], "rows": [{"i": -4}, {"i": 2.0}]});
    assert_eq!(validate(&schema, &good, "m"), Ok(()));
    // Each breach is caught and named (the path and the keyword).
    let bad = |patch: Value, needle: &str| {
        let mut v = good.clone();
        for (k, x) in patch.as_object().expect("patch") {
            if x.is_null() {
                v.as_object_mut().expect("object").remove(k);
            } else {
                v[k] = x.clone();
            }
        }
        let e = validate(&schema, &v, "m").expect_err(needle);
        assert!(e.contains(needle), "{e} does not say {needle}");
    };
    bad(
        serde_json::json!({"k": -1}),
        "m.k: -1 is not of format uint",
    );
    bad(serde_json::json!({"k": 1.5}), "not of type integer");
    bad(serde_json::json!({"x": "1"}), "not of type number");
    bad(serde_json::json!({"ok": 1}), "not of type boolean");
    bad(serde_json::json!({"name": 2}), "not of type string");
    bad(serde_json::json!({"x": null}), "required property `x`");
    bad(serde_json::json!({"v": [1.0]}), "fewer than minItems 2");
    bad(
        serde_json::json!({"v": [1.0, 2.0, 3.0]}),
        "more than maxItems 2",
    );
    bad(serde_json::json!({"v": [1.0, true]}), "m.v[1]");
    bad(
        serde_json::json!({"rows": [{"i": 1}, {}]}),
        "m.rows[1]: the required property `i`",
    );
    bad(serde_json::json!({"rows": [{"i": 0.5}]}), "m.rows[0].i");
    assert!(validate(&schema, &serde_json::json!([1]), "m")
        .expect_err("an array")
        .contains("not of type object"));
    let below = serde_json::json!({"type": "number", "minimum": 0.5, "maximum": 2});
    assert!(validate(&below, &serde_json::json!(0.25), "x").is_err());
    assert!(validate(&below, &serde_json::json!(2.5), "x").is_err());
    assert_eq!(validate(&below, &serde_json::json!(2), "x"), Ok(()));
    // The Rust number formats schemars writes, on a schema without `type` or `minimum`.
    for (format, v, ok) in [
        ("uint", -1.0, false),
        ("uint64", 1.5, false),
        ("uint", 2.0, true),
        ("int32", 0.5, false),
        ("int64", -3.0, true),
        ("double", 0.5, true),
    ] {
        let r = validate(
            &serde_json::json!({ "format": format }),
            &serde_json::json!(v),
            "f",
        );
        assert_eq!(r.is_ok(), ok, "{format} {v}: {r:?}");
        if let Err(e) = r {
            assert!(e.contains(&format!("is not of format {format}")), "{e}");
        }
    }
    // minItems as the draft allows it (2.0 is an integer).
    let pair = serde_json::json!({"type": "array", "minItems": 2.0, "maxItems": 2.0});
    assert!(validate(&pair, &serde_json::json!([1]), "p").is_err());
    assert_eq!(validate(&pair, &serde_json::json!([1, 2]), "p"), Ok(()));
    // A known keyword with a value of the wrong type is an error, not a keyword left out.
    for wrong in [
        serde_json::json!({"type": "object", "required": "k"}),
        serde_json::json!({"type": "number", "minimum": "0"}),
        serde_json::json!({"format": 5}),
        serde_json::json!({"type": "array", "minItems": -1}),
        serde_json::json!({"type": "array", "maxItems": 1.5}),
        serde_json::json!({"type": "integr"}),
        serde_json::json!({"properties": []}),
    ] {
        let e = validate(&wrong, &serde_json::json!({}), "w").expect_err("a wrong schema");
        assert!(
            e.contains("wrong type") || e.contains("`properties`"),
            "{wrong}: {e}"
        );
    }
    // An unknown keyword where no message reaches (the items of an empty array, an absent
    // property) is refused all the same.
    let unreached = serde_json::json!({"type": "object", "properties": {
        "list": {"type": "array", "items": {"type": "object", "enum": [1]}},
        "absent": {"type": "number", "exclusiveMinimum": 0}}});
    let e = validate(&unreached, &serde_json::json!({"list": []}), "u").expect_err("unknown");
    assert!(e.contains("unsupported schema keyword"), "{e}");
    // A keyword it does not know is an error, not a pass.
    for unknown in [
        serde_json::json!({"type": "object", "additionalProperties": false}),
        serde_json::json!({"$ref": "#/$defs/X"}),
        serde_json::json!({"anyOf": [{"type": "number"}, {"type": "null"}]}),
        serde_json::json!({"type": ["number", "null"]}),
    ] {
        assert!(
            validate(&unknown, &serde_json::json!({}), "u").is_err(),
            "{unknown}"
        );
    }
}
