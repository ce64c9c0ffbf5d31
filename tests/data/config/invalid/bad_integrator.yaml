# expect: quadsim.ros__parameters.integrator: unknown variant `rk45`
quadsim:
  ros__parameters:
    integrator: rk45
