//! Topic names (docs/node.md, Topics) under a namespace, and a fleet's: one [`Topics`]
//! per vehicle, each under `<namespace>/<vehicle name>` (the global ones are the same in all).

/// The node's default namespace.
pub const DEFAULT_NAMESPACE: &str = "quad";

/// The node's default namespace for `config`: `quad`, or the root for a named fleet (whose
/// vehicles' topics sit under their names: `/quad3/pose`, the node `/quadsim`).
pub fn default_namespace(config: &crate::config::Config) -> &'static str {
    if config.fleet.named() {
        "/"
    } else {
        DEFAULT_NAMESPACE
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

/// The node `name` in the namespace `ns` (absolute): `/ns/name`, `/name` at the root.
pub fn fully_qualified(ns: &str, name: &str) -> String {
    format!("{}/{name}", ns.trim_end_matches('/'))
}

/// Each vehicle's topics under the node's namespace `ns`: the namespace's own for one vehicle
/// without a fleet, `<ns>/<name>/...` for each vehicle of a named fleet.
pub fn fleet_topics(ns: &str, config: &crate::config::Config) -> Vec<Topics> {
    if !config.fleet.named() {
        return vec![Topics::new(ns)];
    }
    config
        .fleet
        .names()
        .iter()
        .map(|name| Topics::vehicle(ns, name))
        .collect()
}

/// How a node names its topics: its namespace (absolute) and its remap rules.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Naming {
    pub namespace: String,
    pub remaps: crate::ros::remap::Remaps,
}

impl Naming {
    /// The default names under `ns`, without remaps.
    pub fn plain(ns: &str) -> Naming {
        Naming {
            namespace: ns.to_string(),
            remaps: Default::default(),
        }
    }

    /// Each vehicle's topics ([`fleet_topics`]), remapped.
    pub fn fleet(&self, config: &crate::config::Config) -> Vec<Topics> {
        fleet_topics(&self.namespace, config)
            .into_iter()
            .map(|t| t.remapped(&self.remaps))
            .collect()
    }

    /// A fleet vehicle's topics ([`Topics::vehicle`]), remapped.
    pub fn vehicle(&self, name: &str) -> Topics {
        Topics::vehicle(&self.namespace, name).remapped(&self.remaps)
    }
}

/// The vehicle and topic that `name` is, in a fleet's topics (global topics: vehicle 0).
pub fn find(fleet: &[Topics], name: &str) -> Option<(usize, Topic)> {
    fleet
        .iter()
        .enumerate()
        .find_map(|(i, t)| t.topic(name).map(|topic| (i, topic)))
}

/// The node's topics (the topic table of docs/node.md).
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
    /// `<ns>/markers`: every vehicle's rotor thrust arrows and path (MarkerArray).
    Markers,
    /// `<ns>/robot_description`: the URDF of the airframe(s), transient local.
    RobotDescription,
    /// `<ns>/input_events`: every input event but the commands (resets, teleports, spawns,
    /// deletions, parameter changes), in-stream at its tick; recorded only.
    InputEvents,
}

impl Topic {
    /// The four state topics, in the order each tick publishes and records them.
    pub const STATE: [Topic; 4] = [Topic::Pose, Topic::Twist, Topic::Odom, Topic::Imu];

    /// Every topic.
    pub const ALL: [Topic; 12] = [
        Topic::Pose,
        Topic::Twist,
        Topic::Odom,
        Topic::Imu,
        Topic::Cmd,
        Topic::Tf,
        Topic::Clock,
        Topic::Diagnostics,
        Topic::ParameterEvents,
        Topic::Markers,
        Topic::RobotDescription,
        Topic::InputEvents,
    ];
}

/// One `T` per topic (indexed by `Topic as usize`), `None` where there is none.
pub type ByTopic<T> = [Option<T>; Topic::ALL.len()];

/// One `T` per topic of the node's and of each vehicle's (a recording's channels, the live
/// view's): where (topic, vehicle) goes.
#[derive(Clone, Debug)]
pub struct PerTopic<T> {
    pub node: ByTopic<T>,
    /// One set per vehicle.
    pub vehicles: Vec<ByTopic<T>>,
}

impl<T> Default for PerTopic<T> {
    fn default() -> Self {
        PerTopic {
            node: std::array::from_fn(|_| None),
            vehicles: Vec::new(),
        }
    }
}

impl<T: Copy> PerTopic<T> {
    /// The `T` of `topic` (of `vehicle`, for a vehicle's topics); `None` for a topic there is
    /// none of, or a vehicle there is not.
    pub fn of(&self, topic: Topic, vehicle: usize) -> Option<T> {
        let t = topic as usize;
        self.node[t].or_else(|| self.vehicles.get(vehicle).and_then(|c| c[t]))
    }
}

