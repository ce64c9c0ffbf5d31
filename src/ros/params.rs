//! The node's ROS 2 parameter services (`rcl_interfaces/srv/*`: list, describe, get, get
//! types, set, set atomically) as pure request → reply functions over the effective config:
//! every config key is a parameter under its dotted name, the keys of
//! [`crate::config::RUNTIME_KEYS`] may be set while the node runs (validated like the config
//! file; the accepted changes go to the loop, which applies them at the next tick), the others
//! are read-only. `use_sim_time` is accepted, as every ROS 2 node accepts it; quadsim's stamps
//! are its own clock whatever it says.

use serde::{Deserialize, Serialize};

use super::msgs::{from_cdr, parameter_type, to_cdr, DecodeError, Parameter, ParameterValue};
use super::schema::{self, SrvType};
use crate::config::{is_runtime, Config, ParamValue};

/// `rcl_interfaces/msg/FloatingPointRange`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FloatingPointRange {
    pub from_value: f64,
    pub to_value: f64,
    pub step: f64,
}

/// `rcl_interfaces/msg/IntegerRange`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IntegerRange {
    pub from_value: i64,
    pub to_value: i64,
    pub step: u64,
}

/// `rcl_interfaces/msg/ParameterDescriptor`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterDescriptor {
    pub name: String,
    pub r#type: u8,
    pub description: String,
    pub additional_constraints: String,
    pub read_only: bool,
    pub dynamic_typing: bool,
    pub floating_point_range: Vec<FloatingPointRange>,
    pub integer_range: Vec<IntegerRange>,
}

/// `rcl_interfaces/msg/SetParametersResult`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetParametersResult {
    pub successful: bool,
    pub reason: String,
}

/// `rcl_interfaces/msg/ListParametersResult`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListParametersResult {
    pub names: Vec<String>,
    pub prefixes: Vec<String>,
}

/// `ListParameters` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListRequest {
    pub prefixes: Vec<String>,
    pub depth: u64,
}

/// The request of `DescribeParameters`, `GetParameters` and `GetParameterTypes`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NamesRequest {
    pub names: Vec<String>,
}

/// The request of `SetParameters` and `SetParametersAtomically`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetRequest {
    pub parameters: Vec<Parameter>,
}

#[derive(Serialize, Deserialize)]
struct ListResponse {
    result: ListParametersResult,
}
#[derive(Serialize, Deserialize)]
struct DescribeResponse {
    descriptors: Vec<ParameterDescriptor>,
}
#[derive(Serialize, Deserialize)]
struct GetResponse {
    values: Vec<ParameterValue>,
}
#[derive(Serialize, Deserialize)]
struct GetTypesResponse {
    types: Vec<u8>,
}
#[derive(Serialize, Deserialize)]
struct SetResponse {
    results: Vec<SetParametersResult>,
}
#[derive(Serialize, Deserialize)]
struct SetAtomicallyResponse {
    result: SetParametersResult,
}

/// One of the six parameter services of a ROS 2 node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamService {
    Describe,
    GetTypes,
    Get,
    List,
    Set,
    SetAtomically,
}

impl ParamService {
    pub const ALL: [ParamService; 6] = [
        ParamService::Describe,
        ParamService::GetTypes,
        ParamService::Get,
        ParamService::List,
        ParamService::Set,
        ParamService::SetAtomically,
    ];

    /// The service's name under the node (`<node>/<name>`).
    pub fn name(self) -> &'static str {
        match self {
            ParamService::Describe => "describe_parameters",
            ParamService::GetTypes => "get_parameter_types",
            ParamService::Get => "get_parameters",
            ParamService::List => "list_parameters",
            ParamService::Set => "set_parameters",
            ParamService::SetAtomically => "set_parameters_atomically",
        }
    }

    /// Its type, in `rcl_interfaces/srv`.
    pub fn srv_type(self) -> &'static SrvType {
        match self {
            ParamService::Describe => &schema::DESCRIBE_PARAMETERS,
            ParamService::GetTypes => &schema::GET_PARAMETER_TYPES,
            ParamService::Get => &schema::GET_PARAMETERS,
            ParamService::List => &schema::LIST_PARAMETERS,
            ParamService::Set => &schema::SET_PARAMETERS,
            ParamService::SetAtomically => &schema::SET_PARAMETERS_ATOMICALLY,
        }
    }
}

/// A request that did not decode as its service's type.
#[derive(Debug, thiserror::Error)]
#[error("a {service} request that does not decode: {why}")]
pub struct BadRequest {
    pub service: &'static str,
    pub why: String,
}

