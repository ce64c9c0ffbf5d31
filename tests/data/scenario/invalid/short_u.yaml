# expect: commands[0].u: must have 4 numbers (got 3)
duration: 5
commands:
  - {t: 0.0, mode: rates, u: [9.81, 0, 0]}
