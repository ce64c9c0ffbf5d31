# expect: commands[0].dt: unknown field `dt`
duration: 1
commands:
  - {t: 0.0, dt: 1, mode: rates, u: [9.81, 0, 0, 0]}