/// The topics' names under one namespace.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    pub pose: String,
    pub twist: String,
    pub odom: String,
    pub imu: String,
    pub cmd: String,
    /// The vehicle's own reset service (a fleet's `/<name>/reset`).
    pub reset: String,
    /// Global topics (not namespaced, as tf2 and rclpy expect).
    pub tf: String,
    pub clock: String,
    pub diagnostics: String,
    pub parameter_events: String,
    /// The node's (under its namespace, one for the whole fleet).
    pub markers: String,
    pub robot_description: String,
    pub input_events: String,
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
            reset: name("reset"),
            tf: "/tf".into(),
            clock: "/clock".into(),
            diagnostics: "/diagnostics".into(),
            parameter_events: "/parameter_events".into(),
            markers: name("markers"),
            robot_description: name("robot_description"),
            input_events: name("input_events"),
        }
    }
}

impl Topics {
    /// A fleet vehicle's topics: under `<ns>/<name>` (`/quad3/pose` at the root).
    pub fn vehicle(ns: &str, name: &str) -> Self {
        let node = Topics::new(ns);
        Topics {
            markers: node.markers,
            robot_description: node.robot_description,
            input_events: node.input_events,
            ..Topics::new(&format!("{}/{name}", ns.trim_matches('/')))
        }
    }

    /// These names under `remaps` (the vehicle's reset service too).
    pub fn remapped(self, remaps: &crate::ros::remap::Remaps) -> Topics {
        if remaps.is_empty() {
            return self;
        }
        let mut t = self;
        for name in [
            &mut t.pose,
            &mut t.twist,
            &mut t.odom,
            &mut t.imu,
            &mut t.cmd,
            &mut t.reset,
            &mut t.tf,
            &mut t.clock,
            &mut t.diagnostics,
            &mut t.parameter_events,
            &mut t.markers,
            &mut t.robot_description,
            &mut t.input_events,
        ] {
            *name = remaps.apply(name);
        }
        t
    }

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
            Topic::Markers => &self.markers,
            Topic::RobotDescription => &self.robot_description,
            Topic::InputEvents => &self.input_events,
        }
    }

    /// The topic named `name`, if it is one of these.
    pub fn topic(&self, name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| self.name(*t) == name)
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

    #[test]
    fn remaps_rename_a_fleets_topics_and_services() {
        use crate::ros::remap::{Remaps, Rule};
        let mut c = crate::config::Config::default();
        c.fleet.count = Some(2);
        let rule = |from: &str, to: &str| Rule {
            node: None,
            from: from.into(),
            to: to.into(),
        };
        let naming = Naming {
            namespace: "/".into(),
            remaps: Remaps::resolve(
                &[
                    rule("quad1/pose", "/q1/pose"),
                    rule("/tf", "tf_sim"),
                    rule("quad0/reset", "/r0"),
                ],
                "/",
                "quadsim",
            )
            .unwrap(),
        };
        let f = naming.fleet(&c);
        assert_eq!(f[1].pose, "/q1/pose");
        assert_eq!(f[0].pose, "/quad0/pose");
        assert_eq!((f[0].tf.as_str(), f[1].tf.as_str()), ("/tf_sim", "/tf_sim"));
        assert_eq!(f[0].reset, "/r0");
        assert_eq!(naming.vehicle("quad1").pose, "/q1/pose");
        assert_eq!(naming.vehicle("quad7").pose, "/quad7/pose");
        assert_eq!(Naming::plain("/").fleet(&c), fleet_topics("/", &c));
    }

    #[test]
    fn a_named_fleet_puts_each_vehicle_under_its_name() {
        use crate::config::Config;
        let one = Config::default();
        assert_eq!(fleet_topics("/quad", &one), [Topics::new("quad")]);
        assert_eq!(default_namespace(&one), "quad");
        let mut c = Config::default();
        c.fleet.count = Some(3);
        assert_eq!(default_namespace(&c), "/");
        let f = fleet_topics("/", &c);
        assert_eq!(f[2].pose, "/quad2/pose");
        assert_eq!(f[0].cmd, "/quad0/cmd");
        assert_eq!(f[1].tf, "/tf");
        assert_eq!(f[1].markers, "/markers");
        assert_eq!(
            fleet_topics("/sim", &c)[2].robot_description,
            "/sim/robot_description"
        );
        assert_eq!(Topics::new("quad").markers, "/quad/markers");
        assert_eq!(f[2].input_events, "/input_events");
        assert_eq!(Topics::new("quad").input_events, "/quad/input_events");
        assert_eq!(fleet_topics("/sim", &c)[1].imu, "/sim/quad1/imu");
        assert_eq!(find(&f, "/quad1/cmd"), Some((1, Topic::Cmd)));
        assert_eq!(find(&f, "/tf"), Some((0, Topic::Tf)));
        assert_eq!(find(&f, "/quad9/cmd"), None);
    }
}
