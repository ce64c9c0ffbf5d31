# Hover in rates mode from 2 m.
duration: 5.0
initial_state: {position: [0, 0, 2]}
commands:
  - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}
