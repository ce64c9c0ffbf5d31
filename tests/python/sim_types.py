"""Cyclone DDS Python types of two ROS 2 Simulation Interfaces services (simulation_interfaces
2.1.0) in the rmw_cyclonedds wire form (the 16-byte request id before the payload), written from
the standard's .msg/.srv files; each request and response type carries its ``TYPE_HASH``
(Jazzy's RIHS01 hash, which its endpoint announces; checked by test_dds_type_hashes.py). No
``from __future__ import annotations`` here: Cyclone resolves the field types at class
creation."""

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
    TYPE_HASH = "RIHS01_c6d65bc5c0a95ca2886bc57f146f803e01722c84ddb5acd5f32a4417f55eecfb"
    client_guid: uint64 = 0
    seq: int64 = 0
    structure_needs_at_least_one_member: uint8 = 0


@dataclass
class GetSimulationState_Response_(
    IdlStruct, typename="simulation_interfaces::srv::dds_::GetSimulationState_Response_"
):
    TYPE_HASH = "RIHS01_dc80ce852a5ab04c2b23cdd47910cee1bcc46e0f1931cac85825e6916b15517f"
    client_guid: uint64 = 0
    seq: int64 = 0
    state: SimulationState_ = field(default_factory=SimulationState_)
    result: Result_ = field(default_factory=Result_)
