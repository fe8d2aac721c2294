//! Every JSON document a command writes, typed: a serde struct with a
//! `schema_version`, written with [`crate::write_json`] and read back with
//! [`read`] / [`from_json`], which refuse another version by name instead
//! of misreading it. serde_json writes a NaN as `null`; where an `f64` is
//! wanted, `null` reads back as NaN.
//!
//! ```
//! use flexjoint_report::document::{self, Document, DocumentError};
//! #[derive(serde::Serialize, serde::Deserialize)]
//! struct Tally { schema_version: u32, count: u64 }
//! impl Document for Tally {
//!     const WHAT: &'static str = "tally.json";
//!     const SCHEMA_VERSION: u32 = 2;
//!     fn schema_version(&self) -> u32 { self.schema_version }
//! }
//! let t: Tally = document::from_json(br#"{"schema_version": 2, "count": 7}"#).unwrap();
//! assert_eq!(t.count, 7);
//! let old = document::from_json::<Tally>(br#"{"schema_version": 1, "count": 7}"#);
//! assert_eq!(
//!     old.err().unwrap().to_string(),
//!     "tally.json: schema_version 1, this reader knows 2"
//! );
//! ```

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize};

/// A JSON document of a known kind and version.
pub trait Document: Serialize + DeserializeOwned {
    /// What it is, as errors name it: `bench sweep's sweep.json`.
    const WHAT: &'static str;
    /// The version this build writes and reads.
    const SCHEMA_VERSION: u32;
    /// The version a value holds (what was written).
    fn schema_version(&self) -> u32;
}

/// Implements [`Document`] for a struct with a `schema_version: u32` field:
/// `document!(Sweep, "bench sweep's sweep.json", 1);`.
#[macro_export]
macro_rules! document {
    ($ty:ty, $what:expr, $version:expr) => {
        impl $crate::Document for $ty {
            const WHAT: &'static str = $what;
            const SCHEMA_VERSION: u32 = $version;

            fn schema_version(&self) -> u32 {
                self.schema_version
            }
        }
    };
}

/// A document that could not be read as the kind it was read as.
#[derive(Debug, thiserror::Error)]
pub enum DocumentError {
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Not JSON at all.
    #[error("{what}: not JSON: {source}")]
    NotJson {
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
    /// No `schema_version` key: not a document of this kind.
    #[error("{what}: no schema_version key (not such a document)")]
    NoVersion { what: &'static str },
    /// Written by an older or newer version of the writer.
    #[error("{what}: schema_version {found}, this reader knows {knows}")]
    Version {
        what: &'static str,
        found: u64,
        knows: u32,
    },
    /// The right version, with fields that do not fit.
    #[error("{what}: {source}")]
    Fields {
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
    /// In a file: the error names it.
    #[error("{}: {source}", path.display())]
    In {
        path: PathBuf,
        #[source]
        source: Box<DocumentError>,
    },
}

/// Reads a document of kind `D` from JSON text.
pub fn from_json<D: Document>(text: &[u8]) -> Result<D, DocumentError> {
    let value: serde_json::Value =
        serde_json::from_slice(text).map_err(|source| DocumentError::NotJson {
            what: D::WHAT,
            source,
        })?;
    let found = value
        .get("schema_version")
        .and_then(serde_json::Value::as_u64)
        .ok_or(DocumentError::NoVersion { what: D::WHAT })?;
    if found != u64::from(D::SCHEMA_VERSION) {
        return Err(DocumentError::Version {
            what: D::WHAT,
            found,
            knows: D::SCHEMA_VERSION,
        });
    }
    D::deserialize(nan::NullAsNan(&value)).map_err(|source| DocumentError::Fields {
        what: D::WHAT,
        source,
    })
}

/// Reads the document of kind `D` in `path`; the error names the file.
pub fn read<D: Document>(path: &Path) -> Result<D, DocumentError> {
    let text = std::fs::read(path).map_err(|source| DocumentError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    from_json(&text).map_err(|e| DocumentError::In {
        path: path.to_path_buf(),
        source: Box::new(e),
    })
}

/// A `serde_json::Value` read with `null` as NaN wherever an `f64` is wanted.
mod nan {
    use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
    use serde_json::{Error, Value};

    pub struct NullAsNan<'a>(pub &'a Value);

    impl<'de> de::Deserializer<'de> for NullAsNan<'_> {
        type Error = Error;

        fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
            match self.0 {
                Value::Array(items) => visitor.visit_seq(Items(items.iter())),
                Value::Object(map) => visitor.visit_map(Entries {
                    iter: map.iter(),
                    value: None,
                }),
                other => other.clone().deserialize_any(visitor),
            }
        }

        fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
            match self.0 {
                Value::Null => visitor.visit_f64(f64::NAN),
                _ => self.deserialize_any(visitor),
            }
        }

        fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
            self.deserialize_f64(visitor)
        }

        fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
            match self.0 {
                Value::Null => visitor.visit_none(),
                _ => visitor.visit_some(self),
            }
        }

        fn deserialize_newtype_struct<V: Visitor<'de>>(
            self,
            _name: &'static str,
            visitor: V,
        ) -> Result<V::Value, Error> {
            visitor.visit_newtype_struct(self)
        }

        fn deserialize_enum<V: Visitor<'de>>(
            self,
            name: &'static str,
            variants: &'static [&'static str],
            visitor: V,
        ) -> Result<V::Value, Error> {
            self.0.clone().deserialize_enum(name, variants, visitor)
        }

        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf
            unit unit_struct seq tuple tuple_struct map struct identifier ignored_any
        }
    }

    struct Items<'a>(std::slice::Iter<'a, Value>);

    impl<'de> SeqAccess<'de> for Items<'_> {
        type Error = Error;

        fn next_element_seed<T: DeserializeSeed<'de>>(
            &mut self,
            seed: T,
        ) -> Result<Option<T::Value>, Error> {
            self.0
                .next()
                .map(|v| seed.deserialize(NullAsNan(v)))
                .transpose()
        }

        fn size_hint(&self) -> Option<usize> {
            Some(self.0.len())
        }
    }

    struct Entries<'a> {
        iter: serde_json::map::Iter<'a>,
        value: Option<&'a Value>,
    }

    impl<'de> MapAccess<'de> for Entries<'_> {
        type Error = Error;

        fn next_key_seed<K: DeserializeSeed<'de>>(
            &mut self,
            seed: K,
        ) -> Result<Option<K::Value>, Error> {
            let Some((key, value)) = self.iter.next() else {
                return Ok(None);
            };
            self.value = Some(value);
            seed.deserialize(Value::String(key.clone())).map(Some)
        }

        fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Error> {
            let value = self
                .value
                .take()
                .ok_or_else(|| de::Error::custom("a value without its key"))?;
            seed.deserialize(NullAsNan(value))
        }
    }
}

/// An `Option` whose key must be there (`null` for none): serde would
/// otherwise take a missing key for `None`. For
/// `#[serde(deserialize_with = "required")]` on a document's fields.
pub fn required<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<T>, D::Error> {
    Option::<T>::deserialize(d)
}

#[cfg(test)]
mod tests {
    /// What a document writes it reads back to the bit: 0.39072847682119205
    /// (a ratio in a vs-cyclictest.json) read back one ulp off before
    /// serde_json's float_roundtrip was turned on.
    #[test]
    fn an_f64_reads_back_to_the_bit() {
        for x in [
            0.390_728_476_821_192_05_f64,
            1.0 / 3.0,
            2.0_f64.sqrt() * 1e-7,
            0.1 + 0.2,
        ] {
            let text = serde_json::to_string(&x).unwrap();
            let back: f64 = serde_json::from_str(&text).unwrap();
            assert_eq!(
                back.to_bits(),
                x.to_bits(),
                "{x} as {text} read back as {back}"
            );
        }
    }
}
