//! ROS 2 command-line arguments: `--ros-args -r __ns:=/x -r __node:=name -p key:=value
//! --params-file FILE`, as `ros2 run` and launch files pass them.

use std::path::PathBuf;

/// What `--ros-args ... [--]` said.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __ns:=/x`.
    pub namespace: Option<String>,
    /// `-r __node:=name` (or `__name`).
    pub node_name: Option<String>,
    /// `-p key:=value`, in order; the value is YAML.
    pub params: Vec<(String, String)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// Other `-r from:=to` remaps (topic remapping is not supported; kept to report it).
    pub remaps: Vec<(String, String)>,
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

fn split_assign(s: &str) -> Result<(String, String), RosArgsError> {
    s.split_once(":=")
        .filter(|(k, _)| !k.is_empty())
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .ok_or_else(|| RosArgsError::NotAssignment(s.to_string()))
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
                    let (k, v) = split_assign(value()?)?;
                    match k.as_str() {
                        "__ns" => out.namespace = Some(v),
                        "__node" | "__name" => out.node_name = Some(v),
                        _ => out.remaps.push((k, v)),
                    }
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
        assert_eq!(a.namespace.as_deref(), Some("/drone1"));
        assert_eq!(a.node_name.as_deref(), Some("sim"));
        assert_eq!(
            a.params,
            vec![
                ("clock".into(), "lockstep".into()),
                ("airframe.mass".into(), "1.2".into())
            ]
        );
        assert_eq!(a.params_files, vec![PathBuf::from("/tmp/p.yaml")]);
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
