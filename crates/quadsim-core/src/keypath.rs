//! Strict YAML parsing shared by config and scenario files: errors carry the dotted key path
//! (`quadsim.ros__parameters.airframe.mass`, `commands[2].u`) and the rule that was broken.

use serde::de::DeserializeOwned;
use std::fmt;

/// A file that does not parse into the expected shape.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", if key == "." { String::new() } else { format!("{key}: ") })]
pub struct ParseError {
    /// Dotted path to the offending key (`.` for the document itself, which the message
    /// leaves out: "missing field `duration`", not ".: missing field").
    pub key: String,
    pub message: String,
}

/// One broken validation rule.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub key: String,
    pub rule: String,
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.rule)
    }
}

/// Every rule a parsed file breaks (never empty).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct Violations(pub Vec<Violation>);

impl fmt::Display for Violations {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, v) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{v}")?;
        }
        Ok(())
    }
}

/// Collects violations while a validator walks a parsed value.
#[derive(Debug, Default)]
pub struct Checker(Vec<Violation>);

impl Checker {
    /// Records `rule` against `key` unless `ok`.
    pub fn check(&mut self, ok: bool, key: impl Into<String>, rule: impl fmt::Display) {
        if !ok {
            self.0.push(Violation {
                key: key.into(),
                rule: rule.to_string(),
            });
        }
    }

    /// `key` must be finite.
    pub fn finite(&mut self, key: &str, x: f64) -> bool {
        self.check(
            x.is_finite(),
            key,
            format_args!("must be a finite number (got {x})"),
        );
        x.is_finite()
    }

    /// `key` must be finite and > 0.
    pub fn positive(&mut self, key: &str, x: f64) {
        if self.finite(key, x) {
            self.check(x > 0.0, key, format_args!("must be > 0 (got {x})"));
        }
    }

    /// `key` must be finite and ≥ 0.
    pub fn non_negative(&mut self, key: &str, x: f64) {
        if self.finite(key, x) {
            self.check(x >= 0.0, key, format_args!("must be >= 0 (got {x})"));
        }
    }

    pub fn finish(self) -> Result<(), Violations> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(Violations(self.0))
        }
    }
}

/// Parses `text` into `T`, rejecting unknown keys (where `T` says `deny_unknown_fields`) and
/// naming the path of whatever does not fit.
pub fn parse_strict<T: DeserializeOwned>(text: &str) -> Result<T, ParseError> {
    let mut path = String::new();
    let res = serde_saphyr::with_deserializer_from_str(text, |de| {
        serde_path_to_error::deserialize::<_, T>(de).map_err(|e| {
            path = e.path().to_string();
            <serde_saphyr::Error as serde::de::Error>::custom(e.into_inner())
        })
    });
    res.map_err(|e| ParseError {
        key: if path.is_empty() { ".".into() } else { path },
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        inner: Inner,
        list: Vec<Inner>,
    }
    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        a: f64,
    }

    #[test]
    fn unknown_key_names_its_path() {
        let e = parse_strict::<Outer>("inner: {a: 1, b: 2}\nlist: []\n").unwrap_err();
        assert!(e.key.starts_with("inner"), "{e}");
        assert!(e.message.contains("unknown field `b`"), "{e}");
    }

    #[test]
    fn wrong_type_names_its_path_in_a_list() {
        let e = parse_strict::<Outer>("inner: {a: 1}\nlist: [{a: 1}, {a: x}]\n").unwrap_err();
        assert_eq!(e.key, "list[1].a", "{e}");
    }

    #[test]
    fn checker_collects_every_violation() {
        let mut c = Checker::default();
        c.positive("m", -1.0);
        c.non_negative("d", f64::NAN);
        c.positive("ok", 1.0);
        let v = c.finish().unwrap_err();
        assert_eq!(v.0.len(), 2);
        assert_eq!(v.0[0].to_string(), "m: must be > 0 (got -1)");
        assert!(v.0[1].to_string().starts_with("d: must be a finite number"));
    }
}
