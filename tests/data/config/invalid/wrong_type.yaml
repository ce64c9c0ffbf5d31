# expect: quadsim.ros__parameters.gravity
quadsim:
  ros__parameters:
    gravity: strong
