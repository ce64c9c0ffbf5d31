# expect: commands[0].mode: unknown variant `thrust`
duration: 5
commands:
  - {t: 0.0, mode: thrust, u: [9.81, 0, 0, 0]}
