# The seed's yaw scenario cut to 0.6 s (golden recording input; see README.md here).
duration: 0.6
initial_state: {position: [0, 0, 2]}
commands:
  - {t: 0.0, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 0.2, mode: mixer, u: [9.86, 0, 0, 10]}
  - {t: 0.4, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 0.5, mode: rates, u: [10.2, 0.5, -0.3, 1.0]}
