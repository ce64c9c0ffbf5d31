# expect: quadsim.ros__parameters.initial_state.position[2]: must be a finite number
quadsim:
  ros__parameters:
    initial_state: {position: [0, 0, .nan]}
