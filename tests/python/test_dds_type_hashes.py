"""The ROS 2 Jazzy type hashes that the Cyclone DDS mirrors carry (``TYPE_HASH``, announced in
each endpoint's USER_DATA by :func:`quadsim_commander.backend_cyclonedds.typed_qos`), checked
against Jazzy's own: the ``share/<pkg>/<msg|srv|action>/<Type>.json`` that rosidl wrote into
the venv (the wheels', and tests/jazzy/build-msgs' for quadsim_msgs and simulation_interfaces).
tf2_msgs has no wheel: its TFMessage hash is computed here with rosidl's own function from
geometry_msgs' TransformStamped description. No DDS: nothing here opens a participant."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import pytest

from commander_testing import rclpy_missing

WHY = rclpy_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"the Jazzy wheels not here: {WHY}")

SHARE = Path(sys.prefix) / "share"


def _modules() -> list:
    from quadsim_commander import dds_types

    import action_types
    import rcl_types
    import sim_types
    from quadsim_dds import types as peer_types

    return [dds_types, peer_types, rcl_types, sim_types, action_types]


def _mirrors() -> list[type]:
    """Every IDL mirror the commander package and the suite define."""
    from cyclonedds.idl import IdlStruct

    return [
        v
        for m in _modules()
        for v in vars(m).values()
        if isinstance(v, type) and issubclass(v, IdlStruct) and v.__module__ == m.__name__
    ]


def _jazzy(ros_type: str) -> tuple[str, dict]:
    """The hash of ``pkg/kind/Type[_Part]`` and the type description of its json: the file is
    named for the interface (``Trigger`` for ``Trigger_Request``: ROS type names have no
    underscore), and its ``type_hashes`` list every type it defines."""
    pkg, kind, name = ros_type.split("/")
    path = SHARE / pkg / kind / f"{name.split('_')[0]}.json"
    doc = json.loads(path.read_text())
    hashes = {t["type_name"]: t["hash_string"] for t in doc["type_hashes"]}
    return hashes[ros_type], doc["type_description_msg"]


def _sequence_hash(type_name: str, field: str, element: str) -> str:
    """The RIHS01 hash of the message ``type_name`` whose one field ``field`` is an unbounded
    sequence of ``element`` (a type with a json here), by rosidl's own hash function over the
    description rosidl would build."""
    from rosidl_generator_type_description import calculate_type_hash

    _, elem = _jazzy(element)
    refs = [elem["type_description"], *elem["referenced_type_descriptions"]]
    nested_unbounded_sequence = 145  # FIELD_TYPE_NESTED_TYPE_UNBOUNDED_SEQUENCE
    desc = {
        "type_description": {
            "type_name": type_name,
            "fields": [
                {
                    "name": field,
                    "type": {
                        "type_id": nested_unbounded_sequence,
                        "capacity": 0,
                        "string_capacity": 0,
                        "nested_type_name": element,
                    },
                    "default_value": "",
                }
            ],
        },
        "referenced_type_descriptions": sorted(copy.deepcopy(refs), key=lambda t: t["type_name"]),
    }
    return calculate_type_hash(desc)


def test_the_sequence_hash_is_rosidls():
    # The construction for TFMessage, on a type of the same shape that has a json.
    got = _sequence_hash(
        "visualization_msgs/msg/MarkerArray", "markers", "visualization_msgs/msg/Marker"
    )
    assert got == _jazzy("visualization_msgs/msg/MarkerArray")[0]


def test_every_type_hash_is_jazzys():
    from quadsim_commander.dds_types import ros_type_name

    checked = {}
    for cls in _mirrors():
        if not hasattr(cls, "TYPE_HASH"):
            continue
        ros_type = ros_type_name(cls)
        if ros_type == "tf2_msgs/msg/TFMessage":
            want = _sequence_hash(ros_type, "transforms", "geometry_msgs/msg/TransformStamped")
        else:
            want = _jazzy(ros_type)[0]
        assert cls.TYPE_HASH == want, (cls, ros_type)
        checked[cls.__name__] = ros_type
    # The commander's topic types, the suite's /tf and /clock, and each service type's both
    # halves (the message each endpoint carries, not the service type's own hash).
    assert checked == {
        "PoseStamped_": "geometry_msgs/msg/PoseStamped",
        "TwistStamped_": "geometry_msgs/msg/TwistStamped",
        "Odometry_": "nav_msgs/msg/Odometry",
        "Imu_": "sensor_msgs/msg/Imu",
        "DiagnosticArray_": "diagnostic_msgs/msg/DiagnosticArray",
        "Command_": "quadsim_msgs/msg/Command",
        "Trigger_Request_": "std_srvs/srv/Trigger_Request",
        "Trigger_Response_": "std_srvs/srv/Trigger_Response",
        "Step_Request_": "quadsim_msgs/srv/Step_Request",
        "Step_Response_": "quadsim_msgs/srv/Step_Response",
        "ParticipantEntitiesInfo_": "rmw_dds_common/msg/ParticipantEntitiesInfo",
        "TFMessage_": "tf2_msgs/msg/TFMessage",
        "Clock_": "rosgraph_msgs/msg/Clock",
        "GetParameters_Request_": "rcl_interfaces/srv/GetParameters_Request",
        "GetParameters_Response_": "rcl_interfaces/srv/GetParameters_Response",
        "GetSimulationState_Request_": "simulation_interfaces/srv/GetSimulationState_Request",
        "GetSimulationState_Response_": "simulation_interfaces/srv/GetSimulationState_Response",
        "SendReq": "simulation_interfaces/action/SimulateSteps_SendGoal_Request",
        "SendRep": "simulation_interfaces/action/SimulateSteps_SendGoal_Response",
        "ResultReq": "simulation_interfaces/action/SimulateSteps_GetResult_Request",
        "ResultRep": "simulation_interfaces/action/SimulateSteps_GetResult_Response",
    }


def test_every_request_and_reply_type_has_a_hash():
    # A service endpoint's type is one whose first fields are the rmw_cyclonedds header.
    services = [c for c in _mirrors() if list(c.__annotations__)[:2] == ["client_guid", "seq"]]
    assert len(services) == 12, services
    assert [c for c in services if not hasattr(c, "TYPE_HASH")] == []


def test_typed_qos_adds_the_user_data_rmw_writes():
    from cyclonedds.core import Policy
    from quadsim_commander.backend_cyclonedds import reliable_qos, typed_qos
    from quadsim_commander.dds_types import Header_, PoseStamped_

    base = reliable_qos(7, transient_local=True)
    q = typed_qos(base, PoseStamped_)
    assert q[Policy.Userdata] == Policy.Userdata(
        b"typehash=RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8;"
    )
    assert [p for p in q if not isinstance(p, Policy.Userdata)] == list(base)
    # rmw_dds_common's parser: `key=value;` pairs, the hash "RIHS01_" and 64 hex digits.
    value = q[Policy.Userdata].data.decode()
    key, _, rest = value.partition("=")
    assert key == "typehash" and rest.endswith(";") and rest.count(";") == 1
    assert rest.startswith("RIHS01_") and len(rest[7:-1]) == 64 and int(rest[7:-1], 16) >= 0
    with pytest.raises(TypeError, match="Header_ .* has no TYPE_HASH"):
        typed_qos(base, Header_)  # nested only: no topic's own type
