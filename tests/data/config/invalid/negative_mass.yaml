# expect: quadsim.ros__parameters.airframe.mass: must be > 0 (got -0.8)
quadsim:
  ros__parameters:
    airframe: {mass: -0.8}
