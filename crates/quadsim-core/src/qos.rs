//! QoS profiles of quadsim's topics, as the config holds them (`qos.<topic>`). What they mean
//! on the wire (ros2-client's policies) and in a recording (rosbag2's `offered_qos_profiles`) is
//! the `quadsim` crate's (`quadsim::ros::qos`).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    Reliable,
    BestEffort,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Durability {
    Volatile,
    TransientLocal,
}

/// A topic's QoS: keep-last `depth`, with reliability and durability.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Qos {
    pub reliability: Reliability,
    pub durability: Durability,
    pub depth: u32,
}

impl Qos {
    /// State topics: reliable, volatile, keep last 10 (matches reliable and best-effort readers).
    pub const STATE: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
    };

    /// `/parameter_events`: rclcpp's and rclpy's `qos_profile_parameter_events` (reliable,
    /// volatile, keep last 1000).
    pub const PARAMETER_EVENTS: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 1000,
    };

    /// `markers`: reliable, volatile, keep last 10 (RViz's MarkerArray display default).
    pub const MARKERS: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
    };

    /// `input_events` (recorded only; as a topic would be offered for `ros2 bag play`):
    /// reliable, volatile, keep last 1000, as `/parameter_events`.
    pub const INPUT_EVENTS: Qos = Qos::PARAMETER_EVENTS;

    /// `robot_description`: robot_state_publisher's profile (reliable, transient local, keep
    /// last 1), so that a viewer started later still gets the model.
    pub const LATCHED: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::TransientLocal,
        depth: 1,
    };
}
