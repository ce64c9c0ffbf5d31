# The seed's first run: thrust just above g, yaw input +10 for 1 s, 0 for 1 s, -10 for 1 s.
# With config/seed.yaml: yaw ends at 57.3 deg (1 rad) and z rises.
duration: 10.0
initial_state: {position: [0, 0, 2]}
commands:
  - {t: 0.0, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 1.0, mode: mixer, u: [9.86, 0, 0, 10]}
  - {t: 2.0, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 3.0, mode: mixer, u: [9.86, 0, 0, -10]}
  - {t: 4.0, mode: mixer, u: [9.86, 0, 0, 0]}
