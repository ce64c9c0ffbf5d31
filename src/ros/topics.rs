//! Topic names of DESIGN §3 under a namespace.

/// The node's default namespace.
pub const DEFAULT_NAMESPACE: &str = "quad";

/// The node's topics (DESIGN §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    Pose,
    Twist,
    Odom,
    Imu,
    Cmd,
    Tf,
    Clock,
    Diagnostics,
    /// `/parameter_events`: the node's parameter changes, at the tick they took effect.
    ParameterEvents,
}

impl Topic {
    /// The four state topics, in the order each tick publishes and records them.
    pub const STATE: [Topic; 4] = [Topic::Pose, Topic::Twist, Topic::Odom, Topic::Imu];
}

/// The topics' names under one namespace.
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
    pub parameter_events: String,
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
            parameter_events: "/parameter_events".into(),
        }
    }
}

impl Topics {
    pub fn name(&self, t: Topic) -> &str {
        match t {
            Topic::Pose => &self.pose,
            Topic::Twist => &self.twist,
            Topic::Odom => &self.odom,
            Topic::Imu => &self.imu,
            Topic::Cmd => &self.cmd,
            Topic::Tf => &self.tf,
            Topic::Clock => &self.clock,
            Topic::Diagnostics => &self.diagnostics,
            Topic::ParameterEvents => &self.parameter_events,
        }
    }

    /// The topic named `name`, if it is one of these.
    pub fn topic(&self, name: &str) -> Option<Topic> {
        [
            Topic::Pose,
            Topic::Twist,
            Topic::Odom,
            Topic::Imu,
            Topic::Cmd,
            Topic::Tf,
            Topic::Clock,
            Topic::Diagnostics,
            Topic::ParameterEvents,
        ]
        .into_iter()
        .find(|t| self.name(*t) == name)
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
        let t = Topics::new("/a");
        assert_eq!(t.topic("/a/imu"), Some(Topic::Imu));
        assert_eq!(t.topic("/tf").map(|x| t.name(x)), Some("/tf"));
        assert_eq!(t.topic("/quad/imu"), None);
    }
}
