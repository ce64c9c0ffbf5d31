# Every key defaults.
quadsim:
  ros__parameters: {}
