# The seed document's simulation exactly: explicit Euler at 1 ms with quaternion renormalization,
# the seed's airframe, and nothing else (no ground, no motor limits or lag, no drag, ideal IMU).
quadsim:
  ros__parameters:
    rate_hz: 1000.0
    integrator: euler
    gravity: 9.81
    seed: 0
    airframe:
      mass: 0.8
      arm_length: 0.5
      drag_ratio: 100.0
      inertia: [0.001, 0.001, 0.002]
      linear_drag: [0.0, 0.0, 0.0]
    motors:
      saturation: false
      thrust_min: 0.0
      thrust_max: 4.0
      time_constant: 0.0
    ground:
      enabled: false
    rate_controller:
      gains: [20.0, 20.0, 10.0]
    imu:
      gyro_noise_density: 0.0
      gyro_bias_random_walk: 0.0
      accel_noise_density: 0.0
      accel_bias_random_walk: 0.0
