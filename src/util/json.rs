//! Reading the project's JSON files (policies, run.json): a key given twice is an
//! error, and every error names the path of its field (`actor.params[7]`).

use crate::util::excerpt::{message, quoted};
use serde::de::{self, DeserializeOwned, Deserializer, MapAccess, SeqAccess, Visitor};
use std::collections::HashSet;
use std::fmt;

/// Why a JSON document is not the value expected, and where.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{message}", match field.as_str() { "" | "." | "?" => String::new(), f => format!("at {f}: ") })]
pub struct JsonError {
    /// The path of the field, `.` for the document itself (`?` where unknown);
    /// control characters escaped, cut when long.
    pub field: String,
    /// serde's message, control characters escaped, cut when long.
    pub message: String,
}

fn located<E: fmt::Display>(e: serde_path_to_error::Error<E>) -> JsonError {
    JsonError {
        field: message(&e.path().to_string()),
        message: message(&e.inner().to_string()),
    }
}

/// Parses a whole document as `T`: no duplicate key anywhere, nothing after it.
pub fn from_slice<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, JsonError> {
    parse::<Unique>(bytes)?;
    parse(bytes)
}

/// `T` from an already parsed value, naming the field of an error.
pub fn from_value<T: DeserializeOwned>(value: serde_json::Value) -> Result<T, JsonError> {
    serde_path_to_error::deserialize(value).map_err(located)
}

fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, JsonError> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value = serde_path_to_error::deserialize(&mut de).map_err(located)?;
    de.end().map_err(|e| JsonError {
        field: ".".into(),
        message: message(&e.to_string()),
    })?;
    Ok(value)
}

/// Any JSON value whose objects have no key twice (serde_json keeps the last).
struct Unique;

impl<'de> de::Deserialize<'de> for Unique {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Unique, D::Error> {
        d.deserialize_any(UniqueVisitor)
    }
}

struct UniqueVisitor;

impl<'de> Visitor<'de> for UniqueVisitor {
    type Value = Unique;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E>(self, _: bool) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_i64<E>(self, _: i64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_u64<E>(self, _: u64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_f64<E>(self, _: f64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_str<E>(self, _: &str) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_unit<E>(self) -> Result<Unique, E> {
        Ok(Unique)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Unique, A::Error> {
        while seq.next_element::<Unique>()?.is_some() {}
        Ok(Unique)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Unique, A::Error> {
        let mut seen = HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            if seen.contains(&key) {
                return Err(de::Error::custom(format!("duplicate key {}", quoted(&key))));
            }
            map.next_value::<Unique>()?;
            seen.insert(key);
        }
        Ok(Unique)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    struct Outer {
        inner: Vec<Inner>,
        #[serde(default)]
        map: std::collections::BTreeMap<String, f64>,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    struct Inner {
        x: f64,
    }

    #[test]
    fn errors_name_the_field() {
        let ok: Outer = from_slice(br#"{"inner":[{"x":1}]}"#).unwrap();
        assert_eq!(ok.inner, [Inner { x: 1.0 }]);
        let e = from_slice::<Outer>(br#"{"inner":[{"x":1},{"x":null}]}"#).unwrap_err();
        assert_eq!(e.field, "inner[1].x");
        assert!(
            e.to_string()
                .starts_with("at inner[1].x: invalid type: null, expected f64"),
            "{e}"
        );
        let e = from_slice::<Outer>(b"3").unwrap_err();
        assert!(!e.to_string().starts_with("at "), "{e}");
        let e = from_slice::<Outer>(br#"{"inner":[]} x"#).unwrap_err();
        assert!(e.message.contains("trailing characters"), "{e}");
        let value = serde_json::json!({"inner": [{"x": "1"}]});
        assert_eq!(from_value::<Outer>(value).unwrap_err().field, "inner[0].x");
    }

    #[test]
    fn a_key_given_twice_is_an_error_at_any_depth() {
        for (text, field) in [
            (r#"{"inner":[],"inner":[]}"#, "."),
            (r#"{"inner":[{"x":1,"x":2}]}"#, "inner[0]"),
            (r#"{"inner":[],"map":{"a":1,"b":2,"a":3}}"#, "map"),
        ] {
            let e = from_slice::<Outer>(text.as_bytes()).unwrap_err();
            assert!(e.message.starts_with("duplicate key \""), "{text}: {e}");
            assert_eq!(e.field, field, "{text}: {e}");
        }
        let e =
            from_slice::<serde_json::Value>(b"{\"\\u001b[2J\":1,\"\\u001b[2J\":2}").unwrap_err();
        assert!(!e.to_string().contains('\u{1b}'), "{e}");
    }
}
