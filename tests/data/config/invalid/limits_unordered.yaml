# expect: quadsim.ros__parameters.motors.thrust_max: must be greater than motors.thrust_min
quadsim:
  ros__parameters:
    motors: {thrust_min: 3.0, thrust_max: 1.0}
