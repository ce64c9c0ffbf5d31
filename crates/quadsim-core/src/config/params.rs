//! The config as ROS 2 parameters: every leaf key under its dotted name (`rate_hz`,
//! `airframe.mass`, `command.timeout`, ...) with a typed value, which keys may change while the
//! node runs, and a change applied with the same parsing and validation as the config file (an
//! invalid value names the key and the rule, and changes nothing).

use ciborium::Value;
use std::fmt;

use super::overlay::merge;
use super::{Config, ConfigError};

/// A parameter value, as `rcl_interfaces/msg/ParameterValue` types them.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// Its type's name, for messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "bool array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }

    fn to_value(&self) -> Value {
        let arr = |xs: Vec<Value>| Value::Array(xs);
        match self {
            ParamValue::Bool(b) => Value::Bool(*b),
            ParamValue::Integer(i) => Value::Integer((*i).into()),
            ParamValue::Double(x) => Value::Float(*x),
            ParamValue::String(s) => Value::Text(s.clone()),
            ParamValue::BoolArray(xs) => arr(xs.iter().map(|&b| Value::Bool(b)).collect()),
            ParamValue::IntegerArray(xs) => {
                arr(xs.iter().map(|&i| Value::Integer(i.into())).collect())
            }
            ParamValue::DoubleArray(xs) => arr(xs.iter().map(|&x| Value::Float(x)).collect()),
            ParamValue::StringArray(xs) => arr(xs.iter().map(|s| Value::Text(s.clone())).collect()),
        }
    }

    /// A config tree leaf as a parameter (`None`: not representable, e.g. an empty or mixed
    /// list, which no config key holds).
    fn from_value(v: &Value) -> Option<ParamValue> {
        Some(match v {
            Value::Bool(b) => ParamValue::Bool(*b),
            Value::Integer(i) => ParamValue::Integer(i64::try_from(*i).ok()?),
            Value::Float(x) => ParamValue::Double(*x),
            Value::Text(s) => ParamValue::String(s.clone()),
            Value::Array(xs) => match xs.first()? {
                Value::Bool(_) => {
                    ParamValue::BoolArray(xs.iter().map(|x| x.as_bool()).collect::<Option<_>>()?)
                }
                Value::Integer(_) => ParamValue::IntegerArray(
                    xs.iter()
                        .map(|x| x.as_integer().and_then(|i| i64::try_from(i).ok()))
                        .collect::<Option<_>>()?,
                ),
                Value::Float(_) => {
                    ParamValue::DoubleArray(xs.iter().map(|x| x.as_float()).collect::<Option<_>>()?)
                }
                Value::Text(_) => ParamValue::StringArray(
                    xs.iter()
                        .map(|x| x.as_text().map(str::to_string))
                        .collect::<Option<_>>()?,
                ),
                _ => return None,
            },
            _ => return None,
        })
    }
}

/// As a params file writes it: `true`, `3`, `0.8`, `hover`, `[0.0, 0.0, 2.0]`.
impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list<T>(f: &mut fmt::Formatter<'_>, xs: &[T], each: fn(&T) -> String) -> fmt::Result {
            let each: Vec<String> = xs.iter().map(each).collect();
            write!(f, "[{}]", each.join(", "))
        }
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Double(x) => write!(f, "{x:?}"),
            ParamValue::String(s) if s.is_empty() => write!(f, "\"\""),
            ParamValue::String(s) => write!(f, "{s}"),
            ParamValue::BoolArray(xs) => list(f, xs, bool::to_string),
            ParamValue::IntegerArray(xs) => list(f, xs, i64::to_string),
            ParamValue::DoubleArray(xs) => list(f, xs, |x| format!("{x:?}")),
            ParamValue::StringArray(xs) => list(f, xs, String::clone),
        }
    }
}

