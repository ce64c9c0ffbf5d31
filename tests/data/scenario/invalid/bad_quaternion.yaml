# expect: initial_state.orientation: must be a unit quaternion
duration: 1
initial_state: {orientation: [2, 0, 0, 0]}
