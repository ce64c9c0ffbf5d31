//! SROS2 (DDS Security) the ROS 2 way: `ROS_SECURITY_ENABLE=true`,
//! `ROS_SECURITY_STRATEGY=Enforce|Permissive` (default Permissive, as rcl),
//! `ROS_SECURITY_KEYSTORE=DIR`, and the node's enclave (`--ros-args --enclave /x`, or
//! `ROS_SECURITY_ENCLAVE_OVERRIDE`; default the node's fully qualified name, `/quad/quadsim`),
//! whose files are `DIR/enclaves/<enclave>/{identity_ca.cert.pem, cert.pem, key.pem,
//! permissions_ca.cert.pem, governance.p7s, permissions.p7s}` (the sros2 keystore layout).
//!
//! Enforce with anything missing is an error that names the file, before any DDS traffic;
//! Permissive with something missing runs unsecured and says why (rcl's behaviour).

use std::path::{Path, PathBuf};

/// The files of an enclave, as RustDDS's `with_ros_default_names` and Fast DDS read them.
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// Security files must be there: fail otherwise.
    Enforce,
    /// Use them if they are there, else run unsecured (and say so).
    Permissive,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SecurityError {
    #[error("ROS_SECURITY_ENABLE must be true or false (got {0:?})")]
    Enable(String),
    #[error("ROS_SECURITY_STRATEGY must be Enforce or Permissive (got {0:?})")]
    Strategy(String),
    #[error("security enforced: ROS_SECURITY_KEYSTORE is not set")]
    NoKeystore,
    #[error("security enforced: enclave {enclave}: cannot read {path}: {why}")]
    File {
        enclave: String,
        path: String,
        why: String,
    },
    #[error("security enforced: enclave {0:?} is not an absolute ROS name (e.g. /quad/quadsim)")]
    Enclave(String),
    #[error(
        "security enforced, but this quadsim was built without the `security` feature \
         (cargo build --release --features security)"
    )]
    NotBuilt,
}

