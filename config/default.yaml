# quadsim default configuration (embedded in the binary; `quadsim run` uses it when given none).
# ROS 2 params-file shape: any key may be overridden with `--ros-args -p key:=value`, or given in
# a file with `--config FILE` / `--params-file FILE`. Unknown keys are errors. Units in brackets.
quadsim:
  ros__parameters:
    rate_hz: 1000.0            # [Hz] simulation, control and state-publishing rate (one tick = one step)
    integrator: rk4            # rk4 (4th-order Runge-Kutta) | euler (the seed's explicit Euler)
    gravity: 9.81              # [m/s^2] along world -z
    seed: 0                    # seed of the only random source (IMU noise); same seed, same bits

    airframe:                  # the seed's airframe
      mass: 0.8                # [kg]
      arm_length: 0.5          # [m] centre to each rotor ("+" layout)
      drag_ratio: 100.0        # k: rotor drag torque = F_i / k [N m per N]
      inertia: [0.001, 0.001, 0.002]   # [kg m^2] principal moments Ixx, Iyy, Izz (body FLU)
      linear_drag: [0.05, 0.05, 0.1]   # [N s/m] body-frame linear (rotor) drag: F = -D * v_body

    motors:
      saturation: true         # clamp each motor thrust to [thrust_min, thrust_max]
      thrust_min: 0.0          # [N] per motor
      thrust_max: 4.0          # [N] per motor (thrust/weight about 2)
      time_constant: 0.01      # [s] first-order lag from commanded to actual thrust; 0 = instant

    ground:
      enabled: true            # flat ground at z = 0: the vehicle rests on it and reports landed

    rate_controller:           # MODE_RATES: tau = I K (w_cmd - w) + w x I w
      gains: [20.0, 20.0, 10.0]   # [1/s] K per body axis; closed-loop time constant = 1/K

    imu:                       # white noise + bias random walk (ICM-42688-class MEMS); 0 = ideal
      gyro_noise_density: 0.0001       # [rad/s/sqrt(Hz)]
      gyro_bias_random_walk: 0.00001   # [rad/s^2/sqrt(Hz)]
      accel_noise_density: 0.001       # [m/s^2/sqrt(Hz)]
      accel_bias_random_walk: 0.0001   # [m/s^3/sqrt(Hz)]
