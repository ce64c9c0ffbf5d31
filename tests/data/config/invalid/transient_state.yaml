# expect: quadsim.ros__parameters.qos.imu.durability: must be volatile
quadsim:
  ros__parameters:
    qos:
      imu: {reliability: reliable, durability: transient_local, depth: 10}
