# expect: quadsim.ros__parameters.qos.state.durability: must be volatile
quadsim:
  ros__parameters:
    qos:
      state: {reliability: reliable, durability: transient_local, depth: 10}