use crate::config::USE_SIM_TIME;

/// The parameters as the services see them: the config in effect (with the changes accepted so
/// far) and `use_sim_time`.
#[derive(Clone, Debug)]
pub struct ParamStore {
    config: Config,
    use_sim_time: bool,
}

fn value_type(v: &Option<ParamValue>) -> u8 {
    v.as_ref()
        .map_or(parameter_type::NOT_SET, |v| ParameterValue::from(v).r#type)
}

fn refused(why: impl ToString) -> SetParametersResult {
    SetParametersResult {
        successful: false,
        reason: why.to_string(),
    }
}

const OK: SetParametersResult = SetParametersResult {
    successful: true,
    reason: String::new(),
};

impl ParamStore {
    /// The store of `config`, with `use_sim_time` as given at start.
    pub fn new(config: Config, use_sim_time: bool) -> Self {
        ParamStore {
            config,
            use_sim_time,
        }
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Every parameter, `use_sim_time` first.
    pub fn all(&self) -> Vec<(String, ParamValue)> {
        let mut all = vec![(
            USE_SIM_TIME.to_string(),
            ParamValue::Bool(self.use_sim_time),
        )];
        all.extend(self.config.parameters());
        all
    }

    fn get(&self, name: &str) -> Option<ParamValue> {
        if name == USE_SIM_TIME {
            return Some(ParamValue::Bool(self.use_sim_time));
        }
        self.config.parameter(name)
    }

    fn describe(&self, name: &str) -> ParameterDescriptor {
        let value = self.get(name);
        let (description, read_only) = if value.is_none() {
            ("not a parameter of this node".to_string(), true)
        } else if name == USE_SIM_TIME {
            (
                "accepted as every ROS 2 node accepts it; quadsim's stamps are its own clock \
                 (sim time with clock lockstep or fast, wall time with realtime)"
                    .to_string(),
                false,
            )
        } else if is_runtime(name) {
            (
                format!(
                    "config key `{name}`; may change while the node runs: validated as in the \
                     config file, in effect from the next tick, recorded"
                ),
                false,
            )
        } else {
            (
                format!(
                    "config key `{name}`; read-only while the node runs (set it at start: -p \
                     {name}:=VALUE or --params-file)"
                ),
                true,
            )
        };
        ParameterDescriptor {
            name: name.to_string(),
            r#type: value_type(&value),
            description,
            read_only,
            ..ParameterDescriptor::default()
        }
    }

    /// The names `ListParameters` returns for `prefixes` and `depth` (0: any depth), as rclcpp
    /// computes them, with the prefixes of the names found.
    pub fn list(&self, prefixes: &[String], depth: u64) -> ListParametersResult {
        let deep_enough = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
        let mut r = ListParametersResult::default();
        for (name, _) in self.all() {
            let matches = if prefixes.is_empty() {
                deep_enough(&name)
            } else {
                prefixes.iter().any(|p| {
                    name == *p
                        || name
                            .strip_prefix(p.as_str())
                            .and_then(|rest| rest.strip_prefix('.'))
                            .is_some_and(deep_enough)
                })
            };
            if matches {
                if let Some((prefix, _)) = name.rsplit_once('.') {
                    if !r.prefixes.iter().any(|p| p == prefix) {
                        r.prefixes.push(prefix.to_string());
                    }
                }
                r.names.push(name);
            }
        }
        r
    }

    /// Sets `changes` in order, each on its own (`atomic` false: one result each) or all or
    /// none (`atomic`: one result); returns the results and the config changes accepted.
    pub fn set(
        &mut self,
        changes: &[Parameter],
        atomic: bool,
    ) -> (Vec<SetParametersResult>, Vec<(String, ParamValue)>) {
        let mut trial = self.clone();
        let mut accepted = Vec::new();
        let mut results = Vec::new();
        for p in changes {
            match trial.set_one(p) {
                Ok(change) => {
                    accepted.extend(change);
                    results.push(OK);
                }
                Err(why) if atomic => {
                    let why = format!("{}: {why}; nothing was set", p.name);
                    return (vec![refused(why)], Vec::new());
                }
                Err(why) => results.push(refused(why)),
            }
        }
        *self = trial;
        if atomic {
            results = vec![OK];
        }
        (results, accepted)
    }

    /// One change: `Ok(Some)` a config change, `Ok(None)` `use_sim_time`.
    fn set_one(&mut self, p: &Parameter) -> Result<Option<(String, ParamValue)>, String> {
        let Some(value) = p.value.value() else {
            return Err(if p.value.r#type == parameter_type::NOT_SET {
                format!("parameter `{}` cannot be undeclared", p.name)
            } else {
                format!(
                    "parameter `{}`: value type {} is not used by quadsim",
                    p.name, p.value.r#type
                )
            });
        };
        if p.name == USE_SIM_TIME {
            return match value {
                ParamValue::Bool(b) => {
                    self.use_sim_time = b;
                    Ok(None)
                }
                v => Err(format!(
                    "parameter `use_sim_time` is a bool, not a {}",
                    v.type_name()
                )),
            };
        }
        self.config = self
            .config
            .with_parameter(&p.name, &value)
            .map_err(|e| e.to_string())?;
        Ok(Some((p.name.clone(), value)))
    }

    /// Answers a request of `service` (CDR, as `from_cdr` reads it) into `reply`; returns the
    /// config changes a set accepted (for the loop to apply).
    pub fn serve(
        &mut self,
        service: ParamService,
        request: &[u8],
        reply: &mut Vec<u8>,
    ) -> Result<Vec<(String, ParamValue)>, BadRequest> {
        let bad = |e: DecodeError| BadRequest {
            service: service.name(),
            why: e.to_string(),
        };
        let names = || from_cdr::<NamesRequest>(request).map_err(bad);
        match service {
            ParamService::List => {
                let r: ListRequest = from_cdr(request).map_err(bad)?;
                let result = self.list(&r.prefixes, r.depth);
                to_cdr(&ListResponse { result }, reply);
            }
            ParamService::Describe => {
                let descriptors = names()?.names.iter().map(|n| self.describe(n)).collect();
                to_cdr(&DescribeResponse { descriptors }, reply);
            }
            ParamService::Get => {
                let values = names()?
                    .names
                    .iter()
                    .map(|n| {
                        self.get(n)
                            .as_ref()
                            .map(ParameterValue::from)
                            .unwrap_or_default()
                    })
                    .collect();
                to_cdr(&GetResponse { values }, reply);
            }
            ParamService::GetTypes => {
                let types = names()?
                    .names
                    .iter()
                    .map(|n| value_type(&self.get(n)))
                    .collect();
                to_cdr(&GetTypesResponse { types }, reply);
            }
            ParamService::Set | ParamService::SetAtomically => {
                let r: SetRequest = from_cdr(request).map_err(bad)?;
                let atomic = service == ParamService::SetAtomically;
                let (mut results, accepted) = self.set(&r.parameters, atomic);
                if atomic {
                    let result = results.pop().unwrap_or(OK);
                    to_cdr(&SetAtomicallyResponse { result }, reply);
                } else {
                    to_cdr(&SetResponse { results }, reply);
                }
                return Ok(accepted);
            }
        }
        Ok(Vec::new())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(name: &str, v: ParamValue) -> Parameter {
        Parameter {
            name: name.into(),
            value: (&v).into(),
        }
    }

    fn call<Q: Serialize, R: serde::de::DeserializeOwned>(
        s: &mut ParamStore,
        service: ParamService,
        q: &Q,
    ) -> (R, Vec<(String, ParamValue)>) {
        let (mut rq, mut reply) = (Vec::new(), Vec::new());
        to_cdr(q, &mut rq);
        let accepted = s.serve(service, &rq, &mut reply).unwrap();
        (from_cdr(&reply).unwrap(), accepted)
    }

    #[test]
    fn list_follows_prefixes_and_depth_as_rclcpp_does() {
        assert_eq!(
            ParamStore::new(Config::default(), true).get("use_sim_time"),
            Some(ParamValue::Bool(true))
        );
        let s = ParamStore::new(Config::default(), false);
        let all = s.list(&[], 0);
        assert!(all.names.contains(&"use_sim_time".to_string()));
        assert!(all.names.contains(&"airframe.mass".to_string()));
        assert!(all.names.contains(&"command.limits.collective".to_string()));
        assert!(all.prefixes.contains(&"command.limits".to_string()));
        // Depth 1: names without a dot only.
        let top = s.list(&[], 1);
        assert!(
            top.names.iter().all(|n| !n.contains('.')),
            "{:?}",
            top.names
        );
        assert!(top.names.contains(&"rate_hz".to_string()));
        // A prefix: its keys; depth 1 below it leaves command.limits.* out.
        let cmd = s.list(&["command".into()], 1);
        assert!(cmd.names.contains(&"command.timeout".to_string()));
        assert!(!cmd.names.iter().any(|n| n.starts_with("command.limits.")));
        assert!(cmd.names.iter().all(|n| n.starts_with("command.")));
        assert_eq!(cmd.prefixes, ["command"]);
    }

    #[test]
    fn get_describe_and_types_answer_each_name_in_order() {
        let mut s = ParamStore::new(Config::default(), false);
        let q = NamesRequest {
            names: vec!["command.timeout".into(), "nope".into(), "seed".into()],
        };
        let (r, _): (GetResponse, _) = call(&mut s, ParamService::Get, &q);
        assert_eq!(r.values[0].r#type, parameter_type::DOUBLE);
        assert_eq!(r.values[0].double_value, 0.5);
        assert_eq!(r.values[1].r#type, parameter_type::NOT_SET);
        assert_eq!(r.values[2].r#type, parameter_type::INTEGER);
        let (r, _): (GetTypesResponse, _) = call(&mut s, ParamService::GetTypes, &q);
        assert_eq!(
            r.types,
            [
                parameter_type::DOUBLE,
                parameter_type::NOT_SET,
                parameter_type::INTEGER
            ]
        );
        let (r, _): (DescribeResponse, _) = call(&mut s, ParamService::Describe, &q);
        assert_eq!(r.descriptors[0].name, "command.timeout");
        assert!(!r.descriptors[0].read_only);
        assert!(r.descriptors[2].read_only);
        assert!(r.descriptors[2].description.contains("-p seed:=VALUE"));
    }

    #[test]
    fn set_applies_each_valid_change_and_refuses_the_others_with_the_reason() {
        let mut s = ParamStore::new(Config::default(), false);
        let q = SetRequest {
            parameters: vec![
                param("command.timeout", ParamValue::Double(0.2)),
                param("airframe.mass", ParamValue::Double(2.0)),
                param("command.timeout", ParamValue::Double(-1.0)),
                param("use_sim_time", ParamValue::Bool(true)),
                param("imu.accel_noise_density", ParamValue::Integer(0)),
            ],
        };
        let (r, accepted): (SetResponse, _) = call(&mut s, ParamService::Set, &q);
        let ok: Vec<bool> = r.results.iter().map(|r| r.successful).collect();
        assert_eq!(ok, [true, false, false, true, true]);
        assert!(
            r.results[1].reason.contains("read-only"),
            "{:?}",
            r.results[1]
        );
        assert!(
            r.results[2].reason.contains("command.timeout: must be > 0"),
            "{:?}",
            r.results[2]
        );
        assert_eq!(
            accepted,
            [
                ("command.timeout".to_string(), ParamValue::Double(0.2)),
                (
                    "imu.accel_noise_density".to_string(),
                    ParamValue::Integer(0)
                ),
            ]
        );
        assert_eq!(s.config().command.timeout, 0.2);
        assert_eq!(s.config().imu.accel_noise_density, 0.0);
        assert_eq!(s.get("use_sim_time"), Some(ParamValue::Bool(true)));
    }

    #[test]
    fn set_atomically_sets_all_or_nothing() {
        let mut s = ParamStore::new(Config::default(), false);
        let q = SetRequest {
            parameters: vec![
                param("command.timeout", ParamValue::Double(0.2)),
                param("rate_hz", ParamValue::Double(500.0)),
            ],
        };
        let (r, accepted): (SetAtomicallyResponse, _) =
            call(&mut s, ParamService::SetAtomically, &q);
        assert!(!r.result.successful);
        assert!(
            r.result.reason.starts_with("rate_hz: "),
            "{}",
            r.result.reason
        );
        assert!(accepted.is_empty());
        assert_eq!(s.config().command.timeout, 0.5);
        let q = SetRequest {
            parameters: vec![
                param("command.timeout", ParamValue::Double(0.2)),
                param("command.failsafe", ParamValue::String("cut".into())),
            ],
        };
        let (r, accepted): (SetAtomicallyResponse, _) =
            call(&mut s, ParamService::SetAtomically, &q);
        assert!(r.result.successful, "{}", r.result.reason);
        assert_eq!(accepted.len(), 2);
        assert_eq!(s.config().command.timeout, 0.2);
    }

    #[test]
    fn a_request_that_does_not_decode_is_named() {
        let mut s = ParamStore::new(Config::default(), false);
        let e = s
            .serve(ParamService::Set, &[0, 1, 0, 0, 9], &mut Vec::new())
            .unwrap_err();
        assert_eq!(e.service, "set_parameters");
    }
}
