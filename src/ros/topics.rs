//! Topic names of DESIGN §3 under a namespace.

/// The node's default namespace.
pub const DEFAULT_NAMESPACE: &str = "quad";

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    pub pose: String,
    pub twist: String,
    pub odom: String,
    pub imu: String,
    pub cmd: String,
    /// Global topics (not namespaced, as tf2 and rclpy expect).
    pub tf: String,
    pub clock: String,
    pub diagnostics: String,
}

impl Topics {
    /// Names under `ns` (`quad`, `/quad` and `/quad/` are the same; `""` or `/` is the root).
    pub fn new(ns: &str) -> Self {
        let ns = ns.trim_matches('/');
        let name = |n: &str| {
            if ns.is_empty() {
                format!("/{n}")
            } else {
                format!("/{ns}/{n}")
            }
        };
        Topics {
            pose: name("pose"),
            twist: name("twist"),
            odom: name("odom"),
            imu: name("imu"),
            cmd: name("cmd"),
            tf: "/tf".into(),
            clock: "/clock".into(),
            diagnostics: "/diagnostics".into(),
        }
    }
}

impl Default for Topics {
    fn default() -> Self {
        Topics::new(DEFAULT_NAMESPACE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn namespaces_normalize() {
        assert_eq!(Topics::new("quad").pose, "/quad/pose");
        assert_eq!(Topics::new("/quad/").cmd, "/quad/cmd");
        assert_eq!(Topics::new("/a/b").imu, "/a/b/imu");
        assert_eq!(Topics::new("/").odom, "/odom");
    }
}
