"""Cyclone DDS mirrors of the ROS 2 types quadsim speaks on the wire, for the test suite's peer.

The types the commander needs (messages, services, ros_discovery_info) are defined once, in the
installed package (:mod:`quadsim_commander._dds_types`, ``pip install ./python``), and
re-exported here; the ones only tests use (/tf, /clock) are defined below. Every class is a plain
(final) :class:`IdlStruct`, so Cyclone serializes it as XCDR1, the encoding rmw and RustDDS use;
type names follow the rmw mangling ``pkg::msg::dds_::Type_``, field order is the ``.msg`` order.
Services use the rmw_cyclonedds wire form (a 16-byte ``{client_guid, seq}`` header: see
:mod:`quadsim_dds.peer`).
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import sequence

from quadsim_commander._dds_types import (
    MODE_MIXER,
    MODE_MOTORS,
    MODE_RATES,
    STATE_TYPES,
    Command_,
    DiagnosticArray_,
    DiagnosticStatus_,
    Gid_,
    Header_,
    Imu_,
    KeyValue_,
    NodeEntitiesInfo_,
    Odometry_,
    ParticipantEntitiesInfo_,
    Point_,
    Pose_,
    PoseStamped_,
    PoseWithCovariance_,
    Quaternion_,
    Step_Request_,
    Step_Response_,
    Time_,
    Trigger_Request_,
    Trigger_Response_,
    Twist_,
    TwistStamped_,
    TwistWithCovariance_,
    Vector3_,
)

__all__ = [
    "MODE_MIXER",
    "MODE_MOTORS",
    "MODE_RATES",
    "STATE_TYPES",
    "Clock_",
    "Command_",
    "DiagnosticArray_",
    "DiagnosticStatus_",
    "Gid_",
    "Header_",
    "Imu_",
    "KeyValue_",
    "NodeEntitiesInfo_",
    "Odometry_",
    "ParticipantEntitiesInfo_",
    "Point_",
    "Pose_",
    "PoseStamped_",
    "PoseWithCovariance_",
    "Quaternion_",
    "Step_Request_",
    "Step_Response_",
    "TFMessage_",
    "Time_",
    "Transform_",
    "TransformStamped_",
    "Trigger_Request_",
    "Trigger_Response_",
    "Twist_",
    "TwistStamped_",
    "TwistWithCovariance_",
    "Vector3_",
]


# ---- tf2_msgs / rosgraph_msgs (the node's /tf and /clock; the commander reads neither) ---------


@dataclass
class Transform_(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3_ = field(default_factory=Vector3_)
    rotation: Quaternion_ = field(default_factory=Quaternion_)


@dataclass
class TransformStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header_ = field(default_factory=Header_)
    child_frame_id: str = ""
    transform: Transform_ = field(default_factory=Transform_)


@dataclass
class TFMessage_(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped_] = field(default_factory=list)


@dataclass
class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time_ = field(default_factory=Time_)
