"""Cyclone DDS Python types of the rcl_interfaces parameter services in the rmw_cyclonedds wire
form (the 16-byte request id before the payload), written from rcl_interfaces' .msg/.srv files
(Jazzy). No ``from __future__ import annotations`` here: Cyclone resolves the field types at
class creation."""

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
    client_guid: uint64 = 0
    seq: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
class GetParameters_Response_(
    IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"
):
    client_guid: uint64 = 0
    seq: int64 = 0
    values: sequence[ParameterValue_] = field(default_factory=list)
