/**:
  ros__parameters:
    integrator: euler
    rate_hz: 500.0
