# expect: initial_state.attitude: unknown field `attitude`
duration: 1
initial_state: {attitude: [1, 0, 0, 0]}
