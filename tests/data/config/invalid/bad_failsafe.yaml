# expect: quadsim.ros__parameters.command.failsafe: unknown variant `land`
quadsim:
  ros__parameters:
    command: {failsafe: land}
