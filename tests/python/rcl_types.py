"""Cyclone DDS Python types of the rcl_interfaces parameter services in the rmw_cyclonedds wire
form (the 16-byte request id before the payload), written from rcl_interfaces' .msg/.srv files
(Jazzy); each request and response type carries its ``TYPE_HASH`` (Jazzy's RIHS01 hash of
``<Type>_Request``/``<Type>_Response``, which its endpoint announces; checked by
test_dds_type_hashes.py). No ``from __future__ import annotations`` here: Cyclone resolves the
field types at class creation."""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int64, sequence, uint8, uint64


@dataclass
class ParameterValue_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8 = 0
    bool_value: bool = False
    integer_value: int64 = 0
    double_value: float64 = 0.0
    string_value: str = ""
    byte_array_value: sequence[uint8] = field(default_factory=list)
    bool_array_value: sequence[bool] = field(default_factory=list)
    integer_array_value: sequence[int64] = field(default_factory=list)
    double_array_value: sequence[float64] = field(default_factory=list)
    string_array_value: sequence[str] = field(default_factory=list)


@dataclass
class GetParameters_Request_(
    IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"
):
    TYPE_HASH = "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6"
    client_guid: uint64 = 0
    seq: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
class GetParameters_Response_(
    IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"
):
    TYPE_HASH = "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a"
    client_guid: uint64 = 0
    seq: int64 = 0
    values: sequence[ParameterValue_] = field(default_factory=list)
