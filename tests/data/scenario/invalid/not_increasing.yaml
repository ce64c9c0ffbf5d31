# expect: commands[1].t: times must increase
duration: 5
commands:
  - {t: 1.0, mode: mixer, u: [9.81, 0, 0, 0]}
  - {t: 0.5, mode: mixer, u: [9.81, 0, 0, 0]}
