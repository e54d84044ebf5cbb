//! JSON that keeps NaN and ±∞: a finite `f64` is written as a JSON number, a non-finite one as
//! the string `"NaN"`, `"inf"` or `"-inf"` (JSON has no such numbers; `serde_json` would
//! write `null` and refuse to read it back as a number). Reading accepts both forms, so
//! checkpoints and reports round-trip every value bit for bit (NaN as the canonical quiet NaN).
//!
//! Use on fields: `#[serde(with = "ilc_core::nonfinite::vec")]` for `Vec<f64>`,
//! `#[serde(with = "ilc_core::nonfinite::map")]` for `BTreeMap<String, f64>`,
//! `#[serde(with = "ilc_core::nonfinite::scalar")]` for one `f64`.

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;

/// One `f64` in the encoding of the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Float(pub f64);

impl Serialize for Float {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_finite() {
            s.serialize_f64(v)
        } else if v.is_nan() {
            s.serialize_str("NaN")
        } else if v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

struct FloatVisitor;

impl Visitor<'_> for FloatVisitor {
    type Value = Float;
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(r#"a number, or "NaN", "inf" or "-inf""#)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Float, E> {
        Ok(Float(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Float, E> {
        Ok(Float(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Float, E> {
        Ok(Float(v as f64))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Float, E> {
        match v {
            "NaN" => Ok(Float(f64::NAN)),
            "inf" => Ok(Float(f64::INFINITY)),
            "-inf" => Ok(Float(f64::NEG_INFINITY)),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

impl<'de> Deserialize<'de> for Float {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(FloatVisitor)
    }
}

/// `f64` fields.
pub mod scalar {
    use super::*;

    /// Writes the value as [`Float`].
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        Float(*v).serialize(s)
    }

    /// Reads a number or a non-finite string.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Float::deserialize(d)?.0)
    }
}

/// `Vec<f64>` fields.
pub mod vec {
    use super::*;

    /// Writes each value as [`Float`].
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|x| Float(*x)))
    }

    /// Reads numbers and the non-finite strings.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Float>::deserialize(d)?.into_iter().map(|f| f.0).collect())
    }
}

/// `BTreeMap<String, f64>` fields.
pub mod map {
    use super::*;

    /// Writes each value as [`Float`].
    pub fn serialize<S: Serializer>(m: &BTreeMap<String, f64>, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(m.iter().map(|(k, v)| (k, Float(*v))))
    }

    /// Reads numbers and the non-finite strings.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
        Ok(BTreeMap::<String, Float>::deserialize(d)?
            .into_iter()
            .map(|(k, f)| (k, f.0))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct T {
        #[serde(with = "vec")]
        v: Vec<f64>,
        #[serde(with = "map")]
        m: BTreeMap<String, f64>,
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct One {
        #[serde(with = "scalar")]
        x: f64,
    }

    #[test]
    fn one_value_round_trips_bit_for_bit() {
        for x in [1.25, -0.0, 5e-324, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let json = serde_json::to_string(&One { x }).unwrap();
            let back: One = serde_json::from_str(&json).unwrap();
            assert_eq!(
                back.x.to_bits(),
                if x.is_nan() { f64::NAN.to_bits() } else { x.to_bits() },
                "{json}"
            );
        }
        assert_eq!(
            serde_json::to_string(&One { x: f64::INFINITY }).unwrap(),
            r#"{"x":"inf"}"#
        );
    }

    #[test]
    fn every_value_round_trips_bit_for_bit() {
        let values = vec![
            0.0,
            -0.0,
            1.0 / 3.0,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let t = T {
            m: values.iter().enumerate().map(|(i, v)| (i.to_string(), *v)).collect(),
            v: values.clone(),
        };
        let json = serde_json::to_string(&t).unwrap();
        assert!(json.contains(r#""NaN""#) && json.contains(r#""-inf""#), "{json}");
        let back: T = serde_json::from_str(&json).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.v), bits(&values));
        assert_eq!(
            bits(&back.m.values().copied().collect::<Vec<_>>()),
            bits(&t.m.values().copied().collect::<Vec<_>>())
        );
        // Plain JSON numbers (integers too) read as before.
        let old: T = serde_json::from_str(r#"{"v":[1,2.5,-3],"m":{"a":7}}"#).unwrap();
        assert_eq!(old.v, vec![1.0, 2.5, -3.0]);
        let bad = serde_json::from_str::<T>(r#"{"v":["nan"],"m":{}}"#).unwrap_err();
        assert!(bad.to_string().contains("NaN"), "{bad}");
    }
}
