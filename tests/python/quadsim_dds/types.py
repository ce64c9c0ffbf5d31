"""Cyclone DDS mirrors of the node's /tf and /clock types, which only tests read (the commander
reads neither). Every other type is the commander package's
(:mod:`quadsim_commander.dds_types`); these are made the same way: plain (final)
:class:`IdlStruct` (XCDR1, as rmw and RustDDS), rmw-mangled type names, ``.msg`` field order,
``TYPE_HASH`` (Jazzy's RIHS01 hash; tests/python/test_dds_type_hashes.py checks it).
No ``from __future__ import annotations`` here: the field annotations are the IDL types.
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import sequence
from quadsim_commander.dds_types import Header_, Quaternion_, Time_, Vector3_

__all__ = ["Clock_", "TFMessage_", "TransformStamped_", "Transform_"]


# ---- tf2_msgs / rosgraph_msgs -----------------------------------------------------------------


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
    TYPE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    transforms: sequence[TransformStamped_] = field(default_factory=list)


@dataclass
class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    TYPE_HASH = "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564"
    clock: Time_ = field(default_factory=Time_)