/// Keys that take effect at a tick boundary while the node runs (a `*` ends a prefix). Every
/// other key is read-only: it shapes the session (rate, airframe, QoS, recording, ...) and is set
/// at start with `-p key:=value` or `--params-file`.
pub const RUNTIME_KEYS: &[&str] = &[
    "command.timeout",
    "command.failsafe",
    "command.limits.*",
    "imu.*",
    "publish.tf_rate_hz",
    "publish.diagnostics_rate_hz",
];

/// Whether `key` may change while the node runs.
pub fn is_runtime(key: &str) -> bool {
    RUNTIME_KEYS.iter().any(|k| match k.strip_suffix('*') {
        Some(prefix) => key.starts_with(prefix),
        None => key == *k,
    })
}

/// Why a parameter change was refused (the config is unchanged).
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("no parameter `{0}`")]
    Unknown(String),
    #[error(
        "parameter `{0}` is read-only while the node runs (set it at start: -p {0}:=VALUE or \
         --params-file)"
    )]
    ReadOnly(String),
    #[error("parameter `{key}` is a {expected}, not a {given}")]
    Type {
        key: String,
        expected: &'static str,
        given: &'static str,
    },
    #[error("{0}")]
    Invalid(ConfigError),
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, ParamValue)>) {
    match v {
        Value::Map(entries) => {
            for (k, v) in entries {
                if let Value::Text(k) = k {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    flatten(&key, v, out);
                }
            }
        }
        leaf => {
            if let Some(p) = ParamValue::from_value(leaf) {
                out.push((prefix.to_string(), p));
            }
        }
    }
}

/// Whether `new` may replace `old`: the same type, where an integer may stand for a double (as
/// YAML and `ros2 param set` write `1` for `1.0`).
fn same_type(old: &ParamValue, new: &ParamValue) -> bool {
    use ParamValue as P;
    std::mem::discriminant(old) == std::mem::discriminant(new)
        || matches!(
            (old, new),
            (P::Double(_), P::Integer(_)) | (P::DoubleArray(_), P::IntegerArray(_))
        )
}

impl Config {
    /// Every leaf key with its value, in the config's order.
    pub fn parameters(&self) -> Vec<(String, ParamValue)> {
        let mut out = Vec::new();
        flatten("", &self.to_value(), &mut out);
        out
    }

    /// The value of `key`, if it is a parameter.
    pub fn parameter(&self, key: &str) -> Option<ParamValue> {
        self.parameters()
            .into_iter()
            .find_map(|(k, v)| (k == key).then_some(v))
    }

    /// This config with `key` set to `value`, parsed and validated as a file would be; only
    /// [`is_runtime`] keys may change.
    pub fn with_parameter(&self, key: &str, value: &ParamValue) -> Result<Config, ParamError> {
        let old = self
            .parameter(key)
            .ok_or_else(|| ParamError::Unknown(key.to_string()))?;
        if !is_runtime(key) {
            return Err(ParamError::ReadOnly(key.to_string()));
        }
        if !same_type(&old, value) {
            return Err(ParamError::Type {
                key: key.to_string(),
                expected: old.type_name(),
                given: value.type_name(),
            });
        }
        let mut patch = value.to_value();
        for part in key.rsplit('.') {
            patch = Value::Map(vec![(Value::Text(part.to_string()), patch)]);
        }
        let mut tree = self.to_value();
        merge(&mut tree, patch);
        Config::from_value(&tree).map_err(ParamError::Invalid)
    }

