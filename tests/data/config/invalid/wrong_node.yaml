# expect: needs one top-level section `quadsim:`
talker:
  ros__parameters: {}
