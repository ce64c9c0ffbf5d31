# expect: quadsim.ros__parameters.motors.time_constant: must be 0 (no lag) or at least one tick
quadsim:
  ros__parameters:
    motors: {time_constant: 0.0001}
