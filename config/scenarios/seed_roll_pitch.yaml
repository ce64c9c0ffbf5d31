# The seed's second run: roll and pitch pulses of +1e-3 (1.0-1.2 s) and -1e-3 (1.4-1.6 s).
# With config/seed.yaml: roll = pitch = 4.6 deg afterwards, x drifts positive and y negative.
duration: 10.0
initial_state: {position: [0, 0, 2]}
commands:
  - {t: 0.0, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 1.0, mode: mixer, u: [9.86, 0.001, 0.001, 0]}
  - {t: 1.2, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 1.4, mode: mixer, u: [9.86, -0.001, -0.001, 0]}
  - {t: 1.6, mode: mixer, u: [9.86, 0, 0, 0]}
