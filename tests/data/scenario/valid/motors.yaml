duration: 1.0
commands:
  - {t: 0.25, mode: motors, u: [2.5, 2.5, 2.5, 2.5]}
  - {t: 0.5, mode: motors, u: [0, 0, 0, 0]}
