# expect: quadsim.ros__parameters.on_non_finite: unknown variant `ignore`
quadsim:
  ros__parameters:
    on_non_finite: ignore
