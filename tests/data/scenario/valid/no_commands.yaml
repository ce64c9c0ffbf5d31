# A drop from 1 m with the motors off.
duration: 2.0
initial_state: {position: [0, 0, 1], orientation: [0.7071067811865476, 0, 0, 0.7071067811865476]}
