# expect: quadsim.ros__parameters.rate_controller.gains[1]: must be below rate_hz
quadsim:
  ros__parameters:
    rate_controller: {gains: [20, 5000, 10]}
