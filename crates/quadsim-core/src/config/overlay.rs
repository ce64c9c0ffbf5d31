//! Overlays on a loaded config: `--params-file FILE` sections and `-p key:=value` overrides,
//! merged key by key over the base (maps merge, everything else is replaced), then parsed and
//! validated like a file. The generic tree is ciborium's `Value` (it keeps NaN and ±inf, so
//! validation, not the merge, reports them).

use ciborium::Value;
use serde::de::{Deserialize, Deserializer};

use super::{is_node_section, Config, ConfigError, NODE_NAME};
use crate::keypath::ParseError;

const PREFIX: &str = "quadsim.ros__parameters";

thread_local! {
    /// Where the last [`Tracked`] parse on this thread failed.
    static FAILED_AT: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// Parses `T`, noting in [`FAILED_AT`] the path where an error happened (ciborium's value
/// deserializer cannot be wrapped from outside).
struct Tracked<T>(T);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Tracked<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let mut track = serde_path_to_error::Track::new();
        let r = T::deserialize(serde_path_to_error::Deserializer::new(d, &mut track));
        if r.is_err() {
            FAILED_AT.with(|p| *p.borrow_mut() = track.path().to_string());
        }
        r.map(Tracked)
    }
}

fn parse_error(key: String, message: String) -> ConfigError {
    ConfigError::Parse(ParseError { key, message })
}

fn value_error(e: ciborium::value::Error) -> String {
    match e {
        ciborium::value::Error::Custom(s) => s,
    }
}

/// The parameter every ROS 2 node accepts; quadsim's stamps are its own clock whatever it says,
/// so it is checked (a bool) and otherwise left out of the config.
pub const USE_SIM_TIME: &str = "use_sim_time";

fn sim_time(v: Value) -> Result<(), ConfigError> {
    match v {
        Value::Bool(_) => Ok(()),
        _ => Err(parse_error(
            format!("{PREFIX}.{USE_SIM_TIME}"),
            "expected a bool (true or false)".into(),
        )),
    }
}

fn key_is(v: &Value, k: &str) -> bool {
    matches!(v, Value::Text(t) if t == k)
}

/// `over` merged into `base`: maps key by key, anything else replaced. An integer replacing a
/// float becomes a float (YAML `mass: 1` means 1.0 here, as in the file parser).
pub(super) fn merge(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Map(b), Value::Map(o)) => {
            for (k, v) in o {
                match b.iter_mut().find(|(bk, _)| *bk == k) {
                    Some((_, bv)) => merge(bv, v),
                    None => b.push((k, v)),
                }
            }
        }
        (b, o) => *b = coerce(b, o),
    }
}

fn coerce(template: &Value, v: Value) -> Value {
    match (template, v) {
        (Value::Float(_), Value::Integer(i)) => Value::Float(i128::from(i) as f64),
        (Value::Array(t), Value::Array(xs)) if !t.is_empty() => Value::Array(
            xs.into_iter()
                .enumerate()
                .map(|(i, x)| coerce(&t[i.min(t.len() - 1)], x))
                .collect(),
        ),
        (_, v) => v,
    }
}

impl Config {
    pub(super) fn to_value(&self) -> Value {
        Value::serialized(self).expect("a config always converts to a value tree")
    }

    pub(super) fn from_value(v: &Value) -> Result<Config, ConfigError> {
        let c = v
            .deserialized::<Tracked<Config>>()
            .map_err(|e| {
                let path = FAILED_AT.with(|p| std::mem::take(&mut *p.borrow_mut()));
                let key = if path.is_empty() || path == "." {
                    PREFIX.to_string()
                } else {
                    format!("{PREFIX}.{path}")
                };
                parse_error(key, value_error(e))
            })?
            .0;
        c.validate()?;
        Ok(c)
    }

    /// This config with a params file's section for this node merged over it.
    pub fn overlay_params_file(&self, text: &str) -> Result<Config, ConfigError> {
        let doc: Value =
            serde_saphyr::from_str(text).map_err(|e| parse_error(".".into(), e.to_string()))?;
        let Value::Map(sections) = doc else {
            return Err(ConfigError::Section("a document that is not a map".into()));
        };
        let ok = |k: &Value| matches!(k, Value::Text(t) if is_node_section(t));
        let mut v = self.to_value();
        let mut found = false;
        for (k, section) in sections {
            if !ok(&k) {
                continue; // sections for other nodes are theirs
            }
            found = true;
            let Value::Map(entries) = section else {
                return Err(parse_error(
                    NODE_NAME.into(),
                    "expected a map with `ros__parameters`".into(),
                ));
            };
            for (ek, params) in entries {
                if !key_is(&ek, "ros__parameters") {
                    return Err(parse_error(
                        NODE_NAME.into(),
                        format!("unknown key {ek:?}, expected `ros__parameters`"),
                    ));
                }
                let mut params = params;
                if let Value::Map(entries) = &mut params {
                    if let Some(i) = entries.iter().position(|(k, _)| key_is(k, USE_SIM_TIME)) {
                        sim_time(entries.remove(i).1)?;
                    }
                }
                merge(&mut v, params);
            }
        }
        if !found {
            return Err(ConfigError::Section("no section for this node".into()));
        }
        Config::from_value(&v)
    }

