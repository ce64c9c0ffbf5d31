# expect: quadsim.ros__parameters.rate_hz: must be > 0
quadsim:
  ros__parameters:
    rate_hz: 0
