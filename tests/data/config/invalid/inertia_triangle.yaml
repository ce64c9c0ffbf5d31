# expect: quadsim.ros__parameters.airframe.inertia: principal moments must satisfy the triangle inequality
quadsim:
  ros__parameters:
    airframe: {inertia: [0.001, 0.001, 0.005]}
