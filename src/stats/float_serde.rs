//! Lossless serde for `f64` fields that may be infinite or NaN.
//!
//! JSON has no literal for `inf` or `NaN`: serde_json writes them as `null` and refuses to
//! read `null` back as an `f64`, yet a log-space accumulator legitimately holds `-inf`
//! (the running maximum of an empty accumulator, `ln 0` of a zero weight). In
//! human-readable formats a non-finite value is therefore written as one of the strings
//! `"inf"`, `"-inf"`, `"NaN"` and every finite value as a number (bit-exact with
//! serde_json's `float_roundtrip`); binary formats get the plain `f64`.
//!
//! Use with `#[serde(with = "float_serde")]` on an `f64` and
//! `#[serde(with = "float_serde::vec")]` on a `Vec<f64>`.

use std::fmt;

use serde::de::{self, Deserializer, Visitor};
use serde::ser::Serializer;
use serde::{Deserialize, Serialize};

const INF: &str = "inf";
const NEG_INF: &str = "-inf";
const NAN: &str = "NaN";

/// Serialize one `f64` (see the module doc).
pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_finite() || !s.is_human_readable() {
        s.serialize_f64(*x)
    } else if x.is_nan() {
        s.serialize_str(NAN)
    } else if *x > 0.0 {
        s.serialize_str(INF)
    } else {
        s.serialize_str(NEG_INF)
    }
}

struct F64Visitor;

impl Visitor<'_> for F64Visitor {
    type Value = f64;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a number or one of \"{INF}\", \"{NEG_INF}\", \"{NAN}\"")
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        match v {
            INF => Ok(f64::INFINITY),
            NEG_INF => Ok(f64::NEG_INFINITY),
            NAN => Ok(f64::NAN),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

/// Deserialize one `f64` written by [`serialize`].
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    if d.is_human_readable() {
        d.deserialize_any(F64Visitor)
    } else {
        d.deserialize_f64(F64Visitor)
    }
}

/// One `f64` with the module's representation, for use inside containers.
#[derive(Serialize, Deserialize)]
#[serde(transparent)]
struct Repr(#[serde(with = "crate::stats::float_serde")] f64);

/// The same for a `Vec<f64>`.
pub mod vec {
    use super::*;

    /// Serialize a `Vec<f64>` element by element (see the module doc).
    pub fn serialize<S: Serializer>(x: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(x.iter().map(|&v| Repr(v)))
    }

    /// Deserialize a `Vec<f64>` written by [`serialize`].
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Repr>::deserialize(d)?
            .into_iter()
            .map(|r| r.0)
            .collect())
    }
}
