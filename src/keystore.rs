//! `quadsim security create-keystore` / `create-enclave`: an SROS2 keystore for users without the
//! ROS CLI, in the layout and file formats of `ros2 security` (Jazzy's sros2): one CA for
//! identities and permissions (ECDSA P-256), a signed governance, and per enclave its
//! certificate, key and signed permissions. The cryptography is `openssl`'s (the command-line
//! tool, as sros2's own tests use it): keys, certificates and S/MIME signatures.
//!
//! ```text
//! DIR/public/{ca.cert.pem, identity_ca.cert.pem -> ca.cert.pem, permissions_ca.cert.pem -> ca.cert.pem}
//! DIR/private/{ca.key.pem, identity_ca.key.pem -> ca.key.pem, permissions_ca.key.pem -> ca.key.pem}
//! DIR/enclaves/{governance.xml, governance.p7s}
//! DIR/enclaves/<enclave>/{cert.pem, key.pem, permissions.xml, permissions.p7s,
//!     governance.p7s, identity_ca.cert.pem, permissions_ca.cert.pem (the last three links)}
//! ```
//!
//! The governance encrypts discovery, liveliness and every DATA submessage
//! (`metadata_protection_kind` ENCRYPT) and signs each RTPS message; it sets
//! `data_protection_kind` NONE where sros2 sets ENCRYPT, because RustDDS 0.15 cannot decrypt a
//! Fast DDS payload encrypted that way (README, "Security (SROS2)"; with the submessage encrypted
//! the payload is not on the wire in clear either way).

