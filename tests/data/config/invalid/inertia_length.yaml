# expect: quadsim.ros__parameters.airframe.inertia
quadsim:
  ros__parameters:
    airframe: {inertia: [0.001, 0.001]}
