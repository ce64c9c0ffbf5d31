"""Cyclone DDS Python types of two ROS 2 Simulation Interfaces services (simulation_interfaces
2.1.0) in the rmw_cyclonedds wire form (the 16-byte request id before the payload), written from
the standard's .msg/.srv files. No ``from __future__ import annotations`` here: Cyclone resolves
the field types at class creation."""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int64, uint8, uint64


@dataclass
class Result_(IdlStruct, typename="simulation_interfaces::msg::dds_::Result_"):
    result: uint8 = 0
    error_message: str = ""


@dataclass
class SimulationState_(IdlStruct, typename="simulation_interfaces::msg::dds_::SimulationState_"):
    state: uint8 = 0


@dataclass
class GetSimulationState_Request_(
    IdlStruct, typename="simulation_interfaces::srv::dds_::GetSimulationState_Request_"
):
    client_guid: uint64 = 0
    seq: int64 = 0
    structure_needs_at_least_one_member: uint8 = 0


@dataclass
class GetSimulationState_Response_(
    IdlStruct, typename="simulation_interfaces::srv::dds_::GetSimulationState_Response_"
):
    client_guid: uint64 = 0
    seq: int64 = 0
    state: SimulationState_ = field(default_factory=SimulationState_)
    result: Result_ = field(default_factory=Result_)