/// What the environment asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SecurityEnv {
    pub enable: bool,
    pub strategy: Strategy,
    pub keystore: Option<PathBuf>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`.
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    /// From the process environment.
    pub fn from_env() -> Result<Self, SecurityError> {
        Self::from_vars(|k| std::env::var(k).ok())
    }

    /// From `var` (a name's value, if set).
    pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> Result<Self, SecurityError> {
        let set = |k: &str| var(k).filter(|v| !v.trim().is_empty());
        let enable = match set("ROS_SECURITY_ENABLE").as_deref().map(str::trim) {
            None => false,
            Some(v) if v.eq_ignore_ascii_case("true") => true,
            Some(v) if v.eq_ignore_ascii_case("false") => false,
            Some(v) => return Err(SecurityError::Enable(v.to_string())),
        };
        let strategy = match set("ROS_SECURITY_STRATEGY").as_deref().map(str::trim) {
            None => Strategy::Permissive,
            Some(v) if v.eq_ignore_ascii_case("enforce") => Strategy::Enforce,
            Some(v) if v.eq_ignore_ascii_case("permissive") => Strategy::Permissive,
            Some(v) => return Err(SecurityError::Strategy(v.to_string())),
        };
        Ok(SecurityEnv {
            enable,
            strategy,
            keystore: set("ROS_SECURITY_KEYSTORE").map(PathBuf::from),
            enclave_override: set("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        })
    }
}

/// An enclave whose six files are readable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Enclave {
    /// Its name (`/quad/quadsim`).
    pub name: String,
    /// `keystore/enclaves/<name>`.
    pub dir: PathBuf,
    pub strategy: Strategy,
}

/// What the node does about security.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// Not asked for (`ROS_SECURITY_ENABLE` unset or false).
    Off,
    /// Asked for under Permissive, but not possible: why.
    Unsecured(String),
    Secured(Enclave),
}

/// The enclave directory of `enclave` in `keystore`.
pub fn enclave_dir(keystore: &Path, enclave: &str) -> PathBuf {
    keystore
        .join("enclaves")
        .join(enclave.trim_start_matches('/'))
}

/// Decides for a node whose enclave is `enclave` (its `--enclave`, else its fully qualified
/// name) under `env`, checking the enclave's files; `built`: whether this binary has the
/// `security` feature.
pub fn resolve(env: &SecurityEnv, enclave: &str, built: bool) -> Result<Security, SecurityError> {
    if !env.enable {
        return Ok(Security::Off);
    }
    let name = env
        .enclave_override
        .as_deref()
        .unwrap_or(enclave)
        .to_string();
    let enforce = env.strategy == Strategy::Enforce;
    let problem = (|| {
        if !built {
            return Err(SecurityError::NotBuilt);
        }
        if !name.starts_with('/') || name.contains("//") {
            return Err(SecurityError::Enclave(name.clone()));
        }
        let keystore = env.keystore.as_ref().ok_or(SecurityError::NoKeystore)?;
        let dir = enclave_dir(keystore, &name);
        for f in ENCLAVE_FILES {
            let path = dir.join(f);
            std::fs::File::open(&path).map_err(|e| SecurityError::File {
                enclave: name.clone(),
                path: path.display().to_string(),
                why: e.to_string(),
            })?;
        }
        Ok(dir)
    })();
    match problem {
        Ok(dir) => Ok(Security::Secured(Enclave {
            name,
            dir,
            strategy: env.strategy,
        })),
        Err(e) if enforce => Err(e),
        Err(e) => Ok(Security::Unsecured(e.to_string().replacen(
            "security enforced",
            "security permissive",
            1,
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(vars: &[(&str, &str)]) -> Result<SecurityEnv, SecurityError> {
        let m: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        SecurityEnv::from_vars(|k| m.get(k).cloned())
    }

    #[test]
    fn the_variables_parse_as_rcl_reads_them() {
        assert!(!env(&[]).expect("empty").enable);
        let e = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
        ]);
        let e = e.expect("ok");
        assert!(e.enable && e.strategy == Strategy::Enforce);
        assert_eq!(
            env(&[("ROS_SECURITY_ENABLE", "yes")]),
            Err(SecurityError::Enable("yes".into()))
        );
        assert_eq!(
            env(&[("ROS_SECURITY_STRATEGY", "strict")]),
            Err(SecurityError::Strategy("strict".into()))
        );
    }

    #[test]
    fn enforce_names_the_missing_file_and_permissive_runs_unsecured() {
        let ks = std::env::temp_dir().join(format!("quadsim-ks-{}", std::process::id()));
        let dir = enclave_dir(&ks, "/quad/quadsim");
        std::fs::create_dir_all(&dir).expect("dir");
        for f in ENCLAVE_FILES.iter().filter(|f| **f != "permissions.p7s") {
            std::fs::write(dir.join(f), "x").expect("write");
        }
        let mut e = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
        ])
        .expect("env");
        e.keystore = Some(ks.clone());
        match resolve(&e, "/quad/quadsim", true) {
            Err(SecurityError::File { path, .. }) => assert!(path.ends_with("permissions.p7s")),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            resolve(&e, "/quad/quadsim", false),
            Err(SecurityError::NotBuilt)
        );
        e.strategy = Strategy::Permissive;
        assert!(matches!(
            resolve(&e, "/quad/quadsim", true),
            Ok(Security::Unsecured(why)) if why.contains("permissions.p7s")
        ));
        std::fs::write(dir.join("permissions.p7s"), "x").expect("write");
        e.strategy = Strategy::Enforce;
        assert_eq!(
            resolve(&e, "/quad/quadsim", true),
            Ok(Security::Secured(Enclave {
                name: "/quad/quadsim".into(),
                dir: dir.clone(),
                strategy: Strategy::Enforce,
            }))
        );
        e.enable = false;
        assert_eq!(resolve(&e, "/quad/quadsim", true), Ok(Security::Off));
        let _ = std::fs::remove_dir_all(ks);
    }
}
