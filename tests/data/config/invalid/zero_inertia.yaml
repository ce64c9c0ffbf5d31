# expect: quadsim.ros__parameters.airframe.inertia[2]: must be > 0
quadsim:
  ros__parameters:
    airframe: {inertia: [0.001, 0.001, 0.0]}
