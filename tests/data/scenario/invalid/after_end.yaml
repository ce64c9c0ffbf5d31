# expect: commands[0].t: must be within [0, duration = 5]
duration: 5
commands:
  - {t: 6.0, mode: rates, u: [9.81, 0, 0, 0]}
