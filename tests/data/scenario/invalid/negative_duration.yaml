# expect: duration: must be > 0
duration: -1