use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(Debug, thiserror::Error)]
pub enum KeystoreError {
    #[error("cannot run openssl (install it: apt-get install openssl): {0}")]
    NoOpenssl(std::io::Error),
    #[error("openssl {what} failed: {stderr}")]
    Openssl { what: String, stderr: String },
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{0} is not a keystore (no public/ca.cert.pem): run create-keystore first")]
    NotKeystore(String),
    #[error("enclave {0:?} must be an absolute ROS name (e.g. /quad/quadsim)")]
    Enclave(String),
    #[error("{0:?} is not a ROS topic or service name")]
    Name(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> KeystoreError + '_ {
    move |err| KeystoreError::Io {
        path: path.display().to_string(),
        err,
    }
}

fn openssl(what: &str, args: &[&str]) -> Result<(), KeystoreError> {
    let out = Command::new("openssl")
        .args(args)
        .output()
        .map_err(KeystoreError::NoOpenssl)?;
    if !out.status.success() {
        return Err(KeystoreError::Openssl {
            what: what.to_string(),
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap_or_default()
}

fn write(path: &Path, text: &str) -> Result<(), KeystoreError> {
    std::fs::write(path, text).map_err(io(path))
}

/// A fresh link `at` → `to` (relative), replacing what was there.
fn link(to: &str, at: &Path) -> Result<(), KeystoreError> {
    let _ = std::fs::remove_file(at);
    std::os::unix::fs::symlink(to, at).map_err(io(at))
}

/// An ECDSA P-256 private key (PKCS#8 PEM), readable only by its owner.
fn new_key(path: &Path) -> Result<(), KeystoreError> {
    openssl(
        "genpkey",
        &[
            "genpkey",
            "-algorithm",
            "EC",
            "-pkeyopt",
            "ec_paramgen_curve:P-256",
            "-out",
            s(path),
        ],
    )?;
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(io(path))
}

/// `text` signed by the CA as S/MIME (detached, text), as sros2 signs governance and
/// permissions.
fn sign(ks: &Path, text: &Path, out: &Path) -> Result<(), KeystoreError> {
    let (cert, key) = (ks.join("public/ca.cert.pem"), ks.join("private/ca.key.pem"));
    openssl(
        "smime -sign",
        &[
            "smime",
            "-sign",
            "-text",
            "-in",
            s(text),
            "-out",
            s(out),
            "-signer",
            s(&cert),
            "-inkey",
            s(&key),
        ],
    )
}

/// The domains a keystore's governance and permissions cover (ROS_DOMAIN_ID 0..=232).
const DOMAINS: &str = "<domains>
        <id_range>
          <min>0</min>
          <max>232</max>
        </id_range>
      </domains>";

/// The governance of every keystore this tool makes (see the module docs).
pub fn governance_xml() -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      {DOMAINS}
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

/// Creates the keystore `dir` (its CA and signed governance); an existing CA is kept.
pub fn create_keystore(dir: &Path) -> Result<(), KeystoreError> {
    for sub in ["public", "private", "enclaves"] {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(io(&d))?;
    }
    let (cert, key) = (
        dir.join("public/ca.cert.pem"),
        dir.join("private/ca.key.pem"),
    );
    if !cert.exists() {
        new_key(&key)?;
        openssl(
            "req -x509 (the CA)",
            &[
                "req",
                "-x509",
                "-new",
                "-key",
                s(&key),
                "-subj",
                "/CN=sros2CA",
                "-days",
                "3650",
                "-sha256",
                "-addext",
                "basicConstraints=critical,CA:TRUE",
                "-addext",
                "keyUsage=critical,keyCertSign,cRLSign,digitalSignature",
                "-out",
                s(&cert),
            ],
        )?;
    }
    for role in ["identity_ca", "permissions_ca"] {
        link("ca.cert.pem", &dir.join(format!("public/{role}.cert.pem")))?;
        link("ca.key.pem", &dir.join(format!("private/{role}.key.pem")))?;
    }
    let xml = dir.join("enclaves/governance.xml");
    write(&xml, &governance_xml())?;
    sign(dir, &xml, &dir.join("enclaves/governance.p7s"))
}

/// What an enclave may do, in ROS names (`/quad/pose`; `*` matches as DDS permissions match).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Grants {
    pub publish: Vec<String>,
    pub subscribe: Vec<String>,
    /// Services it serves (`/quad/quadsim/reset`).
    pub serve: Vec<String>,
    /// Services it calls.
    pub call: Vec<String>,
}

/// A ROS name as rmw names its DDS topic: `rt/quad/pose` (`prefix` `rt`, `rq`, `rr`, with
/// `suffix` `Request`/`Reply` for services).
fn dds_name(ros: &str, prefix: &str, suffix: &str) -> Result<String, KeystoreError> {
    let ok = ros.starts_with('/')
        && ros.len() > 1
        && ros
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_/*?".contains(c));
    if !ok {
        return Err(KeystoreError::Name(ros.to_string()));
    }
    Ok(format!("{prefix}{ros}{suffix}"))
}

impl Grants {
    /// The DDS topics it may publish and subscribe to, with what every ROS 2 node uses
    /// (`ros_discovery_info`, `rt/rosout`, `rt/parameter_events`).
    pub fn dds(&self) -> Result<(Vec<String>, Vec<String>), KeystoreError> {
        let mut publish = vec!["ros_discovery_info".to_string(), "rt/rosout".into()];
        let mut subscribe = vec!["ros_discovery_info".to_string()];
        publish.push("rt/parameter_events".into());
        subscribe.push("rt/parameter_events".into());
        for t in &self.publish {
            publish.push(dds_name(t, "rt", "")?);
        }
        for t in &self.subscribe {
            subscribe.push(dds_name(t, "rt", "")?);
        }
        for sv in &self.serve {
            subscribe.push(dds_name(sv, "rq", "Request")?);
            publish.push(dds_name(sv, "rr", "Reply")?);
        }
        for sv in &self.call {
            publish.push(dds_name(sv, "rq", "Request")?);
            subscribe.push(dds_name(sv, "rr", "Reply")?);
        }
        Ok((publish, subscribe))
    }
}

/// `enclave`'s permissions for `grants`, valid from `not_before` for ten years (ISO 8601).
pub fn permissions_xml(
    enclave: &str,
    grants: &Grants,
    not_before: &str,
    not_after: &str,
) -> Result<String, KeystoreError> {
    let (publish, subscribe) = grants.dds()?;
    let topics = |ts: &[String]| {
        ts.iter()
            .map(|t| format!("            <topic>{t}</topic>\n"))
            .collect::<String>()
    };
    Ok(format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{enclave}">
      <subject_name>CN={enclave}</subject_name>
      <validity>
        <not_before>{not_before}</not_before>
        <not_after>{not_after}</not_after>
      </validity>
      <allow_rule>
        {DOMAINS}
        <publish>
          <topics>
{}          </topics>
        </publish>
        <subscribe>
          <topics>
{}          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        topics(&publish),
        topics(&subscribe)
    ))
}

/// UTC now and ten years on, as `YYYY-MM-DDTHH:MM:SS` (from `date`, which every system has).
fn validity() -> Result<(String, String), KeystoreError> {
    let date = |args: &[&str]| -> Result<String, KeystoreError> {
        let out = Command::new("date")
            .args(args)
            .output()
            .map_err(|e| KeystoreError::Io {
                path: "date".into(),
                err: e,
            })?;
        Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
    };
    let now = date(&["-u", "+%Y-%m-%dT%H:%M:%S"])?;
    let later = date(&["-u", "-d", "+10 years", "+%Y-%m-%dT%H:%M:%S"])?;
    Ok((now, later))
}

/// A serial number unique to this certificate: the time in nanoseconds.
fn serial() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    t.to_string()
}

/// Creates (or renews) `enclave` in the keystore `dir`: its key and certificate (subject
/// `CN=<enclave>`, signed by the keystore's CA) and its signed permissions for `grants`.
pub fn create_enclave(
    dir: &Path,
    enclave: &str,
    grants: &Grants,
) -> Result<PathBuf, KeystoreError> {
    if !dir.join("public/ca.cert.pem").exists() {
        return Err(KeystoreError::NotKeystore(dir.display().to_string()));
    }
    let valid = enclave.starts_with('/')
        && !enclave.contains("//")
        && enclave
            .trim_start_matches('/')
            .split('/')
            .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
    if !valid && enclave != "/" {
        return Err(KeystoreError::Enclave(enclave.to_string()));
    }
    let e = crate::dds::security::enclave_dir(dir, enclave);
    std::fs::create_dir_all(&e).map_err(io(&e))?;
    let (key, csr, cert) = (e.join("key.pem"), e.join("cert.csr"), e.join("cert.pem"));
    new_key(&key)?;
    let subject = format!("/CN={}", enclave.replace('/', "\\/"));
    openssl(
        "req (the enclave's request)",
        &[
            "req",
            "-new",
            "-key",
            s(&key),
            "-subj",
            &subject,
            "-out",
            s(&csr),
        ],
    )?;
    let (ca_cert, ca_key) = (
        dir.join("public/ca.cert.pem"),
        dir.join("private/ca.key.pem"),
    );
    openssl(
        "x509 -req (the enclave's certificate)",
        &[
            "x509",
            "-req",
            "-in",
            s(&csr),
            "-CA",
            s(&ca_cert),
            "-CAkey",
            s(&ca_key),
            "-set_serial",
            &serial(),
            "-days",
            "3650",
            "-sha256",
            "-out",
            s(&cert),
        ],
    )?;
    let _ = std::fs::remove_file(&csr);
    let (not_before, not_after) = validity()?;
    let xml = e.join("permissions.xml");
    write(
        &xml,
        &permissions_xml(enclave, grants, &not_before, &not_after)?,
    )?;
    sign(dir, &xml, &e.join("permissions.p7s"))?;
    // The shared files, linked relative to the enclave (as sros2 links them).
    let up = "../".repeat(enclave.trim_start_matches('/').split('/').count() + 1);
    link(
        &format!("{up}enclaves/governance.p7s"),
        &e.join("governance.p7s"),
    )?;
    for f in ["identity_ca.cert.pem", "permissions_ca.cert.pem"] {
        link(&format!("{up}public/{f}"), &e.join(f))?;
    }
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grants_name_dds_topics_as_rmw_does() {
        let g = Grants {
            publish: vec!["/quad/cmd".into()],
            subscribe: vec!["/quad/*".into()],
            serve: vec![],
            call: vec!["/quad/quadsim/reset".into()],
        };
        let (p, s) = g.dds().expect("names");
        assert!(p.contains(&"rt/quad/cmd".to_string()));
        assert!(p.contains(&"rq/quad/quadsim/resetRequest".to_string()));
        assert!(s.contains(&"rt/quad/*".to_string()));
        assert!(s.contains(&"rr/quad/quadsim/resetReply".to_string()));
        let bad = Grants {
            publish: vec!["quad/cmd".into()],
            ..Grants::default()
        };
        assert!(matches!(bad.dds(), Err(KeystoreError::Name(_))));
        let x = permissions_xml("/peer", &g, "2026-01-01T00:00:00", "2036-01-01T00:00:00")
            .expect("xml");
        assert!(x.contains("<subject_name>CN=/peer</subject_name>"));
        assert!(x.contains("<default>DENY</default>"));
    }
}
