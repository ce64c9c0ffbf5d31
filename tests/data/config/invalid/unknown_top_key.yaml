# expect: quadsim.ros__parameters.rate: unknown field `rate`
quadsim:
  ros__parameters:
    rate: 500
