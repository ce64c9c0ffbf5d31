# expect: commands[0].u[1]: must be a finite number (got NaN)
duration: 5
commands:
  - {t: 0.0, mode: rates, u: [9.81, .nan, 0, 0]}
