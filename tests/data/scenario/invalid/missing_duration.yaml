# expect: missing field `duration`
commands: []