    /// This config with `key:=value` overrides (dotted keys, YAML values) applied in order.
    pub fn overlay_params(&self, params: &[(String, String)]) -> Result<Config, ConfigError> {
        let mut v = self.to_value();
        for (key, text) in params {
            let value: Value = serde_saphyr::from_str(text)
                .map_err(|e| parse_error(format!("{PREFIX}.{key}"), e.to_string()))?;
            if key == USE_SIM_TIME {
                sim_time(value)?;
                continue;
            }
            let mut patch = value;
            for part in key.rsplit('.') {
                patch = Value::Map(vec![(Value::Text(part.to_string()), patch)]);
            }
            merge(&mut v, patch);
        }
        Config::from_value(&v)
    }
}

/// The `use_sim_time` that params files (their sections for this node, in order) and then
/// `-p` pairs set, the last one winning; `None` if none does. Read after the overlays accepted
/// them (they check that it is a bool).
pub fn use_sim_time(files: &[&str], params: &[(String, String)]) -> Option<bool> {
    let mut out = None;
    for text in files {
        let Ok(Value::Map(sections)) = serde_saphyr::from_str::<Value>(text) else {
            continue;
        };
        for (k, section) in sections {
            let (Value::Text(k), Value::Map(entries)) = (k, section) else {
                continue;
            };
            if !is_node_section(&k) {
                continue;
            }
            for (_, params) in entries {
                let Value::Map(params) = params else { continue };
                for (pk, pv) in params {
                    if let (true, Value::Bool(b)) = (key_is(&pk, USE_SIM_TIME), pv) {
                        out = Some(b);
                    }
                }
            }
        }
    }
    for (key, text) in params {
        if key == USE_SIM_TIME {
            out = serde_saphyr::from_str::<bool>(text).ok().or(out);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn use_sim_time_is_read_from_params_files_then_overrides() {
        let file = "quadsim:\n  ros__parameters:\n    use_sim_time: true\n    seed: 3\n";
        let other = "other_node:\n  ros__parameters:\n    use_sim_time: false\n";
        assert_eq!(use_sim_time(&[], &[]), None);
        assert_eq!(use_sim_time(&[file, other], &[]), Some(true));
        let p = |v: &str| vec![(USE_SIM_TIME.to_string(), v.to_string())];
        assert_eq!(use_sim_time(&[file], &p("false")), Some(false));
        assert_eq!(use_sim_time(&[], &p("true")), Some(true));
    }

    #[test]
    fn overrides_set_nested_keys_and_keep_the_rest() {
        let c = Config::default()
            .overlay_params(&[
                ("airframe.mass".into(), "1.5".into()),
                ("clock".into(), "lockstep".into()),
                ("airframe.inertia".into(), "[0.002, 0.002, 0.003]".into()),
                ("seed".into(), "7".into()),
            ])
            .unwrap();
        assert_eq!(c.airframe.mass, 1.5);
        assert_eq!(c.airframe.inertia, [0.002, 0.002, 0.003]);
        assert_eq!(c.clock, super::super::ClockMode::Lockstep);
        assert_eq!(c.seed, 7);
        // Integers where floats belong, as YAML writes them.
        let c = Config::default()
            .overlay_params(&[("airframe.mass".into(), "2".into())])
            .unwrap();
        assert_eq!(c.airframe.mass, 2.0);
        assert_eq!(c.airframe.arm_length, Config::default().airframe.arm_length);
    }

    #[test]
    fn use_sim_time_is_accepted_as_a_bool_and_left_out_of_the_config() {
        let c = Config::default()
            .overlay_params(&[("use_sim_time".into(), "true".into())])
            .unwrap();
        assert_eq!(c, Config::default());
        let e = Config::default()
            .overlay_params(&[("use_sim_time".into(), "3".into())])
            .unwrap_err()
            .to_string();
        assert!(e.contains("use_sim_time: expected a bool"), "{e}");
        let file = "quadsim:\n  ros__parameters:\n    use_sim_time: true\n    seed: 3\n";
        assert_eq!(Config::default().overlay_params_file(file).unwrap().seed, 3);
    }

    #[test]
    fn bad_overrides_name_the_key() {
        let e = Config::default()
            .overlay_params(&[("airframe.masss".into(), "1".into())])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("quadsim.ros__parameters.airframe.masss: unknown field `masss`"),
            "{e}"
        );
        let e = Config::default()
            .overlay_params(&[("airframe.mass".into(), "-1".into())])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("quadsim.ros__parameters.airframe.mass: must be > 0"),
            "{e}"
        );
        let e = Config::default()
            .overlay_params(&[("rate_hz".into(), ".nan".into())])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("quadsim.ros__parameters.rate_hz: ") && e.contains("non-finite"),
            "{e}"
        );
        let e = Config::default()
            .overlay_params(&[("airframe.inertia".into(), "[1, 2]".into())])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("quadsim.ros__parameters.airframe.inertia"),
            "{e}"
        );
    }

    #[test]
    fn params_files_merge_their_section_only() {
        let text = "other_node:\n  ros__parameters: {x: 1}\n/**:\n  ros__parameters:\n    motors: {thrust_max: 6.0}\n";
        let c = Config::default().overlay_params_file(text).unwrap();
        assert_eq!(c.motors.thrust_max, 6.0);
        assert_eq!(c.motors.thrust_min, 0.0);
        assert!(Config::default()
            .overlay_params_file("other: {ros__parameters: {}}\n")
            .is_err());
    }
}
