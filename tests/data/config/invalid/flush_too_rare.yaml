# expect: quadsim.ros__parameters.record.flush_interval: must be <= 0.25 s
quadsim:
  ros__parameters:
    record: {flush_interval: 1.0}
