//! The common piece of the scenario's hand-written deserializers ([`super::Dist`] and
//! [`super::features::Spec`]): a value read whatever its TOML shape ([`Raw`]) inside a seed that
//! checks it ([`Checked`]), so that a refusal is raised while serde reads that sub-key and its
//! path ends there (`sweep.speed_kmh.min`, `features.roll1.band_hz`).

use std::fmt;

use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

/// A TOML value's shape, keeping what the checks read (a table's contents are not needed).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Raw {
    Number(f64),
    Str(String),
    Bool,
    List(Vec<Raw>),
    Table,
}

impl Raw {
    pub(crate) fn as_number(&self) -> Option<f64> {
        match self {
            Raw::Number(x) => Some(*x),
            _ => None,
        }
    }

    pub(crate) fn as_str(&self) -> Option<&str> {
        match self {
            Raw::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The elements of a list of exactly `n` values each `f` accepts.
    pub(crate) fn list_of<T>(&self, n: usize, f: impl Fn(&Raw) -> Option<T>) -> Option<Vec<T>> {
        match self {
            Raw::List(v) if v.len() == n => v.iter().map(f).collect(),
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for Raw {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Any;
        impl<'de> Visitor<'de> for Any {
            type Value = Raw;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a TOML value")
            }
            fn visit_bool<E>(self, _: bool) -> Result<Raw, E> {
                Ok(Raw::Bool)
            }
            fn visit_i64<E>(self, x: i64) -> Result<Raw, E> {
                Ok(Raw::Number(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<Raw, E> {
                Ok(Raw::Number(x as f64))
            }
            fn visit_f64<E>(self, x: f64) -> Result<Raw, E> {
                Ok(Raw::Number(x))
            }
            fn visit_str<E>(self, s: &str) -> Result<Raw, E> {
                Ok(Raw::Str(s.to_string()))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Raw, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element()? {
                    out.push(x);
                }
                Ok(Raw::List(out))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Raw, A::Error> {
                while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
                Ok(Raw::Table)
            }
        }
        d.deserialize_any(Any)
    }
}

/// A seed that reads a [`Raw`] and hands it to its check; the check's refusal becomes the error
/// of the value being read.
pub(crate) struct Checked<F>(pub F);

impl<'de, T, F: FnOnce(Raw) -> Result<T, String>> DeserializeSeed<'de> for Checked<F> {
    type Value = T;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<T, D::Error> {
        let raw = Raw::deserialize(d)?;
        (self.0)(raw).map_err(de::Error::custom)
    }
}
