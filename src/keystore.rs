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
//! An enclave made without grants gets sros2's default policy (what `ros2 security
//! create_enclave` writes: every ROS topic, service and action, [`SROS2_DEFAULT_TOPICS`]); grants
//! narrow it to what they name.
//!
//! The governance encrypts discovery, liveliness and every DATA submessage
//! (`metadata_protection_kind` ENCRYPT) and signs each RTPS message; it sets
//! `data_protection_kind` NONE where sros2 sets ENCRYPT, because RustDDS 0.15 cannot decrypt a
//! Fast DDS payload encrypted that way (docs/security.md; with the submessage encrypted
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

/// Runs `openssl args`; what it prints.
fn openssl(what: &str, args: &[&str]) -> Result<String, KeystoreError> {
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
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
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
    .map(drop)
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
/// None at all (`Grants::default()`) means sros2's default policy ([`SROS2_DEFAULT_TOPICS`]).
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

/// The DDS topics `ros2 security create_enclave` (Jazzy's sros2) lets an enclave publish and
/// subscribe to when it is given no policy: its default policy (`policy/defaults/policy.xml`:
/// topics, services and actions `/*`, every verb ALLOW) rendered by its
/// `policy/templates/dds/permissions.xsl`, in that template's order. It adds a second rule for
/// `ros_discovery_info` (on rmw_fastrtps, rmw_cyclonedds and rmw_connextdds), as this does.
pub const SROS2_DEFAULT_TOPICS: [&str; 11] = [
    "rq/*/_action/cancel_goalRequest",
    "rq/*/_action/get_resultRequest",
    "rq/*/_action/send_goalRequest",
    "rq/*Request",
    "rr/*/_action/cancel_goalReply",
    "rr/*/_action/get_resultReply",
    "rr/*/_action/send_goalReply",
    "rt/*/_action/feedback",
    "rt/*/_action/status",
    "rr/*Reply",
    "rt/*",
];

impl Grants {
    /// No grant at all: the enclave gets sros2's default policy.
    pub fn is_empty(&self) -> bool {
        self.publish.is_empty()
            && self.subscribe.is_empty()
            && self.serve.is_empty()
            && self.call.is_empty()
    }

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

/// One `allow_rule` of a grant: these DDS topics to publish and to subscribe to, on every domain.
fn allow_rule(publish: &[&str], subscribe: &[&str]) -> String {
    let topics = |ts: &[&str]| {
        ts.iter()
            .map(|t| format!("            <topic>{t}</topic>\n"))
            .collect::<String>()
    };
    format!(
        r#"      <allow_rule>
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
"#,
        topics(publish),
        topics(subscribe)
    )
}

/// `enclave`'s permissions for `grants`, valid from `not_before` to `not_after` (ISO 8601, UTC;
/// its certificate's validity, as sros2 writes it). No grants: sros2's default policy, the
/// rules `ros2 security create_enclave` writes (everything ROS, [`SROS2_DEFAULT_TOPICS`], and
/// `ros_discovery_info`); with grants, one rule with what they name (see [`Grants::dds`]). Both
/// deny everything else and cover every ROS domain, as the governance does (sros2 writes the one
/// `ROS_DOMAIN_ID` it was run with).
pub fn permissions_xml(
    enclave: &str,
    grants: &Grants,
    not_before: &str,
    not_after: &str,
) -> Result<String, KeystoreError> {
    let rules = if grants.is_empty() {
        let discovery = ["ros_discovery_info"];
        allow_rule(&SROS2_DEFAULT_TOPICS, &SROS2_DEFAULT_TOPICS)
            + &allow_rule(&discovery, &discovery)
    } else {
        let (publish, subscribe) = grants.dds()?;
        fn refs(v: &[String]) -> Vec<&str> {
            v.iter().map(String::as_str).collect()
        }
        allow_rule(&refs(&publish), &refs(&subscribe))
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
{rules}      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#
    ))
}

/// The validity of the certificate `cert` as `YYYY-MM-DDTHH:MM:SS` (UTC): what sros2 writes in
/// the enclave's permissions (`openssl` prints the dates, GNU `date` rewrites them).
fn cert_validity(cert: &Path) -> Result<(String, String), KeystoreError> {
    let dates = openssl(
        "x509 -dates (the enclave's certificate)",
        &["x509", "-in", s(cert), "-noout", "-startdate", "-enddate"],
    )?;
    let iso = |key: &str| -> Result<String, KeystoreError> {
        let bad = |err: std::io::Error| KeystoreError::Io {
            path: format!("date (for {key} of {})", cert.display()),
            err,
        };
        let when = dates
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .ok_or_else(|| bad(std::io::Error::other(format!("openssl printed {dates:?}"))))?;
        let out = Command::new("date")
            .args(["-u", "-d", when, "+%Y-%m-%dT%H:%M:%S"])
            .output()
            .map_err(bad)?;
        let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
        if !out.status.success() || text.is_empty() {
            let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
            return Err(bad(std::io::Error::other(stderr)));
        }
        Ok(text)
    };
    Ok((iso("notBefore=")?, iso("notAfter=")?))
}

/// A serial number unique to this certificate: the time in nanoseconds.
fn serial() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    t.to_string()
}

