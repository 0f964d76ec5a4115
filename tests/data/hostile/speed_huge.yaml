# expect: robots[0].path.segments[0].speed
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0], path: {mode: speed-time, segments: [{speed: 1e300, duration: 5}]}}
