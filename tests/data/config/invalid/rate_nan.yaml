# expect: quadsim.ros__parameters.rate_hz: must be a finite number
quadsim:
  ros__parameters:
    rate_hz: .nan
