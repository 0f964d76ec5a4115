# expect: robots[0].path.mode: unknown path mode 'speed_time'; did you mean 'speed-time'
schema_version: 1
robots:
  - id: 0
    pose: [0, 0, 0]
    path: {mode: speed_time, segments: [{speed: 0.3, duration: 10}]}
