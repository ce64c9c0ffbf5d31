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
    /// `--ros-args -r from:=to` for this node: its topics', services' and action's names.
    pub remaps: crate::ros::remap::Remaps,
}

impl NodeIdentity {
    /// How the node names its topics.
    pub fn naming(&self) -> crate::ros::topics::Naming {
        crate::ros::topics::Naming {
            namespace: self.namespace.clone(),
            remaps: self.remaps.clone(),
        }
    }

    pub fn fully_qualified(&self) -> String {
        crate::ros::topics::fully_qualified(&self.namespace, &self.name)
    }
}

pub use crate::ros::topics::absolute_namespace;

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
            remaps: Default::default(),
        };
        assert_eq!(id.fully_qualified(), "/quadsim");
    }
}
