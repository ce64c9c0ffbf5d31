"""Cyclone DDS mirrors of the ROS 2 types a quadsim node speaks on the wire: the messages and
services of the commander's Cyclone DDS backend (:mod:`quadsim_commander.backend_cyclonedds`)
and ``ros_discovery_info``, for anyone who talks to the node with Cyclone DDS directly (readers
that keep every sample, other QoS; the test suite's peer does). Importing this module needs
the ``cyclonedds`` extra.

Every class is a plain (final) :class:`IdlStruct`, so Cyclone serializes it as XCDR1, the
encoding rmw and RustDDS use; an appendable/mutable/XCDR2 type would never match the node, and
silently so. Type names follow the rmw mangling ``pkg::msg::dds_::Type_`` (``srv`` for services),
field order is the ``.msg`` order. Services use the rmw_cyclonedds wire form: every request and
reply starts with the 16-byte header ``{uint64 client_guid, int64 seq}``
(:class:`~quadsim_commander.backend_cyclonedds.ServiceClient` fills it in and matches it).

Every type that is a topic's own (not only nested in one) carries ``TYPE_HASH``: its RIHS01 type
hash on ROS 2 Jazzy (rosidl's, from the Jazzy packages' ``share/<pkg>/<msg|srv>/<Type>.json``;
tests/python/test_dds_type_hashes.py checks each against those files). Jazzy's rmw announces
an endpoint's hash in its USER_DATA as ``typehash=RIHS01_...;`` (:func:`type_hash_user_data`),
and rclpy on rmw_cyclonedds_cpp warns of every endpoint without it. A service's request and
reply endpoints announce the hash of the message each carries (``pkg/srv/Type_Request``,
``pkg/srv/Type_Response``), as rmw_fastrtps_cpp and rmw_cyclonedds_cpp do (each takes the hash
of the request or response type support). ``TYPE_HASH`` is a plain class attribute (no
annotation), so no IDL field and no dataclass field.

No ``from __future__ import annotations`` here: the field annotations are the IDL types.
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, int64, sequence, uint8, uint32, uint64


def ros_type_name(sample_type: type) -> str:
    """The ROS type of the mirror ``sample_type``, from its rmw-mangled DDS type name:
    ``geometry_msgs::msg::dds_::PoseStamped_`` -> ``geometry_msgs/msg/PoseStamped``,
    ``std_srvs::srv::dds_::Trigger_Request_`` -> ``std_srvs/srv/Trigger_Request``."""
    parts = sample_type.__idl_typename__.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_"):
        name = sample_type.__idl_typename__
        raise ValueError(f"{name!r} is no rmw type name (pkg::kind::dds_::Type_)")
    pkg, kind, _, name = parts
    return f"{pkg}/{kind}/{name[:-1]}"


def type_hash_user_data(sample_type: type) -> bytes:
    """The USER_DATA of an endpoint of ``sample_type`` as Jazzy's rmw writes it (rmw_dds_common's
    ``encode_type_hash_for_user_data_qos``): ``typehash=RIHS01_<64 hex>;``. :class:`TypeError`
    for a type without ``TYPE_HASH``."""
    type_hash = getattr(sample_type, "TYPE_HASH", None)
    if not isinstance(type_hash, str):
        raise TypeError(
            f"{sample_type.__name__} ({sample_type.__idl_typename__}) has no TYPE_HASH: give it "
            "its ROS 2 Jazzy RIHS01 hash (share/<pkg>/<msg|srv>/<Type>.json), as Jazzy's rmw "
            "announces one on every endpoint"
        )
    return f"typehash={type_hash};".encode()


# ---- builtin_interfaces / std_msgs ------------------------------------------------------------


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0

    def nanos(self) -> int:
        """The stamp in integer nanoseconds."""
        return self.sec * 1_000_000_000 + self.nanosec

    @staticmethod
    def from_nanos(ns: int) -> "Time_":
        return Time_(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_ = field(default_factory=Time_)
    frame_id: str = ""


# ---- geometry_msgs ----------------------------------------------------------------------------


@dataclass
class Point_(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion_(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose_(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point_ = field(default_factory=Point_)
    orientation: Quaternion_ = field(default_factory=Quaternion_)


@dataclass
class PoseStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    TYPE_HASH = "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
    header: Header_ = field(default_factory=Header_)
    pose: Pose_ = field(default_factory=Pose_)


@dataclass
class Twist_(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3_ = field(default_factory=Vector3_)
    angular: Vector3_ = field(default_factory=Vector3_)


@dataclass
class TwistStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    TYPE_HASH = "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64"
    header: Header_ = field(default_factory=Header_)
    twist: Twist_ = field(default_factory=Twist_)


@dataclass
class PoseWithCovariance_(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose_ = field(default_factory=Pose_)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class TwistWithCovariance_(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist_ = field(default_factory=Twist_)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


# ---- nav_msgs / sensor_msgs / diagnostic_msgs ------------------------------------------------


@dataclass
class Odometry_(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    TYPE_HASH = "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
    header: Header_ = field(default_factory=Header_)
    child_frame_id: str = ""
    pose: PoseWithCovariance_ = field(default_factory=PoseWithCovariance_)
    twist: TwistWithCovariance_ = field(default_factory=TwistWithCovariance_)


@dataclass
class Imu_(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    TYPE_HASH = "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b"
    header: Header_ = field(default_factory=Header_)
    orientation: Quaternion_ = field(default_factory=Quaternion_)
    orientation_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    angular_velocity: Vector3_ = field(default_factory=Vector3_)
    angular_velocity_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    linear_acceleration: Vector3_ = field(default_factory=Vector3_)
    linear_acceleration_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)


@dataclass
class KeyValue_(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8 = 0  # `byte` in the .msg: one octet on the wire
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue_] = field(default_factory=list)

    def as_dict(self) -> dict[str, str]:
        """The key/value pairs as a dict."""
        return {kv.key: kv.value for kv in self.values}


@dataclass
class DiagnosticArray_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    TYPE_HASH = "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e"
    header: Header_ = field(default_factory=Header_)
    status: sequence[DiagnosticStatus_] = field(default_factory=list)


# ---- quadsim_msgs -----------------------------------------------------------------------------

MODE_RATES = 0  # u = [collective m/s², roll rate, pitch rate, yaw rate rad/s (body)]
MODE_MIXER = 1  # u = [u_c, u_p, u_q, u_r], the seed's mixer inputs
MODE_MOTORS = 2  # u = [F1, F2, F3, F4] N


@dataclass
class Command_(IdlStruct, typename="quadsim_msgs::msg::dds_::Command_"):
    TYPE_HASH = "RIHS01_cbd615bf61118ec517c59c9d6c7ffd960315240e63073227d31f1839bb8c81fc"
    header: Header_ = field(default_factory=Header_)
    mode: uint8 = MODE_RATES
    u: array[float64, 4] = field(default_factory=lambda: [0.0] * 4)


# ---- services (rmw_cyclonedds wire form: 16-byte request id before the payload) ---------------


@dataclass
class Trigger_Request_(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Request_"):
    TYPE_HASH = "RIHS01_d010825374ce8918e72bfd826c82603e60f45419e932ea976f807b74a863a199"
    client_guid: uint64 = 0
    seq: int64 = 0
    structure_needs_at_least_one_member: uint8 = 0


@dataclass
class Trigger_Response_(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Response_"):
    TYPE_HASH = "RIHS01_2d946c21e2fc3f1e9ca6986a8191d85fcc70097a8bb7771a053564bc47009cdf"
    client_guid: uint64 = 0
    seq: int64 = 0
    success: bool = False
    message: str = ""


@dataclass
class Step_Request_(IdlStruct, typename="quadsim_msgs::srv::dds_::Step_Request_"):
    TYPE_HASH = "RIHS01_074b423c3e4e29fe535cd44ef6fe1dd5b2a66366268e90da064756aa134ce8a1"
    client_guid: uint64 = 0
    seq: int64 = 0
    ticks: uint32 = 0


@dataclass
class Step_Response_(IdlStruct, typename="quadsim_msgs::srv::dds_::Step_Response_"):
    TYPE_HASH = "RIHS01_53237385a243015cb657d676e6eaf1a62ff214a19bf874623fb4bab50895d6d7"
    client_guid: uint64 = 0
    seq: int64 = 0
    success: bool = False
    tick: uint64 = 0


# ---- rmw_dds_common: ros_discovery_info (Jazzy: 16-byte Gid) ----------------------------------


@dataclass
class Gid_(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class NodeEntitiesInfo_(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str = ""
    node_name: str = ""
    reader_gid_seq: sequence[Gid_] = field(default_factory=list)
    writer_gid_seq: sequence[Gid_] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo_(
    IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
):
    TYPE_HASH = "RIHS01_91a0593bacdcc50ea9bdcf849a938b128412cc1ea821245c663bcd26f83c295e"
    gid: Gid_ = field(default_factory=Gid_)
    node_entities_info_seq: sequence[NodeEntitiesInfo_] = field(default_factory=list)


STATE_TYPES: dict[str, type] = {
    "pose": PoseStamped_,
    "twist": TwistStamped_,
    "odom": Odometry_,
    "imu": Imu_,
}
"""The per-tick state topics under the node's namespace and their types."""
