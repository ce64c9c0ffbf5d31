# expect: quadsim.ros__parameters.clock: unknown variant `wall`
quadsim:
  ros__parameters:
    clock: wall
