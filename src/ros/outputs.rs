//! Every topic of the node, declared once: its id ([`Topic`]), its ROS type, whether it is each
//! vehicle's or the node's, the config key of its cadence, its QoS, and whether it is published,
//! recorded and shown live. The recording's channels (`record::SessionLog`), the live view's
//! channels (`live::sink`), the DDS writers and the `cmd` subscription (`dds::node::entities`)
//! and the message type of each topic ([`super::schema::of`]) come from this table. Adding a
//! topic is one row here plus its conversion: the message in the engine's output
//! (`TickOutput`) and its encoding in [`super::encoded::Encoded::encode`]; the encoder keeps the
//! node's messages by topic, and the recorder, the DDS thread and the live view take them in
//! table order.

use super::qos::Qos;
use super::schema::MsgType;
use super::topics::Topic;
use crate::config::QosParams;

/// Whose topic it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// One per vehicle, under the vehicle's namespace (`/quad3/pose`).
    Vehicle,
    /// One for the node, under its namespace (`/quad/markers`) or global (`/tf`).
    Node,
}

/// One row of [`OUTPUTS`].
#[derive(Clone, Copy, Debug)]
pub struct Output {
    pub topic: Topic,
    pub ty: &'static MsgType,
    pub scope: Scope,
    /// When a message is due: the config key of its rate, or what makes one.
    pub cadence: &'static str,
    /// Its QoS under a config's `qos`.
    pub qos: fn(&QosParams) -> Qos,
    /// Published over DDS by the node (`cmd` is subscribed).
    pub published: bool,
    /// Recorded by `quadsim run` (when the config has it: /clock only in sim time, markers
    /// only at a rate above 0).
    pub recorded: bool,
    /// Served by the live view.
    pub live: bool,
    /// Only with a tick's state: recorded on a tick that stepped (not a halt), published with a
    /// state that is published (not a tick skipped to catch up). The others go whenever they
    /// come (/diagnostics also at a halt).
    pub with_state: bool,
}

use super::schema as s;

/// The table (see the module docs), in the order a vehicle's and the node's channels are made.
pub const OUTPUTS: [Output; 12] = [
    Output {
        topic: Topic::Pose,
        ty: &s::POSE_STAMPED,
        scope: Scope::Vehicle,
        cadence: "publish.rate_hz.pose",
        qos: |q| q.pose,
        published: true,
        recorded: true,
        live: true,
        with_state: true,
    },
    Output {
        topic: Topic::Twist,
        ty: &s::TWIST_STAMPED,
        scope: Scope::Vehicle,
        cadence: "publish.rate_hz.twist",
        qos: |q| q.twist,
        published: true,
        recorded: true,
        live: true,
        with_state: true,
    },
    Output {
        topic: Topic::Odom,
        ty: &s::ODOMETRY,
        scope: Scope::Vehicle,
        cadence: "publish.rate_hz.odom",
        qos: |q| q.odom,
        published: true,
        recorded: true,
        live: true,
        with_state: true,
    },
    Output {
        topic: Topic::Imu,
        ty: &s::IMU,
        scope: Scope::Vehicle,
        cadence: "publish.rate_hz.imu",
        qos: |q| q.imu,
        published: true,
        recorded: true,
        live: true,
        with_state: true,
    },
    Output {
        topic: Topic::Cmd,
        ty: &s::COMMAND,
        scope: Scope::Vehicle,
        cadence: "each command, at the tick it is applied",
        qos: |q| q.cmd,
        published: false,
        recorded: true,
        live: true,
        with_state: false,
    },
    Output {
        topic: Topic::Tf,
        ty: &s::TF_MESSAGE,
        scope: Scope::Node,
        cadence: "publish.tf_rate_hz",
        qos: |q| q.tf,
        published: true,
        recorded: true,
        live: true,
        with_state: true,
    },
    Output {
        topic: Topic::Markers,
        ty: &s::MARKER_ARRAY,
        scope: Scope::Node,
        cadence: "publish.markers_rate_hz",
        qos: |_| Qos::MARKERS,
        published: true,
        recorded: true,
        live: true,
        with_state: true,
    },
    Output {
        topic: Topic::Clock,
        ty: &s::CLOCK,
        scope: Scope::Node,
        cadence: "publish.clock_rate_hz (lockstep and fast)",
        qos: |q| q.clock,
        published: true,
        recorded: true,
        live: true,
        with_state: true,
    },
    Output {
        topic: Topic::Diagnostics,
        ty: &s::DIAGNOSTIC_ARRAY,
        scope: Scope::Node,
        cadence: "publish.diagnostics_rate_hz",
        qos: |q| q.diagnostics,
        published: true,
        recorded: true,
        live: true,
        with_state: false,
    },
    Output {
        topic: Topic::ParameterEvents,
        ty: &s::PARAMETER_EVENT,
        scope: Scope::Node,
        cadence: "each parameter change, at the tick it takes effect",
        qos: |_| Qos::PARAMETER_EVENTS,
        published: true,
        recorded: true,
        live: false,
        with_state: false,
    },
    Output {
        topic: Topic::RobotDescription,
        ty: &s::STRING,
        scope: Scope::Node,
        cadence: "once, at start (transient local)",
        qos: |_| Qos::LATCHED,
        published: true,
        recorded: true,
        live: true,
        with_state: false,
    },
    Output {
        topic: Topic::InputEvents,
        ty: &s::INPUT_EVENT,
        scope: Scope::Node,
        cadence: "each input event but the commands, at the tick it is applied",
        qos: |_| Qos::INPUT_EVENTS,
        published: false,
        recorded: true,
        live: false,
        with_state: false,
    },
];

/// The row of `topic`.
pub fn of(topic: Topic) -> &'static Output {
    // Every topic has a row (tests below).
    OUTPUTS
        .iter()
        .find(|o| o.topic == topic)
        .unwrap_or(&OUTPUTS[0])
}

/// The rows of `scope` that `keep` keeps, in table order.
pub fn each(scope: Scope, keep: fn(&Output) -> bool) -> impl Iterator<Item = &'static Output> {
    OUTPUTS.iter().filter(move |o| o.scope == scope && keep(o))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_one_row() {
        for t in Topic::ALL {
            assert_eq!(OUTPUTS.iter().filter(|o| o.topic == t).count(), 1, "{t:?}");
            assert_eq!(of(t).topic, t);
        }
        assert_eq!(OUTPUTS.len(), Topic::ALL.len());
    }

    #[test]
    fn a_vehicle_has_its_four_state_topics_then_its_commands() {
        let v: Vec<Topic> = each(Scope::Vehicle, |_| true).map(|o| o.topic).collect();
        assert_eq!(v[..4], Topic::STATE);
        assert_eq!(v[4], Topic::Cmd);
        let q = crate::config::Config::default().qos;
        assert_eq!((of(Topic::Imu).qos)(&q), q.imu);
        assert_eq!((of(Topic::Markers).qos)(&q), Qos::MARKERS);
    }
}
