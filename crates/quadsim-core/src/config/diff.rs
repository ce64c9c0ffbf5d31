//! How one config differs from another, key by key: the dotted keys of
//! [`Config::parameters`] whose values are not the same (what `quadsim info` shows of a
//! recorded config against the embedded default).

use super::{Config, ParamValue};

/// A key whose value differs: its value in this config and in the base (`None`: the key is not
/// there, e.g. a fleet vehicle's override the base has not).
#[derive(Clone, Debug, PartialEq)]
pub struct Difference {
    pub key: String,
    pub value: Option<ParamValue>,
    pub base: Option<ParamValue>,
}

fn find(params: &[(String, ParamValue)], key: &str) -> Option<ParamValue> {
    params
        .iter()
        .find_map(|(k, v)| (k == key).then(|| v.clone()))
}

impl Config {
    /// The keys whose values differ from `base`'s: this config's, in its order, then those
    /// only `base` has. Empty when the two are the same.
    pub fn differences(&self, base: &Config) -> Vec<Difference> {
        let (ours, theirs) = (self.parameters(), base.parameters());
        let changed = ours.iter().filter_map(|(key, v)| {
            let base = find(&theirs, key);
            (base.as_ref() != Some(v)).then(|| Difference {
                key: key.clone(),
                value: Some(v.clone()),
                base,
            })
        });
        let dropped = theirs
            .iter()
            .filter(|(key, _)| find(&ours, key).is_none())
            .map(|(key, v)| Difference {
                key: key.clone(),
                value: None,
                base: Some(v.clone()),
            });
        changed.chain(dropped).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_differs_from_itself_in_nothing() {
        let d = Config::embedded_default();
        assert_eq!(d.differences(&d), vec![]);
    }

    #[test]
    fn each_key_set_is_one_difference_with_both_values() {
        let base = Config::embedded_default();
        let c = base
            .overlay_params(&[
                ("airframe.mass".into(), "1.2".into()),
                ("clock".into(), "lockstep".into()),
                ("initial_state.position".into(), "[0, 0, 2]".into()),
                (
                    "airframe.arm_length".into(),
                    base.airframe.arm_length.to_string(),
                ),
            ])
            .unwrap();
        let shown: Vec<String> = c
            .differences(&base)
            .iter()
            .map(|d| format!("{}: {:?} <- {:?}", d.key, d.value, d.base))
            .collect();
        assert_eq!(
            shown,
            [
                "airframe.mass: Some(Double(1.2)) <- Some(Double(0.8))",
                "initial_state.position: Some(DoubleArray([0.0, 0.0, 2.0])) \
                 <- Some(DoubleArray([0.0, 0.0, 0.0]))",
                "clock: Some(String(\"lockstep\")) <- Some(String(\"realtime\"))",
            ]
        );
    }

    #[test]
    fn a_key_only_one_side_has_is_a_difference_too() {
        let base = Config::embedded_default();
        let c = base
            .overlay_params(&[("fleet.names".into(), "[a, b]".into())])
            .unwrap();
        let d = c.differences(&base);
        assert_eq!(
            d,
            vec![Difference {
                key: "fleet.names".into(),
                value: Some(ParamValue::StringArray(vec!["a".into(), "b".into()])),
                base: None,
            }]
        );
        let back = base.differences(&c);
        assert_eq!(
            (back[0].value.clone(), back[0].base.clone()),
            (None, d[0].value.clone())
        );
    }
}
