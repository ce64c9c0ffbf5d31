//! `quadsim security create-keystore DIR` and `create-enclave DIR /enclave [--allow-...]` (no
//! grants: sros2's default policy).

use anyhow::{Context, Result};
use std::process::ExitCode;

use crate::cli::SecurityCmd;
use quadsim::keystore::{create_enclave, create_keystore, Grants};

pub fn run(cmd: SecurityCmd) -> Result<ExitCode> {
    match cmd {
        SecurityCmd::CreateKeystore { dir } => {
            create_keystore(&dir).with_context(|| format!("keystore {}", dir.display()))?;
            out!(
                "keystore {}: CA and signed governance; ROS_SECURITY_KEYSTORE={}",
                dir.display(),
                dir.display()
            );
        }
        SecurityCmd::CreateEnclave {
            dir,
            enclave,
            allow_publish,
            allow_subscribe,
            allow_serve,
            allow_call,
        } => {
            let grants = Grants {
                publish: allow_publish,
                subscribe: allow_subscribe,
                serve: allow_serve,
                call: allow_call,
            };
            let e = create_enclave(&dir, &enclave, &grants)
                .with_context(|| format!("enclave {enclave} in {}", dir.display()))?;
            let policy = if grants.is_empty() {
                " (no grants: sros2's default policy, every ROS topic, service and action)"
            } else {
                ""
            };
            out!("enclave {enclave}: {}{policy}", e.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
