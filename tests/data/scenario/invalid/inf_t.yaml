# expect: commands[0].t: must be a finite number (got inf)
duration: 5
commands:
  - {t: .inf, mode: rates, u: [9.81, 0, 0, 0]}
