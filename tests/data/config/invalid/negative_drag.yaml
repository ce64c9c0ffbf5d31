# expect: quadsim.ros__parameters.airframe.linear_drag[0]: must be >= 0
quadsim:
  ros__parameters:
    airframe: {linear_drag: [-0.1, 0, 0]}
