"""Cyclone DDS mirrors of the ``SimulateSteps`` action's ``send_goal`` and ``get_result``
services in the rmw_cyclonedds wire form (the 16-byte header ``{client_guid, seq}`` first), for
test_simulate_steps.py. Nested messages are flattened: XCDR1 lays a nested struct out as its
fields, so the bytes are the same. Each carries its ``TYPE_HASH`` (Jazzy's RIHS01 hash of
``SimulateSteps_SendGoal_Request`` etc., which its endpoint announces; checked by
test_dds_type_hashes.py).

No ``from __future__ import annotations`` here: the field annotations are the IDL types.
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, int8, int32, int64, uint8, uint32, uint64

PREFIX = "simulation_interfaces::action::dds_::SimulateSteps_"


@dataclass
class SendReq(IdlStruct, typename=PREFIX + "SendGoal_Request_"):
    TYPE_HASH = "RIHS01_275e6fd2fafc5d33dcdc83bdea6de5cf29f30b9df74a3b9514a8c5d501fd0fe3"
    client_guid: uint64 = 0
    seq: int64 = 0
    goal_id: array[uint8, 16] = field(default_factory=lambda: [0] * 16)
    steps: uint64 = 0


@dataclass
class SendRep(IdlStruct, typename=PREFIX + "SendGoal_Response_"):
    TYPE_HASH = "RIHS01_755f44a68d1e8d116f50dfed7ab30a140137fb71ad59eca4851d55abe2b3d4c2"
    client_guid: uint64 = 0
    seq: int64 = 0
    accepted: bool = False
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class ResultReq(IdlStruct, typename=PREFIX + "GetResult_Request_"):
    TYPE_HASH = "RIHS01_4591b0bfbcb881003bbd46a2acebcaddceb977e5352905218688ce5ed051fdeb"
    client_guid: uint64 = 0
    seq: int64 = 0
    goal_id: array[uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class ResultRep(IdlStruct, typename=PREFIX + "GetResult_Response_"):
    TYPE_HASH = "RIHS01_5658172e771cb145a986a8ef4c2b80b5407b741038453b8539e35bed5ff23207"
    client_guid: uint64 = 0
    seq: int64 = 0
    status: int8 = 0
    result: uint8 = 0
    error_message: str = ""
