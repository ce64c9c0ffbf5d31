# expect: quadsim.ros__parameters.airframe.masss: unknown field `masss`
quadsim:
  ros__parameters:
    airframe: {masss: 1.0}
