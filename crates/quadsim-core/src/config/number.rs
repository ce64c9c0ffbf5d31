//! Optional numbers that a file or a `-p key:=value` override may write as integers (`mass: 1`,
//! `rate_hz.pose:=100`): serde's `f64` accepts only floats from a parsed override, and an
//! optional key has no default to coerce against, so these keys read through [`lenient`].

use serde::{Deserialize, Deserializer};

#[derive(Deserialize)]
#[serde(untagged)]
enum Number {
    Float(f64),
    Int(i64),
    Uint(u64),
}

impl Number {
    fn get(self) -> f64 {
        match self {
            Number::Float(x) => x,
            Number::Int(i) => i as f64,
            Number::Uint(u) => u as f64,
        }
    }
}

/// What [`lenient`] reads: a number, or a fixed-size list of numbers.
pub trait Lenient: Sized {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

impl Lenient for f64 {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Number::deserialize(d).map(Number::get)
    }
}

impl<const N: usize> Lenient for [f64; N] {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let xs: Vec<Number> = Vec::deserialize(d)?;
        let n = xs.len();
        let xs: Vec<f64> = xs.into_iter().map(Number::get).collect();
        xs.try_into().map_err(|_| {
            serde::de::Error::invalid_length(n, &format!("a list of {N} numbers").as_str())
        })
    }
}

/// `#[serde(deserialize_with = "lenient")]` on an `Option<f64>` or `Option<[f64; N]>` key.
pub fn lenient<'de, D: Deserializer<'de>, T: Lenient>(d: D) -> Result<Option<T>, D::Error> {
    T::read(d).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize, Debug, PartialEq)]
    struct K {
        #[serde(default, deserialize_with = "lenient")]
        x: Option<f64>,
        #[serde(default, deserialize_with = "lenient")]
        v: Option<[f64; 3]>,
    }

    #[test]
    fn integers_read_as_floats_from_yaml_and_from_a_value_tree() {
        let k: K = serde_saphyr::from_str("{x: 100, v: [1, 2.5, 3]}").unwrap();
        assert_eq!(
            k,
            K {
                x: Some(100.0),
                v: Some([1.0, 2.5, 3.0])
            }
        );
        let tree: ciborium::Value = serde_saphyr::from_str("{x: 7}").unwrap();
        let k: K = tree.deserialized().unwrap();
        assert_eq!(k.x, Some(7.0));
        assert!(serde_saphyr::from_str::<K>("{v: [1, 2]}").is_err());
        assert!(serde_saphyr::from_str::<K>("{x: fast}").is_err());
        let none: K = serde_saphyr::from_str("{}").unwrap();
        assert_eq!(none, K { x: None, v: None });
    }
}
