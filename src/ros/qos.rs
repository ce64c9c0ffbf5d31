//! QoS profiles of quadsim's topics (the types are the core's, [`quadsim_core::qos`]), and their
//! rosbag2 `offered_qos_profiles` form.

pub use quadsim_core::qos::{Durability, Qos, Reliability};

/// A [`Qos`] as rosbag2 writes it into a recording.
pub trait Rosbag2Qos {
    /// The `offered_qos_profiles` channel metadata rosbag2 (Jazzy) writes: a YAML list of one
    /// profile, policies as strings, infinite durations as `RMW_DURATION_INFINITE`.
    fn rosbag2_yaml(&self) -> String;
}

impl Rosbag2Qos for Qos {
    fn rosbag2_yaml(&self) -> String {
        let reliability = match self.reliability {
            Reliability::Reliable => "reliable",
            Reliability::BestEffort => "best_effort",
        };
        let durability = match self.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient_local",
        };
        let inf = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: keep_last\n  depth: {}\n  reliability: {reliability}\n  \
             durability: {durability}\n  deadline:{inf}\n  lifespan:{inf}\n  \
             liveliness: automatic\n  liveliness_lease_duration:{inf}\n  \
             avoid_ros_namespace_conventions: false",
            self.depth
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rosbag2_yaml_matches_jazzy_layout() {
        let want = "- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";
        assert_eq!(Qos::STATE.rosbag2_yaml(), want);
    }
}