    /// [`Config::with_parameter`] for each change in turn: all or none.
    pub fn with_parameters(&self, changes: &[(String, ParamValue)]) -> Result<Config, ParamError> {
        changes
            .iter()
            .try_fold(self.clone(), |c, (k, v)| c.with_parameter(k, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_leaf_is_a_parameter_under_its_dotted_key() {
        let c = Config::default();
        let p = c.parameters();
        let get = |k: &str| p.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
        assert_eq!(get("rate_hz"), Some(ParamValue::Double(1000.0)));
        assert_eq!(
            get("airframe.mass"),
            Some(ParamValue::Double(c.airframe.mass))
        );
        assert_eq!(get("command.timeout"), Some(ParamValue::Double(0.5)));
        assert_eq!(
            get("command.failsafe"),
            Some(ParamValue::String("hover".into()))
        );
        assert_eq!(get("seed"), Some(ParamValue::Integer(c.seed as i64)));
        assert_eq!(get("ground.enabled"), Some(ParamValue::Bool(true)));
        assert_eq!(
            get("airframe.inertia"),
            Some(ParamValue::DoubleArray(c.airframe.inertia.to_vec()))
        );
        // No key twice, none empty.
        let mut keys: Vec<_> = p.iter().map(|(k, _)| k.as_str()).collect();
        keys.sort_unstable();
        let n = keys.len();
        keys.dedup();
        assert_eq!(keys.len(), n);
        assert!(keys.iter().all(|k| !k.is_empty() && !k.ends_with('.')));
    }

    #[test]
    fn a_runtime_change_is_applied_and_validated_like_the_file() {
        let c = Config::default();
        let d = c
            .with_parameter("command.timeout", &ParamValue::Double(0.2))
            .unwrap();
        assert_eq!(d.command.timeout, 0.2);
        assert_eq!(d.airframe, c.airframe);
        // An integer stands for a double.
        let d = c
            .with_parameter("publish.tf_rate_hz", &ParamValue::Integer(50))
            .unwrap();
        assert_eq!(d.publish.tf_rate_hz, 50.0);
        let d = c
            .with_parameter("imu.gyro_noise_density", &ParamValue::Double(0.0))
            .unwrap();
        assert_eq!(d.imu.gyro_noise_density, 0.0);
        let e = c
            .with_parameter("command.timeout", &ParamValue::Double(-1.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("command.timeout") && e.contains("must be"),
            "{e}"
        );
        let e = c
            .with_parameter("command.failsafe", &ParamValue::String("explode".into()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("command.failsafe"), "{e}");
    }

    #[test]
    fn read_only_unknown_and_mistyped_changes_are_refused_by_name() {
        let c = Config::default();
        let e = c.with_parameter("airframe.mass", &ParamValue::Double(2.0));
        assert!(
            matches!(e, Err(ParamError::ReadOnly(ref k)) if k == "airframe.mass"),
            "{e:?}"
        );
        let e = c.with_parameter("airframe.masss", &ParamValue::Double(2.0));
        assert!(matches!(e, Err(ParamError::Unknown(_))), "{e:?}");
        let e = c
            .with_parameter("command.timeout", &ParamValue::String("soon".into()))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "parameter `command.timeout` is a double, not a string");
        // All or none.
        let e = c.with_parameters(&[
            ("command.timeout".into(), ParamValue::Double(0.1)),
            ("rate_hz".into(), ParamValue::Double(500.0)),
        ]);
        assert!(matches!(e, Err(ParamError::ReadOnly(_))));
    }

    #[test]
    fn values_read_as_a_params_file_writes_them() {
        let shown = |v: ParamValue| v.to_string();
        assert_eq!(shown(ParamValue::Double(0.8)), "0.8");
        assert_eq!(shown(ParamValue::Double(1.0)), "1.0");
        assert_eq!(shown(ParamValue::Integer(7)), "7");
        assert_eq!(shown(ParamValue::Bool(false)), "false");
        assert_eq!(shown(ParamValue::String("hover".into())), "hover");
        assert_eq!(shown(ParamValue::String(String::new())), "\"\"");
        assert_eq!(
            shown(ParamValue::DoubleArray(vec![0.0, 0.0, 2.0])),
            "[0.0, 0.0, 2.0]"
        );
        assert_eq!(
            shown(ParamValue::StringArray(vec!["a".into(), "b".into()])),
            "[a, b]"
        );
    }
}
