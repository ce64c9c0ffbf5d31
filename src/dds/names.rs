//! The node's place in the ROS graph: its identity ([`NodeIdentity`]: namespace, name, domain,
//! enclave), the name forms rcl uses (absolute namespaces, `/ns/name` split) and the domain from
//! `ROS_DOMAIN_ID`.

use crate::dds::error::NodeError;

/// The node's identity in the ROS graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeIdentity {
    /// Absolute namespace, `/quad` by default (`/` for the root).
    pub namespace: String,
    pub name: String,
    pub domain_id: u16,
    /// The SROS2 enclave the participant authenticates with (`None`: unsecured).
    pub enclave: Option<crate::dds::security::Enclave>,
}

impl NodeIdentity {
    pub fn fully_qualified(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.name)
        } else {
            format!("{}/{}", self.namespace, self.name)
        }
    }
}

/// Normalizes a namespace to absolute form without a trailing slash (`quad/` → `/quad`).
pub fn absolute_namespace(ns: &str) -> String {
    let t = ns.trim_matches('/');
    if t.is_empty() {
        "/".into()
    } else {
        format!("/{t}")
    }
}

/// Splits `/a/b/name` into (`/a/b`, `name`), `/name` into (`/`, `name`).
pub(crate) fn split_name(topic: &str) -> (&str, &str) {
    match topic.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((ns, base)) => (ns, base),
        None => ("/", topic),
    }
}

/// The DDS domain from `ROS_DOMAIN_ID` (0 when unset or empty), as rcl reads it.
pub fn domain_from_env() -> Result<u16, NodeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or(NodeError::DomainId(v)),
        _ => Ok(0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_to_absolute_forms() {
        assert_eq!(absolute_namespace("quad"), "/quad");
        assert_eq!(absolute_namespace("/quad/"), "/quad");
        assert_eq!(absolute_namespace("/"), "/");
        assert_eq!(split_name("/quad/pose"), ("/quad", "pose"));
        assert_eq!(split_name("/a/b/imu"), ("/a/b", "imu"));
        assert_eq!(split_name("/tf"), ("/", "tf"));
        let id = NodeIdentity {
            namespace: "/".into(),
            name: "quadsim".into(),
            domain_id: 0,
            enclave: None,
        };
        assert_eq!(id.fully_qualified(), "/quadsim");
    }
}
