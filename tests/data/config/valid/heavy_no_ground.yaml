quadsim:
  ros__parameters:
    gravity: 9.80665
    airframe: {mass: 2.5, arm_length: 0.25, drag_ratio: 60, inertia: [0.02, 0.02, 0.035]}
    motors: {saturation: true, thrust_min: 0.5, thrust_max: 12.0, time_constant: 0.03}
    ground: {enabled: false}
