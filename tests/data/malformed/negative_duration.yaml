# expect: robots[0].path.segments[1].duration
# expect: greater than 0
schema_version: 1
robots:
  - id: 0
    pose: [0, 0, 0]
    path: {mode: speed-time, segments: [{speed: 0.3, duration: 10}, {speed: 0.3, duration: -2}]}
