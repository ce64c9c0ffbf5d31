//! ROS 2 command-line arguments: `--ros-args -r __ns:=/x -r __node:=name -r from:=to
//! -p key:=value --params-file FILE`, as `ros2 run` and launch files pass them. As in rcl, a
//! `-r` or `-p` may name the node it is for (`quadsim:__ns:=/x`, `quadsim:clock:=fast`) and the
//! first `-r` rule that matches is the one that counts.

use std::path::PathBuf;

use super::remap::{RemapError, Remaps, Rule};

/// What `--ros-args ... [--]` said.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// Every `-r [node:]from:=to`, in order (`__ns` and `__node` too).
    pub rules: Vec<Rule>,
    /// `-p [node:]key:=value`, in order; the value is YAML.
    pub params: Vec<(Option<String>, String, String)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--enclave /x`: the SROS2 enclave (see `dds::security`).
    pub enclave: Option<String>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RosArgsError {
    #[error("--ros-args: `{0}` needs a value")]
    MissingValue(String),
    #[error("--ros-args: `{0}` must look like name:=value")]
    NotAssignment(String),
    #[error("--ros-args: unknown argument `{0}`")]
    Unknown(String),
}

/// `[node:]name:=value` as (node, name, value).
fn split_assign(s: &str) -> Result<(Option<String>, String, String), RosArgsError> {
    let (k, v) = s
        .split_once(":=")
        .filter(|(k, _)| !k.is_empty() && !k.ends_with(':'))
        .ok_or_else(|| RosArgsError::NotAssignment(s.to_string()))?;
    Ok(match k.split_once(':') {
        Some((node, name)) if !node.is_empty() => {
            (Some(node.to_string()), name.to_string(), v.to_string())
        }
        _ => (None, k.to_string(), v.to_string()),
    })
}

impl RosArgs {
    /// Parses the arguments after `--ros-args` (up to an optional `--`).
    pub fn parse(args: &[String]) -> Result<RosArgs, RosArgsError> {
        let mut out = RosArgs::default();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = || {
                it.next()
                    .ok_or_else(|| RosArgsError::MissingValue(a.clone()))
            };
            match a.as_str() {
                "--" => break,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let (node, from, to) = split_assign(value()?)?;
                    out.rules.push(Rule { node, from, to });
                }
                "-p" | "--param" => out.params.push(split_assign(value()?)?),
                "--params-file" => out.params_files.push(PathBuf::from(value()?)),
                "-e" | "--enclave" => out.enclave = Some(value()?.clone()),
                // Accepted for compatibility with launch files; quadsim logs to stderr.
                "--log-level" => {
                    value()?;
                }
                "--disable-rosout-logs"
                | "--disable-stdout-logs"
                | "--disable-external-lib-logs" => {}
                other => return Err(RosArgsError::Unknown(other.to_string())),
            }
        }
        Ok(out)
    }

    /// The first `-r __ns:=` (or `node:__ns:=`) for the node first named `node`.
    pub fn namespace(&self, node: &str) -> Option<&str> {
        self.first(node, &["__ns"])
    }

    /// The first `-r __node:=` (or `__name`) for the node first named `node`.
    pub fn node_name(&self, node: &str) -> Option<&str> {
        self.first(node, &["__node", "__name"])
    }

    fn first(&self, node: &str, keys: &[&str]) -> Option<&str> {
        self.rules
            .iter()
            .find(|r| keys.contains(&r.from.as_str()) && for_node(&r.node, node))
            .map(|r| r.to.as_str())
    }

    /// The `-p` for the node `node` (unprefixed or prefixed with its name), in order.
    pub fn params_for(&self, node: &str) -> Vec<(String, String)> {
        self.params
            .iter()
            .filter(|(n, _, _)| for_node(n, node))
            .map(|(_, k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// The name remaps (every `-r` but `__ns` and `__node`) for the node named `node` (after
    /// `__node`) in `ns` (absolute), expanded; a bad rule, anyone's, is named.
    pub fn remaps(&self, ns: &str, node: &str) -> Result<Remaps, RemapError> {
        let rules: Vec<Rule> = self
            .rules
            .iter()
            .filter(|r| !matches!(r.from.as_str(), "__ns" | "__node" | "__name"))
            .cloned()
            .collect();
        Remaps::resolve(&rules, ns, node)
    }

    /// Whether there is anything but an enclave (which every DDS command takes).
    pub fn is_empty(&self) -> bool {
        self.rules.is_empty() && self.params.is_empty() && self.params_files.is_empty()
    }
}

/// Whether a rule for `target` (`None`: every node) is one of `node`'s.
fn for_node(target: &Option<String>, node: &str) -> bool {
    target.as_deref().is_none_or(|t| t == node)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &[&str]) -> Vec<String> {
        s.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn parses_what_ros2_run_passes() {
        let a = RosArgs::parse(&v(&[
            "--ros-args",
            "-r",
            "__ns:=/drone1",
            "-r",
            "__node:=sim",
            "-p",
            "clock:=lockstep",
            "--param",
            "airframe.mass:=1.2",
            "--params-file",
            "/tmp/p.yaml",
            "--log-level",
            "info",
            "--enclave",
            "/drone1/sim",
            "--",
        ]))
        .unwrap();
        assert_eq!(a.enclave.as_deref(), Some("/drone1/sim"));
        assert_eq!(a.namespace("quadsim"), Some("/drone1"));
        assert_eq!(a.node_name("quadsim"), Some("sim"));
        assert_eq!(
            a.params_for("quadsim"),
            vec![
                ("clock".into(), "lockstep".into()),
                ("airframe.mass".into(), "1.2".into())
            ]
        );
        assert_eq!(a.params_files, vec![PathBuf::from("/tmp/p.yaml")]);
    }

    #[test]
    fn node_prefixes_pick_the_node_and_the_first_rule_wins() {
        let a = RosArgs::parse(&v(&[
            "-r",
            "other:__ns:=/nope",
            "-r",
            "quadsim:__ns:=/a",
            "-r",
            "__ns:=/b",
            "-p",
            "other:clock:=fast",
            "-p",
            "quadsim:clock:=lockstep",
            "-p",
            "live.address:=127.0.0.1:9000",
            "-r",
            "pose:=/x/pose",
            "-r",
            "other:imu:=/nope",
        ]))
        .unwrap();
        assert_eq!(a.namespace("quadsim"), Some("/a"));
        assert_eq!(a.namespace("other"), Some("/nope"));
        assert_eq!(a.node_name("quadsim"), None);
        assert_eq!(
            a.params_for("quadsim"),
            vec![
                ("clock".into(), "lockstep".into()),
                ("live.address".into(), "127.0.0.1:9000".into())
            ]
        );
        let r = a.remaps("/a", "quadsim").unwrap();
        assert_eq!(r.apply("/a/pose"), "/x/pose");
        assert_eq!(r.apply("/a/imu"), "/a/imu");
    }

    #[test]
    fn bad_arguments_are_named() {
        assert_eq!(
            RosArgs::parse(&v(&["-p"])),
            Err(RosArgsError::MissingValue("-p".into()))
        );
        assert_eq!(
            RosArgs::parse(&v(&["-p", "mass=1"])),
            Err(RosArgsError::NotAssignment("mass=1".into()))
        );
        assert_eq!(
            RosArgs::parse(&v(&["--frobnicate"])),
            Err(RosArgsError::Unknown("--frobnicate".into()))
        );
    }
}
