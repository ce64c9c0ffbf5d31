# expect: quadsim.ros__parameters.imu.gyro_noise_density: must be >= 0
quadsim:
  ros__parameters:
    imu: {gyro_noise_density: -1e-4}
