"""A Simulation Interfaces client in its own process, on whichever release of
``simulation_interfaces`` it imports (Jazzy's 1.5.1 from the venv, or 2.1.0 with the prefix
tests/jazzy/build-msgs builds it into first: see ``sim_interfaces_2.env``), written as a client of
that release would be: 1.5.1 has no ``set_*`` flags and spawns from ``uri``, 2.x sets what its
flags say and spawns from ``entity_resource``.

    sim_release_client.py DOMAIN NAMESPACE ENTITY X Y Z SPAWN_NAME SPAWN_X

Teleports ENTITY to (X, Y, Z) with a twist of 0.5 m/s along x (2.x: ``set_pose`` only, so the
twist must not be applied), reads its state back, spawns SPAWN_NAME at (SPAWN_X, 0, 0), lists the
entities, and prints one JSON object: the release seen, what each call answered, and the type
hashes its own request writers announce."""

from __future__ import annotations

import json
import sys


def main() -> None:
    domain, ns, entity = int(sys.argv[1]), sys.argv[2], sys.argv[3]
    x, y, z = (float(v) for v in sys.argv[4:7])
    spawn_name, spawn_x = sys.argv[7], float(sys.argv[8])

    import rclpy
    from geometry_msgs.msg import Point, Quaternion
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from simulation_interfaces.msg import EntityState
    from simulation_interfaces.srv import GetEntities, GetEntityState, SetEntityState, SpawnEntity

    ctx = Context()
    rclpy.init(args=[], context=ctx, domain_id=domain)
    node = Node(f"release_client_{entity}", context=ctx, start_parameter_services=False)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    types = {
        "set_entity_state": SetEntityState,
        "get_entity_state": GetEntityState,
        "spawn_entity": SpawnEntity,
        "get_entities": GetEntities,
    }
    clients = {n: node.create_client(t, f"{ns}/{n}") for n, t in types.items()}
    for n, c in clients.items():
        assert c.wait_for_service(timeout_sec=20.0), f"{n} not found"

    def call(name: str, req):
        fut = clients[name].call_async(req)
        # The first call after discovery may wait for Fast DDS to repair the request.
        ex.spin_until_future_complete(fut, timeout_sec=15.0)
        assert fut.done(), f"{name}: no reply in 15 s"
        return fut.result()

    v2 = hasattr(SetEntityState.Request(), "set_pose")
    out: dict = {"release": "2.x" if v2 else "1.5.1"}

    state = EntityState()
    state.header.frame_id = "world"
    state.pose.position = Point(x=x, y=y, z=z)
    state.pose.orientation = Quaternion(w=1.0)
    state.twist.linear.x = 0.5
    req = SetEntityState.Request(entity=entity, state=state)
    if v2:
        req.set_pose = True  # and not the twist
    out["set_entity_state"] = call("set_entity_state", req).result.result
    got = call("get_entity_state", GetEntityState.Request(entity=entity))
    p, t = got.state.pose.position, got.state.twist.linear
    out["state"] = {"result": got.result.result, "position": [p.x, p.y, p.z], "twist_x": t.x}

    sp = SpawnEntity.Request(name=spawn_name)
    if v2:
        sp.entity_resource.uri = "model://quadcopter"
    else:
        sp.uri = "model://quadcopter"
    sp.initial_pose.header.frame_id = "world"
    sp.initial_pose.pose.position = Point(x=spawn_x, y=0.0, z=0.0)
    sp.initial_pose.pose.orientation = Quaternion(w=1.0)
    r = call("spawn_entity", sp)
    out["spawn_entity"] = [r.result.result, r.entity_name, r.result.error_message]
    r = call("get_entities", GetEntities.Request())
    out["get_entities"] = [r.result.result, list(r.entities)]

    hashes = {}
    for n in types:
        infos = node.get_publishers_info_by_topic(f"rq{ns}/{n}Request", no_mangle=True)
        hashes[n] = sorted(str(i.topic_type_hash) for i in infos if i.node_name == node.get_name())
    out["own_hashes"] = hashes
    print(json.dumps(out), flush=True)
    ex.shutdown(timeout_sec=2.0)
    node.destroy_node()
    ctx.try_shutdown()


if __name__ == "__main__":
    main()
