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

    on_non_finite: reset       # a step gives a non-finite state: reset (to initial_state, counted) | stop (end the run, exit 1)

    initial_state:             # where the node starts and where ~/reset returns
      position: [0.0, 0.0, 0.0]        # [m] world (on the ground)
      orientation: [1.0, 0.0, 0.0, 0.0] # [w, x, y, z] body -> world
      velocity: [0.0, 0.0, 0.0]        # [m/s] world
      body_rates: [0.0, 0.0, 0.0]      # [rad/s] body

    fleet:                     # the vehicles this node flies; one by default, its topics under the node's namespace (/quad/...)
      # count: 1               # 1..128; default: as many as names, else 1. A fleet puts each vehicle's topics
                               # under its name (/quad3/pose, /quad3/cmd, TF quad3/base_link), the node at /quadsim
      names: []                # default quad0 ... quad{count-1}; ROS name tokens, no duplicates
      spacing: 2.0             # [m] the vehicles spawn on a square grid of this spacing centred on initial_state
      vehicles: {}             # per-vehicle overrides by name, e.g. {quad3: {initial_state: {position: [6, 0, 0]}, airframe: {mass: 1.0}}}

    clock: realtime            # realtime (wall clock) | lockstep (advances on ~/step) | fast (as fast as possible)

    command:                   # the ~/cmd subscription (quadsim_msgs/msg/Command)
      timeout: 0.5             # [s] of sim time without a valid command -> failsafe
      failsafe: hover          # hover (zero rates at u_c = g) | cut (motors off) | hold (keep the last)
      initial: idle            # before the first command: idle (motors off) | hover
      limits:                  # commands beyond these are rejected and counted
        collective: 100.0      # [m/s^2] |u_c| in rates and mixer modes
        rate: 50.0             # [rad/s] |body rate| in rates mode
        mixer: 10000.0         # |u_p|, |u_q| [N m], |u_r| [N m k^2] in mixer mode
        motor: 100.0           # [N] |F_i| in motors mode

    qos:                       # reliability: reliable | best_effort; durability: volatile | transient_local
      pose: {reliability: reliable, durability: volatile, depth: 10}   # state topics: match reliable
      twist: {reliability: reliable, durability: volatile, depth: 10}  # and best-effort readers;
      odom: {reliability: reliable, durability: volatile, depth: 10}   # never transient_local
      imu: {reliability: reliable, durability: volatile, depth: 10}
      tf: {reliability: reliable, durability: volatile, depth: 100}
      clock: {reliability: best_effort, durability: volatile, depth: 1}
      diagnostics: {reliability: reliable, durability: volatile, depth: 10}
      cmd: {reliability: best_effort, durability: volatile, depth: 1}       # subscription: matches any writer

    realtime:                  # the loop thread (clock: realtime)
      max_catch_up: 10         # ticks later than this many periods are stepped but not published
      priority: 80             # SCHED_FIFO priority where permitted (1-99); 0 = normal scheduling
      lock_memory: true        # mlockall where permitted

    publish:
      rate_hz: {}              # [Hz] per state topic, e.g. {pose: 100, imu: 500}: divided down from the tick
                               # (physics stays at rate_hz); a topic not named goes out every tick
      tf_rate_hz: 100.0        # [Hz] /tf world -> base_link
      clock_rate_hz: 1000.0    # [Hz] /clock in lockstep and fast modes
      diagnostics_rate_hz: 1.0 # [Hz] /diagnostics
      markers_rate_hz: 10.0    # [Hz] markers (rotor thrust arrows, the path) for RViz/Foxglove; 0 = none
      markers_trail: 10.0      # [s] of path the markers and the live view show
      queue_depth: 256         # ticks queued between the loop and DDS; oldest dropped (counted) when full

    record:
      enabled: true            # record every session to MCAP
      dir: recordings          # recordings/quadsim_<UTC timestamp>.mcap
      flush_interval: 0.1      # [s] between chunk flushes: the most a SIGKILL can lose (<= 0.25)

    live:                      # the live view for Foxglove/Lichtblick (Foxglove WebSocket protocol)
      enabled: false           # or: quadsim run --live [ADDR]
      address: 127.0.0.1:8765  # HOST:PORT; anything but loopback lets anyone on that network watch