/// Creates (or renews) `enclave` in the keystore `dir`: its key and certificate (subject
/// `CN=<enclave>`, signed by the keystore's CA, not a CA itself, ten years) and its signed
/// permissions for `grants` (none: sros2's default policy), valid as long as the certificate.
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
    // Not a CA, as sros2 marks its enclaves' certificates.
    let ext = e.join("cert.ext");
    write(&ext, "basicConstraints=CA:FALSE\n")?;
    let signed = openssl(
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
            "-extfile",
            s(&ext),
            "-out",
            s(&cert),
        ],
    );
    let _ = std::fs::remove_file(&csr);
    let _ = std::fs::remove_file(&ext);
    signed?;
    let (not_before, not_after) = cert_validity(&cert)?;
    let xml = e.join("permissions.xml");
    write(
        &xml,
        &permissions_xml(enclave, grants, &not_before, &not_after)?,
    )?;
    sign(dir, &xml, &e.join("permissions.p7s"))?;
    // The shared files, linked relative to the enclave (as sros2 links them); the root enclave
    // `/` is `enclaves/` itself, whose governance.p7s is the keystore's own.
    let depth = enclave.split('/').filter(|p| !p.is_empty()).count();
    let up = "../".repeat(depth + 1);
    if depth > 0 {
        link(
            &format!("{up}enclaves/governance.p7s"),
            &e.join("governance.p7s"),
        )?;
    }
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

    /// A grant's rules as (kind, domains, publish topics, subscribe topics).
    type Rule = (String, String, Vec<String>, Vec<String>);

    /// The child elements of `n`.
    fn elems<'a, 'i>(n: roxmltree::Node<'a, 'i>) -> Vec<roxmltree::Node<'a, 'i>> {
        n.children().filter(|c| c.is_element()).collect()
    }

    fn text(n: roxmltree::Node<'_, '_>) -> String {
        n.text().unwrap_or_default().trim().to_string()
    }

    /// Reads the one grant of a permissions document: its name, subject, validity, rules and
    /// default.
    fn read_grant(xml: &str) -> (String, String, (String, String), Vec<Rule>, String) {
        let doc = roxmltree::Document::parse(xml).expect("well-formed XML");
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "dds");
        let perms = elems(root);
        assert_eq!(perms.len(), 1);
        let grants = elems(perms[0]);
        assert_eq!(grants.len(), 1, "one grant");
        let g = grants[0];
        let parts = elems(g);
        let names: Vec<&str> = parts.iter().map(|n| n.tag_name().name()).collect();
        assert_eq!(names[..2], ["subject_name", "validity"], "{names:?}");
        assert_eq!(names.last(), Some(&"default"), "{names:?}");
        let v = elems(parts[1]);
        let validity = (text(v[0]), text(v[1]));
        let topics = |rule: roxmltree::Node<'_, '_>, verb: &str| -> Vec<String> {
            elems(rule)
                .into_iter()
                .filter(|n| n.tag_name().name() == verb)
                .flat_map(|n| elems(elems(n)[0]))
                .map(text)
                .collect()
        };
        let rules = parts[2..parts.len() - 1]
            .iter()
            .map(|r| {
                let d = elems(*r)[0];
                assert_eq!(d.tag_name().name(), "domains");
                let domains = elems(d)
                    .into_iter()
                    .map(|x| {
                        elems(x)
                            .into_iter()
                            .map(text)
                            .collect::<Vec<_>>()
                            .join("..")
                    })
                    .collect::<Vec<_>>()
                    .join(",");
                (
                    r.tag_name().name().to_string(),
                    domains,
                    topics(*r, "publish"),
                    topics(*r, "subscribe"),
                )
            })
            .collect();
        (
            g.attribute("name").unwrap_or_default().to_string(),
            text(parts[0]),
            validity,
            rules,
            text(*parts.last().expect("default")),
        )
    }

    #[test]
    fn no_grants_is_sros2s_default_policy() {
        assert!(Grants::default().is_empty());
        let x = permissions_xml(
            "/quad/quadsim",
            &Grants::default(),
            "2026-01-01T00:00:00",
            "2035-12-30T00:00:00",
        )
        .expect("xml");
        let (name, subject, validity, rules, default) = read_grant(&x);
        assert_eq!(name, "/quad/quadsim");
        assert_eq!(subject, "CN=/quad/quadsim");
        assert_eq!(
            validity,
            ("2026-01-01T00:00:00".into(), "2035-12-30T00:00:00".into())
        );
        assert_eq!(default, "DENY");
        // What sros2's permissions.xsl makes of its policy/defaults/policy.xml: every ROS topic,
        // service and action both ways, then `ros_discovery_info`; no deny rule.
        let all: Vec<String> = [
            "rq/*/_action/cancel_goalRequest",
            "rq/*/_action/get_resultRequest",
            "rq/*/_action/send_goalRequest",
            "rq/*Request",
            "rr/*/_action/cancel_goalReply",
            "rr/*/_action/get_resultReply",
            "rr/*/_action/send_goalReply",
            "rt/*/_action/feedback",
            "rt/*/_action/status",
            "rr/*Reply",
            "rt/*",
        ]
        .map(String::from)
        .into();
        let discovery = vec!["ros_discovery_info".to_string()];
        assert_eq!(
            rules,
            vec![
                ("allow_rule".into(), "0..232".into(), all.clone(), all),
                (
                    "allow_rule".into(),
                    "0..232".into(),
                    discovery.clone(),
                    discovery
                ),
            ]
        );
    }

    #[test]
    fn grants_replace_the_default_policy() {
        let g = Grants {
            subscribe: vec!["/quad/*".into()],
            ..Grants::default()
        };
        assert!(!g.is_empty());
        let x = permissions_xml(
            "/listener",
            &g,
            "2026-01-01T00:00:00",
            "2036-01-01T00:00:00",
        )
        .expect("xml");
        let (_, _, _, rules, default) = read_grant(&x);
        assert_eq!(default, "DENY");
        assert_eq!(rules.len(), 1, "{rules:?}");
        let (kind, domains, publish, subscribe) = &rules[0];
        assert_eq!((kind.as_str(), domains.as_str()), ("allow_rule", "0..232"));
        assert_eq!(
            publish,
            &["ros_discovery_info", "rt/rosout", "rt/parameter_events"]
        );
        assert_eq!(
            subscribe,
            &["ros_discovery_info", "rt/parameter_events", "rt/quad/*"]
        );
    }
}
